"""Compiled ground-truth clearance: the disc's, a polygon footprint's, the site's cells (numba).

The ground-truth clearance of the simulator (docs/simulator.md, "Sites and footprints"):
the distance from the robot's outline to the nearest obstacle, wall or solid cell of the
site grid (:mod:`safetykit.sim.site`), negative when they overlap. For a disc it is the
centre's distance less the radius (``kernels_sensing._clearance``); for a polygon
footprint, exact against walls, circles, boxes and cells:

- two disjoint simple polygons are nearest at a vertex of one, so the distance of the
  footprint to a box (or a cell) is the least of its vertices' distances to the box and the
  box corners' distances to its edges, once an overlap is ruled out (an edge of the
  footprint meets the box, or a box corner lies inside the footprint); an overlap gives
  :data:`OVERLAP`;
- to a circle: the centre's signed distance to the polygon (negative inside) less the radius;
- to the walls of ``[0, w] x [0, h]``: the least of the vertices' distances to the sides.

The site's part is exact up to the cap ``P_SCAP`` (the yellow radius): beyond it a lower
bound from the cell's distance value, within about 1.5 cells of the truth, is returned
(only near-zero clearances decide contacts and red-zone entries).
``tests/test_sim_site.py`` holds every case to shapely's distance.
"""

from __future__ import annotations

import math

from numba import njit

# Float parameter columns (the full list is in kernels_numba, which checks these).
P_RADIUS, P_W, P_H, P_REACH = 0, 15, 16, 17
# A site grid is marched (P_SITE 1); its cell side [m]; the footprint's vertex count (0: a
# disc); the column of p where its vertices (x0, y0, x1, y1, ...) start; the clearance up
# to which the site's part is exact [m].
P_SITE, P_SRES, P_NFOOT, P_FOOTAT, P_SCAP = 28, 29, 30, 31, 32
#: Clearance of a polygon footprint that overlaps an obstacle [m] (its depth is not computed;
#: any negative clearance is a contact).
OVERLAP = -1.0e-9


@njit(cache=True, inline="always")
def _vertex(p, k, x, y, c, s):
    """Vertex ``k`` of the footprint at pose ``(x, y)``, heading cos ``c``, sin ``s``."""
    at = int(p[P_FOOTAT]) + 2 * k
    return x + c * p[at] - s * p[at + 1], y + s * p[at] + c * p[at + 1]


@njit(cache=True, inline="always")
def _segment_d2(ax, ay, bx, by, qx, qy):
    """Squared distance from point q to the segment a-b."""
    dx, dy = bx - ax, by - ay
    length2 = dx * dx + dy * dy
    t = 0.0
    if length2 > 0.0:
        t = min(max(((qx - ax) * dx + (qy - ay) * dy) / length2, 0.0), 1.0)
    ex, ey = ax + t * dx - qx, ay + t * dy - qy
    return ex * ex + ey * ey


@njit(cache=True, inline="always")
def _segment_meets_box(ax, ay, bx, by, x0, y0, x1, y1):
    """Whether the segment a-b meets the closed box (Liang-Barsky clipping)."""
    dx, dy = bx - ax, by - ay
    t0, t1 = 0.0, 1.0
    for k in range(4):
        if k == 0:
            pk, qk = -dx, ax - x0
        elif k == 1:
            pk, qk = dx, x1 - ax
        elif k == 2:
            pk, qk = -dy, ay - y0
        else:
            pk, qk = dy, y1 - ay
        if pk == 0.0:
            if qk < 0.0:
                return False
        else:
            r = qk / pk
            if pk < 0.0:
                t0 = max(t0, r)
            else:
                t1 = min(t1, r)
            if t0 > t1:
                return False
    return True


