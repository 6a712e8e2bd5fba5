"""Braking, reaction time, the speed-dependent protective field and moving obstacles in the
simulator (docs/simulator.md, "Braking and reaction" and "Moving obstacles"; docs/sites.md).

Sources of truth: the stopping distance of a robot that reacts after t_r and then brakes at a,
``v t_r + v^2 / (2 a)`` (docs/sites.md; ``safetykit.spec.footprint.braking_distance``), the
speed-dependent band ``b_Y(v) = v t_r + v^2 / (2 a) + margin`` capped by the declared band
(``protective_band``), a constant-velocity segment of a mover ``p(t) = p0 + s t u``, and the
engine held to the slow reference stepping's outcomes (``safetykit.sim.reference``).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

from safetykit.sim import batch, compiled, movers, reference
from safetykit.sim.params import params_from_spec
from safetykit.sim.world import EpisodeWorld, stack_worlds
from safetykit.spec import load_spec
from safetykit.spec.footprint import braking_distance, protective_band, reaction_cycles

#: The compiled engine and the slow reference stepping.
ENGINES = ["engine", "reference"]
CRUISE, DECEL, REACTION, TAU = 0.8, 2.0, 0.1, 0.02
BOX_X = 5.0  # the face of the box the robot drives at [m]


def straight_robot(**changes) -> dict:
    """A disc robot with one forward ray, Algorithm 1 (no add-ons: red is straight back,
    yellow straight on at cruise speed, the single ray at 0 deg has no turn weight) on a
    straight mission along y = 3, braking at DECEL after REACTION."""
    spec: dict[str, Any] = {
        "name": "braking test",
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
        "zones": {"red": 0.4, "yellow": 0.6},
        "sensors": [
            {
                "name": "front",
                "x": 0.2,
                "y": 0.0,
                "heading_deg": 0,
                "range": 3.0,
                "weight": 1.0,
                "error": {"sigma": 0.0},
            }
        ],
        "controller": {"addons": []},
        "environment": {
            "arena": {"width": 12.0, "height": 6.0},
            "obstacles": {"count": 0, "shape": "cylinder", "diameter": 0.3},
        },
        "missions": [{"waypoints": [[1.5, 3.0], [10.5, 3.0]]}],
    }
    for key, value in changes.items():
        section, name = key.split(".")
        spec[section][name] = value
    return spec


def box_ahead(params, mission, rng):
    """The world of every episode: a 0.4 m box across the route, its face at BOX_X."""
    boxes = np.array([[BOX_X, 2.8, BOX_X + 0.4, 3.2]])
    return EpisodeWorld(np.zeros((0, 3)), boxes, params.missions[mission].waypoints)


def run_chunk(params, engine: str, episodes=(0,), seed: int = 1):
    task = batch.ChunkTask(params, 0, seed, np.asarray(episodes), None, tuple(episodes))
    return (compiled if engine == "engine" else reference).run_chunk(task)


@pytest.mark.slow
@pytest.mark.parametrize("engine", ENGINES)
def test_a_red_zone_stop_takes_the_braking_distance(engine, monkeypatch):
    """From cruise speed, the stop decided on the first red reading ends v t_r + v^2 / (2 a)
    further on, within one cycle's travel v tau (the reaction rounds up to whole cycles and the
    speed falls in steps of a tau)."""
    monkeypatch.setattr(batch, "generate_world", box_ahead)
    params = params_from_spec(load_spec(straight_robot()))
    assert params.reaction_cycles == reaction_cycles(REACTION, TAU) == 5
    xy, _, _ = run_chunk(params, engine).trajectories[0]
    x = xy[:, 0]
    gap = BOX_X - (x + params.radius)  # the single ray's reading relative to the outline
    t0 = int(np.argmax(gap < params.r_red))  # the readings of cycle t0 decide the stop
    speed = np.diff(x) / TAU
    assert speed[t0 - 1] == pytest.approx(CRUISE, abs=1e-9)  # at cruise speed when it sees red
    stop = float(braking_distance(CRUISE, DECEL, REACTION))
    assert stop == pytest.approx(0.24)
    travelled = float(x.max() - x[t0])
    assert abs(travelled - stop) <= CRUISE * TAU
    assert np.all(np.abs(np.diff(speed)) <= DECEL * TAU + 1e-9)  # never faster than a tau
    # Without braking the same robot stops in the cycle it decides (Algorithm 1 as before).
    instant = params_from_spec(
        load_spec(straight_robot(**{"body.reaction_time": None, "body.max_deceleration": None}))
    )
    xy, _, _ = run_chunk(instant, engine).trajectories[0]
    x = xy[:, 0]
    t0 = int(np.argmax(BOX_X - (x + params.radius) < params.r_red))
    assert x.max() == x[t0]


def open_floor(params, mission, rng):
    """The world of every episode: no static obstacles, only the walls."""
    return EpisodeWorld(np.zeros((0, 3)), np.zeros((0, 4)), params.missions[mission].waypoints)


def field_robot(red: float, **more) -> dict:
    """The straight robot with a speed-dependent field (margin 0.1) under a 1 m declared r_Y."""
    spec = straight_robot(**{"zones.red": red, "zones.yellow": 1.0, **more})
    spec["zones"]["protective_field"] = {"kind": "speed_dependent", "margin": 0.1}
    return spec


def test_the_field_radius_is_the_braking_distance_plus_margin_at_two_speeds():
    """r_Y(v) = r_R + v t_r + v^2 / (2 a) + margin below the declared band, the declared r_Y
    above it: a box just inside r_Y(v) is yellow, just outside green, at 0.4 and 0.8 m/s."""
    params = params_from_spec(load_spec(field_robot(0.3)))
    for v, expected in ((0.4, 0.3 + 0.04 + 0.04 + 0.1), (0.8, 0.3 + 0.08 + 0.16 + 0.1)):
        r_y = params.r_red + float(protective_band(v, DECEL, REACTION, 0.1))
        assert r_y == pytest.approx(expected)
        field = reference.protective_field(np.array([v]), params)
        assert field[0][0] == pytest.approx(r_y, abs=1e-15)
        for gap, zone in ((r_y - 1e-6, reference.YELLOW), (r_y + 1e-6, reference.GREEN)):
            s = _one_robot(params, gap)
            s["spd"] = np.array([v])
            reference.step(s, params, 0, None, np.array([0.5]), reference.escape_steps(params))
            assert s["zone"][0] == zone
    capped = reference.protective_field(
        np.array([1.0, -1.0]),
        params_from_spec(load_spec(field_robot(0.3, **{"zones.yellow": 0.6}))),
    )
    np.testing.assert_array_equal(capped[0], [0.6, 0.6])  # 0.1 + 0.25 + 0.1 > the 0.3 band


def _one_robot(params, gap: float):
    """A one-episode numpy state at the start, a box ``gap`` ahead of the outline."""
    x, y = params.missions[0].waypoints[0]
    front = x + params.radius + gap
    world = EpisodeWorld(
        np.zeros((0, 3)),
        np.array([[front, y - 0.2, front + 0.4, y + 0.2]]),
        params.missions[0].waypoints,
    )
    return reference.initial_state(params, stack_worlds([world]))


PERSON_AT, PERSON_T, PERSON_V, PERSON_R = np.array([6.0, 3.0]), 5.0, 0.25, 0.3


def crossing(red: float) -> dict:
    """The field robot and a person crossing the route's middle (x = 6) at 5 s, at 0.25 m/s
    from the right: it steps into the forward ray about 1.4 m ahead of the robot."""
    spec = field_robot(red)
    spec["environment"]["moving_obstacles"] = [
        {
            "kind": "person",
            "radius": PERSON_R,
            "speed": PERSON_V,
            "motion": {"kind": "crossing", "at": 0.5, "time": PERSON_T, "angle_deg": 90},
        }
    ]
    return spec


def person(t: np.ndarray) -> np.ndarray:
    """The crossing person's centre at times ``t`` [m]: ``p(t) = P + s (t - T) u``."""
    return PERSON_AT + (t - PERSON_T)[:, None] * np.array([0.0, PERSON_V])


