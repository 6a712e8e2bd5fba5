"""Calling a batched performance function on a whole population, optionally in sub-batches.

The estimators never call the performance function one point at a time: every call gets a
population ``(n, dim)`` (all Markov chains advance one step together). ``map_fn`` is the hook
for an executor: any callable with the signature of the builtin :func:`map` (for example
``concurrent.futures.Executor.map``) that returns the outputs *in the order of its inputs*.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import numpy as np

from safetykit.errors import DomainError, OptionError

#: ``g(u) -> values``: latent points ``(n, dim)`` to performance values ``(n,)``.
PerformanceFunction = Callable[[np.ndarray], np.ndarray]
#: ``map_fn(g, batches) -> outputs``, like :func:`map`: one output per batch, in order.
MapFunction = Callable[[PerformanceFunction, Iterable[np.ndarray]], Iterable[np.ndarray]]


def evaluate(
    g: PerformanceFunction,
    u: np.ndarray,
    map_fn: MapFunction | None = None,
    batch_size: int | None = None,
) -> np.ndarray:
    """Performance values ``(n,)`` of the latent points ``u`` ``(n, dim)``, checked for shape
    and finiteness.

    Parameters
    ----------
    map_fn
        ``None`` calls ``g(u)`` once; otherwise ``map_fn(g, batches)`` with ``u`` split into
        row blocks of ``batch_size`` (``None``: one block; order preserved, so the values do
        not depend on it).
    """
    if map_fn is None:
        values = np.asarray(g(u), dtype=float)
    else:
        step = max(len(u) if batch_size is None else batch_size, 1)
        blocks = [u[start : start + step] for start in range(0, len(u), step)]
        parts = [
            check_values(part, len(block))
            for block, part in zip(blocks, map_fn(g, blocks), strict=True)
        ]
        values = np.concatenate(parts) if parts else np.empty(0)
    return check_values(values, len(u))


def check_values(values: np.ndarray, n: int) -> np.ndarray:
    """``values`` as a float array ``(n,)`` (a column ``(n, 1)`` is flattened); refuse
    another shape or a non-finite value."""
    values = np.asarray(values, dtype=float)
    values = values.reshape(-1) if values.ndim == 2 and values.shape[1] == 1 else values
    if values.shape != (n,):
        raise DomainError(
            f"the performance function returned shape {values.shape} for {n} points; "
            f"it must return one value per row, shape ({n},)"
        )
    if not np.all(np.isfinite(values)):
        raise DomainError(
            f"the performance function returned {int(np.sum(~np.isfinite(values)))} "
            "non-finite values; it must be finite everywhere for the levels to be defined"
        )
    return values


def check_options(dim: int, n: int, batch_size: int | None) -> None:
    """Refuse a latent dimension, sample size or batch size below 1."""
    if dim < 1:
        raise OptionError(f"the latent dimension must be at least 1, got {dim}")
    if n < 1:
        raise OptionError(f"the sample size must be at least 1, got {n}")
    if batch_size is not None and batch_size < 1:
        raise OptionError(f"batch_size must be at least 1 or None, got {batch_size}")


def check_blocks(blocks: Sequence[np.ndarray] | None, dim: int) -> list[np.ndarray]:
    """The blocks as index arrays, one block of all coordinates by default; refuse blocks that
    do not partition ``range(dim)`` (:class:`~safetykit.errors.OptionError`)."""
    if blocks is None:
        return [np.arange(dim)]
    out = [np.asarray(b, dtype=np.intp).reshape(-1) for b in blocks]
    flat = np.sort(np.concatenate(out)) if out else np.empty(0, np.intp)
    if any(len(b) == 0 for b in out) or not np.array_equal(flat, np.arange(dim)):
        raise OptionError(f"blocks must split the {dim} latent coordinates into non-empty parts")
    return out
