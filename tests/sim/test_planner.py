"""Route planning (safetykit.sim.planner; docs/simulator.md, "Route planning"): straight routes
in the open, the closed-form shortest path around an inflated box, clearance kept against
shapely's distance and the map's exact cell distance, no route through a closed wall, detours
round seen obstacles, and warehouse_amr's missions."""

from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import shapely

from safetykit.sim.params import params_from_spec
from safetykit.sim.planner import (
    crossed_cells,
    grid_for,
    inscribed_half_width,
    plan_grid,
    plan_route,
    route_length,
)
from safetykit.spec import load_spec

RES = 0.05
W, H = 10.0, 6.0


def _samples(route: np.ndarray, step: float) -> np.ndarray:
    """Points every ``step`` [m] or closer along a polyline, its vertices included."""
    out = [route[:1]]
    for a, b in zip(route[:-1], route[1:], strict=True):
        n = max(1, math.ceil(np.hypot(*(b - a)) / step))
        out.append(a + np.outer(np.arange(1, n + 1) / n, b - a))
    return np.vstack(out)


def _cell_clearance(grid, xy: np.ndarray) -> np.ndarray:
    r = np.floor(xy[:, 1] / grid.resolution).astype(int)
    c = np.floor(xy[:, 0] / grid.resolution).astype(int)
    return grid.clearance[r, c]


def _around_square(distance: float, half: float, rho: float) -> float:
    """Shortest path [m] between two points ``distance`` either side of the centre of a square of
    half-side ``half`` on its mid-line, keeping ``rho`` from it (the square grown by a disc):
    the tangent to a corner's circle of radius rho, the arc to the side, the side, and back
    the same way."""
    vx, vy = -(distance - half), -half  # from the corner's centre (-half, half) to the start
    d = math.hypot(vx, vy)
    tangent = math.sqrt(d * d - rho * rho)
    arc = math.atan2(vy, vx) + 1.5 * math.pi - math.acos(rho / d)
    return 2.0 * (tangent + rho * arc) + 2.0 * half


@pytest.fixture(scope="module")
def warehouse():
    spec = load_spec("warehouse_amr")
    params = params_from_spec(spec)
    return spec, params, grid_for(params)


def test_an_empty_arena_gives_the_straight_route():
    # Every cell the segment crosses keeps more than the preferred 0.6 m from the walls, so
    # the shortcut from start to goal is in sight: two points, exactly the given ones.
    grid = plan_grid(None, RES, W, H, inflation_m=0.3, preferred_m=0.6)
    start, goal = np.array([1.0, 1.0]), np.array([9.0, 5.0])
    route = plan_route(grid, start, [goal])
    assert route is not None
    np.testing.assert_array_equal(route, [start, goal])
    # The arena walls are exact: a cell centre's clearance is its distance to the nearest wall.
    assert grid.clearance[0, 0] == pytest.approx(RES / 2)
    assert grid.clearance[60, 100] == pytest.approx(3.0 - RES / 2)


def test_a_route_round_a_box_is_the_shortest_path_within_a_cell():
    # No clearance cost (preferred = inflation), so the route is the shortest one in the free
    # cells. Every point of a free cell keeps at least rho - res from the box (module docs),
    # and every cell whose centre keeps rho + res / sqrt 2 is free: the route lies between
    # the closed-form shortest paths round the square grown by rho - res and by rho + res.
    # Its vertices are cell centres, each within a cell of those paths' tangent points (two
    # cells' slack above).
    rho = 0.5
    box = (4.0, 2.0, 6.0, 4.0)
    solid = np.zeros((round(H / RES), round(W / RES)), dtype=bool)
    solid[40:80, 80:120] = True
    grid = plan_grid(solid, RES, W, H, inflation_m=rho, preferred_m=rho)
    route = plan_route(grid, [1.0, 3.0], [[9.0, 3.0]])
    assert route is not None
    length = route_length(route)
    low, high = _around_square(4.0, 1.0, rho - RES), _around_square(4.0, 1.0, rho + RES)
    assert low <= length <= high + 2 * RES, (low, length, high)
    distance = shapely.distance(shapely.box(*box), shapely.points(_samples(route, RES / 4)))
    assert np.min(distance) >= rho - RES


