"""The declared controller (docs/sensors.md, "Controller"): Algorithm 1 line by line when
``addons: []``, each add-on a switch, the Webots Braitenberg form, and the defaults.

Sources of truth: Algorithm 1 of the paper (SENSE: the zone from the proximity readings;
green: align with D and move forward; yellow: the Braitenberg algorithm decides the motion;
red: move backward, store the signature if there is none, and on a red zone near the stored
signature align randomly and update it); Webots' braitenberg.c (speed_i = sum_j speed_unit
M[j][i] (1 - value_j / range), 0.00053429 rad/s and 2000 for the Khepera III); CONTRACTS.md
section 4 (``controller`` defaults keep robot/1 specs valid).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml

from safetykit.sim import instruments, reference, simulate
from safetykit.sim.params import params_from_spec
from safetykit.sim.world import EpisodeWorld, stack_worlds
from safetykit.spec import builtin_robots, load_spec

X0, Y0 = 1.0, 1.0
WAYPOINT = (4.0, 1.0)


@pytest.fixture(scope="module")
def khepera():
    spec = load_spec("khepera3")
    updates = {}  # the table without its noise: every reading is deterministic
    for i, s in enumerate(spec.sensors):
        updates[f"sensors[{i}].response.table"] = [[d, v, 0.0] for d, v, _ in s.response.table]
    return spec.with_values(updates)


def _state(params, box_gap: float | None, x=X0, y=Y0, th=0.0):
    """A one-episode state at (x, y, th); a 0.4 m box ``box_gap`` ahead of the outline."""
    boxes = np.zeros((0, 4))
    if box_gap is not None:
        front = x + params.radius + box_gap
        boxes = np.array([[front, y - 0.2, front + 0.4, y + 0.2]])
    world = EpisodeWorld(np.zeros((0, 3)), boxes, np.array([[x, y], list(WAYPOINT)]))
    s = reference.initial_state(params, stack_worlds([world]))
    s["th"] = np.array([th])
    return s


def _step(s, params, t, u=0.75):
    reference.step(s, params, t, None, np.array([u]), reference.escape_steps(params))


def _moved(params, x, y, th, v, omega):
    """The pose after one duty cycle of the limited command (v, omega)."""
    v, omega = reference.limit(np.array([v]), np.array([omega]), params)
    return reference.integrate(x, y, th, v, omega, params.tau)


def test_addons_empty_is_algorithm_1_line_by_line(khepera):
    params = params_from_spec(khepera).with_controller(addons=())
    assert params.memory_stride == 0  # no obstacle memory: the present readings only
    # Line 3, green: align with D and move forward (nothing within r_Y).
    s = _state(params, None, th=0.4)
    _step(s, params, 0)
    err = math.sin(-0.4)
    omega = float(
        np.clip(params.gains.heading_gain * err, -params.max_turn_rate, params.max_turn_rate)
    )
    expected = _moved(params, X0, Y0, 0.4, params.cruise_speed * math.cos(0.4), omega)
    np.testing.assert_allclose([s["x"][0], s["y"][0], s["th"][0]], np.ravel(expected), atol=1e-15)
    # Line 4, yellow: the Braitenberg vehicle on the raw values, Webots' form, exactly.
    s = _state(params, 0.05)
    ox, oy, ux, uy, reading, value = reference.perceive(s, params, 0, None)
    assert reference.zone_of(reading - params.ray_exit, reading - params.ray_exit, params) == 1
    unit, vrange = 0.00053429, 2000.0
    m = np.array([sensor.steering for sensor in khepera.sensors])
    left = sum(unit * m[j, 0] * (1 - value[0, j] / vrange) for j in range(9))
    right = sum(unit * m[j, 1] * (1 - value[0, j] / vrange) for j in range(9))
    r_w = khepera.body.wheel_radius
    v, w = 0.5 * (left + right) * r_w, (right - left) * r_w / khepera.body.axle_track
    _step(s, params, 0)
    expected = _moved(params, X0, Y0, 0.0, v, w)
    np.testing.assert_allclose([s["x"][0], s["y"][0], s["th"][0]], np.ravel(expected), atol=1e-12)
    # Line 5, red: move backward (straight, at the back-up speed) ...
    s = _state(params, 0.015)
    _step(s, params, 0)
    back = -params.gains.backup_speed_frac * params.cruise_speed
    np.testing.assert_allclose([s["x"][0], s["th"][0]], [X0 + back * params.tau, 0.0], atol=1e-15)
    # ... and store the signature, there being none.
    assert s["has_sig"][0] and s["sig_x"][0] == X0 and s["esc"][0] == 0
    # A red zone near the signature: align randomly (u = 0.75 -> pi / 2), update it.
    s["x"][0], s["zone"][0] = X0, reference.YELLOW
    _step(s, params, 10, u=0.75)
    assert s["esc"][0] == reference.escape_steps(params) - 1 and s["sig_t"][0] == 10
    assert s["esc_head"][0] == pytest.approx(0.5 * math.pi)
    # A red zone far from the signature: Algorithm 1 leaves the signature as it is.
    far = _state(params, 0.015, x=3.0, y=3.0)
    for key in ("has_sig", "sig_x", "sig_y", "sig_t"):
        far[key] = s[key].copy()
    _step(far, params, 20)
    assert far["sig_x"][0] == X0 and far["sig_t"][0] == 10
    # No trap detection beyond line 5: a robot without progress is not sent on an escape.
    s = _state(params, None)
    s["best"], s["best_t"] = np.array([0.1]), np.array([-(10**6)])
    _step(s, params, 0)
    assert s["esc"][0] == 0 and s["back"][0] == 0


def test_progress_escape_adds_the_trap_detector_and_a_moving_signature(khepera):
    params = params_from_spec(khepera).with_controller(addons=("progress_escape",))
    s = _state(params, 0.015, x=3.0, y=3.0)
    s["has_sig"], s["sig_x"], s["sig_y"] = np.array([True]), np.array([X0]), np.array([Y0])
    _step(s, params, 20)
    assert s["sig_x"][0] == 3.0 and s["sig_t"][0] == 20  # the latest red entry replaces it
    s = _state(params, None)
    s["best"], s["best_t"] = np.array([0.1]), np.array([-(10**6)])
    _step(s, params, 0)
    assert s["esc"][0] > 0  # no progress: a random heading, held for a while


def test_speed_cap_and_turn_commit_change_only_their_part(khepera):
    """In the yellow zone with an obstacle ahead: speed_cap slows the approach below the
    Braitenberg speed; turn_commit turns at least by the frontal activation."""
    base = params_from_spec(khepera).with_controller(addons=())
    for addons, check in ((("speed_cap",), "slower"), (("turn_commit",), "turns")):
        params = base.with_controller(addons=addons)
        a, b = _state(base, 0.03), _state(params, 0.03)
        _step(a, base, 0)
        _step(b, params, 0)
        if check == "slower":
            assert b["x"][0] - X0 < a["x"][0] - X0
        else:
            assert abs(b["th"][0]) > abs(a["th"][0])


def test_webots_braitenberg_cruises_at_0_226_with_nothing_in_sight(khepera):
    """No obstacle: every raw value is the table's far value (7); the Webots wheel speeds
    give 0.226 m/s straight ahead (docs/robots.md)."""
    params = params_from_spec(khepera)
    value = np.full((1, 9), 7.0)
    wheels = reference.webots_wheels(value, params)
    v, omega = reference.braitenberg_motion(wheels, params)
    expected = 20000 * 0.00053429 * (1 - 7 / 2000) * khepera.body.wheel_radius  # sum of M = 2e4
    assert float(v[0]) == pytest.approx(expected, rel=1e-12) == pytest.approx(0.226, abs=1e-3)
    assert float(omega[0]) == 0.0


def test_fused_perception_weighs_a_low_reading_by_its_sensor_weight(khepera):
    """A single sensor reading 0 m: `nearest` sees the red zone; `fused` moves every beam by
    that sensor's weight times its error at the yellow threshold (exit distance + r_Y)."""
    params = params_from_spec(khepera)
    true = np.full((1, 9), 0.5)
    estimate = true.copy()
    estimate[0, 8] = 0.0
    at_yellow = np.minimum(estimate, instruments.decision_distance(true, params))
    fused = instruments.fused_estimate(true, at_yellow, params)
    weight = params.fused_weights[8]
    np.testing.assert_allclose(fused, 0.5 - weight * (params.ray_exit[8] + 0.086), rtol=1e-12)
    assert fused.min() > khepera.zones.yellow


