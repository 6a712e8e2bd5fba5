"""The compiled simulator (numba): one block of duty cycles for a chunk of episodes.

One episode at a time, its state in registers: the sensing of one pose (ray casting against
walls, cylinders, boxes and the site grid; what the sensors deliver), the obstacle memory,
the command and the motion of one duty cycle, and the ground-truth clearance. Obstacles are
culled per step to those within sensor reach (the culling is exact: an obstacle whose nearest
point is farther from the centre than the longest mount offset plus range cannot be hit), and
each beam of a lidar-like fan is tested only against the obstacles in its direction
(:func:`ranges`). The slow reference stepping of the tests (:mod:`safetykit.sim.reference`)
does the same floating-point operations in the same order, and the tests hold the two to the
same readings (1e-12 m) and outcomes. Compiled with ``cache=True`` (numba's cache next to this
file), so only the first run on a machine pays the compile time (:func:`compile_seconds`).

The array layout (the columns of the float and integer state, of the float parameters ``p``
and integer parameters ``q`` that :mod:`safetykit.sim.compiled` packs, of the rays and of the
sensing buffer) is defined once, below; numba compiles the columns in as constants.

The ground-truth clearance (docs/simulator.md, "Sites and footprints") is the distance from
the robot's outline to the nearest obstacle, wall or solid cell of the site grid
(:mod:`safetykit.sim.site`), negative when they overlap. For a disc it is the centre's
distance less the radius (``_clearance``); for a polygon footprint, exact against walls,
circles, boxes and cells:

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
``tests/sim/test_sim_site.py`` holds every case to shapely's distance.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from safetykit.sim.grid import march_site
from safetykit.sim.world import FAR

#: Direction components smaller than this are replaced by +-TINY, so that the slab test never
#: divides by zero (a direction error of 1e-12 rad, i.e. 1e-12 m per metre of range).
TINY = 1e-12
# Float state columns.
X, Y, TH, CLR, MINCLR, TRAV, SIGX, SIGY, ESCH, BEST, TDIR, SPD = range(12)
IMPSUM, IMPMAX = range(12, 14)  # the robot's speed at its red-zone entries: sum, largest
PMX, PMY = range(14, 16)  # path_follow: where the robot last made progress
N_FSTATE = 16
# Beyond N_FSTATE: the reaction delay line, (v, omega) of the last Q_NREACT cycles.
# Integer state columns.
WP, STEPS, COLL, CONT, ESC, ZONE, SIGT, BESTT, BACK, WASRED, HASSIG, DONE, SUCC = range(13)
NTRAP, COLLMV = range(13, 15)
PMT, REPLAN = range(15, 17)  # path_follow: step of the last progress; a replanning request
N_ISTATE = 17
# Float parameters.
P_RADIUS, P_TAU, P_RRED, P_RYEL, P_CRUISE, P_VMAX, P_AXLE, P_WMAX, P_HGAIN, P_YFRAC = range(10)
P_BRAKE, P_BFRAC, P_SIGR, P_GOALTOL, P_TTURN, P_W, P_H, P_REACH, P_PEPS, P_CARVE = range(10, 20)
P_YHOME, P_CORR, P_SUNIT, P_VRANGE, P_WHEELR, P_TREACT, P_DECEL, P_FMARGIN, P_SITE = range(20, 29)
P_SRES, P_NFOOT, P_FOOTAT, P_SCAP = range(29, 33)
P_LOOK, P_WSPEED, P_ROTATE = range(33, 36)  # path_follow: look-ahead, warning speed, turn angle
N_PARAMS = 36
# The footprint's vertices follow the N_PARAMS columns (P_FOOTAT: where), see compiled.
# P_SITE: a site grid is marched (1); P_SRES its cell side [m]; P_NFOOT the footprint's vertex
# count (0: a disc); P_SCAP the clearance up to which the site's part is exact [m].
# Integer parameters.
# Q_NOISE .. Q_FUSED are the sensing flags of sense, in its order.
Q_HOLO, Q_MSTRIDE, Q_MSLOTS, Q_NESC, Q_SIGSTEPS, Q_PSTEPS, Q_BSTEPS, Q_MAXSTEPS, Q_NOISE = range(9)
Q_SHAPED, Q_ZNOISE, Q_RAW, Q_OVERRIDE, Q_BLIND, Q_FUSED, Q_ESCCAP, Q_WEBOTS, Q_CAP = range(9, 18)
Q_COMMIT, Q_ESCAPE, Q_NREACT, Q_DECEL, Q_FIELD, Q_NMOV = range(18, 24)
# path_follow (Q_PATH) and its mechanisms; Q_WAIT: cycles without progress before a replan.
Q_PATH, Q_PSTOP, Q_WSLOW, Q_SWITCH, Q_REPLAN, Q_WAIT = range(24, 30)
Q_ZONEF = 30  # path_follow without any field set: every sensor monitors the zones
N_QPARAMS = 31

GREEN, YELLOW, RED = 0, 1, 2
# Ray columns (safetykit.sim.compiled.pack_rays).
R_X, R_Y, R_ANGLE, R_RANGE, R_SENSOR, R_EXIT, R_TURN, R_FRONT, R_REAR, R_SIDE, R_OUTER = range(11)
R_COS, R_SIN, R_LOOKUP, R_NA, R_NB, R_NC, R_QUANT, R_MINR, R_LUT0, R_LUTN, R_FAR = range(11, 22)
R_FARSIGN, R_LO, R_HI, R_WL, R_WR, R_BLIND, R_BLIND0, R_BLIND1, R_FANN, R_FANSTEP = range(22, 32)
R_FANRANGE = 32
N_RAY_COLS = 33
# Sensing output columns (buf): controller distance, origin x, y, delivered value,
# direction x, y, true distance, error at the decision point (fused perception).
B_READ, B_OX, B_OY, B_VALUE, B_UX, B_UY, B_TRUE, B_FERR = range(8)
N_BUF = 8
#: Fans of fewer rays test every candidate obstacle on every ray (cheaper than the culling).
FAN_MIN = 4
#: Widening of a bounding circle's angular half-width [rad]: ten times the error of
#: :func:`_atan2`, far above the rounding of the angles (1e-15 rad) and of a fan's spacing
#: (checked to 1e-9 rad by safetykit.sim.compiled.fans).
ANGLE_MARGIN = 1e-4
TWO_PI = 2.0 * math.pi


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
    and the site's solid cells when there is a site (:func:`site_clearance`).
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
        turned = body_clearance(x, y, nth, p, circles, nc, boxes, nb, site, cand_c, cand_b, counts)
        if turned >= 0.0:
            return x, y, nth, turned, True
        return x, y, th, old, True
    _clearance(x, y, p, circles, nc, boxes, nb, cand_c, cand_b, counts)  # candidates at (x, y)
    return x, y, nth, old, True


@njit(cache=True, inline="always")
def _safe(u):
    if abs(u) < TINY:
        return -TINY if u < 0.0 else TINY
    return u


@njit(cache=True, inline="always")
def _hit_circle(ox, oy, ux, uy, cx, cy, r):
    """Distance along a ray to a circle, ``inf`` if missed (reference.circle_distance)."""
    dx = cx - ox
    dy = cy - oy
    b = ux * dx + uy * dy
    q = dx * dx + dy * dy - r * r
    disc = b * b - q
    if disc >= 0.0 and b >= 0.0:
        return q / (b + math.sqrt(disc)) if q > 0.0 else 0.0
    return math.inf


@njit(cache=True, inline="always")
def _hit_box(ox, oy, ux, uy, x_min, y_min, x_max, y_max):
    """Distance along a ray to an axis-aligned box, ``inf`` if missed (the slab test)."""
    ix = 1.0 / ux
    iy = 1.0 / uy
    x0 = (x_min - ox) * ix
    x1 = (x_max - ox) * ix
    y0 = (y_min - oy) * iy
    y1 = (y_max - oy) * iy
    t_near = max(min(x0, x1), min(y0, y1))
    t_far = min(max(x0, x1), max(y0, y1))
    t_hit = max(t_near, 0.0)
    return t_hit if t_far >= t_hit else math.inf


@njit(cache=True, inline="always")
def _origins(x, y, th, p, rays, out):
    """Ray origins, safe directions and wall distances of every ray into ``out``."""
    c = math.cos(th)
    s = math.sin(th)
    w, h = p[P_W], p[P_H]
    for j in range(rays.shape[0]):
        ox = x + c * rays[j, R_X] - s * rays[j, R_Y]
        oy = y + s * rays[j, R_X] + c * rays[j, R_Y]
        ux = _safe(c * rays[j, R_COS] - s * rays[j, R_SIN])
        uy = _safe(s * rays[j, R_COS] + c * rays[j, R_SIN])
        tx = (w - ox) / ux if ux > 0.0 else -ox / ux
        ty = (h - oy) / uy if uy > 0.0 else -oy / uy
        out[j, B_OX] = ox
        out[j, B_OY] = oy
        out[j, B_UX] = ux
        out[j, B_UY] = uy
        out[j, B_TRUE] = min(tx, ty)


@njit(cache=True)
def ranges_bruteforce(x, y, th, p, rays, circles, boxes, cand_c, cand_b, counts, out):
    """True ranges with every ray tested against every candidate obstacle: the engine's
    casting before the angular culling of :func:`ranges`, kept for the tests and the
    benchmark. Fills the B_OX, B_OY, B_UX, B_UY, B_TRUE columns of ``out``."""
    _origins(x, y, th, p, rays, out)
    for j in range(rays.shape[0]):
        _all(j, j + 1, circles, boxes, cand_c, cand_b, counts[0], counts[1], out)
        out[j, B_TRUE] = min(out[j, B_TRUE], rays[j, R_RANGE])


@njit(cache=True, inline="always")
def _all(j_first, j_end, circles, boxes, cand_c, cand_b, n_cc, n_cb, out):
    """Rays ``j_first .. j_end - 1`` against every candidate (nearest hit into B_TRUE)."""
    for j in range(j_first, j_end):
        ox, oy, ux, uy, d = out[j, B_OX], out[j, B_OY], out[j, B_UX], out[j, B_UY], out[j, B_TRUE]
        for m in range(n_cc):
            k = cand_c[m]
            d = min(d, _hit_circle(ox, oy, ux, uy, circles[k, 0], circles[k, 1], circles[k, 2]))
        for m in range(n_cb):
            k = cand_b[m]
            d = min(d, _hit_box(ox, oy, ux, uy, boxes[k, 0], boxes[k, 1], boxes[k, 2], boxes[k, 3]))
        out[j, B_TRUE] = d


@njit(cache=True, inline="always")
def _atan2(y, x):
    """``atan2(y, x)`` within 1e-5 rad (Abramowitz and Stegun 4.4.49 on the octant)."""
    ax, ay = abs(x), abs(y)
    big = max(max(ax, ay), 1e-300)
    a = min(ax, ay) / big
    s = a * a
    r = a * (0.9998660 + s * (-0.3302995 + s * (0.1801410 + s * (-0.0851330 + s * 0.0208351))))
    if ay > ax:
        r = 0.5 * math.pi - r
    if x < 0.0:
        r = math.pi - r
    return -r if y < 0.0 else r


@njit(cache=True, inline="always")
def _span(n, fx, fy, base, inv, reach, cx, cy, r):
    """The rays ``i`` of a fan (origin ``fx, fy``, ray ``i`` pointing at ``base + i / inv``)
    that can meet the circle ``cx, cy, r``: up to three index ranges ``(first, last)``
    (empty when ``first > last``; more than one when the window wraps around a turn), none
    if the circle lies beyond ``reach``.

    The rays kept are those within the circle's angular half-width of its centre
    direction, bounded above by ``r / sqrt(dist^2 - r^2) >= asin(r / dist)`` and widened by
    ANGLE_MARGIN, and a few more (``int`` truncates: a first index may be one lower).
    """
    dx, dy = cx - fx, cy - fy
    d2 = dx * dx + dy * dy
    if d2 > (reach + r) * (reach + r):
        return 0, -1, 0, -1, 0, -1  # every hit would lie beyond the range (capped there)
    gap = d2 - r * r
    if gap <= 1e-6 * d2 + 1e-12:
        return 0, n - 1, 0, -1, 0, -1  # the origin is (nearly) inside the circle
    half = r / math.sqrt(gap) + ANGLE_MARGIN
    rel = _atan2(dy, dx) - base
    rel -= TWO_PI * np.floor(rel * (1.0 / TWO_PI))  # in [0, 2 pi)
    lo, hi, turn = (rel - half) * inv, (rel + half) * inv, TWO_PI * inv
    a0, a1 = _clip(lo, hi, n)
    b0, b1 = _clip(lo + turn, hi + turn, n)  # below the first ray: the same one turn up
    c0, c1 = _clip(lo - turn, hi - turn, n)
    return a0, a1, b0, b1, c0, c1


@njit(cache=True, inline="always")
def _clip(lo, hi, n):
    """Indices ``0 <= i < n`` with ``lo <= i <= hi`` (and ``int(lo)`` itself)."""
    if hi < 0.0 or lo >= n:
        return 0, -1
    return (int(lo) if lo > 0.0 else 0), (int(hi) if hi < n - 1.0 else n - 1)


@njit(cache=True)
def ranges(x, y, th, p, rays, circles, boxes, cand_c, cand_b, counts, out, site=None):
    """True ranges of every ray from pose ``(x, y, th)``, culled by angle: the same numbers
    as :func:`ranges_bruteforce` (the nearest hit is the same minimum over fewer tests).

    Rays are grouped in fans (consecutive rays from one mount at equally spaced angles, see
    :func:`safetykit.sim.compiled.fans`); a fan of at least FAN_MIN rays tests each
    candidate obstacle only on the rays that point at its bounding circle (:func:`_span`),
    a smaller one tests every candidate on every ray. Fills the B_OX, B_OY, B_UX, B_UY,
    B_TRUE columns of ``out``. (The helpers take scalars: an array passed into an inlined
    helper inside these loops costs a reference count per call.) With a ``site`` grid
    (:class:`safetykit.sim.site.SimSite`) and ``p[P_SITE]`` set, each ray is then marched on
    it up to its nearest hit so far (:func:`safetykit.sim.grid.march_site`).
    """
    _origins(x, y, th, p, rays, out)
    n_cc, n_cb = counts[0], counts[1]
    j0 = 0
    while j0 < rays.shape[0]:
        n = max(int(rays[j0, R_FANN]), 1)
        if n < FAN_MIN:  # _all, written out: no array enters an inlined call in this loop
            for j in range(j0, j0 + n):
                ox, oy, ux, uy = out[j, B_OX], out[j, B_OY], out[j, B_UX], out[j, B_UY]
                d = out[j, B_TRUE]
                for m in range(n_cc):
                    k = cand_c[m]
                    cx, cy, r = circles[k, 0], circles[k, 1], circles[k, 2]
                    d = min(d, _hit_circle(ox, oy, ux, uy, cx, cy, r))
                for m in range(n_cb):
                    k = cand_b[m]
                    x0, y0, x1, y1 = boxes[k, 0], boxes[k, 1], boxes[k, 2], boxes[k, 3]
                    d = min(d, _hit_box(ox, oy, ux, uy, x0, y0, x1, y1))
                out[j, B_TRUE] = d
            j0 += n
            continue
        fx, fy, base = out[j0, B_OX], out[j0, B_OY], th + rays[j0, R_ANGLE]
        inv = 1.0 / rays[j0, R_FANSTEP]
        reach = rays[j0, R_FANRANGE] * (1.0 + 1e-9) + 1e-9
        for m in range(n_cc):
            k = cand_c[m]
            cx, cy, r = circles[k, 0], circles[k, 1], circles[k, 2]
            spans = _span(n, fx, fy, base, inv, reach, cx, cy, r)
            for w in range(3):
                for j in range(j0 + spans[2 * w], j0 + spans[2 * w + 1] + 1):
                    t = _hit_circle(
                        out[j, B_OX], out[j, B_OY], out[j, B_UX], out[j, B_UY], cx, cy, r
                    )
                    out[j, B_TRUE] = min(out[j, B_TRUE], t)
        for m in range(n_cb):
            k = cand_b[m]
            x0, y0, x1, y1 = boxes[k, 0], boxes[k, 1], boxes[k, 2], boxes[k, 3]
            hw, hh = 0.5 * (x1 - x0), 0.5 * (y1 - y0)
            spans = _span(
                n, fx, fy, base, inv, reach, x0 + hw, y0 + hh, math.sqrt(hw * hw + hh * hh)
            )
            for w in range(3):
                for j in range(j0 + spans[2 * w], j0 + spans[2 * w + 1] + 1):
                    t = _hit_box(
                        out[j, B_OX], out[j, B_OY], out[j, B_UX], out[j, B_UY], x0, y0, x1, y1
                    )
                    out[j, B_TRUE] = min(out[j, B_TRUE], t)
        j0 += n
    for j in range(rays.shape[0]):
        out[j, B_TRUE] = min(out[j, B_TRUE], rays[j, R_RANGE])
    if site is not None:  # noqa: SIM102 - numba prunes the branch only on this test alone
        if p[P_SITE] != 0.0:
            res = p[P_SRES]
            for j in range(rays.shape[0]):
                ox, oy, ux, uy = out[j, B_OX], out[j, B_OY], out[j, B_UX], out[j, B_UY]
                out[j, B_TRUE] = march_site(site, res, ox, oy, ux, uy, out[j, B_TRUE])


@njit(cache=True, inline="always")
def _segment(table, start, n, col, value, hints, j, h):
    """Segment k of rows ``start .. start + n`` holding ``value`` in column ``col``:
    ``searchsorted(side="right") - 1`` clamped to ``[0, n - 2]``, as numpy finds it.

    The search walks from ``hints[j, h]``, the segment this ray found last time (distances
    change little from one cycle to the next), and stores its answer there; the answer does
    not depend on the hint, only the time to find it does.
    """
    k = min(hints[j, h], n - 2)
    while k > 0 and value < table[start + k, col]:
        k -= 1
    while k < n - 2 and value >= table[start + k + 1, col]:
        k += 1
    hints[j, h] = k
    return k


@njit(cache=True, inline="always")
def _finish(value, e_raw, lo, hi, q, no_return, far, stuck):
    """Steps 3-5 of safetykit.sim.instruments on a shaped value: raw error, output range,
    quantisation, no return (``no_return``: a lost ray or one nearer than the minimum
    range), stuck (``stuck`` not ``nan``)."""
    value = value + e_raw
    value = min(max(value, lo), hi)
    if q > 0.0:
        value = math.floor(value / q + 0.5) * q
        value = min(max(value, lo), hi)
    if no_return:
        value = far
    if not math.isnan(stuck):
        value = stuck
    return value


@njit(cache=True)
def sense(
    x,
    y,
    th,
    t,
    p,
    rays,
    sens,
    lut,
    ilut,
    circles,
    nc,
    boxes,
    nb,
    err_m,
    err_raw,
    z,
    override,
    flags,
    out,
    cand_c,
    cand_b,
    counts,
    hints,
    site=None,
):
    """Readings of every ray from pose ``(x, y, th)`` at step ``t``.

    ``out`` ``(rays, N_BUF)`` gets the B_* columns. ``rays``: see
    :func:`safetykit.sim.compiled.pack_rays`; ``sens`` ``(sensors, 3)``: fused weight, first
    ray, ray count. ``err_m``, ``err_raw``, ``override`` ``(sensors,)`` and ``z``
    ``(rays,)``: this cycle's rows (read only where ``flags`` says they are used: 0 errors,
    1 shaped response, 2 response noise, 3 raw errors, 4 overrides, 5 blind rays, 6 fused).
    ``cand_c``, ``cand_b`` and ``counts`` hold the obstacles within reach of this position,
    as left by :func:`_clearance` at the same position (the kernel keeps them current);
    ``hints`` ``(rays, 2)`` the table segments found last time (see :func:`_segment`);
    ``site`` the site grid the rays are marched on (see :func:`ranges`).

    Each ray is delivered once from its true distance and, for ``perception: fused``, once
    more from its decision distance (the error there, instruments.fused_estimate). The
    helpers called in this loop take scalars (an array argument of an inlined call here
    costs atomic reference-count updates on every ray, more than the rest of the ray); the
    responses are therefore written out.
    """
    use_err, shaped, use_z, use_raw = flags[0] != 0, flags[1] != 0, flags[2] != 0, flags[3] != 0
    use_over, use_blind, fused = flags[4] != 0, flags[5] != 0, flags[6] != 0
    general = shaped or use_raw or use_over or use_blind
    ranges(x, y, th, p, rays, circles, boxes, cand_c, cand_b, counts, out, site)
    for j in range(rays.shape[0]):
        d = out[j, B_TRUE]
        i = int(rays[j, R_SENSOR])
        e_m = err_m[i] if use_err else 0.0
        e_raw = err_raw[i] if use_raw else 0.0
        z_j = z[j] if use_z else 0.0
        stuck = override[i] if use_over else math.nan
        lost = use_blind and rays[j, R_BLIND] != 0.0 and rays[j, R_BLIND0] <= t < rays[j, R_BLIND1]
        lo, hi, quant = rays[j, R_LO], rays[j, R_HI], rays[j, R_QUANT]
        min_r, far = rays[j, R_MINR], rays[j, R_FAR]
        for decision in range(2 if fused else 1):
            dist = min(d, rays[j, R_EXIT] + p[P_RYEL]) if decision else d
            if not general:
                reading = min(max(dist + e_m, 0.0), rays[j, R_RANGE]) if use_err else dist
                value = reading
            elif rays[j, R_LOOKUP] == 0.0:  # steps 1-5 of safetykit.sim.instruments
                value = dist + e_m
                if use_z:
                    sd = rays[j, R_NA] + dist * (rays[j, R_NB] + rays[j, R_NC] * dist)
                    value = value + sd * z_j
                value = _finish(value, e_raw, lo, hi, quant, lost or dist < min_r, far, stuck)
                reading = value
            else:  # a lookup table (safetykit.sim.instruments, steps 1-5)
                d_m = dist + e_m
                s, n = int(rays[j, R_LUT0]), int(rays[j, R_LUTN])
                last = s + n - 1
                if d_m >= lut[last, 0]:  # beyond the table: its last row, exactly
                    y_t, rel = lut[last, 1], lut[last, 3]
                else:
                    dc = max(d_m, lut[s, 0])
                    k = s + _segment(lut, s, n, 0, dc, hints, j, 0)
                    y_t = lut[k, 1] + (dc - lut[k, 0]) * lut[k, 2]
                    rel = lut[k, 3] + (dc - lut[k, 0]) * lut[k, 4]
                value = y_t + (rel * y_t) * z_j if use_z else y_t
                value = _finish(value, e_raw, lo, hi, quant, lost or dist < min_r, far, stuck)
                reading = rays[j, R_RANGE]  # no return: nothing within range
                if rays[j, R_FARSIGN] * (value - far) > 0.0:
                    vc = min(max(value, ilut[s, 0]), ilut[last, 0])
                    k = s + _segment(ilut, s, n, 0, vc, hints, j, 1)
                    back = ilut[k, 1] + (vc - ilut[k, 0]) * ilut[k, 2]
                    reading = min(max(back, 0.0), rays[j, R_RANGE])
            if decision:
                out[j, B_FERR] = reading - dist
            else:
                out[j, B_READ] = reading
                out[j, B_VALUE] = value
    if fused:
        _fuse(rays, sens, out)


@njit(cache=True)
def sense_plain(
    x,
    y,
    th,
    p,
    rays,
    sens,
    circles,
    nc,
    boxes,
    nb,
    err_m,
    use_err,
    fused,
    out,
    cand_c,
    cand_b,
    counts,
    site=None,
):
    """:func:`sense` for metre readings without shaping, raw errors, overrides or blind rays
    (``clip(d + e, 0, range)``, or ``d``): the same numbers by a shorter loop, which the
    compiler keeps in registers (a robot/1 spec runs as fast as before measurement models)."""
    ranges(x, y, th, p, rays, circles, boxes, cand_c, cand_b, counts, out, site)
    for j in range(rays.shape[0]):
        d = out[j, B_TRUE]
        reading = d
        if use_err:
            reading = min(max(d + err_m[int(rays[j, R_SENSOR])], 0.0), rays[j, R_RANGE])
        out[j, B_READ] = reading
        out[j, B_VALUE] = reading
        if fused:
            near = min(d, rays[j, R_EXIT] + p[P_RYEL])
            at_yellow = near
            if use_err:
                at_yellow = min(max(near + err_m[int(rays[j, R_SENSOR])], 0.0), rays[j, R_RANGE])
            out[j, B_FERR] = at_yellow - near
    if fused:
        _fuse(rays, sens, out)


@njit(cache=True)
def _fuse(rays, sens, out):
    """The fused distances from the errors at the decision point (instruments.fused_estimate)."""
    total = 0.0
    for i in range(sens.shape[0]):
        start, count = int(sens[i, 1]), int(sens[i, 2])
        acc = 0.0
        for j in range(start, start + count):
            acc += out[j, B_FERR]
        total = total + sens[i, 0] * (acc / count)
    for j in range(rays.shape[0]):
        out[j, B_READ] = min(max(out[j, B_TRUE] + total, 0.0), rays[j, R_RANGE])


@njit(cache=True)
def _cap(gap, factor, t_turn, cap):
    """``min(cap, gap / (factor * T_turn))`` for a beam with a positive factor [m/s]."""
    closing = factor * t_turn
    if closing > 0.0:
        return min(cap, gap / closing)
    return cap


@njit(cache=True)
def _command(zone, err, cos_a, backing, drive, turn_dir, p, q):
    """Commanded (v, omega) and committed turn direction, as :func:`control.command`.

    ``drive`` is ``(signal, frontal, ahead, behind, hold, yv_base, webots_w)`` of :func:`_one_step`.
    """
    signal, frontal, ahead, behind, hold, yv_base, webots_w = drive
    wmax = p[P_WMAX]
    back_speed = p[P_BFRAC] * p[P_CRUISE]
    if zone == GREEN:
        omega = min(max(p[P_HGAIN] * err, -wmax), wmax)
        v = p[P_CRUISE] * max(cos_a, 0.0)
        if hold * omega > 0.0:
            v, omega = p[P_CRUISE] * p[P_YFRAC], 0.0
        turn_dir = 0.0
    else:
        if q[Q_COMMIT] != 0:
            total = signal + webots_w / wmax
            tie = -1.0 if err < 0.0 else 1.0
            side = 1.0 if total > 0.0 else (-1.0 if total < 0.0 else tie)
            if frontal > 0.0:
                if turn_dir == 0.0:
                    turn_dir = side
                omega = wmax * min(max(turn_dir * max(abs(total), frontal), -1.0), 1.0)
            else:
                turn_dir = 0.0
                homing = p[P_YHOME] * min(max(p[P_HGAIN] * err, -wmax), wmax)
                if homing * total < 0.0 or homing * hold > 0.0:
                    homing = 0.0
                omega = wmax * total + homing
            omega = min(max(omega, -wmax), wmax)
            red_omega = omega
        else:
            turn_dir = 0.0
            omega = min(max(wmax * signal, -wmax), wmax) + webots_w
            red_omega = 0.0
        if zone == YELLOW:
            v = min(yv_base, ahead) if q[Q_CAP] != 0 else yv_base
        else:
            v = -min(back_speed, behind) if q[Q_CAP] != 0 else -back_speed
            omega = red_omega
    if backing:
        v = -min(back_speed, behind) if q[Q_CAP] != 0 else -back_speed
        omega = 0.0
    return v, omega, turn_dir


@njit(cache=True)
def _limit(v, omega, p, holonomic):
    vmax = p[P_VMAX]
    if holonomic:
        return min(max(v, -vmax), vmax), min(max(omega, -p[P_WMAX]), p[P_WMAX])
    half = 0.5 * p[P_AXLE]
    left = min(max(v - omega * half, -vmax), vmax)
    right = min(max(v + omega * half, -vmax), vmax)
    return 0.5 * (left + right), (right - left) / p[P_AXLE]


@njit(cache=True)
def _decelerate(v, omega, speed, p, holonomic):
    """The speed within ``speed -+ a tau``, as :func:`control.decelerate`."""
    step = p[P_DECEL] * p[P_TAU]
    v = min(max(v, speed - step), speed + step)
    if not holonomic:
        w = 2.0 * (p[P_VMAX] - abs(v)) / p[P_AXLE]
        omega = min(max(omega, -w), w)
    return v, omega


@njit(cache=True)
def _field(speed, p):
    """The protective field's (r_Y, b_Y) at ``speed``, as :func:`control.protective_field`."""
    band = p[P_RYEL] - p[P_RRED]
    v = abs(speed)
    need = v * p[P_TREACT] + v * v / (2.0 * p[P_DECEL]) + p[P_FMARGIN]
    if need < band:
        return p[P_RRED] + need, need
    return p[P_RYEL], band