def test_routes_keep_the_inflation_on_the_grid_and_to_shapely():
    # A robot of inscribed half-width 0.25 m and r_R 0.05 m (inflation 0.35 m with the cell):
    # every sampled route point lies in a cell with clearance >= the inflation, and its true
    # distance to each box (shapely) and wall is at least the inflation less one cell.
    boxes = np.array([[3.0, 0.0, 3.6, 4.2], [6.0, 1.8, 6.6, 6.0], [4.4, 2.6, 5.0, 3.2]])
    grid = plan_grid(None, RES, W, H, inflation_m=0.35, preferred_m=0.9)
    route = plan_route(grid, [1.0, 1.0], [[8.5, 5.0], [8.5, 1.0]], boxes=boxes)
    assert route is not None
    xy = _samples(route, RES / 4)
    seen = plan_grid(np.asarray(_box_cells(boxes)), RES, W, H, 0.35, 0.9)
    assert np.all(_cell_clearance(seen, xy) >= 0.35)
    shapes = shapely.union_all([shapely.box(*b) for b in boxes])
    assert np.min(shapely.distance(shapes, shapely.points(xy))) >= 0.35 - RES
    walls = np.minimum(np.minimum(xy[:, 0], W - xy[:, 0]), np.minimum(xy[:, 1], H - xy[:, 1]))
    assert np.min(walls) >= 0.35 - RES


def _box_cells(boxes: np.ndarray) -> np.ndarray:
    solid = np.zeros((round(H / RES), round(W / RES)), dtype=bool)
    for x0, y0, x1, y1 in boxes:
        solid[round(y0 / RES) : round(y1 / RES), round(x0 / RES) : round(x1 / RES)] = True
    return solid


def test_a_wall_without_a_gap_gives_no_route():
    # A wall across the arena, 0.1 m thick from floor to ceiling: no cell of the far side is
    # reachable, so the leg has no route.
    solid = np.zeros((round(H / RES), round(W / RES)), dtype=bool)
    solid[:, 100:102] = True
    grid = plan_grid(solid, RES, W, H, inflation_m=0.3, preferred_m=0.6)
    assert plan_route(grid, [1.0, 3.0], [[9.0, 3.0]]) is None
    # The same wall with a 1 m gap (wider than twice the inflation): a route through it.
    solid[50:70, 100:102] = False
    route = plan_route(plan_grid(solid, RES, W, H, 0.3, 0.6), [1.0, 3.0], [[9.0, 3.0]])
    assert route is not None
    assert np.all(np.abs(route[:, 1] - 3.0) <= 0.5 - 0.3 + RES)  # no vertex beyond the gap


def test_a_seen_box_on_the_direct_line_makes_a_detour():
    # The straight route (first test) is blocked by a box seen on it; the replanned route goes
    # round it with the inflation less a cell (shapely), and so is longer than the straight
    # line by at least the closed-form detour round a point grown by that clearance.
    grid = plan_grid(None, RES, W, H, inflation_m=0.35, preferred_m=0.9)
    start, goal = np.array([1.0, 3.0]), np.array([9.0, 3.0])
    box = np.array([[4.6, 2.6, 5.4, 3.4]])
    direct = plan_route(grid, start, [goal])
    route = plan_route(grid, start, [goal], boxes=box)
    circle = plan_route(grid, start, [goal], circles=[[5.0, 3.0, 0.4]])
    assert direct is not None and route is not None and circle is not None
    assert len(direct) == 2
    for path, shape in ((route, shapely.box(*box[0])), (circle, shapely.Point(5, 3).buffer(0.4))):
        gap = shapely.distance(shape, shapely.points(_samples(path, RES / 4)))
        assert np.min(gap) >= 0.35 - RES
        assert route_length(path) >= 2.0 * math.hypot(4.0, 0.4 + 0.35 - RES)
    # Padding boxes (zero-size, far away, as WorldBatch pads) change nothing.
    padded = plan_route(grid, start, [goal], boxes=[[1e9, 1e9, 1e9, 1e9]])
    np.testing.assert_array_equal(padded, direct)


def test_every_waypoint_is_a_vertex_in_order_and_a_start_off_the_free_cells_is_kept():
    # A start 0.1 m from the west wall (inside the 0.35 m inflation) is the route's first
    # point, joined to the nearest free cell's centre (0.375 m from the wall, in the row of
    # y = 3.01 m); then the waypoints, each a vertex, in the given order.
    grid = plan_grid(None, RES, W, H, inflation_m=0.35, preferred_m=0.9)
    start = np.array([0.1, 3.01])
    waypoints = np.array([[5.0, 1.0], [5.0, 5.0], [9.0, 5.0], [2.0, 5.0]])
    route = plan_route(grid, start, waypoints, boxes=[[3.0, 2.0, 4.0, 4.0]])
    assert route is not None
    np.testing.assert_array_equal(route[0], start)
    np.testing.assert_allclose(route[1], [0.375, 3.025])
    at = [int(np.flatnonzero(np.all(route == w, axis=1))[0]) for w in waypoints]
    assert at == sorted(at) and at[-1] == len(route) - 1
    # A waypoint given twice (a zero-length leg) is one vertex: no segment of length 0.
    again = plan_route(grid, start, np.vstack([waypoints[:2], waypoints[1:]]))
    assert again is not None
    assert np.all(np.hypot(*np.diff(again, axis=0).T) > 0.0)
    assert np.sum(np.all(again == waypoints[1], axis=1)) == 1


