"""The controller's short obstacle memory (numpy reference; the kernel mirrors it).

Single-ray infrared sensors leave blind sectors between beams and a depth camera sees only
ahead, so Algorithm 1 driven by the present readings alone grazes box corners it cannot see.
The memory keeps measured hit points in the world frame for a few seconds and offers the most
pressing one to the controller as one more beam (:func:`memory_beam`). A remembered point is
forgotten when a present ray passes by it and reads beyond it, so the memory stands in only
for what the sensors cannot see now.
"""

from __future__ import annotations

import numpy as np

from safetykit.sim.params import SimParams
from safetykit.sim.sensing import TINY
from safetykit.sim.world import FAR


def remember(s: dict, params: SimParams, t: int, ox, oy, ux, uy, reading, rel) -> None:
    """Store this step's hits within ``r_Y + b_Y`` in the obstacle memory (in place).

    Window ``w = (t // stride) % slots`` owns four slots: ``4w + side`` (side 0: beams
    pointing left, 1: right) holds the nearest hit of that side during the window, and
    ``4w + 2 + side`` the latest hit of the outermost beam of that side that saw anything
    within reach. They are emptied when the window starts. The outermost hits keep the
    last-seen edge of an obstacle the robot is turning away from or passing.
    """
    stride = params.memory_stride
    window = (t // stride) % params.gains.memory_slots
    mem = s["mem"]
    if t % stride == 0:
        mem[:, 4 * window : 4 * window + 4, :2] = FAR
        mem[:, 4 * window : 4 * window + 4, 2] = np.inf
    rows = np.arange(rel.shape[0])
    reach = params.r_yellow + (params.r_yellow - params.r_red)

    def store(mask, slot, j, value):
        mem[mask, slot, 0] = (ox[rows, j] + reading[rows, j] * ux[rows, j])[mask]
        mem[mask, slot, 1] = (oy[rows, j] + reading[rows, j] * uy[rows, j])[mask]
        mem[mask, slot, 2] = value[mask]

    for side in (0, 1):
        on_side = params.ray_side == side
        masked = np.where(on_side, rel, np.inf)
        j = masked.argmin(axis=1)
        nearest = masked[rows, j]
        slot = 4 * window + side
        store((nearest < reach) & (nearest < mem[:, slot, 2]), slot, j, nearest)
        outer = np.where(on_side & (rel < reach), params.ray_outer, -1.0)
        j = outer.argmax(axis=1)
        store(outer[rows, j] >= 0.0, 4 * window + 2 + side, j, rel[rows, j])


def _contradicted(q, ox, oy, ux, uy, reading, eps: float) -> np.ndarray:
    """``(episodes,)``: a current ray passes within ``eps`` of point ``q`` ``(episodes, 2)``
    and reads more than ``eps`` beyond it (free-space carving)."""
    dx, dy = q[:, 0, None] - ox, q[:, 1, None] - oy
    along = dx * ux + dy * uy
    lateral = np.abs(dx * uy - dy * ux)
    return ((along > 0.0) & (lateral < eps) & (reading > along + eps)).any(axis=1)


def _memory_geometry(s: dict, params: SimParams):
    """Per remembered point: along, across [m] (robot frame), distance from the centre,
    distance from the outline and projected clearance [m], each ``(episodes, slots)``."""
    x, y, th = s["x"], s["y"], s["th"]
    mem = s["mem"]
    band = params.r_yellow - params.r_red
    dx, dy = mem[:, :, 0] - x[:, None], mem[:, :, 1] - y[:, None]
    ct, st = np.cos(th)[:, None], np.sin(th)[:, None]
    along, across = dx * ct + dy * st, dy * ct - dx * st
    dist = np.sqrt(dx * dx + dy * dy)
    rel_all = dist - params.radius
    passing = np.where(along > 0.0, np.abs(across) - params.radius, rel_all)
    act_all = np.maximum(np.minimum(rel_all, passing), rel_all - band)
    return along, across, dist, rel_all, act_all


def memory_beam(s: dict, params: SimParams, t: int, rays):
    """The most pressing remembered point as a beam: ``rel``, ``rel_act`` [m], ``turn``,
    ``front``, ``rear``, ``path`` [-], and ``hold``, each ``(episodes,)`` (factors as in
    :func:`safetykit.sim.control.avoidance`).

    Each point's *projected* clearance is ``|cross| - R`` for a point ahead (its clearance
    when passed on the present heading; ``cross`` its lateral offset), floored at
    ``rel - b_Y`` so a point acts from ``r_Y + b_Y`` on. The beam is the point with the
    smallest projected clearance (``rel_act``); its ``rel`` is the smallest distance of any
    remembered point from the outline (red zone, speed caps). Both candidates are first
    checked against the current rays ``rays = (ox, oy, ux, uy, reading)``: a point that a ray
    passes within ``carve_frac * b_Y`` of and reads beyond is forgotten (free-space carving,
    so the memory only stands in for what the sensors cannot see now, and a sensor error
    that overshoots erases a remembered obstacle as it would in any occupancy map). The
    nearest point, if within reach, is copied into the current slot, so an obstacle stays
    remembered while the robot is beside it. ``hold`` (see
    :func:`safetykit.sim.control.green_command`) is the side (+1 left, -1 right) of the
    nearest remembered point if it is within reach and not behind (bearing within 120 deg
    of the heading), else 0.
    """
    mem = s["mem"]
    band = params.r_yellow - params.r_red
    rows = np.arange(mem.shape[0])
    along, across, dist, rel_all, act_all = _memory_geometry(s, params)
    eps = params.gains.carve_frac * band
    carved = np.zeros(rows.shape[0], dtype=bool)
    ox, oy, ux, uy, reading = rays
    for index in (act_all.argmin(axis=1), dist.argmin(axis=1)):
        bad = _contradicted(mem[rows, index, :2], ox, oy, ux, uy, reading, eps)
        mem[rows[bad], index[bad], :2] = FAR
        mem[rows[bad], index[bad], 2] = np.inf
        carved |= bad
    if carved.any():
        along, across, dist, rel_all, act_all = _memory_geometry(s, params)
    k, near = act_all.argmin(axis=1), dist.argmin(axis=1)
    rel, rel_act = rel_all[rows, near], act_all[rows, k]
    cos_phi, side = along[rows, k] / np.maximum(dist[rows, k], TINY), across[rows, k]
    front = np.maximum(cos_phi, 0.0)
    turn = np.where(side > 0.0, -front, np.where(side < 0.0, front, 0.0))
    slot = 4 * ((t // params.memory_stride) % params.gains.memory_slots) + (
        across[rows, near] < 0.0
    )
    refresh = (rel < params.r_yellow + band) & (rel < mem[rows, slot, 2])
    qx, qy = mem[rows, near, 0], mem[rows, near, 1]
    mem[rows[refresh], slot[refresh], 0] = qx[refresh]
    mem[rows[refresh], slot[refresh], 1] = qy[refresh]
    mem[rows[refresh], slot[refresh], 2] = rel[refresh]
    abeam = (rel < params.r_yellow + band) & (along[rows, near] > -0.5 * dist[rows, near])
    hold = np.where(abeam, np.sign(across[rows, near]), 0.0)
    path = (along[rows, k] > 0.0) & (np.abs(side) < params.corridor)
    return rel, rel_act, turn, front, np.maximum(-cos_phi, 0.0), path * 1.0, hold


def empty_memory(episodes: int, slots: int) -> np.ndarray:
    """``(episodes, 4 slots, 3)`` memory: hit x, hit y [m] (far away when empty), stored rel [m]."""
    mem = np.full((episodes, 4 * max(slots, 1), 3), FAR)
    mem[:, :, 2] = np.inf
    return mem
