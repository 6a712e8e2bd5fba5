"""One chunk of episodes: random streams, worlds, and the batched numpy run loop.

Random streams (the reproducibility contract): episode ``i`` of mission ``m`` under seed ``s``
owns ``SeedSequence([s, m, i])``, spawned into five independent streams:

- ``world``: start and goal of a random mission, obstacle count, sizes and positions;
- ``noise``: the sensor errors, drawn in blocks of :data:`BLOCK_STEPS` duty cycles through
  :func:`safetykit.model.fusion.sample_errors` (row ``t`` of the episode's error sequence is used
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

The numpy step itself (the working state, :func:`perceive`, :func:`step` and the controller's
durations in duty cycles) is in :mod:`safetykit.sim.batch_step`, re-exported here.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from safetykit.sim import movers, sensing
from safetykit.sim.batch_step import backtrack_steps as backtrack_steps
from safetykit.sim.batch_step import escape_steps, initial_state, step
from safetykit.sim.batch_step import perceive as perceive
from safetykit.sim.batch_step import progress_steps as progress_steps
from safetykit.sim.batch_step import signature_steps as signature_steps
from safetykit.sim.faultmodes import FaultState, fault_block
from safetykit.sim.params import SimParams
from safetykit.sim.world import EpisodeWorld, generate_world, stack_worlds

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