def test_crossed_cells_are_every_cell_a_segment_passes():
    # A segment from (0.01, 0.01) to (0.24, 0.06) on 0.05 m cells crosses x = 0.05 ... 0.2
    # and y = 0.05: 4 + 1 boundaries, 6 cells, in order.
    grid = plan_grid(None, RES, 1.0, 1.0, 0.1, 0.2)
    rows, cols = crossed_cells(grid, np.array([0.01, 0.01]), np.array([0.24, 0.06]))
    assert list(zip(rows.tolist(), cols.tolist(), strict=True)) == [
        (0, 0), (0, 1), (0, 2), (0, 3), (1, 3), (1, 4),
    ]  # fmt: skip


def test_grid_for_inflates_by_the_inscribed_half_width(warehouse):
    # warehouse_amr: a 0.89 x 0.58 m rectangle (half-width 0.29 m), r_R 0.05 m, its 0.05 m map
    # planned on 0.1 m cells (600 x 400 cells > MAX_PLAN_CELLS: 2 x 2 merged); preferred is
    # the circumscribed radius + r_Y. A disc (khepera3) inflates by its radius.
    _, params, grid = warehouse
    assert inscribed_half_width(params) == pytest.approx(0.29)
    assert grid.resolution == pytest.approx(0.1)
    assert grid.free.shape == (200, 300)
    assert grid.inflation_m == pytest.approx(0.29 + 0.05 + 0.1)
    assert grid.preferred_m == pytest.approx(math.hypot(0.445, 0.29) + 0.6)
    disc = params_from_spec(load_spec("khepera3"))
    small = grid_for(disc)
    assert small.resolution == pytest.approx(disc.radius / 4)
    assert small.inflation_m == pytest.approx(disc.radius * 1.25 + disc.r_red)


def test_warehouse_missions_have_routes_close_to_the_straight_legs(warehouse):
    # Each mission's waypoints lie on aisle centre lines joined by open lanes, so its route is
    # at least the straight legs' sum (a route through every waypoint cannot be shorter) and
    # at most 1.3 times it; every point keeps the inflation less a cell from the map's blocked
    # cells (the map's exact disc test) and each mission plans well within 0.5 s (the
    # measured time is about 0.05-0.08 s on one core).
    spec, params, grid = warehouse
    blocked = params.site.placement
    for mission in params.missions:
        w = mission.waypoints
        started = time.perf_counter()
        route = plan_route(grid, w[0], w[1:])
        elapsed = time.perf_counter() - started
        assert route is not None
        ratio = route_length(route) / route_length(w)
        assert 1.0 - 1e-12 <= ratio <= 1.3, ratio
        assert np.all(blocked.is_free(_samples(route, 0.02), grid.inflation_m - grid.resolution))
        assert elapsed < 2.0  # a loose bound for a busy machine; the aim is 0.5 s


UNSEEN = Path(__file__).resolve().parents[1] / "data" / "unseen"


def test_the_unseen_map_is_what_its_script_writes():
    script = Path(__file__).resolve().parents[2] / "scripts" / "unseen_map.py"
    result = subprocess.run([sys.executable, str(script), "--check"], capture_output=True)
    assert result.returncode == 0, result.stderr


def test_the_unseen_maps_stub_leaves_0_31_m_and_its_routes_pass_it():
    # The stub's face is at y = 3.6 m; the 0.58 m wide robot on the first aisle's centre line
    # (y = 4.2 m) has its side 0.29 m off it, so 0.31 m to the stub: a disc of 0.6 m about
    # the centre line's point beside the stub touches it (the map's exact disc test), and one
    # of 0.59 m does not. Both missions' routes exist, keep the inflation less a cell from the
    # map's cells, pass the stub in the first aisle (3.6 < y < 5.4 at x = 10 m) with more
    # room than the centre line gives (the clearance cost), and stay within 1.3 x the legs.
    spec = load_spec(UNSEEN / "unseen_amr.yaml")
    params = params_from_spec(spec)
    cells = params.site.placement
    assert not cells.is_free([[10.0, 4.2]], 0.29 + 0.31 + 1e-9)[0]
    assert cells.is_free([[10.0, 4.2]], 0.29 + 0.31 - 0.01)[0]
    grid = grid_for(params)
    assert grid.resolution == pytest.approx(0.05)  # 400 x 240 cells: no merging
    for mission in params.missions:
        w = mission.waypoints
        route = plan_route(grid, w[0], w[1:])
        assert route is not None
        assert 1.0 - 1e-12 <= route_length(route) / route_length(w) <= 1.3
        xy = _samples(route, 0.02)
        assert np.all(cells.is_free(xy, grid.inflation_m - grid.resolution))
        beside = xy[np.abs(xy[:, 0] - 10.0) < 0.01]
        first_aisle = beside[(beside[:, 1] > 3.6) & (beside[:, 1] < 5.4)]
        assert first_aisle.size and np.all(first_aisle[:, 1] - 3.6 > 0.6)
