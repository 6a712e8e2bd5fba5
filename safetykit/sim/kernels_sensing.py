"""Compiled geometry and sensing of one pose: ray casting, clearance, what sensors deliver.

Scalar versions of :mod:`safetykit.sim.sensing` and :mod:`safetykit.sim.instruments`, with
the same formulas in the same order, so the readings agree with the numpy reference to the
last bit in practice (the tests hold them to 1e-12 m and to identical episodes). Used by the
step loop in :mod:`safetykit.sim.kernels_numba`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from safetykit.sim.grid import march_site
from safetykit.sim.kernels_site import P_SITE, P_SRES

# Re-exported: the step loop (kernels_numba) and the tests read the clearances from here.
from safetykit.sim.kernels_site import _clearance as _clearance
from safetykit.sim.kernels_site import body_clearance as body_clearance
from safetykit.sim.kernels_site import settle as settle

TINY = 1e-12
# Float parameter columns used here (the full list is in kernels_numba).
P_RADIUS, P_RYEL, P_W, P_H, P_REACH = 0, 3, 15, 16, 17
# The site's and the footprint's columns (safetykit.sim.kernels_site).
# Ray columns (safetykit.sim.compiled.pack_rays).
(R_X, R_Y, R_ANGLE, R_RANGE, R_SENSOR, R_EXIT, R_TURN, R_FRONT, R_REAR, R_SIDE, R_OUTER,
 R_COS, R_SIN, R_LOOKUP, R_NA, R_NB, R_NC, R_QUANT, R_MINR, R_LUT0, R_LUTN, R_FAR, R_FARSIGN,
 R_LO, R_HI, R_WL, R_WR, R_BLIND, R_BLIND0, R_BLIND1, R_FANN, R_FANSTEP,
 R_FANRANGE) = range(33)  # fmt: skip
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


@njit(cache=True, inline="always")
def _safe(u):
    if abs(u) < TINY:
        return -TINY if u < 0.0 else TINY
    return u


@njit(cache=True, inline="always")
def _hit_circle(ox, oy, ux, uy, cx, cy, r):
    """Distance along a ray to a circle, ``inf`` if missed (sensing.circle_distance)."""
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
            d = min(d, _hit_box(ox, oy, ux, uy, boxes[k, 0], boxes[k, 1], boxes[k, 2],
                                boxes[k, 3]))  # fmt: skip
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
                    d = min(d, _hit_circle(ox, oy, ux, uy, circles[k, 0], circles[k, 1],
                                           circles[k, 2]))  # fmt: skip
                for m in range(n_cb):
                    k = cand_b[m]
                    d = min(d, _hit_box(ox, oy, ux, uy, boxes[k, 0], boxes[k, 1], boxes[k, 2],
                                        boxes[k, 3]))  # fmt: skip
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
                    t = _hit_circle(out[j, B_OX], out[j, B_OY], out[j, B_UX], out[j, B_UY],
                                    cx, cy, r)  # fmt: skip
                    out[j, B_TRUE] = min(out[j, B_TRUE], t)
        for m in range(n_cb):
            k = cand_b[m]
            x0, y0, x1, y1 = boxes[k, 0], boxes[k, 1], boxes[k, 2], boxes[k, 3]
            hw, hh = 0.5 * (x1 - x0), 0.5 * (y1 - y0)
            spans = _span(n, fx, fy, base, inv, reach, x0 + hw, y0 + hh,
                          math.sqrt(hw * hw + hh * hh))  # fmt: skip
            for w in range(3):
                for j in range(j0 + spans[2 * w], j0 + spans[2 * w + 1] + 1):
                    t = _hit_box(out[j, B_OX], out[j, B_OY], out[j, B_UX], out[j, B_UY],
                                 x0, y0, x1, y1)  # fmt: skip
                    out[j, B_TRUE] = min(out[j, B_TRUE], t)
        j0 += n
    for j in range(rays.shape[0]):
        out[j, B_TRUE] = min(out[j, B_TRUE], rays[j, R_RANGE])
    if site is not None:  # noqa: SIM102 - numba prunes the branch only on this test alone
        if p[P_SITE] != 0.0:
            res = p[P_SRES]
            for j in range(rays.shape[0]):
                out[j, B_TRUE] = march_site(site, res, out[j, B_OX], out[j, B_OY], out[j, B_UX],
                                            out[j, B_UY], out[j, B_TRUE])  # fmt: skip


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


@njit(cache=True, inline="always")
def _deliver_metres(d, e_m, e_raw, z, use_z, lost, stuck, na, nb, nc, lo, hi, q, min_r, far):
    """What a ray without a lookup table delivers from the true distance ``d`` (its
    controller estimate is the same value). Scalars only: see :func:`sense`."""
    value = d + e_m
    if use_z:
        sd = na + d * (nb + nc * d)
        value = value + sd * z
    return _finish(value, e_raw, lo, hi, q, lost or d < min_r, far, stuck)


@njit(cache=True)
def sense(x, y, th, t, p, rays, sens, lut, ilut, circles, nc, boxes, nb, err_m, err_raw, z,
          override, flags, out, cand_c, cand_b, counts, hints, site=None):  # fmt: skip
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
    lookup-table branch is therefore written out.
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
        for decision in range(2 if fused else 1):
            dist = min(d, rays[j, R_EXIT] + p[P_RYEL]) if decision else d
            if not general:
                reading = min(max(dist + e_m, 0.0), rays[j, R_RANGE]) if use_err else dist
                value = reading
            elif rays[j, R_LOOKUP] == 0.0:
                value = _deliver_metres(dist, e_m, e_raw, z_j, use_z, lost, stuck, rays[j, R_NA],
                                        rays[j, R_NB], rays[j, R_NC], rays[j, R_LO],
                                        rays[j, R_HI], rays[j, R_QUANT], rays[j, R_MINR],
                                        rays[j, R_FAR])  # fmt: skip
                reading = value
            else:  # a lookup table (safetykit.sim.instruments, steps 1-5), written out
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
                value = _finish(value, e_raw, rays[j, R_LO], rays[j, R_HI], rays[j, R_QUANT],
                                lost or dist < rays[j, R_MINR], rays[j, R_FAR], stuck)  # fmt: skip
                reading = rays[j, R_RANGE]  # no return: nothing within range
                if rays[j, R_FARSIGN] * (value - rays[j, R_FAR]) > 0.0:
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
def sense_plain(x, y, th, p, rays, sens, circles, nc, boxes, nb, err_m, use_err, fused, out,
                cand_c, cand_b, counts, site=None):  # fmt: skip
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
