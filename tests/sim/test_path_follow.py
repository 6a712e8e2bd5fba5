"""The path_follow controller (docs/simulator.md, "Path following").

Sources of truth: pure pursuit's arc through the look-ahead point, ``kappa = 2 y_l / L_d^2``,
which on a circle of radius R with the robot on it is exactly 1 / R (the chord to the
look-ahead point subtends ``sin alpha = L / (2 R)``); a polyline of chords lies inside its
circle by at most the sagitta ``R (1 - cos(delta / 2))``; the stopping distance of a robot
that reacts after t_r and brakes at a, ``v t_r + v^2 / (2 a)``
(``safetykit.spec.footprint.braking_distance``); the done-when figures of the issue for
warehouse_amr and a warehouse map it was not built on (tests/data/unseen).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from safetykit.errors import SpecError
from safetykit.sim import batch, compiled, kernels
from safetykit.sim.engine import simulate
from safetykit.sim.params import params_from_spec
from safetykit.sim.world import EpisodeWorld
from safetykit.spec import load_spec
from safetykit.spec.footprint import braking_distance
from safetykit.spec.sensors import DropoutFault

ROOT = Path(__file__).resolve().parents[2]
CRUISE, DECEL, REACTION, TAU = 0.8, 2.0, 0.1, 0.02
BOX_X = 6.0  # the face of the box the robot drives at [m]


def robot(addons=("protective_stop",), **changes) -> dict:
    """A disc robot with one forward ray and the path_follow controller, on a straight
    mission along y = 3 of an empty 12 x 6 m arena."""
    spec: dict[str, Any] = {
        "name": "path_follow test",
        "body": {
            "radius": 0.2,
            "drive": "differential",
            "wheel_radius": 0.05,
            "axle_track": 0.3,
            "max_speed": 1.0,
            "cruise_speed": CRUISE,
            "reaction_time": REACTION,
            "max_deceleration": DECEL,
        },
        "duty_cycle": TAU,
        "zones": {"red": 0.1, "yellow": 0.6},
        "sensors": [
            {
                "name": "front",
                "x": 0.2,
                "heading_deg": 0,
                "range": 3.0,
                "weight": 1.0,
                "error": {"sigma": 0.0},
            }
        ],
        "controller": {"kind": "path_follow", "addons": list(addons), "tracking": {}},
        "environment": {
            "arena": {"width": 12.0, "height": 6.0},
            "obstacles": {"count": 0, "shape": "cylinder", "diameter": 0.3},
        },
        "missions": [{"waypoints": [[1.5, 3.0], [10.5, 3.0]]}],
    }
    for key, value in changes.items():
        *path, name = key.split(".")
        node = spec
        for part in path:
            node = node[part]
        node[name] = value
    return spec


def open_floor(params, mission, rng):
    return EpisodeWorld(np.zeros((0, 3)), np.zeros((0, 4)), params.missions[mission].waypoints)


def box_ahead(params, mission, rng):
    """A 0.4 m box across the route, its face at BOX_X."""
    boxes = np.array([[BOX_X, 2.8, BOX_X + 0.4, 3.2]])
    return EpisodeWorld(np.zeros((0, 3)), boxes, params.missions[mission].waypoints)


def trajectory(params) -> np.ndarray:
    task = batch.ChunkTask(params, 0, 1, np.asarray([0]), None, (0,))
    out = compiled.run_chunk(task)
    assert bool(out.success[0])
    return out.trajectories[0][0]


def test_a_straight_route_is_tracked_exactly(monkeypatch):
    """On a straight route from a start facing the goal the robot never leaves the line (the
    look-ahead point is on it: y_l = 0, kappa = 0), its speed rises by at most a tau per
    cycle to exactly the cruise speed, and it stops at the goal."""
    monkeypatch.setattr(batch, "generate_world", open_floor)
    params = params_from_spec(load_spec(robot()))
    xy = trajectory(params)
    assert np.max(np.abs(xy[:, 1] - 3.0)) < 1e-12
    speed = np.diff(xy[:, 0]) / TAU
    assert np.all(np.diff(speed) <= DECEL * TAU + 1e-9)
    assert speed.max() == pytest.approx(CRUISE, abs=1e-9)
    assert np.hypot(*(xy[-1] - [10.5, 3.0])) < params.goal_tolerance


def test_a_circular_arc_is_tracked_at_its_curvature(monkeypatch):
    """A half circle of radius R = 2 m as 90 chords of 2 degrees, at constant cruise speed (no
    reaction delay, no deceleration limit): once past the first look-ahead the robot stays
    within the sagitta plus 5 mm of the circle, and its path's curvature is 1 / R within 2 %
    (pure pursuit on a circle commands exactly 1 / R)."""
    monkeypatch.setattr(batch, "generate_world", open_floor)
    r, cx, cy = 2.0, 6.0, 3.0
    angles = np.radians(np.arange(-90.0, 90.1, 2.0))
    points = np.stack([cx + r * np.cos(angles), cy + r * np.sin(angles)], axis=1)
    spec = robot(
        **{
            "body.reaction_time": None,
            "body.max_deceleration": None,
            "controller.tracking": {"lookahead": 0.4},
            "environment.arena": {"width": 12.0, "height": 7.0},
        }
    )
    spec["missions"] = [{"waypoints": points.round(9).tolist()}]
    params = params_from_spec(load_spec(spec))
    xy = trajectory(params)
    radius = np.hypot(xy[:, 0] - cx, xy[:, 1] - cy)
    phase = np.degrees(np.arctan2(xy[:, 1] - cy, xy[:, 0] - cx))
    settled = (phase > -60.0) & (phase < 60.0)  # past the start-up, before the goal's braking
    sagitta = r * (1.0 - math.cos(math.radians(1.0)))
    assert np.all(radius[settled] <= r + 0.005)
    assert np.all(radius[settled] >= r - sagitta - 0.005)
    step = np.diff(xy[settled], axis=0)
    heading = np.unwrap(np.arctan2(step[:, 1], step[:, 0]))
    curvature = np.diff(heading) / np.hypot(step[1:, 0], step[1:, 1])
    assert float(np.mean(curvature)) == pytest.approx(1.0 / r, rel=0.02)
    assert np.max(np.hypot(step[:, 0], step[:, 1])) == pytest.approx(CRUISE * TAU, rel=1e-6)


@pytest.mark.parametrize("declared", [False, True])
def test_a_protective_stop_takes_the_braking_distance(monkeypatch, declared):
    """From cruise speed, the stop decided on the first reading inside the protective field
    ends v t_r + v^2 / (2 a) further on, within one cycle's travel v tau (the reaction rounds
    up to whole cycles, the speed falls in steps of a tau): for the zones' field (r_Y from
    the outline) and for a declared field set (a 1.5 m rectangle ahead of the sensor)."""
    monkeypatch.setattr(batch, "generate_world", box_ahead)
    spec = robot()
    reach = 0.6 - 0.1 + 0.1  # the zones: r_Y from the outline (the mount is on it)
    if declared:
        reach = 1.5
        field = [[0.0, -0.3], [reach, -0.3], [reach, 0.3], [0.0, 0.3]]
        spec["sensors"][0]["field_set"] = {"protective": field}
    params = params_from_spec(load_spec(spec))
    task = batch.ChunkTask(params, 0, 1, np.asarray([0]), None, (0,))
    out = compiled.run_chunk(task)
    x = out.trajectories[0][0][:, 0]
    gap = BOX_X - (x + 0.2)  # the ray's reading from the mount on the front
    t0 = int(np.argmax(gap < reach))  # the readings of cycle t0 decide the stop
    speed = np.diff(x) / TAU
    assert speed[t0 - 1] == pytest.approx(CRUISE, abs=1e-9)
    stop = float(braking_distance(CRUISE, DECEL, REACTION))
    assert stop == pytest.approx(0.24)
    assert abs(float(x.max() - x[t0]) - stop) <= CRUISE * TAU
    assert int(out.collisions[0]) == 0


def test_without_the_protective_stop_the_robot_drives_into_the_box(monkeypatch):
    """The ablation: the same robot without ``protective_stop`` enters the red zone at cruise
    speed (nothing else stops it), and stands at the box (contact cancels the moves)."""
    monkeypatch.setattr(batch, "generate_world", box_ahead)
    params = params_from_spec(load_spec(robot(addons=())))
    task = batch.ChunkTask(params, 0, 1, np.asarray([0]), None, (0,))
    out = compiled.run_chunk(task)
    assert int(out.collisions[0]) == 1
    assert float(out.impact_speed_max[0]) == pytest.approx(CRUISE, abs=1e-9)


def test_warning_field_slows_to_the_warning_speed(monkeypatch):
    """With a warning field reaching farther than the protective one, the robot is at the
    warning speed (within a tau of deceleration) when the protective field stops it."""
    monkeypatch.setattr(batch, "generate_world", box_ahead)
    spec = robot(addons=("protective_stop", "warning_slow"))
    spec["sensors"][0]["field_set"] = {
        "protective": [[0.0, -0.3], [0.5, -0.3], [0.5, 0.3], [0.0, 0.3]],
        "warning": [[0.0, -0.3], [2.5, -0.3], [2.5, 0.3], [0.0, 0.3]],
    }
    params = params_from_spec(load_spec(spec))
    x = trajectory_to_box(params)
    gap = BOX_X - (x + 0.2)
    t0 = int(np.argmax(gap < 0.5))
    speed = np.diff(x) / TAU
    assert speed[t0 - 1] == pytest.approx(0.3, abs=1e-9)


def trajectory_to_box(params) -> np.ndarray:
    task = batch.ChunkTask(params, 0, 1, np.asarray([0]), None, (0,))
    return compiled.run_chunk(task).trajectories[0][0][:, 0]


def test_field_cases_switch_with_the_speed():
    """A reading 1 m ahead is inside the 1.5 m protective field of the top case and outside
    the 0.5 m field below 0.5 m/s; with field switching off the top case always holds."""
    spec = robot()
    spec["sensors"][0]["field_set"] = {
        "protective": [[0.0, -0.3], [1.5, -0.3], [1.5, 0.3], [0.0, 0.3]],
        "cases": [
            {"below_speed": 0.5, "protective": [[0, -0.3], [0.5, -0.3], [0.5, 0.3], [0, 0.3]]}
        ],
    }
    params = params_from_spec(load_spec(spec))
    p, q = compiled.pack_params(params, 0, False)
    fields = compiled.pack_fields(params)
    rays = compiled.pack_rays(params)
    buf = np.zeros((1, kernels.N_BUF))
    buf[0, kernels.B_READ] = 1.0
    q[kernels.Q_SWITCH] = 1
    assert kernels.field_hits(buf, rays, p, q, fields, 0.8)[0]
    assert not kernels.field_hits(buf, rays, p, q, fields, 0.3)[0]
    q[kernels.Q_SWITCH] = 0
    assert kernels.field_hits(buf, rays, p, q, fields, 0.3)[0]


def test_field_sets_are_checked():
    spec = robot()
    spec["sensors"][0]["field_set"] = {
        "protective": [[0.0, -0.3], [1.5, -0.3], [1.5, 0.3], [0.0, 0.3]],
        "warning": [[0.0, -0.3], [1.0, -0.3], [1.0, 0.3], [0.0, 0.3]],
    }
    with pytest.raises(SpecError, match="warning field must contain the protective"):
        load_spec(spec)
    with pytest.raises(SpecError, match="not one of the path_follow controller"):
        load_spec(robot(addons=("memory",)))


def _site_spec(path: Path, **controller) -> dict:
    spec = yaml.safe_load(path.read_text())
    spec["environment"]["map"] = str(path.parent / spec["environment"]["map"])
    spec["controller"] = {**spec.get("controller", {}), **controller}
    return spec


def test_warehouse_amr_with_perfect_sensing_and_with_both_scanners_blind():
    """warehouse_amr as shipped (path_follow, field sets), perfect sensing: success at least
    0.9 on every mission and no red-zone entry faster than 0.3 m/s; both scanners blind
    (every reading lost: past their range): more red-zone entries, some faster than 0.3 m/s
    (the picker who steps out at half of mission 0 is hit at cruise speed)."""
    spec = load_spec(_site_spec(ROOT / "robots" / "warehouse_amr.yaml"))
    assert spec.controller.kind == "path_follow"
    nominal = params_from_spec(spec)
    perfect = replace(nominal, sigma=np.zeros_like(nominal.sigma))
    lost = DropoutFault(mode="dropout", p=1.0)
    blind = perfect.with_faults([(0, lost), (1, lost)])
    good = simulate(spec, seed=5, episodes=12, workers=1, params=perfect)
    bad = simulate(spec, seed=5, episodes=12, workers=1, params=blind)
    for m in good.missions:
        assert m.success_rate >= 0.9
        assert m.impact_speed_mps is None or m.impact_speed_mps.max <= 0.3
    assert sum(m.collisions_total for m in bad.missions) > sum(
        m.collisions_total for m in good.missions
    )
    assert max(m.impact_speed_mps.max for m in bad.missions if m.impact_speed_mps) > 0.3


def test_a_warehouse_map_it_has_not_seen():
    """On tests/data/unseen (three racks, 2.4 m aisles, a wall stub 0.31 m beside the robot's
    side on its route), with perfect sensing, path_follow reaches the goal in at least 60 %
    of the episodes of each mission and never enters the red zone of a rack."""
    spec = load_spec(_site_spec(ROOT / "tests/data/unseen/unseen_amr.yaml", kind="path_follow"))
    result = simulate(spec, seed=2, episodes=8, workers=1)
    for m in result.missions:
        assert m.success_rate >= 0.6
        assert m.collisions_total == 0


def test_a_blocked_robot_replans_around_the_box_it_sees(monkeypatch):
    """With every mechanism on, the robot stops at the box across its route, waits
    ``blocked_wait`` without progress, and reaches the goal on a route planned round the box
    (no red-zone entry); without ``replan`` it stands at the box until the timeout."""
    monkeypatch.setattr(batch, "generate_world", box_ahead)
    everything = ("protective_stop", "warning_slow", "field_switching", "replan")
    spec = robot(addons=everything, **{"controller.tracking": {"blocked_wait": 2.0}})
    params = params_from_spec(load_spec(spec))
    task = batch.ChunkTask(params, 0, 1, np.asarray([0]), None, (0,))
    out = compiled.run_chunk(task)
    assert bool(out.success[0]) and int(out.collisions[0]) == 0
    xy = out.trajectories[0][0]
    beside = (xy[:, 0] > BOX_X) & (xy[:, 0] < BOX_X + 0.4)
    assert np.all(np.abs(xy[beside, 1] - 3.0) > 0.2 + 0.2)  # passed beside the box, not over
    waiting = replace(params, addons=everything[:3])
    out = compiled.run_chunk(batch.ChunkTask(waiting, 0, 1, np.asarray([0]), None, (0,)))
    assert not bool(out.success[0]) and int(out.collisions[0]) == 0


def test_a_path_follower_is_checked_on_its_planned_route_not_on_straight_legs():
    """On the unseen map a mission straight from the west end of aisle 1 to the east end of
    aisle 2 crosses a rack: the reactive controller, which drives the straight leg, is refused
    (the leg check), path_follow plans round the rack and validates. Stations walled in leave
    no route: a spec error at the mission's key path with the spec's file and line."""
    path = ROOT / "tests/data/unseen/unseen_amr.yaml"
    across = {"missions": [{"route": ["aisle1_west", "aisle2_east"]}]}
    reactive = {**_site_spec(path, kind="reactive", addons=[]), **across}
    with pytest.raises(SpecError, match="passes through"):
        load_spec(reactive)
    planned = load_spec({**_site_spec(path, kind="path_follow"), **across})
    route = params_from_spec(planned).missions[0].route
    assert route is not None and len(route) > 2  # round the rack, not the straight leg
    walled = _site_spec(path, kind="path_follow")
    x, y = walled["environment"]["stations"]["aisle1_east"]
    walls = [
        [[x - 1.2, y - 1.0], [x + 1.2, y - 1.0], [x + 1.2, y - 0.9], [x - 1.2, y - 0.9]],
        [[x - 1.2, y + 0.9], [x + 1.2, y + 0.9], [x + 1.2, y + 1.0], [x - 1.2, y + 1.0]],
        [[x - 1.2, y - 1.0], [x - 1.1, y - 1.0], [x - 1.1, y + 1.0], [x - 1.2, y + 1.0]],
    ]
    walled["environment"]["polygons"] = [
        {"name": f"cage{k}", "kind": "wall", "points": p} for k, p in enumerate(walls)
    ]
    with pytest.raises(SpecError, match="finds no route") as found:
        params_from_spec(load_spec(walled))
    assert found.value.key == "missions[0].route"
