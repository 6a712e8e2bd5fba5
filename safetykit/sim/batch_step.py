"""The batched numpy step: the chunk's working state and one duty cycle of every episode.

:func:`initial_state` builds the working state of a chunk at t = 0, :func:`perceive` and
:func:`step` advance it by one duty cycle (the reference implementation of the compiled
kernels, docs/simulator.md), and the ``*_steps`` helpers turn the controller's travel
fractions into duty cycles (both engines read them). The run loop around it is
:func:`safetykit.sim.batch.run_numpy`.
"""

from __future__ import annotations

import math

import numpy as np

from safetykit.sim import control, instruments, memory, sensing
from safetykit.sim.faultmodes import no_return_mask
from safetykit.sim.params import SimParams
from safetykit.sim.sensing import TINY
from safetykit.sim.world import WorldBatch


def escape_steps(params: SimParams) -> int:
    """Duty cycles a random re-alignment is held (``escape_length_frac`` of travel)."""
    length = params.gains.escape_length_frac * (params.radius + params.r_yellow)
    return int(math.ceil(length / (params.cruise_speed * params.tau)))


def progress_steps(params: SimParams) -> int:
    """Duty cycles without progress toward the waypoint before the robot counts as trapped."""
    length = params.gains.progress_time_frac * (params.radius + params.r_yellow)
    return int(math.ceil(length / (params.cruise_speed * params.tau)))


def backtrack_steps(params: SimParams) -> int:
    """Duty cycles of backtracking out of a barricade."""
    length = params.gains.backtrack_length_frac * (params.radius + params.r_yellow)
    speed = params.gains.backup_speed_frac * params.cruise_speed
    return int(math.ceil(length / (speed * params.tau)))


def signature_steps(params: SimParams) -> int:
    """Duty cycles after which a recurrence near the signature counts as a trap."""
    length = params.gains.signature_time_frac * (params.radius + params.r_yellow)
    return int(math.ceil(length / (params.cruise_speed * params.tau)))


def initial_state(params: SimParams, batch: WorldBatch) -> dict[str, np.ndarray]:
    """Chunk state at t = 0: at the start, facing the first waypoint, clearance measured."""
    e = batch.waypoints.shape[0]
    start, first = batch.waypoints[:, 0], batch.waypoints[:, 1]
    x, y = start[:, 0].copy(), start[:, 1].copy()
    th = np.arctan2(first[:, 1] - y, first[:, 0] - x)
    clr = sensing.body_clearance(x, y, th, params, batch.circles, batch.boxes)
    zeros_i = np.zeros(e, dtype=np.int64)
    return {
        "id": np.arange(e), "x": x, "y": y,
        "th": th,
        "wp": np.ones(e, dtype=np.int64), "steps": zeros_i.copy(), "coll": zeros_i.copy(),
        "cont": zeros_i.copy(), "esc": zeros_i.copy(), "zone": zeros_i.copy(),
        "sig_t": zeros_i.copy(), "best_t": zeros_i.copy(), "back": zeros_i.copy(),
        "dir": np.zeros(e), "ntrap": zeros_i.copy(),
        "best": np.full(e, np.inf),
        "clr": clr, "min_clr": clr.copy(), "was_red": clr < params.r_red,
        "travelled": np.zeros(e), "sig_x": np.zeros(e), "sig_y": np.zeros(e),
        "has_sig": np.zeros(e, dtype=bool), "esc_head": np.zeros(e),
        "circles": batch.circles, "boxes": batch.boxes, "waypoints": batch.waypoints,
        "n_wp": batch.n_waypoints,
        "mem": memory.empty_memory(e, params.gains.memory_slots),
        "spd": np.zeros(e), "coll_mv": zeros_i.copy(),
        "dline": np.zeros((e, params.reaction_cycles, 2)) if params.reaction_cycles else None,
    }  # fmt: skip


