"""The engine: run a chunk through the compiled kernel, packing parameters and state and
looping over blocks of duty cycles.

Everything random comes from :func:`safetykit.sim.batch.prepare` (the episodes' streams,
drawn block by block), so the results depend only on ``(seed, mission, episode)``; the slow
reference of the tests (:mod:`safetykit.sim.reference`) reads the same streams.
"""

from __future__ import annotations

import math

import numpy as np

from safetykit.sim import batch, movers, planner, routes, sensing
from safetykit.sim import kernels as kn
from safetykit.sim.params import BLOCK_STEPS, SimParams, noise_needed
from safetykit.sim.world import FAR


def _cycles(params: SimParams, length_frac: float, speed_frac: float = 1.0) -> int:
    """Duty cycles to travel ``length_frac (R + r_Y)`` at ``speed_frac`` of the cruise speed."""
    length = length_frac * (params.radius + params.r_yellow)
    return int(math.ceil(length / (speed_frac * params.cruise_speed * params.tau)))


def escape_steps(params: SimParams) -> int:
    """Duty cycles a random re-alignment is held (``escape_length_frac`` of travel)."""
    return _cycles(params, params.gains.escape_length_frac)


def progress_steps(params: SimParams) -> int:
    """Duty cycles without progress toward the waypoint before the robot counts as trapped."""
    return _cycles(params, params.gains.progress_time_frac)


def backtrack_steps(params: SimParams) -> int:
    """Duty cycles of backtracking out of a barricade."""
    g = params.gains
    return _cycles(params, g.backtrack_length_frac, g.backup_speed_frac)


def signature_steps(params: SimParams) -> int:
    """Duty cycles after which a recurrence near the signature counts as a trap."""
    return _cycles(params, params.gains.signature_time_frac)


def pack_params(params: SimParams, mission: int, noisy: bool) -> tuple[np.ndarray, np.ndarray]:
    """The kernel's float and integer parameter vectors (column constants of the kernel).

    ``noisy``: the chunk draws nominal errors (:func:`safetykit.sim.noise_needed`).
    """
    g = params.gains
    ins = params.instruments
    reach = float(np.max(np.hypot(params.ray_x, params.ray_y) + params.ray_range))
    p = np.zeros(kn.N_PARAMS)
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
    p[kn.P_SUNIT], p[kn.P_VRANGE] = params.speed_unit, params.value_range
    p[kn.P_WHEELR] = params.wheel_radius
    p[kn.P_TREACT], p[kn.P_DECEL] = params.reaction_time, params.max_deceleration
    p[kn.P_FMARGIN] = params.field_margin
    p = pack_site(params, p)
    q = np.zeros(kn.N_QPARAMS, dtype=np.int64)
    q[kn.Q_HOLO], q[kn.Q_MSTRIDE] = int(params.holonomic), params.memory_stride
    q[kn.Q_MSLOTS], q[kn.Q_NESC] = max(g.memory_slots, 1), escape_steps(params)
    q[kn.Q_SIGSTEPS], q[kn.Q_PSTEPS] = signature_steps(params), progress_steps(params)
    q[kn.Q_BSTEPS], q[kn.Q_MAXSTEPS] = backtrack_steps(params), params.max_steps(mission)
    faulty = bool(params.faults)
    q[kn.Q_NOISE] = int(noisy or faulty)
    q[kn.Q_SHAPED], q[kn.Q_ZNOISE] = int(ins.shaped), int(ins.response_noise)
    q[kn.Q_RAW] = int((noisy and bool(np.any(ins.error_raw))) or _raw_faults(params))
    q[kn.Q_OVERRIDE] = int(any(f.mode in ("stuck", "dropout") for f in params.faults))
    q[kn.Q_BLIND] = int(any(f.mode == "blind" for f in params.faults))
    q[kn.Q_FUSED] = int(params.perception == "fused")
    q[kn.Q_ESCCAP] = g.escape_cap
    q[kn.Q_WEBOTS] = int(ins.webots)
    q[kn.Q_CAP], q[kn.Q_COMMIT] = int(params.has("speed_cap")), int(params.has("turn_commit"))
    q[kn.Q_ESCAPE] = int(params.has("progress_escape"))
    q[kn.Q_NREACT], q[kn.Q_DECEL] = params.reaction_cycles, int(params.max_deceleration > 0.0)
    q[kn.Q_FIELD], q[kn.Q_NMOV] = int(params.speed_field), 0
    p[kn.P_LOOK], p[kn.P_WSPEED] = params.lookahead, params.warning_speed
    p[kn.P_ROTATE] = params.rotate_rad
    q[kn.Q_PATH] = int(params.path_follow)
    q[kn.Q_PSTOP] = int(params.has("protective_stop"))
    q[kn.Q_WSLOW] = int(params.has("warning_slow"))
    q[kn.Q_SWITCH] = int(params.has("field_switching"))
    q[kn.Q_REPLAN] = int(params.has("replan"))
    q[kn.Q_WAIT] = max(1, int(math.ceil(params.blocked_wait / params.tau)))
    q[kn.Q_ZONEF] = int(not any(params.field_sets))
    return p, q


