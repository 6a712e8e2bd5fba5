"""One chunk of episodes: random streams, worlds, and the batched numpy step loop.

Random streams (the reproducibility contract): episode ``i`` of mission ``m`` under seed ``s``
owns ``SeedSequence([s, m, i])``, spawned into five independent streams:

- ``world``: start and goal of a random mission, obstacle count, sizes and positions;
- ``noise``: the sensor errors, drawn in blocks of :data:`BLOCK_STEPS` duty cycles through
  :func:`safetykit.fusion.sample_errors` (row ``t`` of the episode's error sequence is used
  at step ``t``, whatever the chunk); a sensor with ``correlation_time`` > 0 filters those
  draws into an AR(1) error whose state carries over from block to block
  (:func:`safetykit.sim.sensing.error_block`), so persistence does not depend on the blocks;
- ``control``: one uniform number per duty cycle, in the same blocks, used only when the
  trap escape of Algorithm 1 (line 5) draws a random heading at that step;
- ``response``: one standard normal per ray and duty cycle when a measurement model has
  noise (Webots' relative noise, range-proportional noise; :mod:`safetykit.sim.instruments`);
- ``fault``: the injected faults' processes (:mod:`safetykit.sim.faultmodes`), drawn only
  when a fault is injected, the same draws whichever fault it is.

The first three are the streams of earlier versions (``spawn`` is deterministic per child),
so adding the others changed no existing draw. Nothing else is random, so an episode's
result depends only on ``(seed, mission, episode)``:
not on the batch size, chunk size, worker count or engine. Per-episode sigmas (a sensitivity
analysis) change the error scale but not the streams: common random numbers across settings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from safetykit.sim import control, instruments, memory, movers, sensing
from safetykit.sim.faultmodes import FaultState, fault_block, no_return_mask
from safetykit.sim.params import SimParams
from safetykit.sim.sensing import TINY
from safetykit.sim.world import EpisodeWorld, WorldBatch, generate_world, stack_worlds

#: Duty cycles per block of pre-drawn errors and uniforms.
BLOCK_STEPS = 256


@dataclass(frozen=True, eq=False)
class ChunkTask:
    """A plain, picklable unit of work: some episodes of one mission.

    Attributes
    ----------
    params
        The resolved spec.
    mission
        Mission index.
    seed
        The run's seed.
    episodes
        ``(k,)`` global episode indices.
    sigma
        ``(k, sensors)`` per-episode error std [m], or ``None`` for the spec's sigmas.
    engine
        ``"numpy"`` or ``"numba"``.
    record
        Global episode indices whose trajectories are kept.
    latent
        ``(k, dim)`` standard-normal latent points, one per episode, replacing the episodes'
        streams (:mod:`safetykit.sim.latent`); ``None`` (production) uses the streams.
    """

    params: SimParams
    mission: int
    seed: int
    episodes: np.ndarray
    sigma: np.ndarray | None
    engine: str
    record: tuple[int, ...] = ()
    latent: np.ndarray | None = None


@dataclass(frozen=True, eq=False)
class ChunkOutput:
    """Per-episode outcomes of one chunk, arrays of shape ``(k,)``.

    ``trajectories`` maps a recorded global episode index to ``(xy (steps + 1, 2),
    collision_points (c, 2), world)``.
    """

    episodes: np.ndarray
    steps: np.ndarray
    collisions: np.ndarray
    contacts: np.ndarray
    success: np.ndarray
    travelled: np.ndarray
    min_clearance: np.ndarray
    trajectories: dict
    collisions_moving: np.ndarray | None = None  # red-zone entries with a mover in red


def episode_seeds(seed: int, mission: int, episode: int) -> list[np.random.SeedSequence]:
    """The seed sequences of the ``world``, ``noise``, ``control``, ``response`` and
    ``fault`` streams of one episode (module docstring)."""
    return np.random.SeedSequence([seed, mission, episode]).spawn(5)


def episode_streams(seed: int, mission: int, episode: int) -> list[np.random.Generator]:
    """The ``world``, ``noise``, ``control``, ``response`` and ``fault`` generators of one
    episode (module docstring)."""
    return [np.random.Generator(np.random.PCG64(c)) for c in episode_seeds(seed, mission, episode)]


@dataclass(eq=False)
class EpisodeSensing:
    """One episode's sensing streams and states, advanced block by block."""

    error: sensing.ErrorStream
    response: np.random.Generator
    fault: FaultState