@pytest.mark.slow
def test_a_crossing_person_is_seen_at_the_braking_distance_and_the_robot_stops_short(monkeypatch):
    """The person enters the sensed yellow zone at the field radius r_Y(v), at least the
    braking distance v t_r + v^2 / (2 a) away; the red-zone stop (r_R = 0.3 m > 0.24 m)
    then ends before contact. With r_R = 0.1 m the same stop is too late: contact, and the
    red-zone entries are counted as collisions with a mover."""
    monkeypatch.setattr(batch, "generate_world", open_floor)
    zones, step = [], reference.step

    def recording(s, *args):
        step(s, *args)
        zones.append(int(s["zone"][0]))

    monkeypatch.setattr(reference, "step", recording)
    params = params_from_spec(load_spec(crossing(0.3)))
    out = run_chunk(params, "reference")
    xy = out.trajectories[0][0]
    t = np.arange(xy.shape[0]) * TAU
    offset = person(t)[:, 1] - xy[:, 1]
    on_ray = np.abs(offset) < PERSON_R
    mount = xy[:, 0] + params.radius  # the ray's reading: to the near side of the disc
    sensed = np.where(
        on_ray, person(t)[:, 0] - np.sqrt(np.maximum(PERSON_R**2 - offset**2, 0.0)) - mount, np.inf
    )
    t_y = zones.index(reference.YELLOW)
    v = (xy[t_y, 0] - xy[t_y - 1, 0]) / TAU  # the speed the field is chosen by at cycle t_y
    assert v == pytest.approx(CRUISE, abs=1e-9)
    r_y = params.r_red + float(protective_band(v, DECEL, REACTION, 0.1))
    assert sensed[t_y] < r_y <= sensed[t_y - 1] < 1.0  # the field, not the declared 1 m
    gap = np.hypot(*(person(t) - xy).T) - PERSON_R - params.radius
    assert gap[t_y] >= float(braking_distance(v, DECEL, REACTION))
    assert gap.min() > 0.0 and out.contacts[0] == 0
    # The stop comes from the red zone, braking distance further on.
    late = run_chunk(params_from_spec(load_spec(crossing(0.1))), "reference")
    assert late.contacts[0] > 0 and late.collisions_moving[0] >= 1


