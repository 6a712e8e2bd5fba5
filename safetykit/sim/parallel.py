"""Running chunks of episodes: in-process, on local cores, or on a Dask cluster.

A chunk (:class:`~safetykit.sim.batch.ChunkTask`) is a plain picklable task and its result
depends only on its episodes, so where it runs changes nothing but the wall time. Locally the
chunks go to a :class:`concurrent.futures.ProcessPoolExecutor` (``workers=None`` uses every
core, ``workers=1`` runs in this process); with ``scheduler="tcp://host:port"`` they go to an
existing Dask distributed cluster (the optional ``dist`` extra, imported only then).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed

from safetykit.errors import OptionError
from safetykit.sim.batch import ChunkOutput, ChunkTask


def run_chunk(task: ChunkTask) -> ChunkOutput:
    """Simulate one chunk with the engine it names (the unit of parallel work)."""
    if task.engine == "numba":
        from safetykit.sim.compiled import run_numba

        return run_numba(task)
    from safetykit.sim.batch import run_numpy

    return run_numpy(task)


def resolve_workers(workers: int | None) -> int:
    """``None`` -> every core (``os.cpu_count()``); otherwise at least 1."""
    return max(1, int(workers)) if workers is not None else max(1, os.cpu_count() or 1)


def run_tasks(
    tasks: Sequence[ChunkTask],
    workers: int,
    scheduler: str | None = None,
    progress: Callable[[int], None] | None = None,
) -> list[ChunkOutput]:
    """Run every task; results come back in task order.

    ``progress`` is called after each chunk with the number of episodes it finished (an
    increment, as a progress bar's ``advance`` takes it).
    """
    if scheduler is not None:
        return _run_dask(tasks, scheduler, progress)
    results: list[ChunkOutput | None] = [None] * len(tasks)
    if workers == 1 or len(tasks) <= 1:
        for i, task in enumerate(tasks):
            results[i] = run_chunk(task)
            if progress:
                progress(len(task.episodes))
        return results  # type: ignore[return-value]
    with ProcessPoolExecutor(max_workers=min(workers, len(tasks))) as pool:
        futures = {pool.submit(run_chunk, task): i for i, task in enumerate(tasks)}
        for future in as_completed(futures):
            i = futures[future]
            results[i] = future.result()
            if progress:
                progress(len(tasks[i].episodes))
    return results  # type: ignore[return-value]


def _run_dask(tasks, scheduler: str, progress) -> list[ChunkOutput]:
    """Submit the tasks to an existing Dask cluster at ``scheduler``."""
    try:
        from dask.distributed import Client
        from dask.distributed import as_completed as dask_completed
    except ImportError as exc:  # the optional extra is missing
        raise OptionError(
            f"scheduler {scheduler!r} needs dask.distributed: pip install 'safetykit[dist]'"
        ) from exc
    results: list[ChunkOutput | None] = [None] * len(tasks)
    with Client(scheduler) as client:
        futures = client.map(run_chunk, list(tasks), pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        for future in dask_completed(futures):
            i = index[future.key]
            results[i] = future.result()
            if progress:
                progress(len(tasks[i].episodes))
    return results  # type: ignore[return-value]


def cluster_workers(scheduler: str) -> int:
    """Number of worker threads of the Dask cluster at ``scheduler`` (for the report)."""
    from dask.distributed import Client

    with Client(scheduler) as client:
        return int(sum(client.nthreads().values()))