@njit(cache=True, inline="always")
def _actuate(e, t, v, omega, fs, p, q):
    """The commanded (v, omega) as the drive executes it: the drive's limits, the reaction
    delay line and the deceleration limit; the speed is kept in ``fs[e, SPD]``."""
    v, omega = _limit(v, omega, p, q[Q_HOLO] != 0)
    if q[Q_NREACT] > 0:  # the reaction delay: the command of t - n_r acts now
        c = N_FSTATE + 2 * (t % q[Q_NREACT])
        v, omega, fs[e, c], fs[e, c + 1] = fs[e, c], fs[e, c + 1], v, omega
    if q[Q_DECEL] != 0:
        v, omega = _decelerate(v, omega, fs[e, SPD], p, q[Q_HOLO] != 0)
    fs[e, SPD] = v
    return v, omega


@njit(cache=True, inline="always")
def _move(e, x, y, th, v, omega, fs, ist, circ, nc, box, nb, p, cand_c, cand_b, counts, site):
    """One duty cycle's motion from ``(x, y, th)`` and its events: contact, travel, red-zone
    entries with the impact speed, clearance, the step count."""
    tau = p[P_TAU]
    mid = th + 0.5 * omega * tau
    nx = x + v * tau * math.cos(mid)
    ny = y + v * tau * math.sin(mid)
    # Contact cancels the move (a disc keeps the turn; a polygon only a clear turn).
    nx, ny, fs[e, TH], clr, contact = settle(
        x,
        y,
        th,
        nx,
        ny,
        th + omega * tau,
        fs[e, CLR],
        p,
        circ,
        nc,
        box,
        nb,
        site,
        cand_c,
        cand_b,
        counts,
    )
    if contact:
        ist[e, CONT] += 1
        fs[e, SPD] = 0.0  # a cancelled move: the robot stands
    fs[e, TRAV] += math.hypot(nx - x, ny - y)
    fs[e, X], fs[e, Y] = nx, ny
    red = clr < p[P_RRED]
    if red and ist[e, WASRED] == 0:
        ist[e, COLL] += 1
        ist[e, WASRED] = 2  # 2 = entered this step (the recorder resets it to 1)
        fs[e, IMPSUM] += abs(v)  # the speed of the move that entered (also a cancelled one)
        fs[e, IMPMAX] = max(fs[e, IMPMAX], abs(v))
    elif not red:
        ist[e, WASRED] = 0
    fs[e, CLR] = clr
    fs[e, MINCLR] = min(fs[e, MINCLR], clr)
    ist[e, STEPS] += 1