WALKERS = [
    {
        "kind": "person",
        "count": 3,
        "radius": 0.25,
        "speed": 1.2,
        "motion": {"kind": "random_walk", "turn_rate": 0.5},
    }
]


def test_a_walker_without_turns_is_a_billiard_and_blocks_do_not_change_the_walk():
    """turn_rate 0: straight at constant speed, reflected off the walls (the velocity's
    component across the wall flips, the other stays), always wholly inside the arena; the
    positions do not depend on the block size (each walker draws in its own time order)."""
    spec = straight_robot()
    spec["environment"]["moving_obstacles"] = [
        {**WALKERS[0], "motion": {"kind": "random_walk", "turn_rate": 0.0}}
    ]
    params = params_from_spec(load_spec(spec))
    wps = [params.missions[0].waypoints]
    crowd = movers.ChunkMovers(params, 3, 0, [0], wps)
    walker = crowd.episodes[0][0]
    h0 = walker.heading
    xy = np.concatenate([crowd.block([0], t0, 256)[0] for t0 in range(0, 1024, 256)])
    once = movers.ChunkMovers(params, 3, 0, [0], wps).block([0], 0, 1024)[0]
    np.testing.assert_array_equal(xy, once)
    r, step = 0.25, 1.2 * TAU
    assert np.all(xy >= r) and np.all(xy <= np.array([12.0, 6.0]) - r)  # (steps, walkers, 2)
    first = np.abs(np.diff(xy[:, 0], axis=0))  # the first walker's |dx|, |dy| per cycle
    along = step * np.abs([math.cos(h0), math.sin(h0)])
    exact = np.all(np.isclose(first, along, atol=1e-12, rtol=0), axis=1)
    assert exact.mean() > 0.95 and np.all(first <= along + 1e-12)  # only wall hits differ
    # Before it reaches a wall, the closed form p0 + s t u.
    t = np.arange(50) * TAU
    free = xy[0, 0] + 1.2 * t[:, None] * np.array([math.cos(h0), math.sin(h0)])
    inside = np.cumprod(np.all((free > r) & (free < np.array([12.0, 6.0]) - r), axis=1)) > 0
    assert inside.sum() >= 2
    np.testing.assert_allclose(xy[:50, 0][inside], free[inside], atol=1e-12)