@dataclass(eq=False)
class SensingBlock:
    """``BLOCK_STEPS`` cycles of every sensing input of a chunk's live episodes.

    ``err_m``, ``err_raw``, ``override``: ``(episodes, steps, sensors)`` additive errors in
    metres and raw units and stuck or lost values (NaN: none); ``z``: ``(episodes, steps,
    rays)`` response normals. Each is ``None`` when not needed.
    """

    err_m: np.ndarray | None
    err_raw: np.ndarray | None
    z: np.ndarray | None
    override: np.ndarray | None

    def at(self, col: int):
        """The rows of cycle ``col`` of the block: ``(err_m, err_raw, z, override)``."""
        return tuple(None if a is None else a[:, col] for a in
                     (self.err_m, self.err_raw, self.z, self.override))  # fmt: skip

    def keep(self, mask: np.ndarray) -> SensingBlock:
        return SensingBlock(*(None if a is None else a[mask] for a in
                              (self.err_m, self.err_raw, self.z, self.override)))  # fmt: skip


def sensing_block(params: SimParams, streams: list[EpisodeSensing], sigma: np.ndarray,
                  t0: int, steps: int, draw_noise: bool, z_into=None) -> SensingBlock:  # fmt: skip
    """The next ``steps`` cycles of sensing inputs for the given episodes (both engines).

    ``sigma`` is ``(episodes, sensors)`` in the sensors' own error units; ``draw_noise``
    (:func:`noise_needed`) says whether the nominal errors are drawn at all. The response
    normals are float32 (``(steps, rays)`` per episode and block: half the memory traffic;
    both engines read the same numbers). ``z_into = (array, rows)`` writes them straight into
    ``array[rows[k]]`` for the compiled engine instead (the block's ``z`` is then ``None``).
    """
    ins = params.instruments
    err_m = err_raw = z = override = None
    if draw_noise:
        errors = sensing.error_block([s.error for s in streams], sigma, params, steps)
        if np.any(ins.error_raw):
            err_raw = np.where(ins.error_raw, errors, 0.0)
            err_m = np.where(ins.error_raw, 0.0, errors)
        else:
            err_m = errors
    if ins.response_noise:
        if z_into is None:
            z = np.empty((len(streams), steps, params.n_rays), dtype=np.float32)
            target, rows = z, range(len(streams))
        else:
            target, rows = z_into
        for k, st in zip(rows, streams, strict=True):
            st.response.standard_normal(out=target[k], dtype=np.float32)
    if params.faults:
        add_m, add_raw, override = fault_block(params, [s.fault for s in streams], t0, steps)
        err_m = add_m if err_m is None else err_m + add_m
        if np.any(add_raw != 0.0) or err_raw is not None:
            err_raw = add_raw if err_raw is None else err_raw + add_raw
        if np.all(np.isnan(override)):
            override = None
    return SensingBlock(err_m, err_raw, z, override)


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


def prepare(task: ChunkTask):
    """Streams, worlds and sigmas of a chunk.

    Returns ``(worlds, batch, sensing_streams, control_rngs, sigma)``: one
    :class:`EpisodeSensing` per episode (generators and AR states) and ``sigma``
    ``(episodes, sensors)`` in the sensors' own error units (a ``sigmas`` override is in
    metres, range-equivalent, and is converted by the table's slope at r_Y for a sensor
    whose errors are raw). A task with ``latent`` points maps them instead
    (:func:`safetykit.sim.latent.prepare_latent`).
    """
    if task.latent is not None:
        from safetykit.sim.latent import prepare_latent

        return prepare_latent(task)
    worlds: list[EpisodeWorld] = []
    streams, control_rngs = [], []
    for i in task.episodes:
        seqs = episode_seeds(task.seed, task.mission, int(i))
        world_rng, noise_rng, control_rng, response_rng = (
            np.random.Generator(np.random.PCG64(c)) for c in seqs[:4]
        )
        worlds.append(generate_world(task.params, task.mission, world_rng))
        streams.append(EpisodeSensing(sensing.ErrorStream(noise_rng), response_rng,
                                      FaultState(seqs[4])))  # fmt: skip
        control_rngs.append(control_rng)
    k = len(worlds)
    if task.sigma is None:
        sigma = np.tile(task.params.sigma, (k, 1))
    else:
        sigma = np.asarray(task.sigma, float) * task.params.instruments.raw_per_metre
    return worlds, stack_worlds(worlds), streams, control_rngs, np.asarray(sigma, float)