@njit(cache=True, inline="always")
def _signature_and_move(
    e, t, zone, drive, u, fs, ist, circ, nc, box, nb, wps, nw, p, q, cand_c, cand_b, counts, site
):
    """Signature and trap logic, command, motion and events of one duty cycle (``drive`` as
    in :func:`_command`)."""
    x, y, th = fs[e, X], fs[e, Y], fs[e, TH]
    escape = q[Q_ESCAPE] != 0
    entry = zone == RED and ist[e, ZONE] != RED
    near = ist[e, HASSIG] != 0 and math.hypot(x - fs[e, SIGX], y - fs[e, SIGY]) < p[P_SIGR]
    trigger = entry and near and (t - ist[e, SIGT] >= q[Q_SIGSTEPS])
    if trigger:
        fs[e, ESCH] = math.pi * (2.0 * u - 1.0)
        ist[e, ESC] = q[Q_NESC]
    fresh = (not near) if escape else ist[e, HASSIG] == 0
    if entry and (fresh or trigger):
        fs[e, SIGX], fs[e, SIGY], ist[e, SIGT], ist[e, HASSIG] = x, y, t, 1
    ist[e, ZONE] = zone
    w = ist[e, WP]
    gx, gy = wps[w, 0], wps[w, 1]
    if ist[e, ESC] > 0:
        tx, ty = math.cos(fs[e, ESCH]), math.sin(fs[e, ESCH])
    else:
        tx, ty = gx - x, gy - y
    norm = max(math.sqrt(tx * tx + ty * ty), TINY)
    ct, st = math.cos(th), math.sin(th)
    cos_a, sin_a = (ct * tx + st * ty) / norm, (ct * ty - st * tx) / norm
    err = sin_a if cos_a >= 0.0 else (1.0 if sin_a >= 0.0 else -1.0)
    backing = ist[e, BACK] > 0
    v, omega, fs[e, TDIR] = _command(zone, err, cos_a, backing, drive, fs[e, TDIR], p, q)
    v, omega = _actuate(e, t, v, omega, fs, p, q)
    ist[e, BACK] = max(ist[e, BACK] - 1, 0)
    if not backing:
        ist[e, ESC] = max(ist[e, ESC] - 1, 0)
    dist = math.hypot(gx - x, gy - y)
    if dist < fs[e, BEST] - p[P_PEPS]:
        fs[e, BEST], ist[e, BESTT] = dist, t
        ist[e, NTRAP] = 0
    if escape and t - ist[e, BESTT] >= q[Q_PSTEPS]:
        ist[e, BACK], ist[e, ESC] = q[Q_BSTEPS], q[Q_NESC] * (1 + min(ist[e, NTRAP], q[Q_ESCCAP]))
        ist[e, NTRAP] += 1
        fs[e, ESCH] = math.pi * (2.0 * u - 1.0)
        fs[e, BEST], ist[e, BESTT] = dist, t
    _move(e, x, y, th, v, omega, fs, ist, circ, nc, box, nb, p, cand_c, cand_b, counts, site)
    if math.hypot(fs[e, X] - gx, fs[e, Y] - gy) < p[P_GOALTOL]:
        ist[e, WP] += 1
        fs[e, BEST] = np.inf
        ist[e, NTRAP] = 0
    if ist[e, WP] >= nw:
        ist[e, DONE], ist[e, SUCC] = 1, 1
    elif ist[e, STEPS] >= q[Q_MAXSTEPS]:
        ist[e, DONE] = 1


