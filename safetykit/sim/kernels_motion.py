"""The compiled command and motion of one duty cycle (numba).

Commanded speed and turn rate, the drive's limits, deceleration and the protective field
(:mod:`safetykit.sim.control`, scalar by scalar), and :func:`_signature_and_move`: the
signature and trap logic, the command, the motion and the events that end a cycle of
:func:`safetykit.sim.kernels_numba.run_block`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from safetykit.sim.kernels_sensing import TINY, settle

# isort: off
from safetykit.sim.kernels_layout import (
    X, Y, TH, CLR, MINCLR, TRAV, SIGX, SIGY, ESCH, BEST, TDIR, SPD, N_FSTATE, WP, STEPS, COLL, CONT,
    ESC, ZONE, SIGT, BESTT, BACK, WASRED, HASSIG, DONE, SUCC, NTRAP, P_TAU, P_RRED, P_RYEL,
    P_CRUISE, P_VMAX, P_AXLE, P_WMAX, P_HGAIN, P_YFRAC, P_BFRAC, P_SIGR, P_GOALTOL, P_PEPS, P_YHOME,
    P_TREACT, P_DECEL, P_FMARGIN, Q_HOLO, Q_NESC, Q_SIGSTEPS, Q_PSTEPS, Q_BSTEPS, Q_MAXSTEPS,
    Q_ESCCAP, Q_CAP, Q_COMMIT, Q_ESCAPE, Q_NREACT, Q_DECEL, GREEN, YELLOW, RED,
)  # fmt: skip
# isort: on


@njit(cache=True)
def _cap(gap, factor, t_turn, cap):
    """``min(cap, gap / (factor * T_turn))`` for a beam with a positive factor [m/s]."""
    closing = factor * t_turn
    if closing > 0.0:
        return min(cap, gap / closing)
    return cap


@njit(cache=True)
def _command(zone, err, cos_a, backing, signal, frontal, ahead, behind, turn_dir, hold, yv_base,
             webots_w, p, q):  # fmt: skip
    """Commanded (v, omega) and committed turn direction, as :func:`control.command`."""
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
def _signature_and_move(e, t, zone, signal, frontal, ahead, behind, hold, yv_base, webots_w, u,
                        fs, ist, circ, nc, box, nb, wps, nw, p, q, cand_c, cand_b,
                        counts, site):  # fmt: skip
    """Signature and trap logic, command, motion and events of one duty cycle."""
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
    v, omega, fs[e, TDIR] = _command(zone, err, cos_a, backing, signal, frontal, ahead, behind,
                                     fs[e, TDIR], hold, yv_base, webots_w, p, q)  # fmt: skip
    v, omega = _limit(v, omega, p, q[Q_HOLO] != 0)
    if q[Q_NREACT] > 0:  # the reaction delay: the command of t - n_r acts now
        c = N_FSTATE + 2 * (t % q[Q_NREACT])
        v, omega, fs[e, c], fs[e, c + 1] = fs[e, c], fs[e, c + 1], v, omega
    if q[Q_DECEL] != 0:
        v, omega = _decelerate(v, omega, fs[e, SPD], p, q[Q_HOLO] != 0)
    fs[e, SPD] = v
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
    tau = p[P_TAU]
    mid = th + 0.5 * omega * tau
    nx = x + v * tau * math.cos(mid)
    ny = y + v * tau * math.sin(mid)
    # Contact cancels the move (a disc keeps the turn; a polygon only a clear turn).
    nx, ny, fs[e, TH], clr, contact = settle(x, y, th, nx, ny, th + omega * tau, fs[e, CLR],
                                             p, circ, nc, box, nb, site, cand_c, cand_b,
                                             counts)  # fmt: skip
    if contact:
        ist[e, CONT] += 1
        fs[e, SPD] = 0.0  # a cancelled move: the robot stands
    fs[e, TRAV] += math.hypot(nx - x, ny - y)
    fs[e, X], fs[e, Y] = nx, ny
    red = clr < p[P_RRED]
    if red and ist[e, WASRED] == 0:
        ist[e, COLL] += 1
        ist[e, WASRED] = 2  # 2 = entered this step (the recorder resets it to 1)
    elif not red:
        ist[e, WASRED] = 0
    fs[e, CLR] = clr
    fs[e, MINCLR] = min(fs[e, MINCLR], clr)
    ist[e, STEPS] += 1
    if math.hypot(nx - gx, ny - gy) < p[P_GOALTOL]:
        ist[e, WP] += 1
        fs[e, BEST] = np.inf
        ist[e, NTRAP] = 0
    if ist[e, WP] >= nw:
        ist[e, DONE], ist[e, SUCC] = 1, 1
    elif ist[e, STEPS] >= q[Q_MAXSTEPS]:
        ist[e, DONE] = 1