def test_a_spec_without_controller_keeps_todays_behaviour():
    """`controller` absent = nearest reading, every add-on: the same episodes as stated."""
    spec = load_spec("pioneer3dx")
    data = spec.model_dump(mode="json", by_alias=True, exclude_none=True)
    data.pop("controller")
    implicit = load_spec(data)
    assert implicit.controller == spec.controller
    kw = dict(seed=4, episodes=6, missions=(0,), keep_trajectories=0, workers=1)
    a, b = simulate(spec, **kw).missions[0], simulate(implicit, **kw).missions[0]
    np.testing.assert_array_equal(a.times_s, b.times_s)


@pytest.mark.parametrize("robot", sorted(builtin_robots()))
def test_every_builtin_states_its_controller(robot):
    """Each built-in spec file writes its perception rule and add-ons out (not defaults)."""
    data = yaml.safe_load(Path(builtin_robots()[robot]).read_text())
    assert {"perception", "addons"} <= set(data["controller"])


def test_the_reaction_delay_and_the_deceleration_limit(khepera):
    """docs/simulator.md, "Braking and reaction": the command of cycle t acts at t + n_r (the
    robot stands before the first), and the speed moves by at most a tau per cycle, the turn
    rate then within what the wheels have left (2 (v_max - |v|) / b)."""
    line = np.zeros((1, 3, 2))
    acted = [reference.delay(line, np.array([0.1 * t]), np.array([-t]), t)[0][0] for t in range(6)]
    assert acted == [0.0, 0.0, 0.0, 0.0, 0.1, 0.2]
    assert reference.delay(None, 1.0, 2.0, 7) == (1.0, 2.0)
    params = params_from_spec(khepera)
    assert reference.decelerate(np.array([0.0]), np.array([5.0]), 0.2, params)[0][0] == 0.0  # a = 0
    braking = replace(params, max_deceleration=1.0)
    step = braking.tau
    v, w = reference.decelerate(
        np.array([0.0, 0.3]), np.array([50.0, -50.0]), np.array([0.2, 0.0]), braking
    )
    np.testing.assert_allclose(v, [0.2 - step, step])
    np.testing.assert_allclose(w, 2.0 * (params.max_speed - v) / params.axle_track * [1, -1])