@njit(cache=True, inline="always")
def _store(mem, e, slot, buf, j, value):
    mem[e, slot, 0] = buf[j, 1] + buf[j, 0] * buf[j, 4]
    mem[e, slot, 1] = buf[j, 2] + buf[j, 0] * buf[j, 5]
    mem[e, slot, 2] = value


@njit(cache=True)
def _select(mem, e, x, y, ct, st, slots, radius, band):
    """The most pressing (smallest projected clearance) and the nearest remembered point."""
    best_act, kb, near_d, kn = np.inf, 0, np.inf, 0
    for m in range(4 * slots):
        if m > 0 and mem[e, m, 2] == np.inf:
            continue  # an empty slot lies far away and cannot beat slot 0
        dx, dy = mem[e, m, 0] - x, mem[e, m, 1] - y
        dist = math.sqrt(dx * dx + dy * dy)
        rel_m = dist - radius
        along = dx * ct + dy * st
        passing = abs(dy * ct - dx * st) - radius if along > 0.0 else rel_m
        act_m = max(min(rel_m, passing), rel_m - band)
        if act_m < best_act:
            best_act, kb = act_m, m
        if dist < near_d:
            near_d, kn = dist, m
    return best_act, kb, near_d, kn


@njit(cache=True)
def _carve(mem, e, m, buf, eps):
    """Forget point ``m`` if a current ray passes within ``eps`` of it and reads beyond it."""
    for j in range(buf.shape[0]):
        dx, dy = mem[e, m, 0] - buf[j, 1], mem[e, m, 1] - buf[j, 2]
        along = dx * buf[j, 4] + dy * buf[j, 5]
        if along > 0.0 and abs(dx * buf[j, 5] - dy * buf[j, 4]) < eps and buf[j, 0] > along + eps:
            mem[e, m, 0] = FAR
            mem[e, m, 1] = FAR
            mem[e, m, 2] = np.inf
            return True
    return False


