"""Measurement models (docs/sensors.md, "Measurement models"): spec, arithmetic, simulator.

Sources of truth: the Webots DistanceSensor lookup-table definition (linear interpolation
between rows, noise standard deviation = relative noise x value, values bounded by the
table; its Khepera III table in robots/khepera3.yaml), the range-proportional noise
sigma = a + b d + c d^2, and the paper's Exp. III taken literally (sigma = 1 raw unit).
Monte Carlo checks use paired episodes (common random numbers) and bounds several standard
errors wide, so they hold for any seed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from safetykit.errors import SpecError
from safetykit.sim import instruments, simulate
from safetykit.sim.params import params_from_spec
from safetykit.spec import load_spec
from safetykit.spec.sensors import table_slope, table_value


@pytest.fixture(scope="module")
def khepera():
    return load_spec("khepera3")


@pytest.fixture(scope="module")
def kparams(khepera):
    return params_from_spec(khepera)


def _table(spec):
    return spec.sensors[3].response.table


def _deliver(params, d, err_m=0.0, err_raw=0.0, z=None):
    """What every ray of one pose delivers when each true distance is ``d`` [m]."""
    true = np.full((1, params.n_rays), d, dtype=float)
    em = np.full((1, params.n_sensors), err_m)
    er = np.full((1, params.n_sensors), err_raw)
    zz = None if z is None else np.full((1, params.n_rays), z)
    return instruments.deliver(true, em, er, zz, None, None, params)


# ----------------------------------------------------------------------------- spec
def test_khepera_uses_its_webots_table_with_its_own_noise(khepera):
    """The built-in's nominal sensor is the Webots table (21 rows, noise column) in raw units."""
    table = _table(khepera)
    assert len(table) == 21 and table[0] == (0.0, 3983, 0.0015) and table[-1] == (0.4455, 7, 1.0)
    assert all(s.response.kind == "lookup_table" for s in khepera.sensors)
    assert khepera.controller.braitenberg.speed_unit == 0.00053429
    assert khepera.controller.braitenberg.value_range == 2000
    # r_Y = 0.086 m is about raw 100, r_R = 0.026 m about raw 1500 (docs/robots.md).
    assert table_value(table, 0.086) == pytest.approx(100, abs=2)
    assert table_value(table, 0.026) == pytest.approx(1500, rel=0.03)


def test_a_robot1_spec_without_response_reads_metres():
    spec = load_spec("tests/data/minimal.yaml")
    assert all(s.response.kind == "range" for s in spec.sensors)
    assert spec.controller.perception == "nearest"
    assert spec.controller.addons == ("memory", "speed_cap", "turn_commit", "progress_escape")


@pytest.mark.parametrize(
    ("update", "message"),
    [
        ({"sensors[0].response.table": [[0.0, 10, 0], [0.1, 10, 0]]}, "strictly monotone"),
        ({"sensors[0].response.table": [[0.0, 10, 0], [0.0, 5, 0]]}, "increase strictly"),
        ({"controller.braitenberg": None}, "controller.braitenberg"),
        ({"controller.addons": ["memory", "memory"]}, "listed twice"),
        ({"controller.addons": ["memry"]}, "memory"),
        ({"sensors[0].response.min_range": 0.6}, "smaller than the range"),
    ],
)
def test_bad_measurement_models_are_spec_errors(khepera, update, message):
    with pytest.raises(SpecError, match=message):
        khepera.with_values(update)


def test_raw_units_need_a_lookup_table():
    spec = load_spec("pioneer3dx")
    with pytest.raises(SpecError, match="lookup_table"):
        spec.with_values({"sensors[0].error.units": "raw"})


def test_raw_sigma_is_range_equivalent_by_the_local_slope(khepera):
    """sigma = 1 raw unit is 1 / |T'(r_Y)| m for the model: 0.39 mm at r_Y (the
    Webots lookup table, docs/robots.md)."""
    spec = khepera.with_values({"sensors[3].error.sigma": 1.0, "sensors[3].error.units": "raw"})
    slope = abs(table_slope(_table(spec), 0.086))  # ds3 is on the outline: exit distance 0
    assert spec.sigmas[3] == pytest.approx(1.0 / slope, rel=1e-12)
    assert spec.sigmas[3] == pytest.approx(0.39e-3, abs=0.01e-3)


# ----------------------------------------------------------------------------- arithmetic
def test_table_reads_back_its_own_distances(kparams):
    """Without errors the controller's estimate is the true distance inside the table
    (forward and backward interpolation are exact inverses); beyond it, the range."""
    for d in (0.0, 0.004, 0.02, 0.05, 0.086, 0.12, 0.3, 0.44):
        _, estimate = _deliver(kparams, d)
        np.testing.assert_allclose(estimate, d, rtol=0, atol=1e-12)
    value, estimate = _deliver(kparams, 0.48)
    np.testing.assert_array_equal(value, 7.0)
    np.testing.assert_array_equal(estimate, 0.5)


