"""Compiled geometry of one pose: ray casting over culled obstacles and clearance (numba).

Scalar versions of :mod:`safetykit.sim.sensing`, with the same formulas in the same order, so
the readings agree with the numpy reference to the last bit in practice (the tests hold them
to 1e-12 m). Used by the step loop in :mod:`safetykit.sim.kernels_numba`.
"""

from __future__ import annotations

import math

from numba import njit

TINY = 1e-12
# Float parameter columns used here (the full list is in kernels_numba).
P_RADIUS, P_W, P_H, P_REACH = 0, 15, 16, 17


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


@njit(cache=True)
def sense(x, y, th, p, rays, circles, nc, boxes, nb, noise_row, use_noise, out, cand_c, cand_b,
          counts):  # fmt: skip
    """Readings of every ray from pose ``(x, y, th)``.

    ``out`` ``(rays, 6)`` gets: reading [m], origin x, origin y [m], unused, direction x, y
    (safe components).
    ``rays`` columns: see :func:`safetykit.sim.compiled.pack_rays`. ``cand_c``, ``cand_b``
    and ``counts`` hold the obstacles within reach of this position, as left by
    :func:`_clearance` at the same position (the kernel keeps them current).
    """
    c = math.cos(th)
    s = math.sin(th)
    for j in range(rays.shape[0]):
        ox = x + c * rays[j, 0] - s * rays[j, 1]
        oy = y + s * rays[j, 0] + c * rays[j, 1]
        ux = _safe(c * rays[j, 11] - s * rays[j, 12])
        uy = _safe(s * rays[j, 11] + c * rays[j, 12])
        d = _ray(ox, oy, ux, uy, p[P_W], p[P_H], circles, boxes, cand_c, counts[0], cand_b,
                 counts[1])  # fmt: skip
        d = min(d, rays[j, 3])
        if use_noise:
            d = min(max(d + noise_row[int(rays[j, 4])], 0.0), rays[j, 3])
        out[j, 0] = d
        out[j, 1] = ox
        out[j, 2] = oy
        out[j, 3] = 0.0
        out[j, 4] = ux
        out[j, 5] = uy