@njit(cache=True)
def _mover_candidates(x, y, p, circ, base, n_mov, cand_c, counts):
    """Refresh the mover slots ``base ..`` among the circle candidates within sensor reach
    (they moved since :func:`_clearance` listed them; the list is ascending,
    so the movers are its tail, and the result equals a fresh listing)."""
    n = counts[0]
    while n > 0 and cand_c[n - 1] >= base:
        n -= 1
    for k in range(base, base + n_mov):
        dx, dy = circ[k, 0] - x, circ[k, 1] - y
        if math.sqrt(dx * dx + dy * dy) - circ[k, 2] <= p[P_REACH]:
            cand_c[n] = k
            n += 1
    counts[0] = n


@njit(cache=True)
def _mover_gap(x, y, p, circ, base, n_mov):
    """Distance from the outline to the nearest mover [m], as :func:`reference.moving_entries`."""
    best = np.inf
    for k in range(base, base + n_mov):
        dx, dy = circ[k, 0] - x, circ[k, 1] - y
        best = min(best, math.sqrt(dx * dx + dy * dy) - circ[k, 2])
    return best - p[P_RADIUS]


# ----------------------------------------------------------------------------- path_follow
@njit(cache=True, inline="always")
def _inside(poly, n, px, py):
    """Point ``(px, py)`` inside the polygon ``poly[:n]`` (crossing number)."""
    inside = False
    jx, jy = poly[n - 1, 0], poly[n - 1, 1]
    for k in range(n):
        kx, ky = poly[k, 0], poly[k, 1]
        if (ky > py) != (jy > py) and px < (jx - kx) * (py - ky) / (jy - ky) + kx:
            inside = not inside
        jx, jy = kx, ky
    return inside


