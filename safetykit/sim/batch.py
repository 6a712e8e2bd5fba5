"""One chunk of episodes: random streams, worlds, and the inputs the compiled engine runs on.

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
not on the batch size, chunk size or worker count. Per-episode sigmas (a sensitivity
analysis) change the error scale but not the streams: common random numbers across settings.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from safetykit.sim import sensing
from safetykit.sim.faultmodes import FaultState, fault_block
from safetykit.sim.latent import (
    LatentFaultState,
    LatentSource,
    WorldSource,
    check_rows,
    latent_layout,
    sources,
)
from safetykit.sim.params import SimParams
from safetykit.sim.world import EpisodeWorld, generate_world, stack_worlds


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
    impact_speed_sum: np.ndarray | None = None  # sum of |v| at the red-zone entries [m/s]
    impact_speed_max: np.ndarray | None = None  # largest |v| at a red-zone entry [m/s]
    person_in_occupied_cells: np.ndarray | None = None  # mover-cycles inside a solid cell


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
        return tuple(
            None if a is None else a[:, col]
            for a in (self.err_m, self.err_raw, self.z, self.override)
        )

    def keep(self, mask: np.ndarray) -> SensingBlock:
        return SensingBlock(
            *(
                None if a is None else a[mask]
                for a in (self.err_m, self.err_raw, self.z, self.override)
            )
        )


def sensing_block(
    params: SimParams,
    streams: list[EpisodeSensing],
    sigma: np.ndarray,
    t0: int,
    steps: int,
    draw_noise: bool,
    z_into=None,
) -> SensingBlock:
    """The next ``steps`` cycles of sensing inputs for the given episodes (the engine's and the
    tests' reference stepping's).

    ``sigma`` is ``(episodes, sensors)`` in the sensors' own error units; ``draw_noise``
    (:func:`noise_needed`) says whether the nominal errors are drawn at all. The response normals
    are float32 (``(steps, rays)`` per episode and block: half the memory traffic; the engine and
    the reference read the same numbers). ``z_into = (array, rows)`` writes them straight into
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
        return prepare_latent(task)
    worlds: list[EpisodeWorld] = []
    streams, control_rngs = [], []
    for i in task.episodes:
        seqs = episode_seeds(task.seed, task.mission, int(i))
        world_rng, noise_rng, control_rng, response_rng = (
            np.random.Generator(np.random.PCG64(c)) for c in seqs[:4]
        )
        worlds.append(generate_world(task.params, task.mission, world_rng))
        streams.append(
            EpisodeSensing(sensing.ErrorStream(noise_rng), response_rng, FaultState(seqs[4]))
        )
        control_rngs.append(control_rng)
    return worlds, stack_worlds(worlds), streams, control_rngs, _sigma(task, len(worlds))


def _sigma(task: ChunkTask, k: int) -> np.ndarray:
    """``(k, sensors)`` error std in the sensors' own units (docstring of :func:`prepare`)."""
    if task.sigma is None:
        sigma = np.tile(task.params.sigma, (k, 1))
    else:
        sigma = np.asarray(task.sigma, float) * task.params.instruments.raw_per_metre
    return np.asarray(sigma, float)


def prepare_latent(task):
    """:func:`safetykit.sim.batch.prepare` for a task that carries latent points.

    ``task.latent`` is ``(k, dim)``, row ``j`` the episode ``task.episodes[j]``; the spec's
    sigmas (or ``task.sigma``) scale the ``noise`` normals as on the production path.
    """
    params = task.params
    layout = latent_layout(params, task.mission)
    u = check_rows(layout, task.latent)
    worlds, streams, controls = [], [], []
    for row in u:
        src = sources(layout, row)
        world = WorldSource({k[6:]: v for k, v in src.items() if k.startswith("world.")})
        worlds.append(generate_world(params, task.mission, world))  # type: ignore[arg-type]
        faults = {int(k[6:]): v for k, v in src.items() if k.startswith("fault.")}
        for f in params.faults:  # a column absent from the layout still gets a source
            for col in (f.sensor, params.n_sensors + f.sensor):
                faults.setdefault(col, LatentSource(row[:0], row, f"fault.{col}"))
        streams.append(
            EpisodeSensing(
                sensing.ErrorStream(src["noise"]),
                src["response"],  # type: ignore[arg-type]
                LatentFaultState(faults),
            )
        )
        controls.append(src["control"])
    return worlds, stack_worlds(worlds), streams, controls, _sigma(task, len(worlds))
