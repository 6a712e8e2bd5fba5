"""Calling a batched performance function on a whole population, optionally in sub-batches.

The estimators never call the performance function one point at a time: every call gets a
population ``(n, dim)`` (all Markov chains advance one step together). ``map_fn`` is the hook
for an executor: any callable with the signature of the builtin :func:`map` (for example
``concurrent.futures.Executor.map``) that returns the outputs *in the order of its inputs*.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Sequence

import numpy as np

from safetykit.errors import DomainError, OptionError

#: ``g(u) -> values``: latent points ``(n, dim)`` to performance values ``(n,)``.
PerformanceFunction = Callable[[np.ndarray], np.ndarray]
#: ``map_fn(g, batches) -> outputs``, like :func:`map`: one output per batch, in order.
MapFunction = Callable[[PerformanceFunction, Iterable[np.ndarray]], Iterable[np.ndarray]]


def split_batches(u: np.ndarray, batch_size: int | None) -> Iterator[np.ndarray]:
    """Consecutive row blocks of ``u`` ``(n, dim)``, each of at most ``batch_size`` rows."""
    step = len(u) if batch_size is None else batch_size
    for start in range(0, len(u), max(step, 1)):
        yield u[start : start + step]


def evaluate(
    g: PerformanceFunction,
    u: np.ndarray,
    map_fn: MapFunction | None = None,
    batch_size: int | None = None,
) -> np.ndarray:
    """Performance values of a population, checked for shape and finiteness.

    Parameters
    ----------
    g
        Batched performance function, ``(n, dim) -> (n,)``; failure where ``g <= 0``.
    u
        ``(n, dim)`` latent points (standard normal coordinates).
    map_fn
        ``None`` calls ``g(u)`` once; otherwise ``map_fn(g, batches)`` with ``u`` split into
        row blocks of ``batch_size`` (order preserved, so results do not depend on it).
    batch_size
        Rows per block handed to ``map_fn``; ``None`` is one block.

    Returns
    -------
    numpy.ndarray
        ``(n,)`` float values.
    """
    if map_fn is None:
        values = np.asarray(g(u), dtype=float)
    else:
        blocks = list(split_batches(u, batch_size))
        parts = [
            check_values(part, len(block))
            for block, part in zip(blocks, map_fn(g, blocks), strict=True)
        ]
        values = np.concatenate(parts) if parts else np.empty(0)
    return check_values(values, len(u))


def check_values(values: np.ndarray, n: int) -> np.ndarray:
    """``values`` as a float array ``(n,)``; refuse another shape or a non-finite value.

    A column ``(n, 1)`` is accepted and flattened.
    """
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
