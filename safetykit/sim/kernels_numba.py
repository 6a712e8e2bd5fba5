"""The compiled step loop: one block of duty cycles for a chunk of episodes (numba).

The same simulation as :func:`safetykit.sim.batch.step`, written scalar by scalar so numba can
compile it: one episode at a time, its state in registers, obstacles culled per step to those
within sensor reach (the culling is exact: an obstacle whose nearest point is farther from the
centre than the longest mount offset plus range cannot be hit), and each beam of a lidar-like
fan tested only against the obstacles in its direction (:func:`kernels_sensing.ranges`).
The numpy implementation is the reference; ``tests/test_sim_engine.py`` holds the two to the
same readings (1e-12 m) and outcomes. Compiled with ``cache=True`` (numba's cache next to this
file), so only the first run on a machine pays the compile time (reported by
:func:`compile_seconds`).

The column layout is in :mod:`safetykit.sim.kernels_layout` (re-exported here, read as
``kn.*`` by :mod:`safetykit.sim.compiled` and the tests), the command and motion part of a
cycle in :mod:`safetykit.sim.kernels_motion`; this module holds the loop, the sensing and
memory part of a cycle and the obstacle-memory and mover helpers.
"""

from __future__ import annotations

import math
import time

import numpy as np
from numba import njit

from safetykit.sim.kernels_motion import _cap, _field, _signature_and_move
from safetykit.sim.kernels_sensing import (
    B_VALUE,
    N_BUF,
    N_RAY_COLS,
    R_WL,
    R_WR,
    TINY,
    _clearance,  # noqa: F401 - the disc's clearance, read by the tests from here
    body_clearance,
    sense,
    sense_plain,
)

# isort: off
from safetykit.sim.kernels_layout import (  # noqa: F401 - the layout, re-exported (kn.*)
    X, Y, TH, CLR, MINCLR, TRAV, SIGX, SIGY, ESCH, BEST, TDIR, SPD, N_FSTATE, WP, STEPS, COLL, CONT,
    ESC, ZONE, SIGT, BESTT, BACK, WASRED, HASSIG, DONE, SUCC, NTRAP, COLLMV, N_ISTATE, P_RADIUS,
    P_TAU, P_RRED, P_RYEL, P_CRUISE, P_VMAX, P_AXLE, P_WMAX, P_HGAIN, P_YFRAC, P_BRAKE, P_BFRAC,
    P_SIGR, P_GOALTOL, P_TTURN, P_W, P_H, P_REACH, P_PEPS, P_CARVE, P_YHOME, P_CORR, P_SUNIT,
    P_VRANGE, P_WHEELR, P_TREACT, P_DECEL, P_FMARGIN, P_SITE, P_SRES, P_NFOOT, P_FOOTAT, P_SCAP,
    N_PARAMS, Q_HOLO, Q_MSTRIDE, Q_MSLOTS, Q_NESC, Q_SIGSTEPS, Q_PSTEPS, Q_BSTEPS, Q_MAXSTEPS,
    Q_NOISE, Q_SHAPED, Q_ZNOISE, Q_RAW, Q_OVERRIDE, Q_BLIND, Q_FUSED, Q_ESCCAP, Q_WEBOTS, Q_CAP,
    Q_COMMIT, Q_ESCAPE, Q_NREACT, Q_DECEL, Q_FIELD, Q_NMOV, N_QPARAMS, GREEN, YELLOW, RED,
)  # fmt: skip
# isort: on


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
            mem[e, m, 0] = 1.0e9
            mem[e, m, 1] = 1.0e9
            mem[e, m, 2] = np.inf
            return True
    return False