def perceive(s: dict, params: SimParams, t: int, inputs):
    """Ray origins and directions, the controller's distances and the delivered values.

    ``inputs`` is ``(err_m, err_raw, z, override)``, this cycle's rows of a
    :class:`SensingBlock` (or ``None`` for a noiseless, faultless cycle). Returns
    ``(ox, oy, ux, uy, reading, value)``, each ``(episodes, rays)``: ``reading`` is the
    distance the controller uses (the fused one under ``perception: fused``), ``value``
    what the sensors deliver (raw values for lookup-table sensors).
    """
    x, y, th = s["x"], s["y"], s["th"]
    ox, oy, ux, uy = sensing.ray_origins(x, y, th, params)
    true = sensing.ranges_from(ox, oy, ux, uy, params, s["circles"], s["boxes"])
    err_m, err_raw, z, override = inputs if inputs is not None else (None,) * 4
    no_return = no_return_mask(params, t, x.shape[0]) if params.faults else None
    value, reading = instruments.deliver(true, err_m, err_raw, z, no_return, override, params)
    if params.perception == "fused":
        near = instruments.decision_distance(true, params)
        _, at_yellow = instruments.deliver(near, err_m, err_raw, z, no_return, override, params)
        reading = instruments.fused_estimate(true, at_yellow, params)
    return ox, oy, ux, uy, reading, value


