"""The ``persistent`` model variant (safetykit/model/persistence/, docs/model.md).

Monte Carlo checks draw unseeded AR(1) paths and bound the difference by 5 binomial standard
errors (a failure probability below 1e-6 per check, for any seed). Deterministic checks
compare with closed forms or finite differences.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import special

import safetykit
from safetykit import model
from safetykit.model import persistence as P
from safetykit.spec import load_spec

N_MC = 200_000


def _ar1_paths(n: int, m: int, phi: np.ndarray, corr: np.ndarray, rng) -> np.ndarray:
    """``(n, sensors, m)`` AR(1) errors with innovations of correlation ``corr`` (the
    simulator's recursion, docs/simulator.md), started from the stationary cross covariance
    ``corr_ij sqrt((1 - a_i^2)(1 - a_j^2)) / (1 - a_i a_j)``."""
    s = np.sqrt(np.outer(1 - phi**2, 1 - phi**2)) / (1 - np.outer(phi, phi))
    x = rng.standard_normal((n, corr.shape[0])) @ np.linalg.cholesky(corr * s).T
    chol, scale = np.linalg.cholesky(corr), np.sqrt(1 - phi**2)
    out = np.empty((n, corr.shape[0], m))
    for t in range(m):
        out[:, :, t] = x
        x = phi * x + scale * (rng.standard_normal((n, corr.shape[0])) @ chol.T)
    return out


def _mc_bound(p: float) -> float:
    return 5.0 * math.sqrt(max(p * (1 - p), 1e-6) / N_MC)


def test_window_probability_matches_a_brute_force_ar1_monte_carlo():
    """One channel, m = 7 cycles, phi = 0.8: scipy's orthant probability of the Toeplitz
    AR(1) correlation against the fraction of simulated paths above every threshold."""
    b = np.array([-0.6, -0.3, 0.0, 0.2, 0.5, 0.8, 1.1])
    exact = P.window_miss_probability(b, 0.8)
    x = _ar1_paths(N_MC, b.size, np.array([0.8]), np.eye(1), np.random.default_rng())[:, 0]
    mc = float(np.mean(np.all(x > b, axis=1)))
    assert abs(exact - mc) < _mc_bound(exact), (exact, mc)


def test_several_sensors_with_different_times_match_monte_carlo():
    """Two sensors, innovations correlated 0.6, phi 0.5 and 0.9 (their stationary cross
    covariance, :func:`space_time_correlation`): every coordinate of the 2 x 4 window."""
    corr = np.array([[1.0, 0.6], [0.6, 1.0]])
    phi = np.array([0.5, 0.9])
    b = np.array([[-0.4, 0.0, 0.3, 0.7], [0.1, 0.2, 0.4, 0.6]])
    exact = P.orthant_probability(b.ravel(), P.space_time_correlation(corr, phi, 4))
    x = _ar1_paths(N_MC, 4, phi, corr, np.random.default_rng())
    mc = float(np.mean(np.all(x > b[None], axis=(1, 2))))
    assert abs(exact - mc) < _mc_bound(exact), (exact, mc)


@pytest.mark.slow
@pytest.mark.parametrize("loss", [0.0, 0.3])
def test_grid_recursion_matches_monte_carlo_with_and_without_dropout(loss):
    """The large-m approximation (and the dropout mixture): 40 cycles, phi = 0.95; a lost
    reading (probability ``loss`` per cycle, independent) misses."""
    m, phi = 40, 0.95
    b = np.linspace(-1.0, 1.0, m)
    value = float(P.channel_recursion(b, phi, loss)[0])
    rng = np.random.default_rng()
    x = _ar1_paths(N_MC, m, np.array([phi]), np.eye(1), rng)[:, 0]
    lost = rng.random((N_MC, m)) < loss
    mc = float(np.mean(np.all((x > b) | lost, axis=1)))
    assert abs(value - mc) < _mc_bound(value), (value, mc)


@pytest.mark.parametrize("phi", [0.3, 0.8, 0.98])
def test_grid_recursion_agrees_with_scipy(phi):
    """Deterministic: the grid against scipy's orthant probability, 12 cycles."""
    b = np.linspace(-0.5, 1.5, 12)
    exact = P.orthant_probability(b, P.ar1_correlation(12, phi))
    assert abs(float(P.channel_recursion(b, phi)[0]) - exact) < 3e-4


def test_white_limit_is_the_product_of_normal_tails():
    """Correlation time 0: independent cycles, and with independent sensors every
    coordinate is independent (nearest perception over two sensors, scipy path)."""
    b = np.array([[0.1, 0.4, 0.9], [-0.2, 0.3, 0.5]])
    tails = float(np.prod(special.ndtr(-b)))
    big = P.space_time_correlation(np.eye(2), P.ar1_coefficient(0.032, [0.0, 0.0]), 3)
    assert P.orthant_probability(b.ravel(), big) == pytest.approx(tails, rel=1e-4)
    assert float(P.channel_recursion(b[0], 0.0)[0]) == pytest.approx(
        float(np.prod(special.ndtr(-b[0]))), rel=1e-3
    )
    assert P.window_miss_probability(b[0], 0.0) == pytest.approx(np.prod(special.ndtr(-b[0])))


def test_fully_persistent_limit_is_one_tail_at_the_largest_threshold():
    """phi -> 1: the error is one draw, the miss needs it above the most favourable
    (largest) threshold."""
    b = np.array([0.2, 0.9, 0.5, 1.3])
    single = float(special.ndtr(-1.3))
    near_one = P.orthant_probability(b, P.ar1_correlation(4, 1 - 1e-9))
    assert near_one == pytest.approx(single, rel=1e-3)
    assert float(P.channel_recursion(b, 1.0)[0]) == pytest.approx(single, abs=2e-4)
    assert P.ar1_coefficient(0.032, [math.inf])[0] == 1.0


def _inputs(tau: float, **changes) -> model.ModelInputs:
    base = dict(
        d=3.0,
        v=0.21,
        tau=tau,
        mu_O=0.6,
        mu_R=0.2,
        r_R=0.026,
        r_Y=0.086,
        mu_f=0.01,
        sigma_f=0.04,
        ar_coefficient=0.7,
    )
    base.update(changes)
    return model.ModelInputs(**base)


def test_one_cycle_window_is_the_corrected_model():
    """v tau > b_Y: one cycle at the red edge, so Pr(miss) = P(e > b_Y) (corrected item 3)
    whatever the persistence, and E[T], E[CC] are corrected's."""
    inputs = _inputs(0.3)  # v tau = 0.063 > b_Y = 0.06
    persistent, corrected = model.evaluate(inputs, "persistent"), model.evaluate(inputs)
    assert persistent.p_miss == corrected.p_miss
    assert persistent.expected_time == corrected.expected_time
    assert persistent.expected_collisions == corrected.expected_collisions
    assert corrected.p_miss == model.p_miss_corrected(0.06, 0.01, 0.04)


def test_array_form_window_and_white_value():
    """Khepera III numbers: 9 cycles of v tau = 6.72 mm; white errors multiply the tails."""
    inputs = _inputs(0.032, ar_coefficient=0.0)
    a = 0.06 - 0.21 * 0.032 * np.arange(8, -1, -1)
    expected = np.prod(special.ndtr((0.01 - a) / 0.04))
    assert float(model.evaluate(inputs, "persistent").p_miss) == pytest.approx(expected)


@pytest.mark.parametrize("phi", [0.0, 0.6, 0.97, 1.0])
def test_array_form_derivative_equals_central_differences(phi):
    kw = dict(b_Y=0.06, v=0.21, tau=0.032, mu_f=0.005)
    exact = float(P.channel_miss_dsigma(sigma_f=0.04, phi=phi, **kw))
    h = 1e-6
    up, down = (float(P.channel_miss(sigma_f=0.04 + s * h, phi=phi, **kw)) for s in (1, -1))
    assert exact == pytest.approx((up - down) / (2 * h), rel=1e-4, abs=1e-9)


def _noisy_khepera(perception: str = "nearest", **changes):
    """Khepera III, duty cycle 0.1 s (a 3-cycle window: small orthants, fast), every sensor
    noisy and persistent (T = 0.3 s), biased 1 cm."""
    sig = [0.04, 0.04, 0.05, 0.03, 0.045, 0.05, 0.04, 0.04, 0.04]
    updates = {"duty_cycle": 0.1, "controller.perception": perception, **changes}
    for i, s in enumerate(sig):
        updates[f"sensors[{i}].error.sigma"] = s
        updates[f"sensors[{i}].error.correlation_time"] = 0.3
        updates[f"sensors[{i}].error.bias"] = 0.01
    return load_spec("khepera3").with_values(updates)


@pytest.mark.parametrize("perception", ["nearest", "fused"])
def test_local_sensitivities_equal_central_differences(perception, monkeypatch):
    """dE[T]/dsigma_i (miss and false-alarm terms) and dE[CC]/dsigma_i of the spec-level
    variant against central differences (h = 1e-4 m; scipy's error ~1e-7 keeps 2e-3)."""
    monkeypatch.setattr(P.mission, "LATERAL_NODES", 2)
    spec = _noisy_khepera(perception)
    err = P.errors_for_spec(spec)
    out = P.evaluate_spec(spec, 0, errors=err, gradient=True)
    assert out.d_time is not None and out.d_collisions is not None
    assert out.p_miss > 0.01 and out.false_alarm > 0.0
    h = 1e-4
    for i in (2, 3, 4):
        step = h * np.eye(9)[i]
        plus, minus = (
            P.evaluate_spec(spec, 0, errors=dataclasses.replace(err, sigma=err.sigma + s * step))
            for s in (1, -1)
        )
        fd_t = (plus.expected_time - minus.expected_time) / (2 * h)
        fd_c = (plus.expected_collisions - minus.expected_collisions) / (2 * h)
        assert out.d_time[i] == pytest.approx(fd_t, rel=2e-3)
        assert out.d_collisions[i] == pytest.approx(fd_c, rel=2e-3)


def test_fused_long_window_uses_the_grid_and_its_exact_derivative(monkeypatch):
    """Duty cycle 8 ms: a 36-cycle window, beyond scipy's share; E[CC]'s derivative is the
    forward-mode derivative of the grid value (rel 1e-4 against central differences)."""
    monkeypatch.setattr(P.mission, "LATERAL_NODES", 2)
    spec = _noisy_khepera("fused", duty_cycle=0.008)
    err = P.errors_for_spec(spec)
    out = P.evaluate_spec(spec, 0, errors=err, gradient=True)
    assert out.window > P.window.CHANNEL_EXACT_CYCLES and out.d_collisions is not None
    h, i = 1e-5, 3
    step = h * np.eye(9)[i]
    plus, minus = (
        P.evaluate_spec(spec, 0, errors=dataclasses.replace(err, sigma=err.sigma + s * step))
        for s in (1, -1)
    )
    fd = (plus.expected_collisions - minus.expected_collisions) / (2 * h)
    assert out.d_collisions[i] == pytest.approx(fd, rel=1e-4)


def test_fault_modes_have_their_closed_forms(monkeypatch):
    """bias = a shifted mean; stuck far = the sensor never detects (like a dropout with
    p = 1 when the sensors are independent); stuck near = never a miss."""
    monkeypatch.setattr(P.mission, "LATERAL_NODES", 2)
    spec = _noisy_khepera(**{"fusion.correlation": "independent"})
    err = P.errors_for_spec(spec)
    bias = dataclasses.make_dataclass("Bias", ["mode", "value"])("bias", 0.03)
    shifted = P.errors_for_spec(spec, faults={3: bias})
    assert shifted.mean[3] == pytest.approx(err.mean[3] + 0.03)
    base = P.evaluate_spec(spec, 0, errors=err).p_miss
    far = P.errors_for_spec(spec, faults={3: _fault("stuck", value=0.5)})
    lost = P.errors_for_spec(spec, faults={3: _fault("dropout", p=1.0)})
    p_far = P.evaluate_spec(spec, 0, errors=far).p_miss
    assert p_far > base
    assert P.evaluate_spec(spec, 0, errors=lost).p_miss == pytest.approx(p_far, rel=1e-3)
    near = P.errors_for_spec(spec, faults={3: _fault("stuck", value=0.0)})
    stuck_near = P.evaluate_spec(spec, 0, errors=near)
    assert stuck_near.p_miss == 0.0 and stuck_near.false_alarm == 1.0 and not stuck_near.valid


def _fault(mode: str, **fields):
    cls = dataclasses.make_dataclass("Fault", ["mode", *fields, ("correlation_time", float, 0.0)])
    return cls(mode, *fields.values())


def test_white_dropout_on_one_sensor_is_exact():
    """White errors: cycles independent, so a dropout p on the only covering sensor gives
    ``prod_k (p + (1 - p) P(e_k > a_k))``."""
    b = np.array([0.2, 0.5, 0.9])
    expected = float(np.prod(0.4 + 0.6 * special.ndtr(-b)))
    assert P.window_miss_probability(b, 0.0, loss=0.4) == pytest.approx(expected)
    assert float(P.channel_recursion(b, 0.0, 0.4)[0]) == pytest.approx(expected, rel=1e-3)


@pytest.mark.slow
def test_persistent_variant_runs_end_to_end():
    assessment = safetykit.assess(
        "khepera3", simulate=False, sensitivity=False, variant="persistent"
    )
    assert assessment.model.variant == "persistent"
    for mission in assessment.model.missions:
        assert mission.valid
        assert math.isfinite(mission.expected_time_s) and math.isfinite(mission.expected_collisions)
    # Nominal Khepera III: sigma 0 in the model, so perfect sensing: E[T] = T0, no collisions.
    first = assessment.model.missions[0]
    assert first.expected_time_s == pytest.approx(first.expected_time_perfect_s)
    assert first.expected_collisions == 0.0


def test_approach_speed_runs_from_the_speed_cap_bound_to_the_cruise_speed():
    """docs/model.md: the speed cap's bound for a reading at r_Y is ``(1 - brake_margin) b_Y /
    T_turn`` = 0.65 x 0.06 m / (pi / 2 / w_max) = 0.0813 m/s on the Khepera III; the fraction
    f interpolates linearly to the cruise speed; without the add-on, or where the bound lies
    above the cruise speed (the Pioneer 3-DX: 0.75 m/s > 0.45 m/s), the cruise speed."""
    from safetykit.sim.params import params_from_spec

    khepera = load_spec("khepera3")
    turn = params_from_spec(khepera).turn_time
    assert P.speed_cap_bound(khepera) == pytest.approx(0.65 * 0.06 / turn)
    assert P.speed_cap_bound(khepera) == pytest.approx(0.0813, abs=5e-5)
    v = khepera.body.cruise_speed
    assert P.approach_speed_for_spec(khepera, 1.0) == v
    assert P.approach_speed_for_spec(khepera, 0.0) == P.speed_cap_bound(khepera)
    mid = P.approach_speed_for_spec(khepera, 0.25)
    assert mid == pytest.approx(0.75 * P.speed_cap_bound(khepera) + 0.25 * v)
    assert P.approach_speed_for_spec(khepera) == P.approach_speed_for_spec(
        khepera, P.APPROACH_SPEED_FRACTION
    )
    bare = khepera.with_values({"controller.addons": []})
    assert P.approach_speed_for_spec(bare, 0.0) == v
    pioneer = load_spec("pioneer3dx")
    assert P.approach_speed_for_spec(pioneer, 0.0) == pioneer.body.cruise_speed


@pytest.mark.slow
def test_the_default_window_speed_is_the_fitted_one():
    spec = load_spec("khepera3").with_values(
        {f"sensors[{i}].error.sigma": 0.05 for i in range(9)}
        | {f"sensors[{i}].error.correlation_time": 0.5 for i in range(9)}
    )
    fitted = P.evaluate_spec(spec, 0, approach_speed=P.approach_speed_for_spec(spec))
    default = P.evaluate_spec(spec, 0)
    assert default.expected_collisions == fitted.expected_collisions
    assert default.window == fitted.window
    # head-on window floor(b_Y / (v tau)) + 1: 9 cycles at 0.21 m/s, 24 at the 0.0813 m/s bound
    geom, z = P.geometry_for_spec(spec), spec.zones
    for f, cycles in ((1.0, 9), (0.0, 24)):
        speed = P.approach_speed_for_spec(spec, f)
        readings = P.approach_readings(
            geom, 0.0, spec.obstacle_mean_radius, z.red, z.yellow, speed, spec.duty_cycle
        )
        assert readings.shape[1] == cycles
