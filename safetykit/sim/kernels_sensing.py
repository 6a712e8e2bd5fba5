"""Compiled geometry and sensing of one pose: ray casting, clearance, what sensors deliver.

Scalar versions of :mod:`safetykit.sim.sensing` and :mod:`safetykit.sim.instruments`, with
the same formulas in the same order, so the readings agree with the numpy reference to the
last bit in practice (the tests hold them to 1e-12 m and to identical episodes). Used by the
step loop in :mod:`safetykit.sim.kernels_numba`.
"""

from __future__ import annotations

import math

from numba import njit

TINY = 1e-12
# Float parameter columns used here (the full list is in kernels_numba).
P_RADIUS, P_RYEL, P_W, P_H, P_REACH = 0, 3, 15, 16, 17
# Ray columns (safetykit.sim.compiled.pack_rays).
(R_X, R_Y, R_ANGLE, R_RANGE, R_SENSOR, R_EXIT, R_TURN, R_FRONT, R_REAR, R_SIDE, R_OUTER,
 R_COS, R_SIN, R_LOOKUP, R_NA, R_NB, R_NC, R_QUANT, R_MINR, R_LUT0, R_LUTN, R_FAR, R_FARSIGN,
 R_LO, R_HI, R_WL, R_WR, R_BLIND, R_BLIND0, R_BLIND1) = range(30)  # fmt: skip
N_RAY_COLS = 30
# Sensing output columns (buf): controller distance, origin x, y, delivered value,
# direction x, y, true distance, error at the decision point (fused perception).
B_READ, B_OX, B_OY, B_VALUE, B_UX, B_UY, B_TRUE, B_FERR = range(8)
N_BUF = 8


@njit(cache=True, inline="always")
def _safe(u):
    if abs(u) < TINY:
        return -TINY if u < 0.0 else TINY
    return u


@njit(cache=True)
def _ray(ox, oy, ux, uy, w, h, circles, boxes, cand_c, n_cc, cand_b, n_cb):
    """Distance along one ray to the nearest wall or candidate obstacle [m]."""
    tx = (w - ox) / ux if ux > 0.0 else -ox / ux
    ty = (h - oy) / uy if uy > 0.0 else -oy / uy
    d = min(tx, ty)
    for m in range(n_cc):
        k = cand_c[m]
        dx = circles[k, 0] - ox
        dy = circles[k, 1] - oy
        b = ux * dx + uy * dy
        q = dx * dx + dy * dy - circles[k, 2] ** 2
        disc = b * b - q
        if disc >= 0.0 and b >= 0.0:
            t = q / (b + math.sqrt(disc)) if q > 0.0 else 0.0
            d = min(d, t)
    for m in range(n_cb):
        k = cand_b[m]
        ix = 1.0 / ux
        iy = 1.0 / uy
        x0 = (boxes[k, 0] - ox) * ix
        x1 = (boxes[k, 2] - ox) * ix
        y0 = (boxes[k, 1] - oy) * iy
        y1 = (boxes[k, 3] - oy) * iy
        t_near = max(min(x0, x1), min(y0, y1))
        t_far = min(max(x0, x1), max(y0, y1))
        t_hit = max(t_near, 0.0)
        if t_far >= t_hit:
            d = min(d, t_hit)
    return d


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
def _deliver(d, j, rays, lut, ilut, e_m, e_raw, z, use_z, lost, stuck, hints):
    """What ray ``j`` delivers and the controller's distance estimate, from the true
    distance ``d`` (safetykit.sim.instruments, steps 1-5). :func:`sense` has the same body
    written out for its main path; keep the two identical."""
    d_m = d + e_m
    if rays[j, R_LOOKUP] == 0.0:
        value = d_m
        if use_z:
            sd = rays[j, R_NA] + d * (rays[j, R_NB] + rays[j, R_NC] * d)
            value = d_m + sd * z
    else:
        s, n = int(rays[j, R_LUT0]), int(rays[j, R_LUTN])
        last = s + n - 1
        if d_m >= lut[last, 0]:  # beyond the table: its last row, exactly
            y, rel = lut[last, 1], lut[last, 3]
        else:
            dc = max(d_m, lut[s, 0])
            k = s + _segment(lut, s, n, 0, dc, hints, j, 0)
            step = dc - lut[k, 0]
            y = lut[k, 1] + step * lut[k, 2]
            rel = lut[k, 3] + step * lut[k, 4]
        value = y
        if use_z:
            value = y + (rel * y) * z
    value = value + e_raw
    lo, hi = rays[j, R_LO], rays[j, R_HI]
    value = min(max(value, lo), hi)
    q = rays[j, R_QUANT]
    if q > 0.0:
        value = math.floor(value / q + 0.5) * q
        value = min(max(value, lo), hi)
    if lost or d < rays[j, R_MINR]:
        value = rays[j, R_FAR]
    if not math.isnan(stuck):
        value = stuck
    if rays[j, R_LOOKUP] == 0.0:
        return value, value
    if rays[j, R_FARSIGN] * (value - rays[j, R_FAR]) <= 0.0:
        return value, rays[j, R_RANGE]
    s, n = int(rays[j, R_LUT0]), int(rays[j, R_LUTN])
    vc = min(max(value, ilut[s, 0]), ilut[s + n - 1, 0])
    k = s + _segment(ilut, s, n, 0, vc, hints, j, 1)
    back = ilut[k, 1] + (vc - ilut[k, 0]) * ilut[k, 2]
    return value, min(max(back, 0.0), rays[j, R_RANGE])


