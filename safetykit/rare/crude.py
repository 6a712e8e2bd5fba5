"""Crude Monte Carlo of a failure probability, in the interface of the subset simulation.

Independent standard-normal draws, the fraction with ``g <= 0``, and the exact binomial
(Clopper-Pearson) interval: the reference the subset simulation is compared with
(docs/rare-events.md).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Iterator

import numpy as np
from scipy import stats

from safetykit.errors import DomainError
from safetykit.rare.batching import MapFunction, PerformanceFunction, check_options, check_values
from safetykit.results.rare import CRUDE_MONTE_CARLO, LevelRecord, RareEventResult

#: Latent points drawn and evaluated per call of the performance function by default.
DEFAULT_BATCH = 10_000


def crude_monte_carlo(
    g: PerformanceFunction,
    dim: int,
    n: int,
    rng: np.random.Generator,
    *,
    batch_size: int | None = DEFAULT_BATCH,
    map_fn: MapFunction | None = None,
) -> RareEventResult:
    """Estimate ``P(g(U) <= 0)``, ``U ~ N(0, I_dim)``, from ``n`` independent draws.

    Parameters
    ----------
    batch_size
        Points drawn and evaluated together (bounds memory at ``batch_size * dim``
        floats); ``None`` draws all ``n`` at once. The draws are in the same order for any
        value, so the result does not depend on it.
    map_fn
        Optional executor hook, ``map_fn(g, blocks)`` like :func:`map`, outputs in order;
        the blocks of ``batch_size`` draws are generated lazily as it consumes them.

    Returns
    -------
    RareEventResult
        ``probability = k / n``, ``cov = sqrt((1 - p) / (n p))`` (``inf`` if ``k = 0``),
        ``ci95`` the Clopper-Pearson interval, one level record (threshold 0).
    """
    check_options(dim, n, batch_size)
    step = n if batch_size is None else batch_size
    sizes = [min(step, n - start) for start in range(0, n, step)]
    # Drawn lazily, in order: the draws are the same whatever map_fn does with them, and a
    # block is held only until its output comes back (with a lazy map, one at a time).
    drawn: deque[np.ndarray] = deque()

    def draw() -> Iterator[np.ndarray]:
        for size in sizes:
            drawn.append(rng.standard_normal((size, dim)))
            yield drawn[-1]

    outputs = (g(u) for u in draw()) if map_fn is None else map_fn(g, draw())
    failed = []
    for values in outputs:
        u = drawn.popleft()
        failed.append(u[check_values(values, len(u)) <= 0.0])
    if len(failed) != len(sizes):
        raise DomainError(f"map_fn returned {len(failed)} outputs for {len(sizes)} blocks")
    failures = sum(len(block) for block in failed)
    probability = failures / n
    cov = math.sqrt((1.0 - probability) / (n * probability)) if failures else math.inf
    # cov_dof of the n indicators, in closed form: 2 n p (1 - p) / (1 - 2 p)^2, at most n - 1.
    spread = (1.0 - 2.0 * probability) ** 2
    dof = (
        math.inf
        if failures in (0, n)
        else min(n - 1.0, 2.0 * failures * (1.0 - probability) / spread)
        if spread > 0
        else n - 1.0
    )
    interval = stats.binomtest(failures, n).proportion_ci(confidence_level=0.95, method="exact")
    level = LevelRecord(
        level=0,
        threshold=0.0,
        conditional_probability=probability,
        probability=probability,
        cov=cov,
        gamma=0.0,
        acceptance_rate=None,
        scale=None,
        samples=n,
        evaluations=n,
    )
    return RareEventResult(
        method=CRUDE_MONTE_CARLO,
        probability=probability,
        cov=cov,
        ci95=(float(interval.low), float(interval.high)),
        ci_method="clopper-pearson",
        evaluations=n,
        levels=(level,),
        converged=True,
        dim=dim,
        samples_per_level=n,
        p0=None,
        failure_samples=np.concatenate(failed),
        cov_dof=dof,
    )
