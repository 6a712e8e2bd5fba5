"""Public entry of the simulator: :func:`simulate` a spec's missions in batched chunks.

Each mission's episodes are cut into chunks (a few hundred episodes, see
:data:`CHUNK_EPISODES`), run in-process, on local cores or on a Dask cluster
(:mod:`safetykit.sim.parallel`), and gathered into a frozen
:class:`~safetykit.results.SimulationResult`. Episode ``i`` of mission ``m`` depends only on
``(seed, m, i)`` (:mod:`safetykit.sim.batch`), so results do not depend on the chunking or
the worker count.

95 % intervals of means: percentile bootstrap, :data:`BOOTSTRAP_RESAMPLES` resamples of the
episodes, from a generator seeded with ``SeedSequence([seed, mission, 2**31 - 1])`` (the
episode streams never use that key). The bootstrap does not assume a count distribution, which
matters for collisions: they are overdispersed (traps repeat), so an exact Poisson interval
would be too narrow.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

import numpy as np

from safetykit.errors import DomainError
from safetykit.results import MissionSimulation, SimulationResult, Trajectory
from safetykit.results.simulated import ImpactSpeed
from safetykit.sim.batch import ChunkOutput, ChunkTask
from safetykit.sim.checkpoint import ChunkStore
from safetykit.sim.kernels import compile_seconds
from safetykit.sim.parallel import cluster_workers, resolve_workers, run_tasks
from safetykit.sim.params import SimParams, params_from_spec

log = logging.getLogger(__name__)

#: Episodes per chunk (the kernel's temporaries stay in cache; docs/simulator.md).
CHUNK_EPISODES = 256
BOOTSTRAP_RESAMPLES = 2000
CI_METHOD = (
    f"percentile bootstrap of the mean over episodes, {BOOTSTRAP_RESAMPLES} resamples, "
    "generator seeded by SeedSequence([seed, mission, 2**31 - 1]); times over successful "
    "episodes only (timeouts are censored)"
)
_CI_KEY = 2**31 - 1
#: The engine a result names (``SimulationResult.engine``): the compiled kernel.
ENGINE = "numba"


def simulate(
    spec,
    *,
    seed: int,
    episodes: int | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    checkpoints: ChunkStore | None = None,
    sigmas: np.ndarray | None = None,
    keep_trajectories: int = 4,
    progress: Callable[[int], None] | None = None,
    chunk_episodes: int | None = None,
    params: SimParams | None = None,
    missions: tuple[int, ...] | None = None,
) -> SimulationResult:
    """Simulate every mission of ``spec`` (docs/simulator.md) and summarise the outcomes.

    Parameters
    ----------
    spec
        A :class:`~safetykit.spec.RobotSpec`.
    seed
        Root seed; episode ``i`` of mission ``m`` uses ``SeedSequence([seed, m, i])``.
    episodes
        Episodes per mission; default ``sigmas.shape[0]`` or ``spec.simulation.episodes``.
    workers
        Local processes; ``None`` = every core, 1 = in this process.
    scheduler
        Address of an existing Dask scheduler (``tcp://host:port``); overrides ``workers``.
    checkpoints
        Where finished chunks are kept so an interrupted run resumes; ``None`` keeps none.
    sigmas
        ``(episodes, sensors)`` per-episode error std [m] overriding the spec's sigmas (a
        sensitivity analysis runs many settings in one batch); row ``i`` is used by episode
        ``i`` of every mission.
    keep_trajectories
        Paths kept for the first this many episodes of each mission.
    progress
        Called after each chunk with the number of episodes it finished (an increment;
        the calls add up to the episodes of all missions).
    chunk_episodes
        Episodes per chunk (speed only; results do not depend on it).
    params
        Pre-resolved parameters (e.g. changed controller gains, ``with_controller`` for an
        ablation, ``with_faults`` for injected faults); default from ``spec``.
    missions
        Indices of the missions to simulate (default all); the result lists them in order.

    Raises
    ------
    DomainError
        Bad ``sigmas`` shape or values, or a mission that does not fit the arena.
    """
    start = time.perf_counter()
    params = params or params_from_spec(spec)
    n = _episode_count(params, episodes, sigmas)
    sigma_rows = None if sigmas is None else np.asarray(sigmas, dtype=float)
    compile_s = warm_up()
    size = chunk_episodes or CHUNK_EPISODES
    record = tuple(range(min(keep_trajectories, n)))
    chosen = tuple(range(len(params.missions))) if missions is None else tuple(missions)
    if not chosen or any(not 0 <= m < len(params.missions) for m in chosen):
        raise DomainError(f"missions must index the spec's {len(params.missions)} missions")
    tasks = [
        ChunkTask(params, m, seed, idx, None if sigma_rows is None else sigma_rows[idx], record)
        for m in chosen
        for idx in np.array_split(np.arange(n), max(1, -(-n // size)))
    ]
    n_workers = cluster_workers(scheduler) if scheduler else resolve_workers(workers)
    outputs = run_tasks(tasks, n_workers, scheduler, progress, checkpoints=checkpoints)
    summaries: list[MissionSimulation] = []
    trajectories: list[Trajectory] = []
    for m in chosen:
        mine = [o for t, o in zip(tasks, outputs, strict=False) if t.mission == m]
        summaries.append(summarise(params, m, mine, seed))
        trajectories += _trajectories(m, mine, params.site)
    wall = time.perf_counter() - start
    steps = int(sum(int(o.steps.sum()) for o in outputs))
    log.info(
        "simulated %d episodes x %d missions, %d steps in %.2f s", n, len(summaries), steps, wall
    )
    return SimulationResult(
        episodes=n,
        robot_steps=steps,
        wall_s=round(wall, 3),
        seed=seed,
        workers=n_workers,
        engine=ENGINE,
        ci_method=CI_METHOD,
        missions=tuple(summaries),
        trajectories=tuple(trajectories),
        compile_s=round(compile_s, 3),
    )


def _episode_count(params: SimParams, episodes: int | None, sigmas) -> int:
    if sigmas is not None:
        shape = np.shape(sigmas)
        if len(shape) != 2 or shape[1] != params.n_sensors:
            raise DomainError(f"sigmas must have shape (episodes, {params.n_sensors}), got {shape}")
        values = np.asarray(sigmas, dtype=float)
        if not np.all(np.isfinite(values)) or np.any(values < 0):
            raise DomainError("sigmas must be finite and >= 0")
        if episodes is not None and episodes != shape[0]:
            raise DomainError(f"episodes={episodes} but sigmas has {shape[0]} rows")
        episodes = shape[0]
    n = params.episodes if episodes is None else int(episodes)
    if n < 1:
        raise DomainError(f"episodes must be at least 1, got {n}")
    return n


def warm_up() -> float:
    """Compile (or load) the numba kernel once in this process; its time [s]."""
    seconds = compile_seconds()
    log.info("numba kernel ready in %.2f s", seconds)
    return seconds


def mean_ci(values: np.ndarray, rng: np.random.Generator) -> tuple[float, float]:
    """95 % percentile-bootstrap interval of the mean of ``values`` ``(n,)``."""
    values = np.asarray(values, dtype=float)
    if values.size == 0:
        return (float("nan"), float("nan"))
    if values.size == 1 or np.all(values == values[0]):
        return (float(values[0]), float(values[0]))
    means = np.empty(BOOTSTRAP_RESAMPLES)
    batch = max(1, 2_000_000 // values.size)
    for lo in range(0, BOOTSTRAP_RESAMPLES, batch):
        hi = min(lo + batch, BOOTSTRAP_RESAMPLES)
        means[lo:hi] = values[rng.integers(0, values.size, (hi - lo, values.size))].mean(axis=1)
    low, high = np.percentile(means, [2.5, 97.5])
    return (float(low), float(high))


def _impact_speed(outputs: list[ChunkOutput], collisions: np.ndarray) -> ImpactSpeed | None:
    """The robot's speed at the chunks' red-zone entries, ``None`` without any entry (or
    from chunks that did not record it)."""
    total = int(collisions.sum())
    if total == 0 or any(o.impact_speed_sum is None for o in outputs):
        return None
    sums = np.concatenate([o.impact_speed_sum for o in outputs])  # type: ignore[misc]
    largest = np.concatenate([o.impact_speed_max for o in outputs])  # type: ignore[misc]
    return ImpactSpeed(mean=float(sums.sum() / total), max=float(largest.max()))


def summarise(params: SimParams, mission: int, outputs: list[ChunkOutput], seed: int):
    """One :class:`MissionSimulation` from the chunks of one mission."""
    order = np.argsort(np.concatenate([o.episodes for o in outputs]))

    def cat(name: str) -> np.ndarray:
        return np.concatenate([getattr(o, name) for o in outputs])[order]

    steps, collisions, success = cat("steps"), cat("collisions"), cat("success")
    travelled, contacts, clearance = cat("travelled"), cat("contacts"), cat("min_clearance")
    moving = np.concatenate(
        [
            np.zeros(o.steps.size, np.int64) if o.collisions_moving is None else o.collisions_moving
            for o in outputs
        ]
    )[order]
    impact = _impact_speed(outputs, collisions)
    recorded = all(o.impact_speed_max is not None for o in outputs)
    times = steps * params.tau
    d = params.missions[mission].length_m
    n = steps.size
    rng = np.random.default_rng(np.random.SeedSequence([seed, mission, _CI_KEY]))
    ok = times[success]
    blocked = contacts * params.tau
    return MissionSimulation(
        length_m=d,
        episodes=n,
        successes=int(success.sum()),
        timeouts=int(n - success.sum()),
        time_mean_s=float(ok.mean()) if ok.size else None,
        time_ci95=mean_ci(ok, rng) if ok.size else None,
        collisions_mean=float(collisions.mean()),
        collisions_ci95=mean_ci(collisions, rng),
        collisions_total=int(collisions.sum()),
        collisions_per_km=float(collisions.sum() / (d * n / 1000.0)),
        distance_total_m=float(travelled.sum()),
        success_rate=float(success.mean()),
        contacts_total=int(contacts.sum()),
        min_clearance_m=float(clearance.min()),
        timeout_s=params.max_steps(mission) * params.tau,
        blocked_episodes=int(np.count_nonzero(blocked)),
        blocked_time_mean_s=float(blocked.mean()),
        blocked_time_max_s=float(blocked.max()),
        collisions_moving_total=int(moving.sum()),
        collisions_moving_mean=float(moving.mean()),
        collision_episodes=int(np.count_nonzero(collisions)),
        impact_speed_mps=impact,
        person_in_occupied_cells=sum(
            int(o.person_in_occupied_cells.sum())
            for o in outputs
            if o.person_in_occupied_cells is not None
        ),
        times_s=times,
        collisions=collisions,
        success=success,
        travelled_m=travelled,
        blocked_s=blocked,
        collisions_moving=moving,
        impact_speed_max=cat("impact_speed_max").astype(float) if recorded else None,
    )


def _trajectories(mission: int, outputs: list[ChunkOutput], site=None) -> list[Trajectory]:
    """The recorded episodes, in the map frame on a site (the simulator's site frame is the
    map frame less the map's origin: :mod:`safetykit.sim.site`)."""
    kept = []
    for out in outputs:
        for episode, (xy, hits, world) in sorted(out.trajectories.items()):
            row = int(np.flatnonzero(out.episodes == episode)[0])
            if site is not None and tuple(site.origin) != (0.0, 0.0):
                ox, oy = site.origin
                circles, boxes = world.circles + [ox, oy, 0.0], world.boxes + [ox, oy, ox, oy]
                world = type(world)(circles, boxes, site.to_map(world.waypoints))
                xy, hits = site.to_map(xy), site.to_map(hits)
            kept.append(
                Trajectory(
                    mission=mission,
                    episode=episode,
                    xy=xy,
                    collision_points=hits,
                    circles=world.circles,
                    boxes=world.boxes,
                    waypoints=world.waypoints,
                    success=bool(out.success[row]),
                )
            )
    return kept