@njit(cache=True)
def sense(x, y, th, t, p, rays, sens, lut, ilut, circles, nc, boxes, nb, err_m, err_raw, z,
          override, flags, out, cand_c, cand_b, counts, hints):  # fmt: skip
    """Readings of every ray from pose ``(x, y, th)`` at step ``t``.

    ``out`` ``(rays, N_BUF)`` gets the B_* columns. ``rays``: see
    :func:`safetykit.sim.compiled.pack_rays`; ``sens`` ``(sensors, 3)``: fused weight, first
    ray, ray count. ``err_m``, ``err_raw``, ``override`` ``(sensors,)`` and ``z``
    ``(rays,)``: this cycle's rows (read only where ``flags`` says they are used: 0 errors,
    1 shaped response, 2 response noise, 3 raw errors, 4 overrides, 5 blind rays, 6 fused).
    ``cand_c``, ``cand_b`` and ``counts`` hold the obstacles within reach of this position,
    as left by :func:`_clearance` at the same position (the kernel keeps them current);
    ``hints`` ``(rays, 2)`` the table segments found last time (see :func:`_segment`).
    """
    use_err, shaped, use_z, use_raw = flags[0] != 0, flags[1] != 0, flags[2] != 0, flags[3] != 0
    use_over, use_blind, fused = flags[4] != 0, flags[5] != 0, flags[6] != 0
    general = shaped or use_raw or use_over or use_blind
    c = math.cos(th)
    s = math.sin(th)
    for j in range(rays.shape[0]):
        ox = x + c * rays[j, R_X] - s * rays[j, R_Y]
        oy = y + s * rays[j, R_X] + c * rays[j, R_Y]
        ux = _safe(c * rays[j, R_COS] - s * rays[j, R_SIN])
        uy = _safe(s * rays[j, R_COS] + c * rays[j, R_SIN])
        d = _ray(ox, oy, ux, uy, p[P_W], p[P_H], circles, boxes, cand_c, counts[0], cand_b,
                 counts[1])  # fmt: skip
        d = min(d, rays[j, R_RANGE])
        i = int(rays[j, R_SENSOR])
        lost = False
        if general:
            lost = (
                use_blind and rays[j, R_BLIND] != 0.0 and rays[j, R_BLIND0] <= t < rays[j, R_BLIND1]
            )
            # The body of _deliver, written out here: as a call (even numba-inlined) it costs
            # about 30 ns per ray more, a third of a Khepera III step.
            d_m = d + (err_m[i] if use_err else 0.0)
            lookup = rays[j, R_LOOKUP] != 0.0
            s0, n0, last = 0, 2, 1
            if not lookup:
                value = d_m
                if use_z:
                    sd = rays[j, R_NA] + d * (rays[j, R_NB] + rays[j, R_NC] * d)
                    value = d_m + sd * z[j]
            else:
                s0, n0 = int(rays[j, R_LUT0]), int(rays[j, R_LUTN])
                last = s0 + n0 - 1
                if d_m >= lut[last, 0]:  # beyond the table: its last row, exactly
                    y_t, rel = lut[last, 1], lut[last, 3]
                else:
                    dc = max(d_m, lut[s0, 0])
                    k = s0 + _segment(lut, s0, n0, 0, dc, hints, j, 0)
                    step = dc - lut[k, 0]
                    y_t = lut[k, 1] + step * lut[k, 2]
                    rel = lut[k, 3] + step * lut[k, 4]
                value = y_t
                if use_z:
                    value = y_t + (rel * y_t) * z[j]
            value = value + (err_raw[i] if use_raw else 0.0)
            lo, hi = rays[j, R_LO], rays[j, R_HI]
            value = min(max(value, lo), hi)
            q = rays[j, R_QUANT]
            if q > 0.0:
                value = math.floor(value / q + 0.5) * q
                value = min(max(value, lo), hi)
            if lost or d < rays[j, R_MINR]:
                value = rays[j, R_FAR]
            if use_over and not math.isnan(override[i]):
                value = override[i]
            reading = value
            if lookup:
                if rays[j, R_FARSIGN] * (value - rays[j, R_FAR]) <= 0.0:
                    reading = rays[j, R_RANGE]
                else:
                    vc = min(max(value, ilut[s0, 0]), ilut[last, 0])
                    k = s0 + _segment(ilut, s0, n0, 0, vc, hints, j, 1)
                    back = ilut[k, 1] + (vc - ilut[k, 0]) * ilut[k, 2]
                    reading = min(max(back, 0.0), rays[j, R_RANGE])
        elif use_err:
            reading = min(max(d + err_m[i], 0.0), rays[j, R_RANGE])
            value = reading
        else:
            reading = d
            value = d
        out[j, B_READ] = reading
        out[j, B_OX] = ox
        out[j, B_OY] = oy
        out[j, B_VALUE] = value
        out[j, B_UX] = ux
        out[j, B_UY] = uy
        out[j, B_TRUE] = d
        if fused:  # the error at the decision point (instruments.fused_estimate)
            near = min(d, rays[j, R_EXIT] + p[P_RYEL])
            if general:
                _, at_yellow = _deliver(
                    near, j, rays, lut, ilut, err_m[i] if use_err else 0.0,
                    err_raw[i] if use_raw else 0.0, z[j] if use_z else 0.0, use_z, lost,
                    override[i] if use_over else math.nan, hints,
                )  # fmt: skip
            elif use_err:
                at_yellow = min(max(near + err_m[i], 0.0), rays[j, R_RANGE])
            else:
                at_yellow = near
            out[j, B_FERR] = at_yellow - near
    if fused:
        _fuse(rays, sens, out)


