"""Route planning on the site's grid: the routes the ``path_follow`` controller follows.

A :class:`PlanGrid` is the site's solid cells seen by the robot's centre: each cell's
*clearance* (distance from its centre to the nearest solid cell or arena wall [m]) and whether
the centre may stand there (*free*: clearance at least the inflation, the footprint's
inscribed half-width + r_R + one cell). :func:`plan_route` finds the cheapest 8-connected
path of free cells through the mission's waypoints (scipy's Dijkstra), with a step cost that
grows where the clearance is below the preferred one (routes keep to the aisles' centres),
and shortens it by line-of-sight shortcuts that never come nearer the solid cells than the
path they replace. docs/simulator.md, "Route planning", describes it; the frame is the site
frame (:mod:`safetykit.sim.site`): the arena is ``[0, w] x [0, h]``, grid row 0 at the bottom.

The clearance of a cell is ``(edt - 1/2) res`` from scipy's Euclidean distance transform of
the cell centres (``edt`` cells to the nearest solid cell's centre), capped by the distance to
the arena's walls: exact beside a wall along the grid, at most ``(sqrt 2 - 1) / 2`` of a cell
above the true distance at a corner. A point of a cell lies within ``sqrt(1/2)`` cells of its
centre, so every point of a free cell, and so every point of a route, keeps at least the
inflation less one cell (the inscribed half-width + r_R) from the solid cells; the tests hold
routes to that with shapely.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np
import scipy.sparse as sp
from scipy.ndimage import distance_transform_edt
from scipy.sparse.csgraph import dijkstra

if TYPE_CHECKING:
    from safetykit.sim.params import SimParams

CLEARANCE_WEIGHT = 4.0
"""w of the step cost ``length (1 + w max(0, preferred - clearance) / preferred)`` [-]. A step
on the inflated boundary (warehouse_amr: clearance 0.39 m against the preferred 1.13 m) costs
``1 + 4 (1 - 0.39 / 1.13) = 3.6`` times its length, so the route pays a detour of up to 2.6
times a stretch's length to keep the preferred clearance instead, and drives an aisle's centre
line (the cost's minimum across it) unless the aisle is wide enough for no cost at all. A
larger w buys little more centring for longer detours; w = 1 would let a route hug a rack for
any detour longer than the clearance it gains."""

EMPTY_CELLS_PER_RADIUS = 4
"""Cells per body radius of the grid over an empty arena (:func:`grid_for` without a site)
[-]: a route keeps the inflation to one cell of radius / 4, and the arena walls are exact."""

MAX_PLAN_CELLS = 150_000
"""Most cells of the planning grid [-]. :func:`grid_for` merges k x k cells of a larger site
grid (a merged cell is solid if any of its cells is): Dijkstra's cost grows with the cells,
and a route needs no finer cells than a few centimetres (warehouse_amr's 30 x 20 m at 0.05 m
has 240 000 cells and plans on 0.1 m ones)."""

SHORTCUT_PASSES = 3
"""Passes of :func:`_shortcut`'s corner refinement [-] (the routes tested settle in one or two)."""

_STEPS = ((0, 1, 1.0), (1, 0, 1.0), (1, 1, math.sqrt(2.0)), (1, -1, math.sqrt(2.0)))
"""The 8-connected grid's steps (row, column, length in cells), one of each opposite pair."""


@dataclass(frozen=True, eq=False)
class PlanGrid:
    """The site as the robot's centre sees it, for :func:`plan_route` (the site frame).

    Attributes
    ----------
    free
        ``(rows, cols)`` bool: cells the robot's centre may occupy (clearance >= inflation).
    clearance
        ``(rows, cols)`` float: distance [m] from each cell's centre to the nearest solid cell
        or arena wall; 0 on a solid cell or with the centre outside the arena.
    resolution
        Cell side [m]; cell ``(r, c)`` covers ``[c res, (c + 1) res] x [r res, (r + 1) res]``.
    inflation_m
        Clearance [m] the robot's centre keeps: the footprint's inscribed half-width + r_R +
        one cell.
    preferred_m
        Clearance [m] the route prefers (the step cost grows below it).
    solid
        ``(rows, cols)`` bool: the solid cells (the map's, with any obstacles added).
    arena
        Arena width and height [m]; its walls count as solid.
    """

    free: np.ndarray
    clearance: np.ndarray
    resolution: float
    inflation_m: float
    preferred_m: float
    solid: np.ndarray
    arena: tuple[float, float]

    @cached_property
    def graph(self) -> tuple[sp.csr_matrix, np.ndarray]:
        """The 8-connected graph of the free cells (a diagonal step only past two free cells)
        with the step costs of :data:`CLEARANCE_WEIGHT`, and each free cell's node number
        (-1 for the other cells)."""
        free = self.free
        node = np.full(free.shape, -1, dtype=np.int64)
        node[free] = np.arange(int(free.sum()))
        pref = self.preferred_m
        penalty = np.clip((pref - self.clearance) / pref, 0.0, 1.0) if pref > 0 else free * 0.0
        rows, cols = free.shape
        heads, tails, costs = [], [], []
        for dr, dc, length in _STEPS:
            a = (slice(0, rows - dr), slice(max(0, -dc), cols - max(0, dc)))
            b = (slice(dr, rows), slice(max(0, dc), cols - max(0, -dc)))
            ok = free[a] & free[b]
            if dr and dc:  # no corner cutting: both orthogonal neighbours free too
                side_r = (slice(dr, rows), slice(max(0, -dc), cols - max(0, dc)))
                side_c = (slice(0, rows - dr), slice(max(0, dc), cols - max(0, -dc)))
                ok &= free[side_r] & free[side_c]
            step = length * self.resolution
            heads.append(node[a][ok])
            tails.append(node[b][ok])
            costs.append(step * (1.0 + CLEARANCE_WEIGHT * 0.5 * (penalty[a][ok] + penalty[b][ok])))
        i, j, w = np.concatenate(heads), np.concatenate(tails), np.concatenate(costs)
        n = int(free.sum())
        graph = sp.csr_matrix((np.r_[w, w], (np.r_[i, j], np.r_[j, i])), shape=(n, n))
        return graph, node


def plan_grid(
    solid: np.ndarray | None,
    resolution: float,
    arena_w: float,
    arena_h: float,
    inflation_m: float,
    preferred_m: float,
) -> PlanGrid:
    """The :class:`PlanGrid` of a bool grid of solid cells (``[row, col]``, row 0 at the bottom,
    cells of side ``resolution`` [m] from the origin); ``None``: the empty arena
    ``[0, arena_w] x [0, arena_h]`` gridded at ``resolution``. The arena's walls are solid."""
    res = float(resolution)
    if solid is None:
        shape = (max(math.ceil(arena_h / res - 1e-9), 1), max(math.ceil(arena_w / res - 1e-9), 1))
        solid = np.zeros(shape, dtype=bool)
    solid = np.array(solid, dtype=bool, order="C")  # a copy: read-only below, not the caller's
    rows, cols = solid.shape
    x = (np.arange(cols) + 0.5) * res
    y = (np.arange(rows) + 0.5) * res
    walls = np.minimum.outer(np.minimum(y, arena_h - y), np.minimum(x, arena_w - x))
    clearance = np.maximum(walls, 0.0)
    if solid.any():
        edt = np.asarray(distance_transform_edt(~solid), dtype=float)
        clearance = np.minimum(clearance, (edt - 0.5) * res)
    clearance = np.where(solid, 0.0, np.maximum(clearance, 0.0))
    free = clearance >= inflation_m
    for a in (free, clearance, solid):
        a.flags.writeable = False
    return PlanGrid(
        free, clearance, res, float(inflation_m), float(preferred_m), solid, (arena_w, arena_h)
    )


def inscribed_half_width(params: SimParams) -> float:
    """Least distance [m] from the body centre to the footprint's outline: the radius of a
    disc, the half-width of a rectangle, the nearest edge of a polygon."""
    if params.footprint is None:
        return float(params.radius)
    a = np.asarray(params.footprint, dtype=float)
    d = np.roll(a, -1, axis=0) - a
    t = np.clip(-np.einsum("ij,ij->i", a, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
    return float(np.min(np.hypot(*(a + t[:, None] * d).T)))


def grid_for(params: SimParams) -> PlanGrid:
    """The :class:`PlanGrid` the robot of ``params`` plans on.

    The site's blocked cells (solid, and keep-out: a route keeps out of them, as validate's
    route checks require), merged k x k to at most :data:`MAX_PLAN_CELLS` cells; without a
    site, the empty arena at :data:`EMPTY_CELLS_PER_RADIUS` cells per body radius. Inflation:
    the inscribed half-width + r_R + one cell; preferred: the body radius (circumscribed) +
    r_Y.
    """
    site = params.site
    if site is None:
        res = params.radius / EMPTY_CELLS_PER_RADIUS
        solid = None
    else:
        blocked = np.asarray(site.placement.blocked, dtype=bool)
        k = max(1, math.ceil(math.sqrt(blocked.size / MAX_PLAN_CELLS)))
        solid = coarsen(blocked, k)
        res = site.resolution * k
    inflation = inscribed_half_width(params) + params.r_red + res
    preferred = params.radius + params.r_yellow
    return plan_grid(solid, res, params.arena_w, params.arena_h, inflation, preferred)


def coarsen(solid: np.ndarray, k: int) -> np.ndarray:
    """Merge ``k x k`` cells of a bool grid: a merged cell is solid if any of its cells is (the
    grid is padded with free cells to a multiple of k; the arena walls bound it anyway)."""
    if k == 1:
        return np.asarray(solid, dtype=bool)
    rows, cols = solid.shape
    padded = np.zeros((-(-rows // k) * k, -(-cols // k) * k), dtype=bool)
    padded[:rows, :cols] = solid
    blocks = padded.reshape(padded.shape[0] // k, k, padded.shape[1] // k, k)
    return np.asarray(blocks.any(axis=(1, 3)), dtype=bool)


def with_obstacles(grid: PlanGrid, boxes: Any = None, circles: Any = None) -> PlanGrid:
    """``grid`` with boxes ``(k, 4)`` (x0, y0, x1, y1) and circles ``(k, 3)`` (x, y, r) [m]
    added as solid (every cell they overlap, touching edges aside), inflated afresh."""
    extra = obstacle_cells(grid.solid.shape, grid.resolution, boxes, circles)
    if not extra.any():
        return grid
    return plan_grid(
        grid.solid | extra, grid.resolution, *grid.arena, grid.inflation_m, grid.preferred_m
    )


def obstacle_cells(
    shape: tuple[int, int], resolution: float, boxes: Any = None, circles: Any = None
) -> np.ndarray:
    """Bool grid of the cells that boxes ``(k, 4)`` and circles ``(k, 3)`` overlap with positive
    area (a box's zero-size padding, as :class:`~safetykit.sim.world.WorldBatch` pads, or an
    obstacle beyond the grid marks nothing)."""
    rows, cols = shape
    res = resolution
    out = np.zeros(shape, dtype=bool)
    for x0, y0, x1, y1 in np.reshape(np.asarray([] if boxes is None else boxes, float), (-1, 4)):
        if not (x1 > x0 and y1 > y0):
            continue
        c0, c1 = max(math.floor(x0 / res), 0), min(math.ceil(x1 / res), cols)
        r0, r1 = max(math.floor(y0 / res), 0), min(math.ceil(y1 / res), rows)
        if c1 > c0 and r1 > r0:
            out[r0:r1, c0:c1] = True
    for cx, cy, r in np.reshape(np.asarray([] if circles is None else circles, float), (-1, 3)):
        if not r > 0.0:
            continue
        c0, c1 = max(math.floor((cx - r) / res), 0), min(math.ceil((cx + r) / res), cols)
        r0, r1 = max(math.floor((cy - r) / res), 0), min(math.ceil((cy + r) / res), rows)
        if c1 <= c0 or r1 <= r0:
            continue
        col, row = np.arange(c0, c1), np.arange(r0, r1)
        # Nearest point of each cell's square to the centre; overlap when strictly nearer than r.
        dx = np.clip(cx, col * res, (col + 1) * res) - cx
        dy = np.clip(cy, row * res, (row + 1) * res) - cy
        out[r0:r1, c0:c1] |= np.add.outer(dy**2, dx**2) < r * r
    return out


def plan_route(
    grid: PlanGrid, start: Any, waypoints: Any, *, boxes: Any = None, circles: Any = None
) -> np.ndarray | None:
    """The route [m] from ``start`` through ``waypoints`` ``(n, 2)`` in order, in the site frame.

    ``(points, 2)`` float: begins at ``start``, every waypoint is a vertex, shortened by
    line-of-sight shortcuts, no two successive points equal; None if some leg has no route.
    The cheapest 8-connected path of free cells per leg (scipy's Dijkstra on
    :attr:`PlanGrid.graph`); a point in a cell that is not free (a start beside a rack) is
    searched from its nearest free cell and joined to it by a straight segment. ``boxes``
    ``(k, 4)`` (x0, y0, x1, y1) and ``circles`` ``(k, 3)`` (x, y, r) are obstacles seen on
    the way (replanning when blocked), solid before the inflation (:func:`with_obstacles`).
    """
    grid = with_obstacles(grid, boxes, circles)
    points = np.vstack([np.reshape(np.asarray(start, float), (1, 2)), np.asarray(waypoints, float)])
    graph, node = grid.graph
    cells = [_search_cell(grid, p) for p in points]
    nodes = np.array([node[c] for c in cells])
    if np.any(nodes < 0):
        return None  # not one free cell on the grid
    sources = np.unique(nodes[:-1])
    dist, pred = dijkstra(graph, indices=sources, return_predecessors=True)
    row_of = {int(s): k for k, s in enumerate(sources)}
    free_cells = np.argwhere(grid.free)  # node n is free_cells[n] (row-major numbering)
    route = [points[0]]
    for leg in range(len(points) - 1):
        a, b = int(nodes[leg]), int(nodes[leg + 1])
        row = row_of[a]
        if not np.isfinite(dist[row, b]):
            return None
        chain = [b]
        while chain[-1] != a:
            chain.append(int(pred[row, chain[-1]]))
        centres = (free_cells[chain[::-1]][:, ::-1] + 0.5) * grid.resolution
        path = np.vstack([points[leg], centres, points[leg + 1]])
        for point in _shortcut(grid, path)[1:]:
            if np.any(point != route[-1]):  # a repeated waypoint adds no zero-length segment
                route.append(point)
    return np.asarray(route, dtype=float)


def _search_cell(grid: PlanGrid, point: np.ndarray) -> tuple[int, int]:
    """The free cell a point's leg is searched from: its own if free, else the free cell whose
    centre is nearest the point."""
    rows, cols = grid.free.shape
    res = grid.resolution
    r = min(max(math.floor(point[1] / res), 0), rows - 1)
    c = min(max(math.floor(point[0] / res), 0), cols - 1)
    if grid.free[r, c]:
        return r, c
    free = np.argwhere(grid.free)
    if free.size == 0:
        return r, c  # no free cell at all: node -1, which plan_route reports as no route
    d = np.hypot((free[:, 1] + 0.5) * res - point[0], (free[:, 0] + 0.5) * res - point[1])
    best = free[int(np.argmin(d))]
    return int(best[0]), int(best[1])


def _shortcut(grid: PlanGrid, path: np.ndarray) -> np.ndarray:
    """``path`` ``(n, 2)`` shortened by line-of-sight shortcuts between its points.

    Greedy first: from each kept point, straight to the farthest point along the path still
    in sight (:func:`_reach`). Then, :data:`SHORTCUT_PASSES` times at most, each kept interior
    point goes if its neighbours see each other, else moves to the point that makes the two
    segments shortest among those both neighbours see (the greedy bend lies where the path
    leaves an obstacle's side, the moved one at its corner). A shortcut from point i to
    point j is in sight when every cell it crosses is free with a clearance of at least
    min(preferred, the least clearance of the points i..j it replaces), so it never comes
    nearer the solid cells than the path did (neighbours on the path see each other).
    """
    clear = grid.clearance[_cells_of(grid, path)]

    def sees(i: int, j: int) -> bool:
        i, j = min(i, j), max(i, j)
        if j == i + 1:
            return True
        need = min(grid.preferred_m, float(np.min(clear[i : j + 1])))
        return _in_sight(grid, path[i], path[j], need)

    n = len(path)
    kept = [0]
    while kept[-1] < n - 1:
        kept.append(_reach(sees, kept[-1], n - 1))
    for _ in range(SHORTCUT_PASSES):
        moved, k = False, 1
        while k < len(kept) - 1:
            a, b = kept[k - 1], kept[k + 1]
            if sees(a, b):
                del kept[k]
                moved = True
                continue
            lo, hi = _reach(sees, b, a + 1), _reach(sees, a, b - 1)
            if lo <= hi:
                c = np.arange(lo, hi + 1)
                total = np.hypot(*(path[c] - path[a]).T) + np.hypot(*(path[b] - path[c]).T)
                best = int(c[np.argmin(total)])
                if best != kept[k] and sees(a, best) and sees(best, b):
                    kept[k], moved = best, True
            k += 1
        if not moved:
            break
    return path[kept]


def _reach(sees: Any, i: int, end: int) -> int:
    """The farthest point from ``i`` towards ``end`` (either way along the path) that ``i``
    sees, galloping (the step doubles while in sight) and bisecting between the last point
    in sight and the first out of it: exact where sight along the path ends once, as it does
    along an aisle to a corner; a point in sight in any case. Its neighbour when ``i`` sees
    nothing farther."""
    way = 1 if end >= i else -1
    span = abs(end - i)
    if span <= 1:
        return end
    seen, step = 1, 1
    while seen + step <= span and sees(i, i + way * (seen + step)):
        seen, step = seen + step, 2 * step
    hidden = min(seen + step, span + 1)
    while hidden - seen > 1:
        mid = (seen + hidden) // 2
        seen, hidden = (mid, hidden) if sees(i, i + way * mid) else (seen, mid)
    return i + way * seen


def _cells_of(grid: PlanGrid, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of the cells holding points ``(n, 2)``, clipped to the grid."""
    rows, cols = grid.free.shape
    r = np.clip(np.floor(xy[:, 1] / grid.resolution).astype(np.int64), 0, rows - 1)
    c = np.clip(np.floor(xy[:, 0] / grid.resolution).astype(np.int64), 0, cols - 1)
    return r, c


def crossed_cells(grid: PlanGrid, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of every cell the segment ``a``-``b`` passes through [m]: the cells of the
    midpoints between its successive crossings of the grid lines (exact: a cell it only
    touches at a corner is not crossed)."""
    res = grid.resolution
    ts = [np.array([0.0, 1.0])]
    for k in (0, 1):
        u0, u1 = a[k] / res, b[k] / res
        if u1 != u0:
            lines = np.arange(math.ceil(min(u0, u1)), math.floor(max(u0, u1)) + 1)
            ts.append((lines - u0) / (u1 - u0))
    t = np.unique(np.clip(np.concatenate(ts), 0.0, 1.0))
    mid = 0.5 * (t[:-1] + t[1:]) if t.size > 1 else t
    return _cells_of(grid, a + np.outer(mid, b - a))


def _in_sight(grid: PlanGrid, a: np.ndarray, b: np.ndarray, need: float) -> bool:
    """Every cell the segment crosses is free with a clearance of at least ``need`` [m]."""
    cells = crossed_cells(grid, a, b)
    return bool(np.all(grid.free[cells]) and np.all(grid.clearance[cells] >= need))


def route_length(route: np.ndarray) -> float:
    """Length [m] of a polyline ``(points, 2)``."""
    return float(np.sum(np.hypot(*np.diff(route, axis=0).T)))
