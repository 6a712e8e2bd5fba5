"""Subset simulation of a robot's collision probability on the simulator (docs/rare-events.md).

The performance function of an episode is its minimum clearance minus the red-zone radius,
``g(u) = min_t clearance_t - r_R`` over the episode driven by the latent point ``u``
(:mod:`safetykit.sim.latent`): a collision (a red-zone entry, what ``collisions_per_km``
counts) happens exactly when ``g(u) <= 0``. :func:`subset_simulation` moves through the
latent space; each population is simulated as chunks of latent points on the same executor
as every campaign (:func:`safetykit.sim.parallel.run_tasks`: in-process, local processes or
Dask), so where the episodes run changes nothing but the wall time.

Collisions per km: ``p * E[collisions | collision] / (d / 1000)``, the conditional mean from
re-running the final level's failure samples (a sample of ``u`` given a collision); its CI
is the probability's scaled by the same factor (the conditional mean taken as known: its
own spread is reported as ``collisions_given_collision_sd``).
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from safetykit.rare.batching import MapFunction, PerformanceFunction
from safetykit.rare.subset import ProgressCallback, subset_simulation
from safetykit.results.rare import MissionRareEvent
from safetykit.sim.batch import ChunkOutput, ChunkTask
from safetykit.sim.latent import LatentLayout, latent_layout
from safetykit.sim.parallel import resolve_workers, run_chunk, run_tasks
from safetykit.sim.params import SimParams, params_from_spec

log = logging.getLogger(__name__)

#: Key of the subset simulation's generator, ``SeedSequence([seed, mission, RARE_KEY])``
#: (episode streams never use it; the bootstrap uses ``2**31 - 1``).
RARE_KEY = 2**31 - 2
#: Defaults of the simulator run: ``N`` per level and ``p0`` (100 chains of 10 states).
N_PER_LEVEL = 1000
P0 = 0.1
MAX_LEVELS = 10
#: Markov chain moves per kept state (one per block: world, then per-step draws).
THIN = 1


@dataclass(frozen=True, eq=False)
class EpisodePerformance:
    """``g(u)`` of one mission's episodes: picklable; called in-process it runs one chunk.

    Attributes
    ----------
    params, mission, engine
        The resolved spec, the mission index and the simulator engine.
    """

    params: SimParams
    mission: int
    engine: str

    @property
    def layout(self) -> LatentLayout:
        return latent_layout(self.params, self.mission)

    def task(self, u: np.ndarray) -> ChunkTask:
        """The chunk that simulates the episodes of the latent points ``u`` ``(k, dim)``."""
        u = np.asarray(u, dtype=float)
        return ChunkTask(self.params, self.mission, 0, np.arange(u.shape[0]), None, self.engine,
                         (), u)  # fmt: skip

    def values(self, out: ChunkOutput) -> np.ndarray:
        """``g`` of a chunk's episodes: clearance minus ``r_R``, ``<= 0`` iff it collided."""
        return performance(out, self.params.r_red)

    def __call__(self, u: np.ndarray) -> np.ndarray:
        return self.values(run_chunk(self.task(u)))


def performance(out: ChunkOutput, r_red: float) -> np.ndarray:
    """``min_clearance - r_R`` with the sign forced to match the collision count.

    The simulator counts a red-zone entry when the clearance drops strictly below ``r_R``,
    so ``min_clearance == r_R`` exactly is not a collision: it gets the smallest positive
    value, and a counted collision is ``<= 0`` by construction.
    """
    g = np.asarray(out.min_clearance, dtype=float) - r_red
    collided = np.asarray(out.collisions) > 0
    return np.where(collided, np.minimum(g, 0.0), np.maximum(g, np.finfo(float).tiny))


def executor_map(workers: int, scheduler: str | None = None) -> MapFunction:
    """A ``map_fn`` for :func:`subset_simulation` of an :class:`EpisodePerformance`: every
    block of latent points a chunk, all of one population sent to
    :func:`~safetykit.sim.parallel.run_tasks` at once."""

    def map_fn(g: PerformanceFunction, blocks: Iterable[np.ndarray]) -> list[np.ndarray]:
        assert isinstance(g, EpisodePerformance)
        tasks = [g.task(b) for b in blocks]
        return [g.values(o) for o in run_tasks(tasks, workers, scheduler)]

    return map_fn


def latent_blocks(layout: LatentLayout) -> tuple[np.ndarray, ...]:
    """The sampler's blocks: the world placement (``world.*`` sections: few coordinates, each
    able to move an obstacle across the path) and everything drawn per duty cycle (control,
    noise, response, faults: many coordinates, each of small effect). Moved in turn, each
    with its own aCS scaling (docs/rare-events.md, "On the simulator")."""
    world = [np.arange(a, a + n) for name, a, n in layout.sections if name.startswith("world.")]
    rest = [np.arange(a, a + n) for name, a, n in layout.sections if not name.startswith("world.")]
    return tuple(np.concatenate(part) for part in (world, rest) if part)


