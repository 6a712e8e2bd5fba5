"""Run a chunk through the compiled kernel: pack parameters and state, loop over blocks.

Everything random is drawn exactly as in :func:`safetykit.sim.batch.run_numpy` (same
streams, same blocks), so the two engines see the same worlds, errors and uniforms.
"""

from __future__ import annotations

import numpy as np

from safetykit.sim import batch, sensing
from safetykit.sim import kernels_numba as kn
from safetykit.sim.params import SimParams


def pack_params(params: SimParams, mission: int, noisy: bool) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's float and integer parameter vectors (column constants of the kernel)."""
    g = params.gains
    reach = float(np.max(np.hypot(params.ray_x, params.ray_y) + params.ray_range))
    p = np.zeros(22)
    p[kn.P_RADIUS], p[kn.P_TAU] = params.radius, params.tau
    p[kn.P_RRED], p[kn.P_RYEL] = params.r_red, params.r_yellow
    p[kn.P_CRUISE], p[kn.P_VMAX], p[kn.P_AXLE] = (
        params.cruise_speed,
        params.max_speed,
        params.axle_track,
    )
    p[kn.P_WMAX], p[kn.P_HGAIN], p[kn.P_YFRAC] = (
        params.max_turn_rate,
        g.heading_gain,
        g.yellow_speed_frac,
    )
    p[kn.P_BRAKE], p[kn.P_BFRAC] = g.brake_margin, g.backup_speed_frac
    p[kn.P_SIGR] = g.signature_radius_frac * (params.radius + params.r_yellow)
    p[kn.P_GOALTOL], p[kn.P_TTURN] = params.goal_tolerance, params.turn_time
    p[kn.P_W], p[kn.P_H] = params.arena_w, params.arena_h
    p[kn.P_REACH] = reach * (1.0 + 1e-9) + 1e-9
    p[kn.P_PEPS] = g.progress_frac * (params.radius + params.r_yellow)
    p[kn.P_CARVE] = g.carve_frac
    p[kn.P_YHOME] = g.yellow_homing
    p[kn.P_CORR] = params.corridor
    q = np.zeros(10, dtype=np.int64)
    q[kn.Q_HOLO], q[kn.Q_MSTRIDE] = int(params.holonomic), params.memory_stride
    q[kn.Q_MSLOTS], q[kn.Q_NESC] = max(g.memory_slots, 1), batch.escape_steps(params)
    q[kn.Q_SIGSTEPS], q[kn.Q_PSTEPS] = batch.signature_steps(params), batch.progress_steps(params)
    q[kn.Q_BSTEPS], q[kn.Q_MAXSTEPS] = batch.backtrack_steps(params), params.max_steps(mission)
    q[kn.Q_NOISE] = int(noisy)
    q[kn.Q_ESCCAP] = g.escape_cap
    return p, q


def pack_rays(params: SimParams) -> np.ndarray:
    """``(rays, 13)``: mount x, y, angle, range, sensor, exit, turn, front, rear, side, outer,
    cos(angle), sin(angle)."""
    cols = (params.ray_x, params.ray_y, params.ray_angle, params.ray_range, params.ray_sensor,
            params.ray_exit, params.ray_turn, params.ray_front, params.ray_rear,
            params.ray_side, params.ray_outer, np.cos(params.ray_angle),
            np.sin(params.ray_angle))  # fmt: skip
    return np.ascontiguousarray(np.stack([np.asarray(c, float) for c in cols], axis=1))


def _initial(params: SimParams, world_batch) -> tuple[np.ndarray, np.ndarray]:
    s = batch.initial_state(params, world_batch)
    e = s["x"].shape[0]
    fs = np.zeros((e, kn.N_FSTATE))
    ist = np.zeros((e, kn.N_ISTATE), dtype=np.int64)
    fs[:, kn.X], fs[:, kn.Y], fs[:, kn.TH] = s["x"], s["y"], s["th"]
    fs[:, kn.CLR], fs[:, kn.MINCLR], fs[:, kn.BEST] = s["clr"], s["min_clr"], np.inf
    ist[:, kn.WP], ist[:, kn.WASRED] = 1, s["was_red"]
    return fs, ist


def run_numba(task: batch.ChunkTask) -> batch.ChunkOutput:
    """Simulate one chunk with the compiled kernel (same results as the numpy reference)."""
    params = task.params
    worlds, wb, noise_rngs, control_rngs, sigma = batch.prepare(task)
    noisy = batch.noise_needed(params, sigma)
    p, q = pack_params(params, task.mission, noisy)
    rays = pack_rays(params)
    fs, ist = _initial(params, wb)
    e, k_steps = fs.shape[0], batch.BLOCK_STEPS
    mem = np.full((e, 4 * max(params.gains.memory_slots, 1), 3), 1.0e9)
    mem[:, :, 2] = np.inf
    rec_ids = [j for j in range(e) if int(task.episodes[j]) in task.record]
    rec_slot = np.full(e, -1, dtype=np.int64)
    rec_slot[rec_ids] = np.arange(len(rec_ids))
    paths = {j: [fs[j : j + 1, [kn.X, kn.Y]].copy()] for j in rec_ids}
    hits = {j: [np.zeros(1, bool)] for j in rec_ids}
    noise = np.zeros((e, k_steps, params.n_sensors))
    t0 = 0
    while not ist[:, kn.DONE].all():
        live = np.flatnonzero(ist[:, kn.DONE] == 0)
        if noisy:
            live_rngs = [noise_rngs[i] for i in live]
            noise[live] = sensing.error_block(live_rngs, sigma[live], params, k_steps)
        unif = np.zeros((e, k_steps))
        unif[live] = np.stack([control_rngs[i].random(k_steps) for i in live])
        before = ist[:, kn.STEPS].copy()
        rec_xy = np.zeros((len(rec_ids), k_steps, 2))
        rec_hit = np.zeros((len(rec_ids), k_steps), dtype=np.bool_)
        kn.run_block(t0, k_steps, fs, ist, mem, wb.circles, wb.n_circles, wb.boxes, wb.n_boxes,
                     wb.waypoints, wb.n_waypoints, noise, unif, rays, p, q, rec_slot, rec_xy,
                     rec_hit)  # fmt: skip
        for j in rec_ids:
            n = int(ist[j, kn.STEPS] - before[j])
            paths[j].append(rec_xy[rec_slot[j], :n])
            hits[j].append(rec_hit[rec_slot[j], :n])
        t0 += k_steps
    trajectories = {}
    for j in rec_ids:
        xy = np.concatenate(paths[j])
        trajectories[int(task.episodes[j])] = (xy, xy[np.concatenate(hits[j])], worlds[j])
    return batch.ChunkOutput(
        episodes=np.asarray(task.episodes), steps=ist[:, kn.STEPS].copy(),
        collisions=ist[:, kn.COLL].copy(), contacts=ist[:, kn.CONT].copy(),
        success=ist[:, kn.SUCC].astype(bool), travelled=fs[:, kn.TRAV].copy(),
        min_clearance=fs[:, kn.MINCLR].copy(), trajectories=trajectories,
    )  # fmt: skip