@njit(cache=True)
def _mover_candidates(x, y, p, circ, base, n_mov, cand_c, counts):
    """Refresh the mover slots ``base ..`` among the circle candidates within sensor reach
    (they moved since :func:`kernels_sensing._clearance` listed them; the list is ascending,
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
    """Distance from the outline to the nearest mover [m], as :func:`movers.mover_clearance`."""
    best = np.inf
    for k in range(base, base + n_mov):
        dx, dy = circ[k, 0] - x, circ[k, 1] - y
        best = min(best, math.sqrt(dx * dx + dy * dy) - circ[k, 2])
    return best - p[P_RADIUS]


@njit(cache=True)
def run_block(t0, n_steps, fs, ist, mem, circles, n_circ, boxes, n_box, waypoints, n_wp, err_m,
              err_raw, z, override, unif, rays, sens, lut, ilut, p, q, rec_slot, rec_xy,
              rec_hit, site, mov_xy, mov_base):  # fmt: skip
    """Advance every unfinished episode by up to ``n_steps`` duty cycles from step ``t0``.

    ``fs`` ``(episodes, N_FSTATE)`` and ``ist`` ``(episodes, N_ISTATE)`` are the state (see
    the column constants), ``mem`` ``(episodes, slots, 3)`` the obstacle memory; ``err_m``,
    ``err_raw``, ``override`` ``(episodes, n_steps, sensors)`` and ``z`` ``(episodes, n_steps,
    rays)`` (float32) the sensing inputs of :class:`safetykit.sim.batch.SensingBlock` (each
    read only when its flag in ``q`` is set; an unused one may have a single step); ``unif``
    ``(episodes, n_steps)``; ``rays``, ``sens``, ``lut``, ``ilut`` as in
    :func:`kernels_sensing.sense`; ``p``, ``q`` the float and integer parameters. Episodes
    with ``rec_slot >= 0`` write their positions to ``rec_xy[slot, k]`` and collisions to
    ``rec_hit[slot, k]``. ``site`` is the site grid (:class:`safetykit.sim.site.SimSite`;
    a (1, 1) dummy when ``p[P_SITE]`` is 0). ``mov_xy`` ``(episodes, n_steps, movers, 2)``
    are the movers' positions, written each cycle into the circle slots from ``mov_base[e]``
    (``q[Q_NMOV]`` movers; :mod:`safetykit.sim.movers`). Everything is updated in place.
    """
    n_rays = rays.shape[0]
    buf = np.empty((n_rays, N_BUF))
    hints = np.zeros((n_rays, 2), np.int64)
    flags = q[Q_NOISE : Q_FUSED + 1].copy()
    m_on, raw_on, z_on, o_on = q[Q_NOISE] != 0, q[Q_RAW] != 0, q[Q_ZNOISE] != 0, q[Q_OVERRIDE] != 0
    cand_c = np.empty(max(circles.shape[1], 1), np.int64)
    cand_b = np.empty(max(boxes.shape[1], 1), np.int64)
    counts = np.zeros(2, np.int64)
    for e in range(fs.shape[0]):
        if ist[e, DONE]:
            continue
        # Views of this episode's arrays, made once (each view costs reference counts).
        circ, box, wps = circles[e], boxes[e], waypoints[e]
        em_all, er_all, z_all, o_all = err_m[e], err_raw[e], z[e], override[e]
        mv_all, n_mov, m_base = mov_xy[e], q[Q_NMOV], mov_base[e]
        body_clearance(fs[e, X], fs[e, Y], fs[e, TH], p, circ, n_circ[e], box, n_box[e], site,
                       cand_c, cand_b, counts)  # fmt: skip
        for k in range(n_steps):
            t = t0 + k
            # At most 30 arguments and no expressions in the call: beyond that CPython passes
            # them as one tuple (CALL_FUNCTION_EX), which numba builds and unpacks every step.
            k_m, k_raw, k_z, k_o = (k if m_on else 0), (k if raw_on else 0), (k if z_on else 0), (
                k if o_on else 0)  # fmt: skip
            em_row, er_row, z_row, o_row = em_all[k_m], er_all[k_raw], z_all[k_z], o_all[k_o]
            if n_mov > 0:  # this cycle's mover positions, seen and collidable as cylinders
                for j in range(n_mov):
                    circ[m_base + j, 0] = mv_all[k, j, 0]
                    circ[m_base + j, 1] = mv_all[k, j, 1]
                _mover_candidates(fs[e, X], fs[e, Y], p, circ, m_base, n_mov, cand_c, counts)
            coll0 = ist[e, COLL]
            _one_step(e, t, fs, ist, mem, circ, n_circ[e], box, n_box[e], wps, n_wp[e], em_row,
                      er_row, z_row, o_row, flags, unif[e, k], rays, sens, lut, ilut, p, q, buf,
                      cand_c, cand_b, counts, hints, site)  # fmt: skip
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
def _one_step(e, t, fs, ist, mem, circ, nc, box, nb, wps, nw, em_row, er_row, z_row, o_row,
              flags, u, rays, sens, lut, ilut, p, q, buf, cand_c, cand_b, counts,
              hints, site):  # fmt: skip
    """One duty cycle of one episode (the order of :func:`safetykit.sim.batch.step`)."""
    band = p[P_RYEL] - p[P_RRED]
    stride, slots = q[Q_MSTRIDE], q[Q_MSLOTS]
    x, y, th = fs[e, X], fs[e, Y], fs[e, TH]
    if q[Q_SHAPED] or q[Q_RAW] or q[Q_OVERRIDE] or q[Q_BLIND]:
        sense(x, y, th, t, p, rays, sens, lut, ilut, circ, nc, box, nb, em_row, er_row, z_row,
              o_row, flags, buf, cand_c, cand_b, counts, hints, site)  # fmt: skip
    else:
        sense_plain(x, y, th, p, rays, sens, circ, nc, box, nb, em_row, q[Q_NOISE] != 0,
                    q[Q_FUSED] != 0, buf, cand_c, cand_b, counts, site)  # fmt: skip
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
                mem[e, m, 0] = 1.0e9
                mem[e, m, 1] = 1.0e9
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
    _signature_and_move(e, t, zone, signal, frontal, ahead, behind, hold, yv_base, webots_w, u,
                        fs, ist, circ, nc, box, nb, wps, nw, p, q, cand_c, cand_b,
                        counts, site)  # fmt: skip


def compile_seconds() -> float:
    """Time to compile (or load from numba's cache) the kernel on a tiny problem [s]."""
    start = time.perf_counter()
    fs = np.zeros((1, N_FSTATE))
    ist = np.zeros((1, N_ISTATE), np.int64)
    ist[0, DONE] = 1
    one = np.zeros((1, 1, 1))
    run_block(0, 1, fs, ist, np.zeros((1, 1, 3)), np.zeros((1, 1, 3)), np.zeros(1, np.int64),
              np.zeros((1, 1, 4)), np.zeros(1, np.int64), np.zeros((1, 2, 2)),
              np.ones(1, np.int64), one, one, one.astype(np.float32), one, np.zeros((1, 1)),
              np.zeros((1, N_RAY_COLS)), np.zeros((1, 3)), np.zeros((2, 5)), np.zeros((2, 3)),
              np.zeros(N_PARAMS), np.zeros(N_QPARAMS, np.int64), np.full(1, -1, np.int64),
              np.zeros((1, 1, 2)), np.zeros((1, 1), np.bool_), np.zeros((1, 1)),
              np.zeros((1, 1, 1, 2)), np.zeros(1, np.int64))  # fmt: skip
    return time.perf_counter() - start
