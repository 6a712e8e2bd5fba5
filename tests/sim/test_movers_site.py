"""People on a site map stay in free space (docs/simulator.md, "Moving obstacles"): every
motion keeps the mover's disc off the solid cells, also through narrow rack gaps, and the
simulator counts any mover-cycle whose centre stands in a solid cell
(``person_in_occupied_cells``), which the arena's motions on a map would break."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from safetykit.errors import SpecError
from safetykit.sim import movers, simulate
from safetykit.sim.params import params_from_spec
from safetykit.spec import builtin_robots, load_spec

RADIUS = 0.3
"""The people's radius [m]."""


def gap_map(tmp_path):
    """A 12 x 8 m map (5 cm cells): a rack row across y 3.5-4.5 m with one 0.9 m gap at
    x 5.55-6.45 m (room for a 0.6 m person with 15 cm each side), walls all round."""
    pixels = np.full((160, 240), 254, np.uint8)
    pixels[[0, -1], :] = 0
    pixels[:, [0, -1]] = 0
    rack = slice(160 - 90, 160 - 70)  # image rows from the top: y in [3.5, 4.5)
    pixels[rack, :111] = 0
    pixels[rack, 129:] = 0
    Image.fromarray(pixels).save(tmp_path / "gap.pgm")
    (tmp_path / "gap.yaml").write_text("image: gap.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    return tmp_path / "gap.yaml"


def gap_spec(tmp_path, moving):
    data = load_spec("warehouse_amr").model_dump(mode="json", by_alias=True, exclude_none=True)
    env = data["environment"]
    env["map"] = str(gap_map(tmp_path))
    for key in ("arena", "polygons", "stations"):
        env.pop(key, None)
    env["obstacles"] = {"count": 0, "shape": "box", "side": 0.2}
    env["moving_obstacles"] = moving
    data["missions"] = [{"waypoints": [[1.5, 2.0], [10.5, 2.0]]}]  # along the gap's aisle
    data["simulation"] = {"episodes": 2, "max_time_factor": 3.0}
    return load_spec(data)


MOTIONS = [
    {"radius": RADIUS, "speed": 1.2, "count": 3, "motion": {"kind": "aisle_walk"}},
    {"radius": RADIUS, "speed": 1.0, "count": 3, "motion": {"kind": "random_walk"}},
    # Out of the gap (above the route, at x = 6 m) into the aisle at 5 s, standing there.
    {
        "radius": RADIUS,
        "speed": 1.0,
        "motion": {"kind": "step_out", "at": [6.0, 2.0], "time": 5.0, "angle_deg": -90},
    },
    # A crossing whose straight line runs through the rack row away from the gap.
    {"radius": RADIUS, "speed": 1.0, "motion": {"kind": "crossing", "at": 0.2, "time": 3.0}},
]


@pytest.fixture()
def crowd(tmp_path):
    spec = gap_spec(tmp_path, MOTIONS)
    params = params_from_spec(spec)
    waypoints = [np.array([[1.5, 2.0], [10.5, 2.0]])] * 6
    return params, movers.ChunkMovers(params, 7, 0, range(6), waypoints)


def test_every_motion_keeps_the_disc_in_free_space_through_a_narrow_gap(crowd):
    params, chunk = crowd
    steps = int(120.0 / params.tau)
    xy = chunk.block(range(6), 0, steps)  # (episodes, steps, movers, 2), two minutes
    space = movers.FreeSpace(params.site, RADIUS)
    # The grid's clearance is a lower bound, conservative by up to two cells' diagonal
    # between the marched samples: nothing closer to a solid cell than that.
    slack = 2.0 * math.sqrt(2.0) * params.site.resolution
    assert space.clearance(xy).min() >= RADIUS - slack
    assert chunk.occupied_cells(np.full(6, steps)).sum() == 0
    # The aisle walkers use the gap: some pass from below the rack row to above it.
    walkers = xy[:, :, :3, 1]
    assert np.any((walkers.min(axis=1) < 3.0) & (walkers.max(axis=1) > 5.0))


def test_a_step_out_waits_in_the_gap_reaches_the_route_on_time_and_stands(crowd):
    params, chunk = crowd
    times = np.array([0.0, 4.0, 5.0, 30.0])
    person = chunk.episodes[0][6]  # entries in order: 3 + 3 before it
    where = person.positions(times, params.arena_w, params.arena_h)
    # It waits depth = 2 m back from the route point (inside the gap: the rack row spans
    # y 3.5-4.5 m, the gap's free run is longer), starts at 5 - 2 / 1 = 3 s, walks at 1 m/s
    # and stands on the route from 5 s on.
    np.testing.assert_allclose(where[0], [6.0, 4.0], atol=1e-9)
    np.testing.assert_allclose(where[1], [6.0, 3.0], atol=1e-9)
    np.testing.assert_allclose(where[2:], [[6.0, 2.0], [6.0, 2.0]], atol=1e-9)


def test_a_crossing_stops_where_its_line_meets_the_rack(crowd):
    params, chunk = crowd
    crossing = chunk.episodes[0][7]
    late = crossing.positions(np.array([60.0]), params.arena_w, params.arena_h)[0]
    # Heading +90 deg from the route (+x): up toward the rack row at y = 3.5 m; it stops
    # with its disc clear of it, never walking through.
    assert late[1] == pytest.approx(3.5 - RADIUS, abs=2 * params.site.resolution)


def test_the_counter_sees_a_walker_that_ignores_the_map(crowd):
    # The arena's billiard walk (no free space) goes through the racks: counted.
    params, chunk = crowd
    for episode in chunk.episodes:
        for mover in episode:
            if isinstance(mover, movers._Walker):
                mover.space, mover.t_block = None, math.inf
    steps = int(120.0 / params.tau)
    chunk.block(range(6), 0, steps)
    assert chunk.occupied_cells(np.full(6, steps)).sum() > 0


def test_the_simulation_reports_no_person_in_occupied_cells(tmp_path):
    spec = gap_spec(tmp_path, MOTIONS)
    result = simulate(spec, seed=2, episodes=2, workers=1)
    assert result.missions[0].person_in_occupied_cells == 0


def test_an_aisle_walk_needs_a_map():
    data = load_spec("khepera3").model_dump(mode="json", by_alias=True, exclude_none=True)
    walker = {"radius": 0.05, "speed": 0.1, "motion": {"kind": "aisle_walk"}}
    data["environment"]["moving_obstacles"] = [walker]
    with pytest.raises(SpecError, match="aisle_walk walks the free space of a site map"):
        load_spec(data)


# ------------------------------------------------------------------------------ parked
PALLET = 0.72
"""A EUR pallet's disc (1.2 x 0.8 m): half its diagonal, sqrt(0.6^2 + 0.4^2) = 0.721 m."""


def parked(**motion) -> dict:
    return {"kind": "pallet", "radius": PALLET, "motion": {"kind": "parked", **motion}}


def test_a_parked_pallet_stands_at_the_route_point_during_its_window_only(tmp_path):
    """The position law: at the route point at fraction ``at`` (here the middle of the
    straight route from (1.5, 2) to (10.5, 2): (6, 2)), moved ``offset`` to the route's left
    (+y), for time <= t < time + duration; at FAR (out of the world) before and after."""
    spec = gap_spec(tmp_path, [parked(at=0.5, offset=0.4, time=3.0, duration=10.0)])
    params = params_from_spec(spec)
    chunk = movers.ChunkMovers(params, 7, 0, range(1), [np.array([[1.5, 2.0], [10.5, 2.0]])])
    times = np.array([0.0, 2.99, 3.0, 8.0, 12.99, 13.0, 60.0])
    where = chunk.episodes[0][0].positions(times, params.arena_w, params.arena_h)
    np.testing.assert_array_equal(movers.absent(where), [1, 1, 0, 0, 0, 1, 1])
    np.testing.assert_allclose(where[2:5], [[6.0, 2.4]] * 3, atol=1e-12)
    # Absent is out of every sensor's reach and in no cell: not counted as occupied.
    steps = int(20.0 / params.tau)
    chunk.block(range(1), 0, steps)
    assert chunk.occupied_cells(np.array([steps])).sum() == 0


def test_a_parked_pallet_is_never_put_into_a_rack(tmp_path):
    """On the narrow-gap map (rack row y 3.5-4.5 m, aisle below it down to the wall cell at
    y 0.05 m) an offset that would put the pallet into the rack or through the wall is cut
    where its disc meets them (within the grid's conservatism, two cells' diagonal), and a
    point ``at`` inside the rack is moved to the nearest cell where the disc fits."""
    moving = [
        parked(at=0.25, offset=5.0),  # towards the rack, at x = 3.75 m (no gap above)
        parked(at=0.25, offset=-5.0),  # towards the south wall
        parked(at=[3.0, 4.0]),  # inside the rack
    ]
    spec = gap_spec(tmp_path, moving)
    params = params_from_spec(spec)
    chunk = movers.ChunkMovers(params, 7, 0, range(1), [np.array([[1.5, 2.0], [10.5, 2.0]])])
    xy = chunk.block(range(1), 0, 1)[0, 0]
    res = params.site.resolution
    slack = 2.0 * math.sqrt(2.0) * res
    assert xy[0, 0] == pytest.approx(3.75) and xy[1, 0] == pytest.approx(3.75)
    assert 3.5 - PALLET - slack <= xy[0, 1] <= 3.5 - PALLET
    assert 0.05 + PALLET <= xy[1, 1] <= 0.05 + PALLET + slack
    # The nearest cell centre where the disc fits: straight below the rack, x = 3 m.
    assert xy[2] == pytest.approx([3.0 + res / 2, 3.5 - PALLET], abs=slack)
    space = movers.FreeSpace(params.site, PALLET)
    assert space.clearance(xy).min() >= PALLET - slack
    assert chunk.occupied_cells(np.array([1])).sum() == 0


@pytest.mark.parametrize(
    ("change", "where", "message"),
    [
        ({"duration": 0.0}, ".motion.parked.duration: ", "greater than 0"),
        ({"time": -1.0}, ".motion.parked.time: ", "greater than or equal to 0"),
        ({"at": 1.5}, ".motion.parked.at", ""),
        ({"offset": "left"}, ".motion.parked.offset: ", ""),
        ({"count": 2}, ": ", "a parked mover is one mover (count 1)"),
        ({"speed": 1.0}, ": ", "a parked mover stands still: omit speed"),
    ],
)
def test_bad_parked_values_are_errors_with_their_key_path(tmp_path, change, where, message):
    entry = parked(at=0.5)
    for key, value in change.items():
        (entry if key in ("count", "speed") else entry["motion"])[key] = value
    with pytest.raises(SpecError) as err:
        gap_spec(tmp_path, [entry])
    assert f"environment.moving_obstacles[0]{where}" in str(err.value)
    assert message in str(err.value)


def test_a_moving_mover_needs_its_speed(tmp_path):
    walker = {"radius": RADIUS, "motion": {"kind": "aisle_walk"}}
    with pytest.raises(SpecError, match="give the speed of a aisle_walk mover"):
        gap_spec(tmp_path, [walker])


def test_path_follow_waits_behind_a_parked_pallet_or_replans_round_it(tmp_path):
    """warehouse_amr (path_follow, field sets) on the narrow-gap map's aisle, a pallet parked
    on the middle of its route (x = 6 m) from the start for 20 s: the protective field stops
    the robot before the pallet (no red-zone entry faster than the 0.3 m/s warning speed).
    Without ``replan`` it stands there and reaches the goal after the pallet is taken away:
    its centre cannot pass the pallet's near face less its front overhang (6 - 0.72 - 0.445
    m) before 20 s, so it arrives no earlier than 20 s + the rest of the way at cruise speed
    (0.8 m/s), less the goal tolerance. With ``replan`` it backs off, drives round the pallet
    on a new route and arrives before that."""
    spec = gap_spec(tmp_path, [parked(at=0.5, time=0.0, duration=20.0)])
    spec = spec.with_values({"simulation.max_time_factor": 4.0})
    tolerance = params_from_spec(spec).goal_tolerance
    stand = 6.0 - PALLET - 0.445
    after_removal = 20.0 + (10.5 - stand - tolerance) / 0.8
    waiting = spec.with_values(
        {"controller.addons": ["protective_stop", "warning_slow", "field_switching"]}
    )
    for variant, waits in ((waiting, True), (spec, False)):
        m = simulate(variant, seed=1, episodes=2, workers=1).missions[0]
        assert m.success_rate == 1.0 and m.person_in_occupied_cells == 0
        assert m.impact_speed_mps is None or m.impact_speed_mps.max <= 0.3
        assert (m.time_mean_s >= after_removal) == waits


SITE_ROBOTS = [n for n in sorted(builtin_robots()) if load_spec(n).site is not None]


@pytest.mark.parametrize("name", SITE_ROBOTS)
def test_no_mover_of_a_shipped_site_spec_enters_an_occupied_cell(name):
    """Every shipped site spec's movers (people, pallets), 8 episodes of every mission over
    its whole timeout: no mover-cycle with a centre in an occupied cell."""
    params = params_from_spec(load_spec(name))
    assert params.movers
    for m, plan in enumerate(params.missions):
        steps = params.max_steps(m)
        chunk = movers.ChunkMovers(params, 3, m, range(8), [plan.waypoints] * 8)
        for t0 in range(0, steps, 256):
            chunk.block(range(8), t0, min(256, steps - t0))
        assert chunk.occupied_cells(np.full(8, steps)).sum() == 0