@njit(cache=True)
def polygon_point(p, x, y, c, s, qx, qy):
    """Signed distance [m] from point q to the footprint at the pose: negative inside."""
    n = int(p[P_NFOOT])
    best = math.inf
    inside = False
    ax, ay = _vertex(p, n - 1, x, y, c, s)
    for k in range(n):
        bx, by = _vertex(p, k, x, y, c, s)
        best = min(best, _segment_d2(ax, ay, bx, by, qx, qy))
        if (ay > qy) != (by > qy) and qx < ax + (qy - ay) * (bx - ax) / (by - ay):
            inside = not inside
        ax, ay = bx, by
    d = math.sqrt(best)
    return -d if inside else d


@njit(cache=True)
def polygon_box(p, x, y, c, s, x0, y0, x1, y1):
    """Distance [m] from the footprint at the pose to the box; :data:`OVERLAP` if they meet."""
    n = int(p[P_NFOOT])
    best = math.inf
    ax, ay = _vertex(p, n - 1, x, y, c, s)
    for k in range(n):
        bx, by = _vertex(p, k, x, y, c, s)
        if _segment_meets_box(ax, ay, bx, by, x0, y0, x1, y1):
            return OVERLAP
        dx = max(max(x0 - bx, bx - x1), 0.0)
        dy = max(max(y0 - by, by - y1), 0.0)
        best = min(best, dx * dx + dy * dy)
        ax, ay = bx, by
    for corner in range(4):
        qx = x0 if corner % 2 == 0 else x1
        qy = y0 if corner < 2 else y1
        d = polygon_point(p, x, y, c, s, qx, qy)
        if d < 0.0:
            return OVERLAP
        best = min(best, d * d)
    return math.sqrt(best)


@njit(cache=True)
def outline_clearance(x, y, th, p, circles, nc, boxes, nb):
    """Clearance [m] of the polygon footprint at ``(x, y, th)`` from the walls, circles and
    boxes (exact; an obstacle whose centre-distance bound cannot beat the best is skipped)."""
    c, s = math.cos(th), math.sin(th)
    radius = p[P_RADIUS]
    best = math.inf
    for k in range(int(p[P_NFOOT])):
        vx, vy = _vertex(p, k, x, y, c, s)
        best = min(best, min(min(vx, p[P_W] - vx), min(vy, p[P_H] - vy)))
    for k in range(nc):
        dx, dy = circles[k, 0] - x, circles[k, 1] - y
        if math.sqrt(dx * dx + dy * dy) - circles[k, 2] - radius < best:
            d = polygon_point(p, x, y, c, s, circles[k, 0], circles[k, 1]) - circles[k, 2]
            best = min(best, d if d >= 0.0 else min(d, OVERLAP))
    for k in range(nb):
        bdx = max(max(boxes[k, 0] - x, x - boxes[k, 2]), 0.0)
        bdy = max(max(boxes[k, 1] - y, y - boxes[k, 3]), 0.0)
        if math.sqrt(bdx * bdx + bdy * bdy) - radius < best:
            d = polygon_box(p, x, y, c, s, boxes[k, 0], boxes[k, 1], boxes[k, 2], boxes[k, 3])
            best = min(best, d)
    return best


@njit(cache=True)
def site_clearance(x, y, th, p, site, best):
    """The least of ``best`` and the footprint's clearance [m] from the site's solid cells.

    ``site`` is :attr:`safetykit.sim.site.SimSite.grid` (1 solid, else minus a lower bound
    of the cell's distance to the solid cells). Exact below ``min(best, P_SCAP)``; beyond,
    a lower bound (module docstring). A disc's clearance is its centre's distance less the
    radius (negative inside a cell).
    """
    res, radius = p[P_SRES], p[P_RADIUS]
    rows, cols = site.shape
    i = min(max(int(math.floor(y / res)), 0), rows - 1)
    j = min(max(int(math.floor(x / res)), 0), cols - 1)
    polygon = p[P_NFOOT] > 0.0
    if site[i, j] > 0.0:  # the centre lies in a solid cell
        return min(best, OVERLAP if polygon else -radius)
    bound = -site[i, j] - radius
    if bound >= best:
        return best
    limit = min(best, p[P_SCAP])
    if bound >= limit:
        return min(best, bound)
    reach = radius + limit
    i0, i1 = max(int(math.floor((y - reach) / res)), 0), min(int((y + reach) / res), rows - 1)
    j0, j1 = max(int(math.floor((x - reach) / res)), 0), min(int((x + reach) / res), cols - 1)
    c, s = math.cos(th), math.sin(th)
    found = best
    for ii in range(i0, i1 + 1):
        y0 = ii * res
        dy = max(max(y0 - y, y - (y0 + res)), 0.0)
        if dy - radius >= found:
            continue
        for jj in range(j0, j1 + 1):
            if site[ii, jj] <= 0.0:
                continue
            x0 = jj * res
            dx = max(max(x0 - x, x - (x0 + res)), 0.0)
            d = math.sqrt(dx * dx + dy * dy) - radius
            if polygon and d < found:
                d = polygon_box(p, x, y, c, s, x0, y0, x0 + res, y0 + res)
            found = min(found, d)
    if found < limit:
        return found
    return min(best, max(bound, limit))