def pack_fields(params: SimParams) -> tuple[np.ndarray, ...]:
    """The safety fields for :func:`safetykit.sim.kernels.field_hits`: per sensor its cases'
    polygons ``(sensors, cases, 2, vertices, 2)`` (protective, warning; sensor frame), vertex
    counts (0: no such field), the speed below which each case holds (``inf`` for the last)
    and the number of cases (0: no field set, the zones decide); per ray its direction in its
    sensor's frame."""
    sets = params.field_sets or ((),) * params.n_sensors
    n_cases = max([len(c) for c in sets] + [1])
    n_vert = max(
        [len(poly) for c in sets for _, pr, w in c for poly in (pr, w) if poly is not None] + [3]
    )
    fpoly = np.zeros((params.n_sensors, n_cases, 2, n_vert, 2))
    fnv = np.zeros((params.n_sensors, n_cases, 2), np.int64)
    fspeed = np.full((params.n_sensors, n_cases), np.inf)
    fcases = np.array([len(c) for c in sets], np.int64)
    for i, cases in enumerate(sets):
        for c, (below, protective, warning) in enumerate(cases):
            fspeed[i, c] = below
            for k, poly in enumerate((protective, warning)):
                if poly is not None:
                    fpoly[i, c, k, : len(poly)] = poly
                    fnv[i, c, k] = len(poly)
    heading = params.sensor_heading
    if heading is None:
        heading = np.zeros(params.n_sensors)
    relative = params.ray_angle - heading[params.ray_sensor]
    rdir = np.stack([np.cos(relative), np.sin(relative)], axis=1)
    return fpoly, fnv, fspeed, fcases, np.ascontiguousarray(rdir)


def pack_site(params: SimParams, p: np.ndarray) -> np.ndarray:
    """``p`` with the site's and the footprint's columns set and the footprint's vertices
    appended (robot frame, x0, y0, x1, y1, ...; docs/simulator.md, "Sites and footprints")."""
    site, vertices = params.site, params.footprint
    if site is not None:
        p[kn.P_SITE], p[kn.P_SRES] = 1.0, site.resolution
    p[kn.P_SCAP] = params.r_yellow
    p[kn.P_FOOTAT] = p.shape[0]
    if vertices is None:
        return p
    p[kn.P_NFOOT] = vertices.shape[0]
    return np.concatenate([p, np.ascontiguousarray(vertices, dtype=float).ravel()])


def site_array(params: SimParams) -> np.ndarray:
    """The site grid the kernel marches on, or a (1, 1) free dummy without a site."""
    return params.site.grid if params.site is not None else np.zeros((1, 1))


def _raw_faults(params: SimParams) -> bool:
    return any(getattr(f.fault, "units", "m") == "raw" for f in params.faults)