def test_a_crossing_follows_its_line_and_the_mover_stream_is_a_new_child():
    """A crossing is ``P + s (t - T) u`` with P at the route's fraction (or the point given)
    and u the route's heading plus angle_deg; the movers draw from child 5 of the episode's
    seed sequence, after the five existing streams."""
    wps = np.array([[1.5, 3.0], [10.5, 3.0]])
    point, heading = movers.route_point(wps, 0.5)
    np.testing.assert_allclose(point, [6.0, 3.0]) and pytest.approx(heading) == 0.0
    point, heading = movers.route_point(np.array([[0.0, 0.0], [4.0, 0.0], [4.0, 4.0]]), (5.0, 3.0))
    np.testing.assert_allclose(point, [5.0, 3.0]) and pytest.approx(heading) == math.pi / 2
    params = params_from_spec(load_spec(crossing(0.3)))
    xy = movers.ChunkMovers(params, 1, 0, [0], [wps]).block([0], 0, 500)[0, :, 0]
    np.testing.assert_allclose(xy, person(np.arange(500) * TAU), atol=1e-12)
    seq = movers.mover_seed(7, 1, 4)
    assert seq.spawn_key == np.random.SeedSequence([7, 1, 4]).spawn(6)[5].spawn_key
    assert (
        seq.generate_state(4).tolist()
        == np.random.SeedSequence([7, 1, 4]).spawn(6)[5].generate_state(4).tolist()
    )


@pytest.mark.slow
def test_the_engines_agree_with_braking_a_field_and_walkers():
    """The compiled kernel and the numpy reference give the same episodes (steps,
    collisions, collisions with movers, contacts, travel) with every add-on on."""
    spec = load_spec("pioneer3dx").with_values(
        {
            "body.reaction_time": 0.1,
            "body.max_deceleration": 1.0,
            "zones.protective_field": {"kind": "speed_dependent", "margin": 0.05},
            "environment.moving_obstacles": WALKERS,
        }
    )
    params = params_from_spec(spec)
    a, b = (run_chunk(params, engine, episodes=(0, 1, 2, 3)) for engine in ENGINES)
    for name in ("steps", "collisions", "collisions_moving", "contacts", "success"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_allclose(a.travelled, b.travelled, atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("engine", ENGINES)
def test_a_spec_without_movers_keeps_its_episodes(engine):
    """Adding movers changes no draw of the other streams: a crossing that never comes near
    (a day after the start) leaves every episode as without movers, bit for bit."""
    spec = load_spec("khepera3")
    far = spec.with_values(
        {
            "environment.moving_obstacles": [
                {
                    "radius": 0.1,
                    "speed": 0.1,
                    "motion": {"kind": "crossing", "at": 0.5, "time": 86400.0},
                }
            ]
        }
    )
    a = run_chunk(params_from_spec(spec), engine, episodes=(0, 1, 2), seed=9)
    b = run_chunk(params_from_spec(far), engine, episodes=(0, 1, 2), seed=9)
    for name in ("steps", "collisions", "contacts", "success", "travelled", "min_clearance"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert b.collisions_moving.tolist() == [0, 0, 0]


def test_the_model_says_the_simulator_governs_braking_the_field_and_movers():
    """The simulator uses all three; the model keeps an
    instant stop, the fixed band and static obstacles, and each is a warning of its own."""
    from safetykit.model import model_for_spec

    spec = load_spec(crossing(0.3))
    warnings = model_for_spec(spec).warnings
    for key in ("body.reaction_time", "zones.protective_field", "environment.moving_obstacles"):
        assert any(w.startswith(key) and "the simulator governs" in w for w in warnings), key
    plain = load_spec(straight_robot(**{"body.reaction_time": None, "body.max_deceleration": None}))
    assert not any("governs" in w for w in model_for_spec(plain).warnings)