@njit(cache=True)
def _clearance(x, y, p, circles, nc, boxes, nb, cand_c, cand_b, counts):
    """Ground-truth clearance [m]; fills the obstacle candidates within sensor reach."""
    best = min(min(x, p[P_W] - x), min(y, p[P_H] - y))
    reach = p[P_REACH]
    n_cc = 0
    for k in range(nc):
        dx = circles[k, 0] - x
        dy = circles[k, 1] - y
        d = math.sqrt(dx * dx + dy * dy) - circles[k, 2]
        best = min(best, d)
        if d <= reach:
            cand_c[n_cc] = k
            n_cc += 1
    n_cb = 0
    for k in range(nb):
        bdx = max(max(boxes[k, 0] - x, x - boxes[k, 2]), 0.0)
        bdy = max(max(boxes[k, 1] - y, y - boxes[k, 3]), 0.0)
        d = math.sqrt(bdx * bdx + bdy * bdy)
        best = min(best, d)
        if d <= reach:
            cand_b[n_cb] = k
            n_cb += 1
    counts[0] = n_cc
    counts[1] = n_cb
    return best - p[P_RADIUS]


@njit(cache=True)
def body_clearance(x, y, th, p, circles, nc, boxes, nb, site, cand_c, cand_b, counts):
    """Ground-truth clearance [m] of the body at ``(x, y, th)``: :func:`_clearance` (which
    also fills the candidates), then the polygon footprint's exact distance when there is one
    and the site's solid cells when there is a site (:mod:`safetykit.sim.kernels_site`).
    A disc without a site gives :func:`_clearance`'s number."""
    clr = _clearance(x, y, p, circles, nc, boxes, nb, cand_c, cand_b, counts)
    if p[P_NFOOT] > 0.0:
        clr = outline_clearance(x, y, th, p, circles, nc, boxes, nb)
    if p[P_SITE] != 0.0:
        clr = site_clearance(x, y, th, p, site, clr)
    return clr


@njit(cache=True)
def settle(x, y, th, nx, ny, nth, old, p, circles, nc, boxes, nb, site, cand_c, cand_b, counts):
    """The pose after a move from ``(x, y, th)`` to ``(nx, ny, nth)``: ``(x, y, th, clearance,
    contact)``. A move into contact is cancelled: a disc keeps the turn (it turns freely) and
    its last clearance ``old``; a polygon keeps the turn only if the turn alone is clear. The
    candidates are left at the final position."""
    clr = body_clearance(nx, ny, nth, p, circles, nc, boxes, nb, site, cand_c, cand_b, counts)
    if clr >= 0.0:
        return nx, ny, nth, clr, False
    if p[P_NFOOT] > 0.0:
        turned = body_clearance(x, y, nth, p, circles, nc, boxes, nb, site, cand_c, cand_b,
                                counts)  # fmt: skip
        if turned >= 0.0:
            return x, y, nth, turned, True
        return x, y, th, old, True
    _clearance(x, y, p, circles, nc, boxes, nb, cand_c, cand_b, counts)  # candidates at (x, y)
    return x, y, nth, old, True