def step(s: dict, params: SimParams, t: int, inputs, uniforms, n_escape: int) -> None:
    """Advance every episode of the working state ``s`` from step ``t`` to ``t + 1`` (in place).

    ``inputs`` as in :func:`perceive`; ``uniforms`` is ``(episodes,)``. The add-ons of
    ``controller.addons`` switch parts on: ``memory`` (the remembered beam and the green
    ``hold``), ``progress_escape`` (the no-progress trap and a signature that follows the
    latest red entry); ``speed_cap`` and ``turn_commit`` act in :func:`control.command`.
    """
    x, y, th = s["x"], s["y"], s["th"]
    ox, oy, ux, uy, reading, value = perceive(s, params, t, inputs)
    wheels = control.webots_wheels(value, params) if params.instruments.webots else None
    rel = reading - params.ray_exit
    beams = [rel, rel] + [
        np.broadcast_to(a, rel.shape) for a in (params.ray_turn, params.ray_front, params.ray_rear)
    ]
    ahead = params.ray_x + reading * np.cos(params.ray_angle)
    lateral = params.ray_y + reading * np.sin(params.ray_angle)
    beams.append(((ahead > 0.0) & (np.abs(lateral) < params.corridor)) * 1.0)
    hold = np.zeros(x.shape[0])
    if params.memory_stride:
        memory.remember(s, params, t, ox, oy, ux, uy, reading, rel)
        *extra, hold = memory.memory_beam(s, params, t, (ox, oy, ux, uy, reading))
        beams = [np.concatenate([b, e[:, None]], axis=1) for b, e in zip(beams, extra, strict=True)]
    field = control.protective_field(s["spd"], params)
    zone = control.zone_of(beams[0], beams[1], params, field)
    # Algorithm 1, line 5: on entering red, the first signature is stored; a red entry near
    # it (and older than the signature time) is a trap: random heading, and the signature is
    # updated. With progress_escape, a red entry far from it replaces it too.
    entry = (zone == control.RED) & (s["zone"] != control.RED)
    sig_r = params.gains.signature_radius_frac * (params.radius + params.r_yellow)
    near = s["has_sig"] & (np.hypot(x - s["sig_x"], y - s["sig_y"]) < sig_r)
    trigger = entry & near & (t - s["sig_t"] >= signature_steps(params))
    escape = params.has("progress_escape")
    store = entry & ((~near if escape else ~s["has_sig"]) | trigger)
    s["esc_head"] = np.where(trigger, math.pi * (2.0 * uniforms - 1.0), s["esc_head"])
    s["esc"] = np.where(trigger, n_escape, s["esc"])
    s["sig_x"] = np.where(store, x, s["sig_x"])
    s["sig_y"] = np.where(store, y, s["sig_y"])
    s["sig_t"] = np.where(store, t, s["sig_t"])
    s["has_sig"] = s["has_sig"] | store
    s["zone"] = zone
    rows = np.arange(x.shape[0])
    gx, gy = s["waypoints"][rows, s["wp"], 0], s["waypoints"][rows, s["wp"], 1]
    escaping = s["esc"] > 0
    tx = np.where(escaping, np.cos(s["esc_head"]), gx - x)
    ty = np.where(escaping, np.sin(s["esc_head"]), gy - y)
    norm = np.maximum(np.sqrt(tx * tx + ty * ty), TINY)
    ct, st = np.cos(th), np.sin(th)
    cos_a, sin_a = (ct * tx + st * ty) / norm, (ct * ty - st * tx) / norm
    err = control.heading_error(sin_a, cos_a)
    backing = s["back"] > 0
    rel, rel_act, turn, front, rear, path = beams
    v, omega, s["dir"] = control.command(
        rel, rel_act, turn, front, rear, path, zone, err, cos_a, backing, s["dir"], hold, params,
        wheels, field,
    )  # fmt: skip
    # Braking (docs/simulator.md): the command acts n_r cycles late, the speed changes by at
    # most a tau per cycle.
    v, omega = control.delay(s["dline"], v, omega, t)
    v, omega = control.decelerate(v, omega, s["spd"], params)
    s["back"] = np.maximum(s["back"] - 1, 0)
    s["esc"] = np.where(backing, s["esc"], np.maximum(s["esc"] - 1, 0))
    # progress_escape: no progress toward the waypoint for a while: trapped (the barricade
    # of Sec. IV-B): backtrack, then a random heading (Algorithm 1, line 5), held longer on
    # each further trap without progress (``escape_cap``).
    dist = np.hypot(gx - x, gy - y)
    gain = dist < s["best"] - params.gains.progress_frac * (params.radius + params.r_yellow)
    s["best"] = np.where(gain, dist, s["best"])
    s["best_t"] = np.where(gain, t, s["best_t"])
    s["ntrap"] = np.where(gain, 0, s["ntrap"])
    stuck = (t - s["best_t"] >= progress_steps(params)) & escape
    s["back"] = np.where(stuck, backtrack_steps(params), s["back"])
    longer = n_escape * (1 + np.minimum(s["ntrap"], params.gains.escape_cap))
    s["esc"] = np.where(stuck, longer, s["esc"])
    s["ntrap"] = np.where(stuck, s["ntrap"] + 1, s["ntrap"])
    s["esc_head"] = np.where(stuck, math.pi * (2.0 * uniforms - 1.0), s["esc_head"])
    s["best"] = np.where(stuck, dist, s["best"])
    s["best_t"] = np.where(stuck, t, s["best_t"])
    nx, ny, nth = control.integrate(x, y, th, v, omega, params.tau)
    clr = sensing.body_clearance(nx, ny, nth, params, s["circles"], s["boxes"])
    contact = clr < 0.0  # the move is cancelled (the turn is kept: a disc turns freely)
    kept = s["clr"]
    if params.footprint is not None:  # a polygon keeps the turn only if the turn is clear
        turned = sensing.body_clearance(x, y, nth, params, s["circles"], s["boxes"])
        turn_ok = contact & (turned >= 0.0)
        nth = np.where(contact & ~turn_ok, th, nth)
        kept = np.where(turn_ok, turned, kept)
    s["th"] = nth
    nx, ny, clr = (
        np.where(contact, x, nx),
        np.where(contact, y, ny),
        np.where(contact, kept, clr),
    )
    s["cont"] += contact
    s["spd"] = np.where(contact, 0.0, v)  # a cancelled move: the robot stands
    s["travelled"] += np.hypot(nx - x, ny - y)
    s["x"], s["y"] = nx, ny
    red = clr < params.r_red
    s["coll"] += red & ~s["was_red"]
    s["was_red"], s["clr"] = red, clr
    s["min_clr"] = np.minimum(s["min_clr"], clr)
    s["steps"] += 1
    reached = np.hypot(nx - gx, ny - gy) < params.goal_tolerance
    s["wp"] += reached
    s["best"] = np.where(reached, np.inf, s["best"])
    s["ntrap"] = np.where(reached, 0, s["ntrap"])