@njit(cache=True)
def field_hits(buf, rays, p, q, fields, speed, backing=False, turning=False):
    """``(protective, warning)``: some reading lies in a protective / warning field.

    ``fields`` is ``(fpoly, fnv, fspeed, fcases, rdir)`` of
    :func:`safetykit.sim.compiled.pack_fields`: per sensor its field cases (polygons in the
    sensor frame, vertex counts, the speed below which each holds, the number of cases; 0: the
    sensor has no field set) and per ray its direction in the sensor frame. A reading counts
    when it is a return (nearer than the range). On a robot where no sensor has a field set
    (``q[Q_ZONEF]``), every sensor monitors the zones: protective within the protective
    field's r_Y of the outline (at ``speed`` with a speed-dependent field), warning within one
    yellow band more; otherwise only the sensors with field sets stop or slow the robot.
    ``q[Q_SWITCH]`` 0 keeps the fields of the highest speed. ``backing``: the robot backs off
    straight, and only readings behind its centre (robot frame x < 0) can stop it (the
    direction it moves in). ``turning``: the robot turns in place, and the fields of
    standstill hold (the first case; for the zones, the red zone r_R: a turn in place
    approaches nothing but what its outline sweeps).
    """
    fpoly, fnv, fspeed, fcases, rdir = fields
    r_fy, band = p[P_RYEL], p[P_RYEL] - p[P_RRED]
    if q[Q_FIELD] != 0:
        r_fy = _field(speed, p)[0]
    if turning:
        r_fy = p[P_RRED]
    prot, warn = False, False
    for j in range(rays.shape[0]):
        d = buf[j, B_READ]
        if d >= rays[j, R_RANGE]:
            continue
        if backing and rays[j, R_X] + d * rays[j, R_COS] >= 0.0:
            continue
        i = int(rays[j, R_SENSOR])
        n_cases = fcases[i]
        if n_cases == 0:
            if q[Q_ZONEF] == 0:
                continue  # not part of the safety function (others carry the fields)
            rel = d - rays[j, R_EXIT]
            prot = prot or rel < r_fy
            warn = warn or rel < r_fy + band
            continue
        c = n_cases - 1
        if q[Q_SWITCH] != 0:
            c = 0
            while not turning and c < n_cases - 1 and abs(speed) >= fspeed[i, c]:
                c += 1
        px, py = d * rdir[j, 0], d * rdir[j, 1]
        if fnv[i, c, 0] > 0 and _inside(fpoly[i, c, 0], fnv[i, c, 0], px, py):
            prot = True
        if fnv[i, c, 1] > 0 and _inside(fpoly[i, c, 1], fnv[i, c, 1], px, py):
            warn = True
    return prot, warn


@njit(cache=True)
def pursue(x, y, th, wps, nw, w, p, holonomic):
    """Pure pursuit of the route ``wps[:nw]`` (vertex 0 the start) from vertex ``w``.

    Returns ``(v, omega, w)``: the target vertex advances while the next one is within the
    look-ahead ``L`` (never past the last); the look-ahead point is where the circle of
    radius ``L`` about the robot leaves the segment ``wps[w - 1] -> wps[w]`` (the segment's
    nearest point when the circle misses it, its end when the end is within ``L``). The
    command is the arc through that point, ``kappa = 2 y_l / (x_l^2 + y_l^2)`` in the robot
    frame, at the cruise speed, slower where the turn-rate limit needs it (``v = w_max /
    |kappa|``) and on the last segment so that braking at ``a`` stops at the goal
    (``v <= sqrt(2 a d)``); a differential robot turns in place while the point is more than
    ``P_ROTATE`` off its heading.
    """
    look = p[P_LOOK]
    while w < nw - 1 and math.hypot(wps[w, 0] - x, wps[w, 1] - y) < look:
        w += 1
    ax, ay, bx, by = wps[w - 1, 0], wps[w - 1, 1], wps[w, 0], wps[w, 1]
    dx, dy = bx - ax, by - ay
    fx, fy = ax - x, ay - y
    a2 = dx * dx + dy * dy
    if math.hypot(bx - x, by - y) <= look or a2 == 0.0:
        cx, cy = bx, by
    else:
        b_half = fx * dx + fy * dy
        c0 = fx * fx + fy * fy - look * look
        disc = b_half * b_half - a2 * c0
        if disc >= 0.0:
            u = min(max((-b_half + math.sqrt(disc)) / a2, 0.0), 1.0)
        else:
            u = min(max(-b_half / a2, 0.0), 1.0)
        cx, cy = ax + u * dx, ay + u * dy
    ct, st = math.cos(th), math.sin(th)
    ex, ey = cx - x, cy - y
    lx, ly = ct * ex + st * ey, ct * ey - st * ex
    wmax = p[P_WMAX]
    if not holonomic and abs(math.atan2(ly, lx)) > p[P_ROTATE]:
        return 0.0, (wmax if ly >= 0.0 else -wmax), w
    d2 = max(lx * lx + ly * ly, TINY)
    kappa = 2.0 * ly / d2
    v = p[P_CRUISE]
    if abs(kappa) * v > wmax:
        v = wmax / abs(kappa)
    if w == nw - 1 and p[P_DECEL] > 0.0:
        remaining = math.hypot(bx - x, by - y)
        v = min(v, max(math.sqrt(2.0 * p[P_DECEL] * remaining), 0.25 * p[P_CRUISE]))
    return v, v * kappa, w


@njit(cache=True, inline="always")
def _path_step(
    e,
    t,
    fs,
    ist,
    circ,
    nc,
    box,
    nb,
    wps,
    nw,
    em_row,
    er_row,
    z_row,
    o_row,
    flags,
    rays,
    sens,
    lut,
    ilut,
    p,
    q,
    buf,
    cand_c,
    cand_b,
    counts,
    hints,
    site,
    fields,
):
    """One duty cycle of the path_follow controller (docs/simulator.md, "Path following"):
    perceive, test the safety fields at the current speed, pursue the route, stop on a
    protective field (``Q_PSTOP``), keep to the warning speed in a warning field
    (``Q_WSLOW``), request a replan after ``Q_WAIT`` cycles without progress (``Q_REPLAN``),
    then the drive's delay and deceleration and the motion. While ``BACK`` counts down (set
    with a replanned route), the robot backs off straight at a quarter of the cruise speed."""
    x, y, th = fs[e, X], fs[e, Y], fs[e, TH]
    _perceive(
        x,
        y,
        th,
        t,
        p,
        q,
        rays,
        sens,
        lut,
        ilut,
        circ,
        nc,
        box,
        nb,
        em_row,
        er_row,
        z_row,
        o_row,
        flags,
        buf,
        cand_c,
        cand_b,
        counts,
        hints,
        site,
    )
    backing = ist[e, BACK] > 0  # backing off before a replanned route (room to turn)
    v, omega, w = pursue(x, y, th, wps, nw, ist[e, WP], p, q[Q_HOLO] != 0)
    ist[e, WP] = w
    turning = not backing and v == 0.0 and omega != 0.0
    prot, warn = field_hits(buf, rays, p, q, fields, fs[e, SPD], backing, turning)
    if backing:
        v, omega = -0.25 * p[P_CRUISE], 0.0
        ist[e, BACK] -= 1
    if warn and q[Q_WSLOW] != 0 and v > p[P_WSPEED]:
        omega, v = omega * (p[P_WSPEED] / v), p[P_WSPEED]
    if prot and q[Q_PSTOP] != 0:
        v, omega = 0.0, 0.0
    if math.hypot(x - fs[e, PMX], y - fs[e, PMY]) > p[P_RADIUS]:
        fs[e, PMX], fs[e, PMY], ist[e, PMT] = x, y, t
    elif q[Q_REPLAN] != 0 and t - ist[e, PMT] >= q[Q_WAIT]:
        ist[e, REPLAN] = 1
    v, omega = _actuate(e, t, v, omega, fs, p, q)
    _move(e, x, y, th, v, omega, fs, ist, circ, nc, box, nb, p, cand_c, cand_b, counts, site)
    gx, gy = wps[nw - 1, 0], wps[nw - 1, 1]
    if w == nw - 1 and math.hypot(fs[e, X] - gx, fs[e, Y] - gy) < p[P_GOALTOL]:
        ist[e, WP] = nw
        ist[e, DONE], ist[e, SUCC] = 1, 1
    elif ist[e, STEPS] >= q[Q_MAXSTEPS]:
        ist[e, DONE] = 1


