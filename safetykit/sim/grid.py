"""Ray marching on an occupancy grid (site maps): Amanatides-Woo traversal, compiled.

A site map is a boolean grid ``occ[i, j]``: cell ``(i, j)`` is the square
``[origin_x + j r, origin_x + (j + 1) r) x [origin_y + i r, origin_y + (i + 1) r)`` of side
``r`` = ``resolution`` (row ``i`` counts up in y, so a ROS map_server image, whose first row
is the top, is flipped on loading). Cells outside the grid are free. :func:`march_grid`
visits the cells a ray crosses in order (J. Amanatides and A. Woo, "A fast voxel traversal
algorithm for ray tracing", Eurographics 1987) and returns the distance at which it enters
the first occupied one: the exact distance to the union of the occupied squares, up to
rounding (``tests/sim/test_raycast.py`` holds it to polygon ray casting with shapely). The cost
is proportional to the cells crossed, not to the map's size. Used by the simulator's map
environments (docs/simulator.md, "Speed").
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, inline="always")
def _entry(o, u, lo, hi):
    """Parameter interval ``(t0, t1)`` of the ray ``o + t u`` inside the slab ``[lo, hi]``."""
    if u == 0.0:
        return (-math.inf, math.inf) if lo <= o <= hi else (math.inf, -math.inf)
    a, b = (lo - o) / u, (hi - o) / u
    return min(a, b), max(a, b)


@njit(cache=True)
def march_grid(occ, resolution, origin_x, origin_y, ox, oy, ux, uy, max_range):
    """Distance [m] along the ray from ``(ox, oy)`` in the unit direction ``(ux, uy)`` to the
    first occupied cell of ``occ`` (rows along y; a cell is occupied when its value is above
    0: a bool or uint8 grid, or the float grid of :class:`safetykit.sim.site.SimSite`),
    capped at ``max_range``.

    0 if the ray starts in an occupied cell; ``max_range`` if it meets none within that
    distance (the grid's outside is free).
    """
    rows, cols = occ.shape
    r = resolution
    tx0, tx1 = _entry(ox, ux, origin_x, origin_x + cols * r)
    ty0, ty1 = _entry(oy, uy, origin_y, origin_y + rows * r)
    t_in, t_out = max(max(tx0, ty0), 0.0), min(min(tx1, ty1), max_range)
    if t_in > t_out:
        return max_range  # the ray misses the grid within its range
    # The cell where the ray enters the grid (or starts), clamped against rounding.
    px, py = ox + t_in * ux, oy + t_in * uy
    j = min(max(int(math.floor((px - origin_x) / r)), 0), cols - 1)
    i = min(max(int(math.floor((py - origin_y) / r)), 0), rows - 1)
    step_j = 1 if ux > 0.0 else -1
    step_i = 1 if uy > 0.0 else -1
    # Ray parameter at the next cell boundary in x and in y, and the parameter per cell.
    if ux != 0.0:
        bx = origin_x + (j + (1 if ux > 0.0 else 0)) * r
        t_x, dt_x = (bx - ox) / ux, r / abs(ux)
    else:
        t_x, dt_x = math.inf, math.inf
    if uy != 0.0:
        by = origin_y + (i + (1 if uy > 0.0 else 0)) * r
        t_y, dt_y = (by - oy) / uy, r / abs(uy)
    else:
        t_y, dt_y = math.inf, math.inf
    t = t_in
    while True:
        if occ[i, j] > 0:
            return min(t, max_range)
        if t_x < t_y:
            t, t_x = t_x, t_x + dt_x
            j += step_j
        else:
            t, t_y = t_y, t_y + dt_y
            i += step_i
        if t > t_out or j < 0 or j >= cols or i < 0 or i >= rows:
            return max_range


@njit(cache=True, inline="always")
def _slab(o, inv, lo, hi):
    """:func:`_entry` from the inverse direction component ``inv`` (inf for 0)."""
    if math.isinf(inv):
        return (-math.inf, math.inf) if lo <= o <= hi else (math.inf, -math.inf)
    a, b = (lo - o) * inv, (hi - o) * inv
    return min(a, b), max(a, b)


@njit(cache=True)
def march_site(grid, resolution, ox, oy, ux, uy, max_range):
    """:func:`march_grid` on a site grid (:class:`safetykit.sim.site.SimSite`, origin (0, 0)),
    skipping empty space: a free cell holds ``-lb``, a lower bound of the distance from any
    of its points to the solid cells, so from a point in a cell with ``lb`` of at least two
    cells the ray advances by ``lb`` at once (no solid cell lies nearer); near the solid
    cells it steps cell by cell as :func:`march_grid` does, with the cell boundaries
    computed from the ray's origin, so the distance returned is the same up to rounding
    (three divisions per ray: the rest multiplies by inverses).
    """
    rows, cols = grid.shape
    r = resolution
    inv_r = 1.0 / r
    inv_x = 1.0 / ux if ux != 0.0 else math.inf
    inv_y = 1.0 / uy if uy != 0.0 else math.inf
    tx0, tx1 = _slab(ox, inv_x, 0.0, cols * r)
    ty0, ty1 = _slab(oy, inv_y, 0.0, rows * r)
    t, t_out = max(max(tx0, ty0), 0.0), min(min(tx1, ty1), max_range)
    if t > t_out:
        return max_range
    near, far = 2.0 * r, 4.0 * r
    step_j = 1 if ux > 0.0 else -1
    step_i = 1 if uy > 0.0 else -1
    dt_x, dt_y = r * abs(inv_x), r * abs(inv_y)
    while True:
        j = min(max(int(math.floor((ox + t * ux) * inv_r)), 0), cols - 1)
        i = min(max(int(math.floor((oy + t * uy) * inv_r)), 0), rows - 1)
        v = grid[i, j]
        if v > 0.0:
            return min(t, max_range)
        if -v >= near:  # jump: nothing solid within -v of this point
            t -= v
            if t > t_out:
                return max_range
            continue
        t_x = ((j + (1 if ux > 0.0 else 0)) * r - ox) * inv_x if ux != 0.0 else math.inf
        t_y = ((i + (1 if uy > 0.0 else 0)) * r - oy) * inv_y if uy != 0.0 else math.inf
        while True:  # cell by cell (Amanatides-Woo), until a hit or open space again
            if t_x < t_y:
                t, t_x = t_x, t_x + dt_x
                j += step_j
            else:
                t, t_y = t_y, t_y + dt_y
                i += step_i
            if t > t_out or j < 0 or j >= cols or i < 0 or i >= rows:
                return max_range
            v = grid[i, j]
            if v > 0.0:
                return min(t, max_range)
            if -v >= far:  # open space: jump from this cell's entry point
                t -= v
                if t > t_out:
                    return max_range
                break


@njit(cache=True)
def march_many(grid, resolution, ox, oy, ux, uy, max_range):
    """:func:`march_site` of every ray of ``(episodes, rays)`` arrays (the site frame,
    :mod:`safetykit.sim.site`): the marching of the tests' numpy reference,
    :mod:`safetykit.sim.reference`."""
    out = np.empty(ox.shape)
    for e in range(ox.shape[0]):
        for j in range(ox.shape[1]):
            out[e, j] = march_site(
                grid, resolution, ox[e, j], oy[e, j], ux[e, j], uy[e, j], max_range[e, j]
            )
    return out