def pack_rays(params: SimParams) -> np.ndarray:
    """``(rays, N_RAY_COLS)`` in the order of the ``R_*`` constants of
    :mod:`safetykit.sim.kernels`: mount x, y, angle, range, sensor, exit, turn, front,
    rear, side, outer, cos(angle), sin(angle), then the measurement model (lookup flag, noise
    a, b, c, quantisation, min range, table start and rows, no-return value and sign, output
    range, Webots wheel weights), the blind-sector flag and window, and the fans of
    :func:`fans`."""
    geometry = [params.ray_x, params.ray_y, params.ray_angle, params.ray_range, params.ray_sensor]
    roles = [params.ray_exit, params.ray_turn, params.ray_front, params.ray_rear, params.ray_side]
    ins = params.instruments
    noise = [ins.lookup, ins.noise_a, ins.noise_b, ins.noise_c, ins.quant, ins.min_range]
    output = [ins.lut_start, ins.lut_n, ins.far_value, ins.far_sign, ins.out_lo, ins.out_hi]
    cols = [*geometry, *roles, params.ray_outer, np.cos(params.ray_angle), np.sin(params.ray_angle)]
    cols += [*noise, *output, ins.webots_l, ins.webots_r, *params.blind, *fans(params)]
    rays = np.stack([np.asarray(c, float) for c in cols], axis=1)
    assert rays.shape[1] == kn.N_RAY_COLS
    return np.ascontiguousarray(rays)


#: Largest deviation of a fan's ray angle from ``angle0 + i step`` [rad] (the kernel widens
#: its angular windows by ``kernels.ANGLE_MARGIN``, a thousand times more).
FAN_TOLERANCE = 1e-9