@njit(cache=True)
def run_block(t0, n_steps, state, world, inputs, sensing, p, q, record, moving, fields):
    """Advance every unfinished episode by up to ``n_steps`` duty cycles from step ``t0``.

    ``state`` is ``(fs, ist, mem)``: ``fs`` ``(episodes, N_FSTATE)`` and ``ist`` ``(episodes,
    N_ISTATE)`` (see the column constants), ``mem`` ``(episodes, slots, 3)`` the obstacle
    memory. ``world`` is ``(circles, n_circ, boxes, n_box, waypoints, n_wp, site)``, the
    padded world batch and the site grid (:class:`safetykit.sim.site.SimSite`; a (1, 1) dummy
    when ``p[P_SITE]`` is 0). ``inputs`` is ``(err_m, err_raw, z, override, unif)``: ``err_m``,
    ``err_raw``, ``override`` ``(episodes, n_steps, sensors)`` and ``z`` ``(episodes, n_steps,
    rays)`` (float32) the sensing inputs of :class:`safetykit.sim.batch.SensingBlock` (each
    read only when its flag in ``q`` is set; an unused one may have a single step), ``unif``
    ``(episodes, n_steps)``. ``sensing`` is ``(rays, sens, lut, ilut)`` as in :func:`sense`;
    ``p``, ``q`` the float and integer parameters. ``record`` is ``(rec_slot, rec_xy,
    rec_hit)``: episodes with ``rec_slot >= 0`` write their positions to ``rec_xy[slot, k]``
    and collisions to ``rec_hit[slot, k]``. ``moving`` is ``(mov_xy, mov_base)``: ``mov_xy``
    ``(episodes, n_steps, movers, 2)`` are the movers' positions, written each cycle into the
    circle slots from ``mov_base[e]`` (``q[Q_NMOV]`` movers; :mod:`safetykit.sim.movers`).
    ``fields`` the safety fields of :func:`field_hits` (read only by ``path_follow``,
    ``q[Q_PATH]``). Everything is updated in place.
    """
    fs, ist, mem = state
    circles, n_circ, boxes, n_box, waypoints, n_wp, site = world
    err_m, err_raw, z, override, unif = inputs
    rec_slot, rec_xy, rec_hit = record
    mov_xy, mov_base = moving
    n_rays = sensing[0].shape[0]
    buf = np.empty((n_rays, N_BUF))
    hints = np.zeros((n_rays, 2), np.int64)
    flags = q[Q_NOISE : Q_FUSED + 1].copy()
    m_on, raw_on, z_on, o_on = q[Q_NOISE] != 0, q[Q_RAW] != 0, q[Q_ZNOISE] != 0, q[Q_OVERRIDE] != 0
    cand_c = np.empty(max(circles.shape[1], 1), np.int64)
    cand_b = np.empty(max(boxes.shape[1], 1), np.int64)
    counts = np.zeros(2, np.int64)
    rays, sens, lut, ilut = sensing
    for e in range(fs.shape[0]):
        if ist[e, DONE]:
            continue
        # Views of this episode's arrays, made once (each view costs reference counts).
        circ, box, wps = circles[e], boxes[e], waypoints[e]
        em_all, er_all, z_all, o_all = err_m[e], err_raw[e], z[e], override[e]
        mv_all, n_mov, m_base = mov_xy[e], q[Q_NMOV], mov_base[e]
        x, y, th, nc, nb = fs[e, X], fs[e, Y], fs[e, TH], n_circ[e], n_box[e]
        body_clearance(x, y, th, p, circ, nc, box, nb, site, cand_c, cand_b, counts)
        for k in range(n_steps):
            t = t0 + k
            # At most 30 arguments and no expressions in the call: beyond that CPython passes
            # them as one tuple (CALL_FUNCTION_EX), which numba builds and unpacks every step;
            # arrays packed in tuples cost reference counts on every step as well.
            k_m, k_raw = (k if m_on else 0), (k if raw_on else 0)
            k_z, k_o = (k if z_on else 0), (k if o_on else 0)
            em_row, er_row, z_row, o_row = em_all[k_m], er_all[k_raw], z_all[k_z], o_all[k_o]
            if n_mov > 0:  # this cycle's mover positions, seen and collidable as cylinders
                for j in range(n_mov):
                    circ[m_base + j, 0] = mv_all[k, j, 0]
                    circ[m_base + j, 1] = mv_all[k, j, 1]
                _mover_candidates(fs[e, X], fs[e, Y], p, circ, m_base, n_mov, cand_c, counts)
            coll0 = ist[e, COLL]
            if q[Q_PATH] != 0:
                _path_step(
                    e,
                    t,
                    fs,
                    ist,
                    circ,
                    nc,
                    box,
                    nb,
                    wps,
                    n_wp[e],
                    em_row,
                    er_row,
                    z_row,
                    o_row,
                    flags,
                    rays,
                    sens,
                    lut,
                    ilut,
                    p,
                    q,
                    buf,
                    cand_c,
                    cand_b,
                    counts,
                    hints,
                    site,
                    fields,
                )
            else:
                _one_step(
                    e,
                    t,
                    fs,
                    ist,
                    mem,
                    circ,
                    nc,
                    box,
                    nb,
                    wps,
                    n_wp[e],
                    em_row,
                    er_row,
                    z_row,
                    o_row,
                    flags,
                    unif[e, k],
                    rays,
                    sens,
                    lut,
                    ilut,
                    p,
                    q,
                    buf,
                    cand_c,
                    cand_b,
                    counts,
                    hints,
                    site,
                )
            entered = n_mov > 0 and ist[e, COLL] > coll0  # a red entry: is a mover in red?
            if entered and _mover_gap(fs[e, X], fs[e, Y], p, circ, m_base, n_mov) < p[P_RRED]:
                ist[e, COLLMV] += 1
            slot = rec_slot[e]
            if slot >= 0:
                rec_xy[slot, k, 0] = fs[e, X]
                rec_xy[slot, k, 1] = fs[e, Y]
                rec_hit[slot, k] = ist[e, WASRED] == 2
                if ist[e, WASRED] == 2:
                    ist[e, WASRED] = 1
            if ist[e, DONE]:
                break


@njit(cache=True, inline="always")
def _perceive(
    x,
    y,
    th,
    t,
    p,
    q,
    rays,
    sens,
    lut,
    ilut,
    circ,
    nc,
    box,
    nb,
    em_row,
    er_row,
    z_row,
    o_row,
    flags,
    buf,
    cand_c,
    cand_b,
    counts,
    hints,
    site,
):
    """This cycle's readings into ``buf``: :func:`sense`, or :func:`sense_plain` where no
    measurement model, raw error, override or blind ray needs the general loop."""
    if q[Q_SHAPED] or q[Q_RAW] or q[Q_OVERRIDE] or q[Q_BLIND]:
        sense(
            x,
            y,
            th,
            t,
            p,
            rays,
            sens,
            lut,
            ilut,
            circ,
            nc,
            box,
            nb,
            em_row,
            er_row,
            z_row,
            o_row,
            flags,
            buf,
            cand_c,
            cand_b,
            counts,
            hints,
            site,
        )
    else:
        sense_plain(
            x,
            y,
            th,
            p,
            rays,
            sens,
            circ,
            nc,
            box,
            nb,
            em_row,
            q[Q_NOISE] != 0,
            q[Q_FUSED] != 0,
            buf,
            cand_c,
            cand_b,
            counts,
            site,
        )