@pytest.mark.parametrize("d", [0.03, 0.06, 0.09, 0.2])
def test_a_raw_error_maps_to_a_range_error_by_the_local_slope(kparams, khepera, d):
    """A raw error e (small enough to stay in the segment) moves the estimate by e / T'(d):
    the table is linear between rows, so the relation is exact there."""
    slope = table_slope(_table(khepera), d)
    e = 0.2 * abs(slope) * 1e-3  # a fifth of a millimetre's worth of raw value
    _, estimate = _deliver(kparams, d, err_raw=e)
    np.testing.assert_allclose(estimate - d, e / slope, rtol=1e-9, atol=1e-15)
    # The same error in metres is added to the distance before the table.
    _, estimate = _deliver(kparams, d, err_m=-1e-4)
    np.testing.assert_allclose(estimate, d - 1e-4, rtol=0, atol=1e-12)


def test_webots_noise_is_relative_to_the_value(kparams, khepera):
    """Delivered noise standard deviation = relative noise x value (Webots); 6 SE bound."""
    d, n = 0.06, 40_000
    y = table_value(_table(khepera), d)
    rows = np.asarray(_table(khepera))
    rel = np.interp(d, rows[:, 0], rows[:, 2])
    z = np.random.default_rng().standard_normal((n, kparams.n_rays))
    true = np.full((n, kparams.n_rays), d)
    value, _ = instruments.deliver(true, None, None, z, None, None, kparams)
    sd = value[:, 3].std(ddof=1)
    assert abs(sd / (rel * y) - 1.0) < 6.0 / math.sqrt(2 * n)


def test_values_stay_within_the_table_and_quantise(khepera):
    """Values are bounded by the table's range (Webots) and rounded to `quantisation`."""
    spec = khepera.with_values({"sensors[3].response.quantisation": 10.0})
    params = params_from_spec(spec)
    value, _ = _deliver(params, 0.001, err_raw=500.0)
    assert value[0, 3] == 3980.0 and value[0, 0] == 3983.0
    value, _ = _deliver(params, 0.3, err_raw=-500.0)
    assert np.all(np.delete(value, 3) == 7.0) and value[0, 3] == 10.0  # 7 rounds to 10
    value, _ = _deliver(params, 0.0605)
    assert value[0, 3] % 10.0 == 0.0


def test_range_proportional_noise_and_min_range():
    """sigma(d) = a + b d + c d^2 per ray; a true distance below min_range gives no return."""
    spec = load_spec("pioneer3dx").with_values(
        {
            "sensors[0].response": {
                "kind": "range_proportional",
                "a": 0.01,
                "b": 0.02,
                "c": 0.03,
                "min_range": 0.5,
            }
        }
    )
    params = params_from_spec(spec)
    d, n = 2.0, 20_000
    z = np.random.default_rng().standard_normal((n, params.n_rays))
    value, estimate = instruments.deliver(
        np.full((n, params.n_rays), d), None, None, z, None, None, params
    )
    expected = 0.01 + 0.02 * d + 0.03 * d * d
    assert abs(value.std(ddof=1) / expected - 1.0) < 6.0 / math.sqrt(2 * n * params.n_rays) * 3
    value, estimate = instruments.deliver(
        np.full((1, params.n_rays), 0.4), None, None, None, None, None, params
    )
    np.testing.assert_array_equal(estimate, 3.5)


# ----------------------------------------------------------------------------- simulator
def _paired(a, b, attr):
    diff = np.asarray(getattr(b, attr), float) - np.asarray(getattr(a, attr), float)
    return float(diff.mean()), float(diff.std(ddof=1) / math.sqrt(diff.size))


def _no_table_noise(spec):
    updates = {}
    for i, sensor in enumerate(spec.sensors):
        updates[f"sensors[{i}].response.table"] = [[d, v, 0.0] for d, v, _ in sensor.response.table]
    return spec.with_values(updates)


def _within(a, b, tolerances):
    """Paired means within 4 standard errors plus a practical tolerance, per outcome."""
    for attr, tolerance in tolerances.items():
        mean, se = _paired(a, b, attr)
        assert abs(mean) <= 4.0 * se + tolerance, (attr, mean, se)


@pytest.mark.slow
def test_webots_nominal_noise_leaves_the_perfect_sensing_baseline(khepera):
    """The table's own noise (0.3 mm at r_Y, a few mm at r_R) does not change the outcome:
    the nominal robot and the same table without noise agree in time, collisions and success
    within the paired CI (400 episodes; 0.5 s, 0.02 entries and 0.02 success of slack)."""
    kw = dict(seed=31, episodes=400, missions=(0,), keep_trajectories=0)
    perfect = simulate(_no_table_noise(khepera), **kw).missions[0]
    nominal = simulate(khepera, **kw).missions[0]
    _within(perfect, nominal, {"times_s": 0.5, "collisions": 0.02, "success": 0.02})


@pytest.mark.slow
def test_sigma_of_one_raw_unit_has_no_measurable_effect(khepera):
    """The paper's Exp. III taken literally: N(0, 1) in raw units on the front sensors ds3,
    ds4, one at a time and together (0.39 mm at r_Y), changes nothing measurable."""
    kw = dict(seed=32, episodes=400, missions=(0,), keep_trajectories=0)
    nominal = simulate(khepera, **kw).missions[0]
    for sensors in ((3,), (4,), (3, 4)):
        updates = {}
        for i in sensors:
            updates |= {f"sensors[{i}].error.sigma": 1.0, f"sensors[{i}].error.units": "raw"}
        faulty = simulate(khepera.with_values(updates), **kw).missions[0]
        _within(nominal, faulty, {"times_s": 0.5, "collisions": 0.02, "success": 0.02})