def noise_needed(params: SimParams, sigma: np.ndarray) -> bool:
    """False when every nominal error is exactly zero: no nominal errors are drawn then."""
    return bool(np.any(sigma != 0.0) or np.any(params.bias != 0.0))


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


def run_numpy(task: ChunkTask) -> ChunkOutput:
    """Simulate one chunk with the batched numpy reference implementation."""
    params = task.params
    worlds, batch, streams, control_rngs, sigma = prepare(task)
    crowd, batch, mbase = movers.for_chunk(task, worlds, batch)
    max_steps = params.max_steps(task.mission)
    n_escape = escape_steps(params)
    draw_noise = noise_needed(params, sigma)
    k = len(worlds)
    out: dict[str, np.ndarray] = {
        n: np.zeros(k, dtype=np.int64) for n in ("steps", "coll", "cont", "coll_mv")
    }
    out.update(success=np.zeros(k, bool), travelled=np.zeros(k), min_clr=np.zeros(k))
    record: dict[int, list] = {j: [] for j in range(k) if int(task.episodes[j]) in task.record}
    s: dict[str, Any] = initial_state(params, batch)
    s["mbase"] = mbase
    for j in record:
        record[j].append((s["x"][j], s["y"][j], False))
    t = 0
    while s["id"].size:
        if t % BLOCK_STEPS == 0:
            ids = s["id"]
            block = sensing_block(params, [streams[i] for i in ids], sigma[ids], t, BLOCK_STEPS,
                                  draw_noise)  # fmt: skip
            s["unif"] = np.stack([control_rngs[i].random(BLOCK_STEPS) for i in ids])
            s["mpos"] = None if crowd is None else crowd.block(ids, t, BLOCK_STEPS)
        col = t % BLOCK_STEPS
        before = s["coll"].copy()
        if crowd is not None:  # the movers' positions of this cycle (docs/simulator.md)
            movers.place(s["circles"], s["mbase"], s["mpos"][:, col])
        step(s, params, t, block.at(col), s["unif"][:, col], n_escape)
        if crowd is not None:
            s["coll_mv"] += movers.moving_entries(s, params, s["coll"] > before)
        t += 1
        for row in np.flatnonzero(np.isin(s["id"], list(record))):
            record[s["id"][row]].append((s["x"][row], s["y"][row], s["coll"][row] > before[row]))
        success = s["wp"] >= s["n_wp"]
        done = success | (s["steps"] >= max_steps)
        if done.any():
            fin, ids = np.flatnonzero(done), s["id"][done]
            out["steps"][ids], out["coll"][ids] = s["steps"][fin], s["coll"][fin]
            out["cont"][ids], out["success"][ids] = s["cont"][fin], success[fin]
            out["travelled"][ids], out["min_clr"][ids] = s["travelled"][fin], s["min_clr"][fin]
            out["coll_mv"][ids] = s["coll_mv"][fin]
            s = {name: (v if v is None else v[~done]) for name, v in s.items()}
            block = block.keep(~done)
    return ChunkOutput(
        episodes=np.asarray(task.episodes), steps=out["steps"], collisions=out["coll"],
        contacts=out["cont"], success=out["success"], travelled=out["travelled"],
        min_clearance=out["min_clr"], trajectories=_trajectories(task, worlds, record),
        collisions_moving=out["coll_mv"],
    )  # fmt: skip


def _trajectories(task: ChunkTask, worlds, record: dict) -> dict:
    """Recorded paths as ``{global episode: (xy, collision points, world)}``."""
    result = {}
    for j, rows in record.items():
        xy = np.array([(px, py) for px, py, _ in rows], dtype=float).reshape(-1, 2)
        hits = np.array([hit for _, _, hit in rows], dtype=bool)
        result[int(task.episodes[j])] = (xy, xy[hits], worlds[j])
    return result