@njit(cache=True, inline="always")
def _one_step(
    e,
    t,
    fs,
    ist,
    mem,
    circ,
    nc,
    box,
    nb,
    wps,
    nw,
    em_row,
    er_row,
    z_row,
    o_row,
    flags,
    u,
    rays,
    sens,
    lut,
    ilut,
    p,
    q,
    buf,
    cand_c,
    cand_b,
    counts,
    hints,
    site,
):
    """One duty cycle of one episode (the order of :func:`safetykit.sim.reference.step`)."""
    band = p[P_RYEL] - p[P_RRED]
    stride, slots = q[Q_MSTRIDE], q[Q_MSLOTS]
    x, y, th = fs[e, X], fs[e, Y], fs[e, TH]
    _perceive(
        x,
        y,
        th,
        t,
        p,
        q,
        rays,
        sens,
        lut,
        ilut,
        circ,
        nc,
        box,
        nb,
        em_row,
        er_row,
        z_row,
        o_row,
        flags,
        buf,
        cand_c,
        cand_b,
        counts,
        hints,
        site,
    )
    # Webots' Braitenberg wheel speeds from the delivered raw values (control.webots_wheels).
    yv_base, webots_w = p[P_CRUISE] * p[P_YFRAC], 0.0
    if q[Q_WEBOTS] != 0:
        wl, wr = 0.0, 0.0
        for j in range(rays.shape[0]):
            scaled = 1.0 - buf[j, B_VALUE] / p[P_VRANGE]
            wl += p[P_SUNIT] * rays[j, R_WL] * scaled
            wr += p[P_SUNIT] * rays[j, R_WR] * scaled
        left, right = wl * p[P_WHEELR], wr * p[P_WHEELR]
        yv_base, webots_w = 0.5 * (left + right), (right - left) / p[P_AXLE]
    r_red, r_yel, t_turn, brake = p[P_RRED], p[P_RYEL], p[P_TTURN], p[P_BRAKE] * band
    corridor = p[P_CORR]
    # The zone and the activation use the protective field (declared, or at this speed).
    r_fy, band_f = r_yel, band
    if q[Q_FIELD] != 0:
        r_fy, band_f = _field(fs[e, SPD], p)
    min_rel, min_act = np.inf, np.inf
    # Per side (0 left, 1 right): nearest reading and its ray, outermost ray within reach.
    rel_l, rel_r, j_l, j_r = np.inf, np.inf, 0, 0
    out_l, out_r, oj_l, oj_r = -1.0, -1.0, 0, 0
    reach_mem = p[P_RYEL] + band
    signal, frontal, ahead, behind = 0.0, 0.0, np.inf, np.inf
    for j in range(rays.shape[0]):
        rel = buf[j, 0] - rays[j, 5]
        min_rel = min(min_rel, rel)
        if rays[j, 9] == 0.0:
            if rel < rel_l:
                rel_l, j_l = rel, j
            if rel < reach_mem and rays[j, 10] > out_l:
                out_l, oj_l = rays[j, 10], j
        else:
            if rel < rel_r:
                rel_r, j_r = rel, j
            if rel < reach_mem and rays[j, 10] > out_r:
                out_r, oj_r = rays[j, 10], j
        act = min(max((r_fy - rel) / band_f, 0.0), 1.0)
        signal += act * rays[j, 6]
        d = buf[j, 0]
        if rays[j, 0] + d * rays[j, 11] > 0.0 and abs(rays[j, 1] + d * rays[j, 12]) < corridor:
            frontal = max(frontal, act)
        gap = max(rel - r_red - brake, 0.0)
        ahead = _cap(gap, rays[j, 7], t_turn, ahead)
        behind = _cap(gap, rays[j, 8], t_turn, behind)
    min_act = min_rel
    hold = 0.0
    if stride > 0:
        window = (t // stride) % slots
        if t % stride == 0:
            for m in range(4 * window, 4 * window + 4):
                mem[e, m, 0] = FAR
                mem[e, m, 1] = FAR
                mem[e, m, 2] = np.inf
        base = 4 * window
        if rel_l < reach_mem and rel_l < mem[e, base, 2]:
            _store(mem, e, base, buf, j_l, rel_l)
        if rel_r < reach_mem and rel_r < mem[e, base + 1, 2]:
            _store(mem, e, base + 1, buf, j_r, rel_r)
        if out_l >= 0.0:
            _store(mem, e, base + 2, buf, oj_l, buf[oj_l, 0] - rays[oj_l, 5])
        if out_r >= 0.0:
            _store(mem, e, base + 3, buf, oj_r, buf[oj_r, 0] - rays[oj_r, 5])
        ct, st = math.cos(th), math.sin(th)
        best_act, kb, near_d, kn_ = _select(mem, e, x, y, ct, st, slots, p[P_RADIUS], band)
        eps = p[P_CARVE] * band
        carved = _carve(mem, e, kb, buf, eps)
        carved = _carve(mem, e, kn_, buf, eps) or carved
        if carved:
            best_act, kb, near_d, kn_ = _select(mem, e, x, y, ct, st, slots, p[P_RADIUS], band)
        dx, dy = mem[e, kb, 0] - x, mem[e, kb, 1] - y
        cos_phi = (dx * ct + dy * st) / max(math.sqrt(dx * dx + dy * dy), TINY)
        across = dy * ct - dx * st
        front = max(cos_phi, 0.0)
        turn = -front if across > 0.0 else (front if across < 0.0 else 0.0)
        m_rel, m_act = near_d - p[P_RADIUS], best_act
        ndx, ndy = mem[e, kn_, 0] - x, mem[e, kn_, 1] - y
        n_across = ndy * ct - ndx * st
        slot = 4 * window + (1 if n_across < 0.0 else 0)
        if m_rel < reach_mem and ndx * ct + ndy * st > -0.5 * near_d:
            hold = 1.0 if n_across > 0.0 else (-1.0 if n_across < 0.0 else 0.0)
        if m_rel < reach_mem and m_rel < mem[e, slot, 2]:
            mem[e, slot, 0] = mem[e, kn_, 0]
            mem[e, slot, 1] = mem[e, kn_, 1]
            mem[e, slot, 2] = m_rel
        min_rel, min_act = min(min_rel, m_rel), min(min_act, m_act)
        act = min(max((r_fy - m_act) / band_f, 0.0), 1.0)
        signal += act * turn
        if cos_phi > 0.0 and abs(across) < corridor:
            frontal = max(frontal, act)
        gap = max(m_rel - r_red - brake, 0.0)
        ahead = _cap(gap, front, t_turn, ahead)
        behind = _cap(gap, max(-cos_phi, 0.0), t_turn, behind)
    zone = RED if min_rel < r_red else (YELLOW if min_act < r_fy else GREEN)
    drive = (signal, frontal, ahead, behind, hold, yv_base, webots_w)
    _signature_and_move(
        e,
        t,
        zone,
        drive,
        u,
        fs,
        ist,
        circ,
        nc,
        box,
        nb,
        wps,
        nw,
        p,
        q,
        cand_c,
        cand_b,
        counts,
        site,
    )


def no_fields(sensors: int, rays: int) -> tuple[np.ndarray, ...]:
    """:func:`field_hits`' arrays for sensors without field sets (the zones decide)."""
    return (
        np.zeros((sensors, 1, 2, 3, 2)),
        np.zeros((sensors, 1, 2), np.int64),
        np.full((sensors, 1), np.inf),
        np.zeros(sensors, np.int64),
        np.zeros((rays, 2)),
    )


def compile_seconds() -> float:
    """Time to compile (or load from numba's cache) the kernel on a tiny problem [s]."""
    start = time.perf_counter()
    fs = np.zeros((1, N_FSTATE))
    ist = np.zeros((1, N_ISTATE), np.int64)
    ist[0, DONE] = 1
    one, one_i = np.zeros((1, 1, 1)), np.zeros(1, np.int64)
    mem, circles, boxes = np.zeros((1, 1, 3)), np.zeros((1, 1, 3)), np.zeros((1, 1, 4))
    world = (circles, one_i, boxes, one_i, np.zeros((1, 2, 2)), np.ones(1, np.int64), one[0])
    inputs = (one, one, one.astype(np.float32), one, np.zeros((1, 1)))
    sensing = (np.zeros((1, N_RAY_COLS)), np.zeros((1, 3)), np.zeros((2, 5)), np.zeros((2, 3)))
    record = (np.full(1, -1, np.int64), np.zeros((1, 1, 2)), np.zeros((1, 1), np.bool_))
    moving = (np.zeros((1, 1, 1, 2)), one_i)
    p, q = np.zeros(N_PARAMS), np.zeros(N_QPARAMS, np.int64)
    run_block(0, 1, (fs, ist, mem), world, inputs, sensing, p, q, record, moving, no_fields(1, 1))
    return time.perf_counter() - start