def fans(params: SimParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rays grouped into fans for the angular culling of :func:`kernels.ranges`.

    A fan is a run of consecutive rays from one mount point at angles ``angle0 + i step``
    (``0 < step``, within :data:`FAN_TOLERANCE`): a lidar's beams, a sonar cone's rays. Per
    ray: the number of rays in the fan that starts at it (0 inside a fan), the fan's step
    [rad] and its longest range [m]. Any grouping gives the same ranges; a fan only makes
    fewer tests.
    """
    n = params.n_rays
    count, step, reach = np.zeros(n), np.zeros(n), np.zeros(n)
    j0 = 0
    while j0 < n:
        j1 = j0 + 1  # the fan is rays j0 .. j1 - 1
        delta = 0.0
        while j1 < n and _extends(params, j0, j1, delta if j1 > j0 + 1 else None):
            if j1 == j0 + 1:
                delta = _wrapped(params.ray_angle[j1] - params.ray_angle[j0])
            j1 += 1
        count[j0], step[j0] = j1 - j0, delta if delta > 0.0 else 1.0
        reach[j0] = float(np.max(params.ray_range[j0:j1]))
        j0 = j1
    return count, step, reach


def _wrapped(angle: float) -> float:
    """``angle`` in ``(-pi, pi]``."""
    return float(np.pi - (np.pi - angle) % (2.0 * np.pi))


def _extends(params: SimParams, j0: int, j: int, step: float | None) -> bool:
    """Whether ray ``j`` continues the fan that starts at ray ``j0`` (``step`` None: its
    second ray, which sets the step)."""
    if params.ray_x[j] != params.ray_x[j0] or params.ray_y[j] != params.ray_y[j0]:
        return False
    turn = _wrapped(params.ray_angle[j] - params.ray_angle[j0])
    if step is None:
        return turn > 1e-6
    total = (j - j0) * step
    if total >= 2.0 * np.pi - 1e-6:
        return False
    return abs(_wrapped(turn - total)) <= FAN_TOLERANCE


def pack_sensors(params: SimParams) -> np.ndarray:
    """``(sensors, 3)``: normalised fusion weight, first ray, ray count."""
    return np.ascontiguousarray(
        np.stack(
            [params.fused_weights, params.sensor_ray_start, params.sensor_ray_count], axis=1
        ).astype(float)
    )


def pack_tables(params: SimParams) -> tuple[np.ndarray, np.ndarray]:
    """The lookup rows and their inverse, at least two rows each (the kernel's types)."""
    ins = params.instruments
    lut = ins.lut if ins.lut.shape[0] else np.zeros((2, 5))
    ilut = ins.ilut if ins.ilut.shape[0] else np.zeros((2, 3))
    return np.ascontiguousarray(lut), np.ascontiguousarray(ilut)


def body_clearance(x, y, theta, params, circles, boxes) -> np.ndarray:
    """Ground-truth clearance of the body at ``(x, y, theta)`` ``(episodes,)`` [m]: the
    disc's :func:`safetykit.sim.sensing.clearance` on a plain arena; with a site or a polygon
    footprint, the kernel's :func:`~safetykit.sim.kernels.body_clearance` per episode
    (exact distances from the outline, docs/simulator.md "Sites and footprints")."""
    if params.site is None and params.footprint is None:
        return sensing.clearance(
            x, y, params.radius, circles, boxes, params.arena_w, params.arena_h
        )
    p, _ = pack_params(params, 0, noisy=False)
    grid = site_array(params)
    cand_c = np.empty(max(circles.shape[1], 1), np.int64)
    cand_b = np.empty(max(boxes.shape[1], 1), np.int64)
    counts = np.zeros(2, np.int64)
    out = np.empty(np.shape(x))
    for e in range(out.shape[0]):
        pose = float(x[e]), float(y[e]), float(theta[e])
        obstacles = circles[e], circles.shape[1], boxes[e], boxes.shape[1], grid
        out[e] = kn.body_clearance(*pose, p, *obstacles, cand_c, cand_b, counts)
    return out


def start_poses(params: SimParams, world_batch) -> tuple[np.ndarray, ...]:
    """``x, y, theta, clearance`` ``(episodes,)`` at t = 0: at the start, facing the first
    waypoint, clearance measured."""
    start, first = world_batch.waypoints[:, 0], world_batch.waypoints[:, 1]
    x, y = start[:, 0].copy(), start[:, 1].copy()
    th = np.arctan2(first[:, 1] - y, first[:, 0] - x)
    return x, y, th, body_clearance(x, y, th, params, world_batch.circles, world_batch.boxes)


def _initial(params: SimParams, world_batch) -> tuple[np.ndarray, np.ndarray]:
    x, y, th, clr = start_poses(params, world_batch)
    e = x.shape[0]
    fs = np.zeros((e, kn.N_FSTATE + 2 * params.reaction_cycles))  # + the delay line
    ist = np.zeros((e, kn.N_ISTATE), dtype=np.int64)
    fs[:, kn.X], fs[:, kn.Y], fs[:, kn.TH] = x, y, th
    fs[:, kn.CLR], fs[:, kn.MINCLR], fs[:, kn.BEST] = clr, clr, np.inf
    ist[:, kn.WP], ist[:, kn.WASRED] = 1, clr < params.r_red
    fs[:, kn.PMX], fs[:, kn.PMY] = x, y
    return fs, ist


def empty_memory(episodes: int, slots: int) -> np.ndarray:
    """``(episodes, 4 slots, 3)`` memory: hit x, hit y [m] (far away when empty), stored rel [m]."""
    mem = np.full((episodes, 4 * max(slots, 1), 3), FAR)
    mem[:, :, 2] = np.inf
    return mem


def run_chunk(task: batch.ChunkTask) -> batch.ChunkOutput:
    """Simulate one chunk with the compiled kernel."""
    params = task.params
    worlds, wb, streams, control_rngs, sigma = batch.prepare(task)
    crowd, wb, mbase = movers.for_chunk(task, worlds, wb)
    noisy = noise_needed(params, sigma)
    p, q = pack_params(params, task.mission, noisy)
    q[kn.Q_NMOV] = 0 if crowd is None else crowd.n
    mov_base = np.zeros(len(worlds), np.int64) if mbase is None else mbase
    mov_xy = np.zeros((len(worlds), 1, 1, 2))
    rays, sens = pack_rays(params), pack_sensors(params)
    lut, ilut = pack_tables(params)
    grid = site_array(params)
    fields = pack_fields(params)
    stations, plan_grid = wb, None  # path_follow: the mission's waypoints; the planner's grid
    passed = np.zeros(len(worlds), np.int64)  # stations behind each episode's route
    if params.path_follow:
        wb = routes.initial(params, task.mission, wb)
    fs, ist = _initial(params, wb)
    e, k_steps = fs.shape[0], BLOCK_STEPS
    mem = empty_memory(e, params.gains.memory_slots)
    rec_ids = [j for j in range(e) if int(task.episodes[j]) in task.record]
    rec_slot = np.full(e, -1, dtype=np.int64)
    rec_slot[rec_ids] = np.arange(len(rec_ids))
    paths = {j: [fs[j : j + 1, [kn.X, kn.Y]].copy()] for j in rec_ids}
    hits = {j: [np.zeros(1, bool)] for j in rec_ids}
    n = params.n_sensors
    inputs = {
        "err_m": (kn.Q_NOISE, n, 0.0),
        "err_raw": (kn.Q_RAW, n, 0.0),
        "override": (kn.Q_OVERRIDE, n, np.nan),
    }
    arrays = {
        name: np.full((e, k_steps if q[flag] else 1, width), fill)
        for name, (flag, width, fill) in inputs.items()
    }
    z = np.zeros((e, k_steps if q[kn.Q_ZNOISE] else 1, params.n_rays), dtype=np.float32)
    state, sensing = (fs, ist, mem), (rays, sens, lut, ilut)
    world = (wb.circles, wb.n_circles, wb.boxes, wb.n_boxes, wb.waypoints, wb.n_waypoints, grid)
    t0 = 0
    while not ist[:, kn.DONE].all():
        live = np.flatnonzero(ist[:, kn.DONE] == 0)
        block = batch.sensing_block(
            params, [streams[i] for i in live], sigma[live], t0, k_steps, noisy, z_into=(z, live)
        )
        for name in inputs:
            found = getattr(block, name)
            if found is not None:
                arrays[name][live] = found
            elif q[inputs[name][0]]:
                arrays[name][live] = inputs[name][2]
        unif = np.zeros((e, k_steps))
        unif[live] = np.stack([control_rngs[i].random(k_steps) for i in live])
        if crowd is not None:
            mov_xy = np.zeros((e, k_steps, crowd.n, 2))
            mov_xy[live] = crowd.block(live, t0, k_steps)
        before = ist[:, kn.STEPS].copy()
        rec_xy = np.zeros((len(rec_ids), k_steps, 2))
        rec_hit = np.zeros((len(rec_ids), k_steps), dtype=np.bool_)
        drawn = (arrays["err_m"], arrays["err_raw"], z, arrays["override"], unif)
        record = (rec_slot, rec_xy, rec_hit)
        kn.run_block(
            t0, k_steps, state, world, drawn, sensing, p, q, record, (mov_xy, mov_base), fields
        )
        if params.path_follow and ist[:, kn.REPLAN].any():
            plan_grid = plan_grid or planner.grid_for(params)
            wb = routes.replan(
                params,
                stations.waypoints,
                stations.n_waypoints,
                wb,
                fs,
                ist,
                plan_grid,
                passed,
            )
            world = (
                wb.circles,
                wb.n_circles,
                wb.boxes,
                wb.n_boxes,
                wb.waypoints,
                wb.n_waypoints,
                grid,
            )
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
        episodes=np.asarray(task.episodes),
        steps=ist[:, kn.STEPS].copy(),
        collisions=ist[:, kn.COLL].copy(),
        contacts=ist[:, kn.CONT].copy(),
        success=ist[:, kn.SUCC].astype(bool),
        travelled=fs[:, kn.TRAV].copy(),
        min_clearance=fs[:, kn.MINCLR].copy(),
        trajectories=trajectories,
        collisions_moving=ist[:, kn.COLLMV].copy(),
        impact_speed_sum=fs[:, kn.IMPSUM].copy(),
        impact_speed_max=fs[:, kn.IMPMAX].copy(),
        person_in_occupied_cells=None if crowd is None else crowd.occupied_cells(ist[:, kn.STEPS]),
    )