def simulate_latent(
    g: EpisodePerformance, u: np.ndarray, workers: int = 1, scheduler: str | None = None,
    block: int = 64,
) -> list[ChunkOutput]:  # fmt: skip
    """The chunk outputs of the episodes of ``u`` ``(k, dim)``, in blocks of ``block``."""
    tasks = [g.task(u[i : i + block]) for i in range(0, u.shape[0], block)]
    return run_tasks(tasks, workers, scheduler)


def collision_rate(
    spec,
    *,
    seed: int,
    mission: int = 0,
    params: SimParams | None = None,
    n_per_level: int = N_PER_LEVEL,
    p0: float = P0,
    max_levels: int = MAX_LEVELS,
    thin: int = THIN,
    workers: int | None = None,
    scheduler: str | None = None,
    engine: str | None = None,
    progress: ProgressCallback | None = None,
) -> MissionRareEvent:
    """Probability of at least one collision per episode, and collisions per km, of one
    mission by subset simulation on the simulator (module docstring).

    Parameters
    ----------
    spec
        A :class:`~safetykit.spec.RobotSpec` (``params`` overrides its resolution).
    seed
        The estimator's generator is ``SeedSequence([seed, mission, RARE_KEY])``: the same
        seed gives the same estimate, whatever ``workers`` or ``scheduler``.
    n_per_level, p0, max_levels, thin
        As in :func:`~safetykit.rare.subset_simulation` (blocks: :func:`latent_blocks`).
    workers, scheduler
        The executor (as :func:`safetykit.sim.simulate`); ``workers=1`` runs in-process.
    engine
        ``numba`` (default when importable) or ``numpy``.
    progress
        ``progress(level, record)`` after each level.
    """
    from safetykit.sim.engine import _warm_up, default_engine

    start = time.perf_counter()
    params = params or params_from_spec(spec)
    engine = engine or default_engine()
    if engine == "numba":
        _warm_up(engine)
    g = EpisodePerformance(params, mission, engine)
    layout = g.layout
    n_workers = resolve_workers(workers) if scheduler is None else 1
    chains = max(1, round(p0 * n_per_level))
    batch = max(1, -(-chains // max(n_workers, 1)))
    map_fn = executor_map(n_workers, scheduler) if (scheduler or n_workers > 1) else None
    rng = np.random.default_rng(np.random.SeedSequence([seed, mission, RARE_KEY]))
    result = subset_simulation(
        g, layout.dim, rng, n_per_level=n_per_level, p0=p0, max_levels=max_levels,
        blocks=latent_blocks(layout), thin=thin, progress=progress, map_fn=map_fn,
        batch_size=batch if map_fn else None,
    )  # fmt: skip
    given, given_sd, reruns = _collisions_given_collision(g, result.failure_samples, n_workers,
                                                          scheduler)  # fmt: skip
    km = params.missions[mission].length_m / 1000.0
    factor = (given or 0.0) / km
    wall = time.perf_counter() - start
    log.info("rare event mission %d: p %.3g cov %.3g, %d evaluations, %.1f s", mission,
             result.probability, result.cov, result.evaluations, wall)  # fmt: skip
    return MissionRareEvent(
        mission=mission,
        length_m=params.missions[mission].length_m,
        p_collision_per_episode=result.probability,
        collisions_per_km=result.probability * factor,
        collisions_per_km_ci95=(result.ci95[0] * factor, result.ci95[1] * factor),
        collisions_given_collision=given,
        collisions_given_collision_sd=given_sd,
        rerun_evaluations=reruns,
        seed=seed,
        wall_s=round(wall, 3),
        result=result,
    )


def _collisions_given_collision(
    g: EpisodePerformance, samples: np.ndarray | None, workers: int, scheduler: str | None
) -> tuple[float | None, float | None, int]:
    """Mean and sd of the collision count over the failure samples (each distinct point run
    once, weighted by its repeats), and the episodes that took."""
    if samples is None or samples.shape[0] == 0:
        return None, None, 0
    unique, counts = np.unique(samples, axis=0, return_counts=True)
    outputs = simulate_latent(g, unique, workers, scheduler)
    hits = np.concatenate([np.asarray(o.collisions, dtype=float) for o in outputs])
    mean = float(np.average(hits, weights=counts))
    sd = math.sqrt(float(np.average((hits - mean) ** 2, weights=counts)))
    return mean, sd, int(unique.shape[0])
