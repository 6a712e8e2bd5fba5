"""Many variants of one spec in one parallel batch (fault campaigns, ablations).

A fault campaign simulates the same episodes under dozens of parameter sets (one fault, one
controller configuration each). Run one by one, each would be a single chunk on a single
core; :func:`simulate_variants` cuts every variant into chunks and sends them all to the
same pool, so the cores stay busy. Each variant's episodes are keyed exactly as in
:func:`safetykit.sim.simulate` (``SeedSequence([seed, mission, episode])``): a variant's
result is what ``simulate(spec, params=variant, ...)`` returns for that mission, and two
variants see the same worlds and streams (paired comparisons).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from safetykit.errors import DomainError
from safetykit.results import MissionSimulation
from safetykit.sim.batch import ChunkOutput, ChunkTask
from safetykit.sim.checkpoint import ChunkStore
from safetykit.sim.engine import CHUNK_EPISODES, summarise, warm_up
from safetykit.sim.parallel import cluster_workers, resolve_workers, run_tasks
from safetykit.sim.params import SimParams

#: Episodes per chunk of a campaign: smaller than a plain run's, so that a variant of a
#: few hundred episodes still spreads over the cores.
CAMPAIGN_CHUNK = 64


def run_variant_chunks(
    variants: Sequence[SimParams],
    *,
    seed: int,
    episodes: int,
    mission: int = 0,
    workers: int | None = None,
    progress: Callable[[int], None] | None = None,
    scheduler: str | None = None,
    checkpoints: ChunkStore | None = None,
) -> tuple[list[list[ChunkOutput]], int]:
    """Every variant's episodes ``0 .. episodes - 1`` of ``mission`` as one parallel batch:
    per variant its chunks' raw outputs (in episode order), and the worker count used.

    The one executor of every campaign: local processes (``workers``) or the Dask cluster
    at ``scheduler``, the same chunks either way, so the same results for the same seed.
    ``checkpoints`` keeps the finished chunks so an interrupted run resumes (``None``: none).
    """
    if episodes < 1:
        raise DomainError(f"episodes must be at least 1, got {episodes}")
    warm_up()
    size = min(CAMPAIGN_CHUNK, CHUNK_EPISODES)
    splits = np.array_split(np.arange(episodes), max(1, -(-episodes // size)))
    tasks = [ChunkTask(p, mission, seed, idx, None) for p in variants for idx in splits]
    count = cluster_workers(scheduler) if scheduler else resolve_workers(workers)
    outputs = run_tasks(tasks, count, scheduler, progress, checkpoints=checkpoints)
    per = len(splits)
    return [outputs[k * per : (k + 1) * per] for k in range(len(variants))], count


def simulate_variants(
    variants: Sequence[SimParams],
    *,
    seed: int,
    episodes: int,
    mission: int = 0,
    workers: int | None = None,
    progress: Callable[[int], None] | None = None,
    scheduler: str | None = None,
    checkpoints: ChunkStore | None = None,
) -> list[MissionSimulation]:
    """One mission of every variant, ``episodes`` episodes each, as one parallel batch: a
    :class:`MissionSimulation` per variant, in the order of ``variants``.

    ``variants`` are resolved parameters (:func:`~safetykit.sim.params.params_from_spec`,
    then ``with_faults`` / ``with_controller``) of the same spec's missions; the rest as in
    :func:`safetykit.sim.simulate` (episode ``i`` keyed by ``(seed, mission, i)``;
    ``progress`` receives increments; with ``scheduler`` the chunks run on that Dask cluster,
    with the same results; ``checkpoints`` keeps the finished chunks so an interrupted run
    resumes).
    """
    chunks, _ = run_variant_chunks(
        variants,
        seed=seed,
        episodes=episodes,
        mission=mission,
        workers=workers,
        progress=progress,
        scheduler=scheduler,
        checkpoints=checkpoints,
    )
    return [summarise(p, mission, c, seed) for p, c in zip(variants, chunks, strict=True)]
