"""Subset simulation in a standard-normal latent space (docs/rare-events.md).

Au & Beck (2001): the small failure probability ``P(g(U) <= 0)``, ``U ~ N(0, I_dim)``, is a
product of larger conditional probabilities ``P(g <= b_j | g <= b_{j-1})`` over adaptive
thresholds ``b_1 > b_2 > ... > 0``, each set at the ``p0``-quantile of a population. Level 0
is crude Monte Carlo; each later level runs Markov chains from the previous level's samples
below its threshold (the seeds), so its population is distributed as ``U`` conditional on
``g(U) <= b_j``.

The Markov chains use the adaptive conditional sampling (aCS) of Papaioannou et al. (2015):
the proposal ``v = rho * u + sigma * xi`` (component-wise ``rho = sqrt(1 - sigma^2)``) is
reversible with respect to the standard normal, so the only rejection is ``g(v) > b_j``, and
``sigma = min(lambda * seed spread, 1)`` with ``lambda`` steered towards an acceptance rate of
0.44. All chains advance one step together, so the performance function is called with a
whole population ``(chains, dim)`` per step, never one point at a time.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from safetykit.errors import OptionError
from safetykit.rare.batching import MapFunction, PerformanceFunction, check_options, evaluate
from safetykit.results.rare import SUBSET_SIMULATION, LevelRecord, RareEventResult

log = logging.getLogger(__name__)

#: Standard normal quantile of a two-sided 95 % interval.
Z95 = 1.959963984540054
#: Acceptance rate the aCS scaling is steered to (Papaioannou et al. 2015).
TARGET_ACCEPTANCE = 0.44
#: Initial aCS scaling ``lambda`` at the first conditional level (Papaioannou et al. 2015).
INITIAL_SCALE = 0.6

#: ``progress(level, record)``, called once per finished level.
ProgressCallback = Callable[[int, LevelRecord], None]


@dataclass(frozen=True)
class _Population:
    """One level's samples in chain layout: row ``t * chains + c`` is step ``t`` of chain ``c``.

    ``u`` is ``(N, dim)``, ``g`` is ``(N,)``; ``acceptance``, ``scale`` are ``None`` at level
    0, ``scaling`` is the aCS ``lambda`` the next level starts from.
    """

    u: np.ndarray
    g: np.ndarray
    chains: int
    acceptance: float | None
    scale: float | None
    scaling: float


def lognormal_ci(probability: float, cov: float) -> tuple[float, float]:
    """95 % interval for ``p`` from an estimate taken as lognormal with mean ``p``, CoV ``cov``.

    ``ln p_hat ~ N(ln p - s^2 / 2, s^2)`` with ``s^2 = ln(1 + cov^2)``, inverted for ``p``:
    ``p_hat * exp(s^2 / 2 -+ 1.96 s)``. A product of level estimates is close to lognormal,
    and the interval stays positive and right-skewed as the estimate's distribution is.
    """
    s2 = math.log1p(cov * cov)
    s = math.sqrt(s2)
    centre = probability * math.exp(0.5 * s2)
    return centre * math.exp(-Z95 * s), centre * math.exp(Z95 * s)


def lognormal_bounds(probability: float, cov: float, confidence: float) -> tuple[float, float]:
    """One-sided ``(lower, upper)`` bounds at ``confidence`` of the lognormal model of
    :func:`lognormal_ci`: ``p_hat * exp(s^2 / 2 -+ z_c s)``, ``z_c = Phi^-1(confidence)``."""
    from scipy.special import ndtri

    s2 = math.log1p(cov * cov)
    s, z = math.sqrt(s2), float(ndtri(confidence))
    centre = probability * math.exp(0.5 * s2)
    return centre * math.exp(-z * s), centre * math.exp(z * s)


def chain_gamma(hits: np.ndarray) -> float:
    """Au & Beck's (2001) correlation factor of the indicator along the chains.

    Parameters
    ----------
    hits
        ``(steps, chains)`` indicators ``g <= b`` of the level's samples, row ``t`` the
        ``t``-th state of every chain (seeds in row 0).

    Returns
    -------
    float
        ``gamma = 2 sum_{k=1}^{L-1} (1 - k / L) rho(k)``, ``L = steps``, with ``rho(k)`` the
        indicator's lag-``k`` correlation pooled over chains; ``Var(P_hat) = P (1 - P) / N *
        (1 + gamma)``. Clipped at 0 (a negative value is sampling noise and would claim
        better than independent sampling), and 0 when every indicator is equal.
    """
    steps, chains = hits.shape
    x = hits.astype(float)
    p = float(x.mean())
    r0 = p * (1.0 - p)
    if steps < 2 or r0 <= 0.0:
        return 0.0
    total = steps * chains
    gamma = 0.0
    for k in range(1, steps):
        rk = float(np.sum(x[:-k] * x[k:])) / (total - k * chains) - p * p
        gamma += 2.0 * (1.0 - k / steps) * rk / r0
    return max(gamma, 0.0)


def conditional_sampling(
    g: PerformanceFunction,
    seeds_u: np.ndarray,
    seeds_g: np.ndarray,
    threshold: float,
    steps: int,
    rng: np.random.Generator,
    scaling: float,
    map_fn: MapFunction | None = None,
    batch_size: int | None = None,
) -> _Population:
    """Run one Markov chain per seed for ``steps`` states (seed included), all in lockstep.

    Parameters
    ----------
    g
        Batched performance function, ``(chains, dim) -> (chains,)``.
    seeds_u, seeds_g
        ``(chains, dim)`` seeds below ``threshold`` and their ``(chains,)`` values.
    threshold
        The level ``b``: a candidate is accepted iff ``g(v) <= b``.
    steps
        States per chain ``L``, seed included (``steps - 1`` calls of ``g``).
    rng
        Source of the proposals.
    scaling
        aCS ``lambda`` to start from; adapted after every step by
        ``ln lambda += (acceptance - 0.44) / sqrt(step)`` (Papaioannou et al. 2015).
    map_fn, batch_size
        Executor hook, see :func:`safetykit.rare.batching.evaluate`.

    Returns
    -------
    _Population
        ``steps * chains`` samples in chain layout, the acceptance rate, mean ``sigma``,
        and the adapted ``lambda``.
    """
    chains, dim = seeds_u.shape
    # Per-component spread of the seeds: a narrow direction (towards the failure domain)
    # gets proportionally smaller steps.
    spread = seeds_u.std(axis=0, ddof=1) if chains > 1 else np.ones(dim)
    u = np.empty((steps, chains, dim))
    values = np.empty((steps, chains))
    u[0], values[0] = seeds_u, seeds_g
    accepted, sigmas = 0, []
    for t in range(1, steps):
        sigma = np.minimum(scaling * spread, 1.0)
        rho = np.sqrt(1.0 - sigma * sigma)
        candidate = rho * u[t - 1] + sigma * rng.standard_normal((chains, dim))
        candidate_g = evaluate(g, candidate, map_fn, batch_size)
        accept = candidate_g <= threshold
        u[t] = np.where(accept[:, None], candidate, u[t - 1])
        values[t] = np.where(accept, candidate_g, values[t - 1])
        accepted += int(accept.sum())
        sigmas.append(float(sigma.mean()))
        scaling = math.exp(
            math.log(scaling) + (float(accept.mean()) - TARGET_ACCEPTANCE) / math.sqrt(t)
        )
    moves = chains * (steps - 1)
    return _Population(
        u=u.reshape(steps * chains, dim),
        g=values.reshape(-1),
        chains=chains,
        acceptance=accepted / moves if moves else None,
        scale=float(np.mean(sigmas)) if sigmas else None,
        scaling=scaling,
    )


def level_shape(n_per_level: int, p0: float) -> tuple[int, int]:
    """``(chains, steps)`` of a level: ``chains = p0 * N`` seeds, ``steps = N / chains``.

    Raises :class:`~safetykit.errors.OptionError` unless ``0 < p0 <= 0.5`` and ``p0 * N`` is
    a whole number of at least 2 that divides ``N``.
    """
    chains = round(p0 * n_per_level)
    if not 0.0 < p0 <= 0.5 or chains < 2 or abs(p0 * n_per_level - chains) > 1e-9:
        raise OptionError(
            f"p0 * n_per_level must be a whole number of seeds >= 2 with 0 < p0 <= 0.5, "
            f"got p0={p0}, n_per_level={n_per_level}"
        )
    if n_per_level % chains:
        raise OptionError(
            f"n_per_level={n_per_level} must be a multiple of its {chains} seeds (1 / p0 "
            "states per chain)"
        )
    return chains, n_per_level // chains


def quantile_threshold(values: np.ndarray, chains: int) -> float:
    """The level threshold: midway between the ``chains``-th and next smallest of ``values``."""
    ordered = np.partition(values, (chains - 1, chains))
    return 0.5 * float(ordered[chains - 1] + ordered[chains])


def subset_simulation(
    g: PerformanceFunction,
    dim: int,
    rng: np.random.Generator,
    *,
    n_per_level: int = 2000,
    p0: float = 0.1,
    max_levels: int = 10,
    progress: ProgressCallback | None = None,
    map_fn: MapFunction | None = None,
    batch_size: int | None = None,
) -> RareEventResult:
    """Estimate ``P(g(U) <= 0)``, ``U ~ N(0, I_dim)``, by subset simulation with aCS chains.

    Parameters
    ----------
    g
        Batched performance function, ``(n, dim) -> (n,)``, continuous in ``u``; failure
        where ``g <= 0``. It must be deterministic in ``u`` (all randomness in ``u``).
    dim
        Dimension of the latent space.
    rng
        The only randomness (level-0 draws, seed choice, proposals): same generator state,
        same result, whatever ``map_fn`` and ``batch_size``.
    n_per_level
        Population ``N`` of every level; ``p0 * N`` chains of ``1 / p0`` states each.
    p0
        Target conditional probability of the intermediate levels.
    max_levels
        Levels at most, level 0 included (reaches about ``p0 ** max_levels``).
    progress
        ``progress(level, record)`` after each level (for a progress display).
    map_fn, batch_size
        Executor hook: ``map_fn(g, blocks)`` like :func:`map` (outputs in input order) over
        row blocks of ``batch_size``; see :func:`safetykit.rare.batching.evaluate`.

    Returns
    -------
    RareEventResult
        ``probability`` the product of the levels' conditional probabilities, ``cov`` from
        ``cov^2 = sum_j (1 - P_j) / (N P_j) (1 + gamma_j)`` (Au & Beck 2001; level
        estimates taken as uncorrelated), ``ci95`` lognormal from ``cov``
        (:func:`lognormal_ci`), ``evaluations = N + (levels - 1) (1 - p0) N``.
    """
    check_options(dim, n_per_level, batch_size)
    if max_levels < 1:
        raise OptionError(f"max_levels must be at least 1, got {max_levels}")
    chains, steps = level_shape(n_per_level, p0)
    u0 = rng.standard_normal((n_per_level, dim))
    population = _Population(u0, evaluate(g, u0, map_fn, batch_size), n_per_level, None, None,
                             INITIAL_SCALE)  # fmt: skip
    records: list[LevelRecord] = []
    previous = math.inf
    while True:
        level = len(records)
        threshold = quantile_threshold(population.g, chains)
        final = threshold <= 0.0 or level == max_levels - 1 or threshold >= previous
        records.append(_record(level, 0.0 if final else threshold, population, records))
        if progress is not None:
            progress(level, records[-1])
        log.debug("subset simulation level %d: %s", level, records[-1])
        if final:
            return _result(records, population, threshold, dim, p0)
        seeds = _seeds(population, threshold, chains, rng)
        population = conditional_sampling(g, population.u[seeds], population.g[seeds],
                                          threshold, steps, rng, population.scaling, map_fn,
                                          batch_size)  # fmt: skip
        previous = threshold


def _seeds(
    population: _Population, threshold: float, chains: int, rng: np.random.Generator
) -> np.ndarray:
    """Indices of ``chains`` samples below ``threshold`` (a random subset if ties give more)."""
    below = np.flatnonzero(population.g <= threshold)
    if len(below) > chains:
        below = np.sort(rng.choice(below, size=chains, replace=False))
    return below


def _record(
    level: int, threshold: float, population: _Population, records: list[LevelRecord]
) -> LevelRecord:
    """The :class:`LevelRecord` of a population against ``threshold`` (0 at the final level)."""
    n = len(population.g)
    hits = population.g <= threshold
    p = float(hits.mean())
    gamma = 0.0 if level == 0 else chain_gamma(hits.reshape(-1, population.chains))
    cov = math.sqrt((1.0 - p) / (n * p) * (1.0 + gamma)) if p > 0 else math.inf
    before = records[-1].probability if records else 1.0
    return LevelRecord(
        level=level,
        threshold=threshold,
        conditional_probability=p,
        probability=before * p,
        cov=cov,
        gamma=gamma,
        acceptance_rate=population.acceptance,
        scale=population.scale,
        samples=n,
        evaluations=n if level == 0 else n - population.chains,
    )


def _result(
    records: list[LevelRecord], population: _Population, threshold: float, dim: int, p0: float
) -> RareEventResult:
    """Assemble the estimate; an unconverged run gets the interval ``(0, bound)``."""
    probability = records[-1].probability
    cov = math.sqrt(sum(r.cov**2 for r in records)) if probability > 0 else math.inf
    converged = threshold <= 0.0
    if converged:
        ci95 = lognormal_ci(probability, cov)
    else:
        # F = {g <= 0} lies inside {g <= threshold} (threshold > 0): bound P(F) by that.
        bound = _record(records[-1].level, threshold, population, records[:-1])
        bound_cov = math.sqrt(sum(r.cov**2 for r in (*records[:-1], bound)))
        ci95 = (0.0, lognormal_ci(bound.probability, bound_cov)[1])
        log.warning(
            "subset simulation stopped at level %d before the failure event (threshold "
            "%.4g > 0): max_levels reached or g has a plateau; only the upper bound %.3g holds",
            records[-1].level, threshold, ci95[1],
        )  # fmt: skip
    return RareEventResult(
        method=SUBSET_SIMULATION,
        probability=probability,
        cov=cov,
        ci95=ci95,
        ci_method="lognormal",
        evaluations=sum(r.evaluations for r in records),
        levels=tuple(records),
        converged=converged,
        dim=dim,
        samples_per_level=records[0].samples,
        p0=p0,
        failure_samples=population.u[population.g <= 0.0],
    )
