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
from safetykit.spec import load_spec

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
