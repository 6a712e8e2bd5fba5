"""A robot's collision probability on the simulator by subset simulation or by importance
sampling of its persistent errors (docs/rare-events.md).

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

import dataclasses
import logging
import math
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from safetykit.errors import OptionError
from safetykit.rare.batching import MapFunction, PerformanceFunction
from safetykit.rare.importance import importance_sampling
from safetykit.rare.subset import ProgressCallback, subset_simulation
from safetykit.results.rare import IMPORTANCE_SAMPLING, SUBSET_SIMULATION, MissionRareEvent
from safetykit.sim.batch import ChunkOutput, ChunkTask
from safetykit.sim.checkpoint import ChunkStore
from safetykit.sim.compiled import run_chunk
from safetykit.sim.engine import warm_up
from safetykit.sim.latent import LatentLayout, latent_layout
from safetykit.sim.parallel import resolve_workers, run_tasks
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
#: ``method`` of :func:`collision_rate` that picks the estimator from the spec.
AUTO = "auto"
#: Importance sampling's elite share per cross-entropy level (200 of 1,000: room for
#: four mixture components, so that both sides of a two-sided failure domain keep theirs).
ELITE_SHARE = 0.2
#: Importance sampling's failures re-run, at most, for the collisions per collision.
RERUN_CAP = 200


@dataclass(frozen=True, eq=False)
class EpisodePerformance:
    """``g(u)`` of one mission's episodes of the resolved spec ``params``: picklable; called
    in-process it runs one chunk."""

    params: SimParams
    mission: int

    @property
    def layout(self) -> LatentLayout:
        return latent_layout(self.params, self.mission)

    def task(self, u: np.ndarray) -> ChunkTask:
        """The chunk that simulates the episodes of the latent points ``u`` ``(k, dim)``."""
        u = np.asarray(u, dtype=float)
        return ChunkTask(self.params, self.mission, 0, np.arange(u.shape[0]), None, (), u)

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


def executor_map(
    workers: int, scheduler: str | None = None, checkpoints: ChunkStore | None = None
) -> MapFunction:
    """A ``map_fn`` for :func:`subset_simulation` of an :class:`EpisodePerformance`: every
    block of latent points a chunk, all of one population sent to
    :func:`~safetykit.sim.parallel.run_tasks` at once (``checkpoints`` keeps the finished
    chunks so an interrupted run resumes; ``None`` keeps none)."""

    def map_fn(g: PerformanceFunction, blocks: Iterable[np.ndarray]) -> list[np.ndarray]:
        assert isinstance(g, EpisodePerformance)
        tasks = [g.task(b) for b in blocks]
        return [g.values(o) for o in run_tasks(tasks, workers, scheduler, checkpoints=checkpoints)]

    return map_fn


def lasting_errors(params: SimParams, mission: int) -> np.ndarray:
    """The sensors whose error outlasts the mission: ``sigma > 0`` and a correlation time at
    least the mission's timeout, so the error each starts with is the one it keeps (a
    calibration error). A failure they drive depends on a few coordinates, their starts,
    where importance sampling is efficient (docs/rare-events.md, "Calibration errors")."""
    duration = params.max_steps(mission) * params.tau
    return np.flatnonzero((params.sigma > 0.0) & (params.correlation_time >= duration))


def persistent_starts(layout: LatentLayout, persistent: Sequence[int] | np.ndarray) -> np.ndarray:
    """The coordinates of ``u`` that start the persistent errors: row 0 of ``noise`` for the
    sensors in ``persistent`` (:func:`lasting_errors`: the error each carries through the
    episode). :class:`OptionError` when there are none."""
    start, stop = layout.span("noise")
    if not len(persistent) or stop <= start:
        raise OptionError(
            "importance sampling shifts the sensor errors that outlast the mission, and no "
            "sensor has one (error.sigma > 0 with error.correlation_time at least the "
            "mission's timeout); use subset simulation"
        )
    return start + np.unique(np.asarray(persistent, dtype=np.int64))


def latent_blocks(
    layout: LatentLayout, persistent: Sequence[int] | np.ndarray = ()
) -> tuple[np.ndarray, ...]:
    """The sampler's blocks, moved in turn, each with its own aCS scaling (docs/rare-events.md,
    "On the simulator"): the world placement (``world.*`` sections: few coordinates, each able
    to move an obstacle across the path); the starts of the persistent errors
    (:func:`persistent_starts`); everything else drawn per duty cycle (control, noise
    innovations, response, faults: many coordinates, each of small effect). Empty blocks are
    left out, so without persistent sensors there are the two of old.
    """
    world = [np.arange(a, a + n) for name, a, n in layout.sections if name.startswith("world.")]
    rest = [np.arange(a, a + n) for name, a, n in layout.sections if not name.startswith("world.")]
    starts: list[np.ndarray] = []
    if len(persistent):
        starts = [persistent_starts(layout, persistent)]
        rest = [np.setdiff1d(np.concatenate(rest), starts[0], assume_unique=True)]
    return tuple(np.concatenate(part) for part in (world, starts, rest) if part)


def simulate_latent(
    g: EpisodePerformance,
    u: np.ndarray,
    workers: int = 1,
    scheduler: str | None = None,
    block: int = 64,
    checkpoints: ChunkStore | None = None,
) -> list[ChunkOutput]:
    """The chunk outputs of the episodes of ``u`` ``(k, dim)``, in blocks of ``block``
    (``checkpoints`` keeps the finished chunks so an interrupted run resumes)."""
    tasks = [g.task(u[i : i + block]) for i in range(0, u.shape[0], block)]
    return run_tasks(tasks, workers, scheduler, checkpoints=checkpoints)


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
    method: str = AUTO,
    workers: int | None = None,
    scheduler: str | None = None,
    checkpoints: ChunkStore | None = None,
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
    method
        ``subset_simulation``; ``importance_sampling``: a cross-entropy Gaussian mixture on
        the persistent errors' starts (:func:`persistent_starts`), ``n_per_level`` draws per
        level (``p0`` the elite share) and ``2 n_per_level`` in the final stage
        (:func:`~safetykit.rare.importance_sampling`), :class:`OptionError` when no sensor
        has a persistent error; ``auto`` (the default): importance sampling when a sensor's
        error outlasts the mission (:func:`lasting_errors`), then subset simulation if
        it does not converge (``fallback`` says why), else subset simulation.
    workers, scheduler
        The executor (as :func:`safetykit.sim.simulate`); ``workers=1`` runs in-process.
    checkpoints
        Where finished chunks are kept so an interrupted run resumes; ``None`` keeps none.
    progress
        ``progress(level, record)`` after each level.
    """
    start = time.perf_counter()
    params = params or params_from_spec(spec)
    warm_up()
    g = EpisodePerformance(params, mission)
    layout = g.layout
    n_workers = resolve_workers(workers) if scheduler is None else 1
    chains = max(1, round(p0 * n_per_level))
    batch = max(1, -(-chains // max(n_workers, 1)))
    # In-process without checkpoints, g is called directly; the values do not depend on it.
    use_map = scheduler or n_workers > 1 or checkpoints is not None
    map_fn = executor_map(n_workers, scheduler, checkpoints) if use_map else None
    rng = np.random.default_rng(np.random.SeedSequence([seed, mission, RARE_KEY]))
    persistent = lasting_errors(params, mission)
    chosen = method
    if method == AUTO:
        chosen = IMPORTANCE_SAMPLING if persistent.size else SUBSET_SIMULATION
    elif method not in (SUBSET_SIMULATION, IMPORTANCE_SAMPLING):
        raise OptionError(
            f"method must be {AUTO}, {SUBSET_SIMULATION} or {IMPORTANCE_SAMPLING}, got {method!r}"
        )
    sampling: dict[str, Any] = {
        "n_per_level": n_per_level,
        "max_levels": max_levels,
        "progress": progress,
        "map_fn": map_fn,
        "batch_size": batch if map_fn else None,
    }
    fallback, spent = "", 0
    if chosen == IMPORTANCE_SAMPLING:
        shift = persistent_starts(layout, persistent)
        result = importance_sampling(
            g, layout.dim, rng, shift=shift, n_final=2 * n_per_level, rho=ELITE_SHARE, **sampling
        )
        if method == AUTO and not result.converged:
            fallback = (
                f"importance sampling not converged ({result.reason}); subset simulation instead"
            )
            chosen, spent = SUBSET_SIMULATION, result.evaluations
    if chosen == SUBSET_SIMULATION:
        blocks = latent_blocks(layout, persistent)
        result = subset_simulation(g, layout.dim, rng, p0=p0, thin=thin, blocks=blocks, **sampling)
        if spent:
            result = dataclasses.replace(result, evaluations=result.evaluations + spent)
    given, given_sd, reruns = _collisions_given_collision(
        g, result.failure_samples, result.failure_weights, n_workers, scheduler, checkpoints
    )
    km = params.missions[mission].length_m / 1000.0
    factor = (given or 0.0) / km
    wall = time.perf_counter() - start
    log.info(
        "rare event mission %d: p %.3g cov %.3g, %d evaluations, %.1f s",
        mission,
        result.probability,
        result.cov,
        result.evaluations,
        wall,
    )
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
        fallback=fallback,
    )


def _collisions_given_collision(
    g: EpisodePerformance,
    samples: np.ndarray | None,
    weights: np.ndarray | None,
    workers: int,
    scheduler: str | None,
    checkpoints: ChunkStore | None = None,
) -> tuple[float | None, float | None, int]:
    """Mean and sd of the collision count over the failure samples, and the episodes that
    took: each distinct point run once, weighted by its repeats (subset simulation), or at
    most :data:`RERUN_CAP` of the weighted failures, evenly spaced (importance sampling)."""
    if samples is None or samples.shape[0] == 0:
        return None, None, 0
    if weights is not None:
        # The failures come in the order of the mixture's components: an evenly spaced
        # subset keeps each component's share.
        pick = np.unique(np.linspace(0, len(weights) - 1, RERUN_CAP).round().astype(int))
        unique, counts = samples[pick], weights[pick]
    else:
        unique, counts = np.unique(samples, axis=0, return_counts=True)
    outputs = simulate_latent(g, unique, workers, scheduler, checkpoints=checkpoints)
    hits = np.concatenate([np.asarray(o.collisions, dtype=float) for o in outputs])
    mean = float(np.average(hits, weights=counts))
    sd = math.sqrt(float(np.average((hits - mean) ** 2, weights=counts)))
    return mean, sd, int(unique.shape[0])
