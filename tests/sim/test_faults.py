"""Fault modes (docs/sensors.md, "Fault modes"): each moves the outcome in its physical
direction, and the campaigns' ablation is well formed.

Source of truth: the physics of each fault on the Khepera III (robots/khepera3.yaml) and the
Pioneer 3-AT lidar: a reading that is too long, frozen far, lost or blind hides obstacles
(more red-zone entries); a reading frozen near on any sensor holds a robot whose zone is
decided by the nearest reading in the red zone (it stalls), not one that fuses its sensors
with a small weight for that one. Every comparison is paired (same seed: the same worlds and
streams) and judged at several standard errors of the paired difference.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from safetykit.model.fusion import resolve
from safetykit.sensitivity.faults import declared_faults, fault_mode_study, fault_runs
from safetykit.sim import simulate
from safetykit.sim.params import params_from_spec
from safetykit.spec import load_spec
from safetykit.spec.sensors import (
    BiasFault,
    BlindFault,
    DriftFault,
    DropoutFault,
    StuckFault,
)

FRONT = (2, 3, 4, 5)  # ds2-ds5: the sensors facing forward (headings within 43 deg)
REAR = (0, 7, 8)  # ds0, ds7, ds8: facing backward
B_Y = 0.06  # the Khepera III's yellow band [m]


@pytest.fixture(scope="module")
def khepera():
    return load_spec("khepera3")


def _run(spec, params, n, seed=41):
    return simulate(
        spec, seed=seed, episodes=n, missions=(0,), keep_trajectories=0, params=params
    ).missions[0]


def _diff(base, faulty, attr):
    d = np.asarray(getattr(faulty, attr), float) - np.asarray(getattr(base, attr), float)
    return float(d.mean()), float(d.std(ddof=1) / math.sqrt(d.size))


@pytest.fixture(scope="module")
def nominal(khepera):
    params = params_from_spec(khepera)
    return params, _run(khepera, params, 400)


def _effect(khepera, nominal, faults, n=400):
    params, base = nominal
    return base, _run(khepera, params.with_faults(faults), n)


@pytest.mark.slow
def test_a_bias_reading_b_y_long_on_every_sensor_raises_collisions(khepera, nominal):
    """Every reading 0.06 m (b_Y) too long: obstacles enter the red zone before the robot
    sees them in the yellow band. Measured: about +0.46 entries per 3 m mission."""
    base, faulty = _effect(
        khepera, nominal, [(i, BiasFault(mode="bias", value=B_Y)) for i in range(9)]
    )
    mean, se = _diff(base, faulty, "collisions")
    assert mean > 4 * se and mean > 0.1, (mean, se)


@pytest.mark.slow
def test_the_same_bias_on_the_rear_sensors_alone_does_not(khepera, nominal):
    """The rear sensors (ds0, ds7, ds8) face away from the direction of travel: reading long
    there hides nothing the robot drives into. Measured: no extra entries."""
    base, faulty = _effect(khepera, nominal, [(i, BiasFault(mode="bias", value=B_Y)) for i in REAR])
    mean, se = _diff(base, faulty, "collisions")
    assert mean <= 4 * se + 0.02, (mean, se)


@pytest.mark.slow
@pytest.mark.parametrize(
    "fault",
    [
        StuckFault(mode="stuck", value=0.5),  # frozen far: sees nothing
        DropoutFault(mode="dropout", p=0.8, correlation_time=0.5),  # lost, in bursts
        DriftFault(mode="drift", rate=0.01),  # reads 1 cm longer every second
    ],
    ids=["stuck_far", "dropout", "drift_long"],
)
def test_front_sensors_that_hide_obstacles_raise_collisions(khepera, nominal, fault):
    """Stuck far, dropout (no return = max range) and a drift toward long readings on the
    front sensors ds2-ds5. Measured: +0.50, +0.18 and +0.14 entries (400 episodes)."""
    base, faulty = _effect(khepera, nominal, [(i, fault) for i in FRONT])
    mean, se = _diff(base, faulty, "collisions")
    assert mean > 4 * se, (mean, se)


@pytest.mark.slow
def test_a_stuck_near_rear_sensor_stalls_nearest_but_not_fused(khepera):
    """ds8 (rear, weight 0.033) frozen at 0 m: with `perception: nearest` the robot is in the
    red zone for good and never arrives; with `fused` the fused error is 0.033 x 0.086 m,
    which changes nothing measurable."""
    stuck = [(8, StuckFault(mode="stuck", value=0.0))]
    for perception in ("nearest", "fused"):
        params = params_from_spec(khepera).with_controller(perception=perception)
        base, faulty = _run(khepera, params, 200), _run(khepera, params.with_faults(stuck), 200)
        loss, se = _diff(faulty, base, "success")  # success lost to the fault
        if perception == "nearest":
            assert faulty.success_rate == 0.0 and base.success_rate > 0.9
        else:
            assert abs(loss) <= 4 * se + 0.03, (loss, se)


@pytest.mark.slow
def test_a_persistent_error_raises_collisions_above_perfect_sensing(khepera, nominal):
    """sigma = 0.05 m on every sensor, correlated (the spec's circulant matrix): persistent
    (T = 2 s) it keeps reading long through an encounter and lets obstacles into the red
    zone; white, the same sigma only costs time (tests/sim/test_sim_persistence.py)."""
    params, base = nominal
    updates = {}
    for i in range(9):
        updates |= {f"sensors[{i}].error.sigma": 0.05, f"sensors[{i}].error.correlation_time": 2.0}
    persistent = khepera.with_values(updates)
    faulty = _run(persistent, params_from_spec(persistent), 400)
    mean, se = _diff(base, faulty, "collisions")
    assert mean > 3 * se and faulty.collisions_mean > 0.03, (mean, se)


@pytest.mark.slow
def test_a_blind_sector_ahead_raises_collisions():
    """Pioneer 3-AT: the central 30 % of the lidar's 91 beams give no return (a dirty window).
    Measured: +0.19 entries per 25 m mission (300 episodes)."""
    spec = load_spec("pioneer3at")
    params = params_from_spec(spec)
    base = _run(spec, params, 300)
    faulty = _run(spec, params.with_faults([(0, BlindFault(mode="blind", fraction=0.3))]), 300)
    mean, se = _diff(base, faulty, "collisions")
    assert mean > 4 * se, (mean, se)


def test_a_fault_outside_its_window_changes_nothing(khepera):
    """A fault whose onset lies after every episode's end leaves every episode as it was,
    bit for bit (the fault's window, docs/sensors.md)."""
    params = params_from_spec(khepera)
    late = [(3, StuckFault(mode="stuck", value=0.5, onset=1000.0))]
    base, faulty = _run(khepera, params, 16), _run(khepera, params.with_faults(late), 16)
    np.testing.assert_array_equal(base.times_s, faulty.times_s)
    np.testing.assert_array_equal(base.collisions, faulty.collisions)


@pytest.mark.slow
def test_fault_mode_study_runs_every_configuration(khepera):
    """The ablation: every declared fault under all add-ons and with each one off; the
    rankings name every sensor, and the study serialises to JSON."""
    study = fault_mode_study(khepera, seed=3, episodes=8)
    labels = [c.configuration for c in study.configurations]
    assert labels == ["all add-ons"] + [f"without {a}" for a in khepera.controller.addons]
    assert all(set(c.order) == set(khepera.sensor_names) for c in study.configurations)
    assert len(study.effects) == len(labels) * len(declared_faults(khepera))
    assert study.configurations[0].rank_correlation is None
    assert study.metric in ("extra_collisions", "success_loss", "extra_time_s")
    assert "ranking" in study.dependence
    json.dumps(study.to_dict())
    runs = len(labels) * (1 + len(declared_faults(khepera)))
    assert fault_runs(khepera, resolve(khepera)) >= runs
    assert set(study.rankings) >= {study.metric} and set(study.dependences) == set(study.rankings)