@njit(cache=True)
def sense_plain(x, y, th, p, rays, sens, circles, nc, boxes, nb, err_m, use_err, fused, out,
                cand_c, cand_b, counts):  # fmt: skip
    """:func:`sense` for metre readings without shaping, raw errors, overrides or blind rays
    (``clip(d + e, 0, range)``, or ``d``): the same numbers by a shorter loop, which the
    compiler keeps in registers (a robot/1 spec runs as fast as before measurement models)."""
    c = math.cos(th)
    s = math.sin(th)
    for j in range(rays.shape[0]):
        ox = x + c * rays[j, R_X] - s * rays[j, R_Y]
        oy = y + s * rays[j, R_X] + c * rays[j, R_Y]
        ux = _safe(c * rays[j, R_COS] - s * rays[j, R_SIN])
        uy = _safe(s * rays[j, R_COS] + c * rays[j, R_SIN])
        d = _ray(ox, oy, ux, uy, p[P_W], p[P_H], circles, boxes, cand_c, counts[0], cand_b,
                 counts[1])  # fmt: skip
        d = min(d, rays[j, R_RANGE])
        reading = d
        if use_err:
            reading = min(max(d + err_m[int(rays[j, R_SENSOR])], 0.0), rays[j, R_RANGE])
        out[j, B_READ] = reading
        out[j, B_OX] = ox
        out[j, B_OY] = oy
        out[j, B_VALUE] = reading
        out[j, B_UX] = ux
        out[j, B_UY] = uy
        out[j, B_TRUE] = d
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
