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
0.44. The coordinates may be split into blocks (for a robot: world placement and sensor
noise), each with its own ``lambda``, the chain moving one block per step in turn. All chains
advance one step together, so the performance function is called with a whole population
``(chains, dim)`` per step, never one point at a time.

The uncertainty of the estimate (docs/rare-events.md, "Reading the CoV"): two estimates of
the coefficient of variation and the lognormal interval built from them (:func:`lognormal_ci`,
:func:`lognormal_bounds`):

- :func:`chain_gamma`: Au & Beck's (2001) correlation factor of one level's chains, which
  gives each level's CoV; their quadrature sum treats the levels as independent.
- :func:`ancestral_cov`: the genealogical (Chan & Lai 2013; Lee & Whiteley 2018) estimate,
  which groups the final failures by the level-0 draw they descend from. It sees what the
  level-wise CoV cannot: the levels are correlated through their seeds, and a chain that
  cannot leave its seed's neighbourhood (the robot's world placement) keeps every later level
  tied to the few level-0 draws that started it.

A level whose chains cannot move (none moved, or too few distinct states), a threshold
that does not decrease, or ``max_levels`` end the run as not converged, with the reason.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats
from scipy.special import ndtri

from safetykit.errors import OptionError
from safetykit.rare.batching import (
    MapFunction,
    PerformanceFunction,
    check_blocks,
    check_options,
    evaluate,
)
from safetykit.results.rare import SUBSET_SIMULATION, LevelRecord, RareEventResult

log = logging.getLogger(__name__)

#: Acceptance rate the aCS scaling is steered to (Papaioannou et al. 2015).
TARGET_ACCEPTANCE = 0.44
#: Fewer level-0 draws than this under a level's threshold: the genealogy has collapsed.
MIN_ANCESTORS = 10
#: Offset of the log-ratio adaptation of ``lambda``: a step with no acceptance divides it by
#: (0.44 + 0.05) / 0.05 ~ 10 at the first update of a level, not by exp(0.44) ~ 1.6.
ADAPT_EPS = 0.05
#: Initial aCS scaling ``lambda`` at the first conditional level (Papaioannou et al. 2015).
INITIAL_SCALE = 0.6
#: A conditional level with fewer distinct states than this fraction of ``N`` has stalled.
MIN_DISTINCT = 0.1

#: ``progress(level, record)``, called once per finished level.
ProgressCallback = Callable[[int, LevelRecord], None]


@dataclass(frozen=True)
class _Population:
    """One level's samples in chain layout: row ``t * chains + c`` is step ``t`` of chain ``c``.

    ``u`` is ``(N, dim)``, ``g`` is ``(N,)``, ``ancestors`` ``(N,)`` the level-0 draw each
    descends from; ``acceptance``, ``scale``, ``moved`` (fraction of chains that moved) are
    ``None`` at level 0; ``scaling`` holds each block's aCS ``lambda`` for the next level.
    """

    u: np.ndarray
    g: np.ndarray
    chains: int
    scaling: tuple[float, ...]
    ancestors: np.ndarray
    acceptance: float | None = None
    scale: float | None = None
    moved: float | None = None
    evaluations: int | None = None
    block_acceptance: tuple[float, ...] | None = None


def conditional_sampling(
    g: PerformanceFunction,
    seeds: _Population,
    threshold: float,
    steps: int,
    rng: np.random.Generator,
    blocks: Sequence[np.ndarray],
    map_fn: MapFunction | None = None,
    batch_size: int | None = None,
    thin: int = 1,
) -> _Population:
    """Run one Markov chain per seed for ``steps`` states (seed included), all in lockstep.

    Parameters
    ----------
    seeds
        The ``chains`` seeds below ``threshold`` (``u``, ``g``, ``ancestors``) and the
        per-block ``lambda`` to start from (``scaling``); a candidate ``v`` is accepted iff
        ``g(v) <= threshold``.
    blocks
        Index arrays that partition the coordinates; move ``m`` (from 0) changes block ``m %
        len(blocks)`` only. Each block's ``lambda`` is adapted after each of its moves,
        ``lambda *= ((a + 0.05) / (0.44 + 0.05)) ** (1 / sqrt(i))`` at its ``i``-th update,
        ``a`` the move's acceptance rate (Papaioannou et al. 2015 use ``ln lambda += (a -
        0.44) / sqrt(i)``; docs/rare-events.md says why not). Each block move leaves the
        conditional distribution invariant, so their cycle does too.
    thin
        Moves per kept state (``(steps - 1) * thin`` calls of ``g``): ``thin = len(blocks)``
        moves every block once between kept states.
    """
    chains, dim = seeds.u.shape
    # Per-component spread of the seeds: a narrow direction (towards the failure domain)
    # gets proportionally smaller steps.
    spread = seeds.u.std(axis=0, ddof=1) if chains > 1 else np.ones(dim)
    u = np.empty((steps, chains, dim))
    values = np.empty((steps, chains))
    u[0], values[0] = seeds.u, seeds.g
    current, current_g = seeds.u.copy(), seeds.g.copy()
    scaling, updates, hits = list(seeds.scaling), [0] * len(blocks), [0] * len(blocks)
    moved = np.zeros(chains, dtype=bool)
    accepted, sigmas = 0, []
    for move in range((steps - 1) * thin):
        b = move % len(blocks)
        idx = blocks[b]
        sigma = np.minimum(scaling[b] * spread[idx], 1.0)
        rho = np.sqrt(1.0 - sigma * sigma)
        candidate = current.copy()
        candidate[:, idx] = rho * current[:, idx] + sigma * rng.standard_normal((chains, len(idx)))
        candidate_g = evaluate(g, candidate, map_fn, batch_size)
        accept = candidate_g <= threshold
        current = np.where(accept[:, None], candidate, current)
        current_g = np.where(accept, candidate_g, current_g)
        if (move + 1) % thin == 0:
            u[(move + 1) // thin], values[(move + 1) // thin] = current, current_g
        moved |= accept
        accepted += int(accept.sum())
        sigmas.append(float(sigma.mean()))
        updates[b] += 1
        hits[b] += int(accept.sum())
        rate = float(accept.mean())
        scaling[b] *= ((rate + ADAPT_EPS) / (TARGET_ACCEPTANCE + ADAPT_EPS)) ** (
            1.0 / math.sqrt(updates[b])
        )
    moves = chains * (steps - 1) * thin
    return _Population(
        u=u.reshape(steps * chains, dim),
        g=values.reshape(-1),
        chains=chains,
        acceptance=accepted / moves if moves else None,
        scale=float(np.mean(sigmas)) if sigmas else None,
        scaling=tuple(scaling),
        ancestors=np.tile(seeds.ancestors, steps),
        moved=float(moved.mean()),
        evaluations=moves,
        block_acceptance=tuple(
            h / (chains * max(n, 1)) for h, n in zip(hits, updates, strict=True)
        ),
    )


def level_shape(n_per_level: int, p0: float) -> tuple[int, int]:
    """``(chains, steps)`` of a level: ``chains = p0 * N`` seeds (a whole number >= 2 that
    divides ``N``, ``0 < p0 <= 0.5``, else :class:`OptionError`), ``steps = N / chains``."""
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
    blocks: Sequence[np.ndarray] | None = None,
    min_distinct: float = MIN_DISTINCT,
    min_ancestors: int = MIN_ANCESTORS,
    thin: int = 1,
    progress: ProgressCallback | None = None,
    map_fn: MapFunction | None = None,
    batch_size: int | None = None,
) -> RareEventResult:
    """Estimate ``P(g(U) <= 0)``, ``U ~ N(0, I_dim)``, by subset simulation with aCS chains.

    Parameters
    ----------
    g
        Batched performance function, continuous and deterministic in ``u`` (all randomness
        in ``u``); failure where ``g <= 0``.
    rng
        The only randomness (level-0 draws, seed choice, proposals): same generator state,
        same result, whatever ``map_fn`` and ``batch_size``.
    n_per_level, p0, max_levels
        Population ``N`` of every level (``p0 * N`` chains of ``1 / p0`` states), the target
        conditional probability, the levels at most, level 0 included (reaches about ``p0 **
        max_levels``).
    blocks, thin
        Index arrays partitioning ``range(dim)``, each moved with its own aCS scaling
        (``None``: one block), and the moves per kept state (:func:`conditional_sampling`).
    min_distinct
        A conditional level with fewer than ``min_distinct * N`` distinct states has
        stalled (copies of a few states its chains could not leave): not converged.
    min_ancestors
        A level whose samples below its threshold descend from fewer level-0 draws has
        collapsed onto them: the estimate and both CoVs would rest on that few independent
        draws (the genealogical CoV is then a floor of 1, not an estimate): not converged.
    progress, map_fn, batch_size
        ``progress(level, record)`` after each level; the executor hook
        (:func:`safetykit.rare.batching.evaluate`).

    Returns
    -------
    RareEventResult
        ``probability`` the product of the levels' conditional probabilities; ``cov`` the
        larger of the level-wise ``sqrt(sum_j (1 - P_j) / (N P_j) (1 + gamma_j))`` (Au &
        Beck 2001) and the genealogical estimate (:func:`ancestral_cov`); ``ci95``
        lognormal from ``cov`` (:func:`lognormal_ci`);
        ``evaluations = N + (levels - 1) (1 - p0) N thin``. Not converged: ``reason`` says why.
    """
    check_options(dim, n_per_level, batch_size)
    if max_levels < 1:
        raise OptionError(f"max_levels must be at least 1, got {max_levels}")
    if thin < 1:
        raise OptionError(f"thin must be at least 1, got {thin}")
    if not 0.0 <= min_distinct < 1.0:
        raise OptionError(f"min_distinct must be in [0, 1), got {min_distinct}")
    parts = check_blocks(blocks, dim)
    chains, steps = level_shape(n_per_level, p0)
    u0 = rng.standard_normal((n_per_level, dim))
    g0 = evaluate(g, u0, map_fn, batch_size)
    population = _Population(
        u0, g0, n_per_level, (INITIAL_SCALE,) * len(parts), np.arange(n_per_level)
    )
    records: list[LevelRecord] = []
    previous = math.inf
    while True:
        level = len(records)
        threshold = quantile_threshold(population.g, chains)
        reason = _stall(
            level, population, threshold, previous, max_levels, min_distinct, min_ancestors
        )
        final = threshold <= 0.0 or bool(reason)
        # A converged run's last level is the failure event; a stopped one keeps its own
        # threshold, so its records do not show the failure event reached.
        records.append(
            _record(level, 0.0 if final and not reason else threshold, population, records)
        )
        if progress is not None:
            progress(level, records[-1])
        log.debug("subset simulation level %d: %s", level, records[-1])
        if final:
            return _result(records, population, threshold, dim, p0, reason)
        seeds = _seeds(population, threshold, chains, rng)
        population = conditional_sampling(
            g, seeds, threshold, steps, rng, parts, map_fn, batch_size, thin
        )
        previous = threshold


def _stall(
    level: int,
    population: _Population,
    threshold: float,
    previous: float,
    max_levels: int,
    min_distinct: float,
    min_ancestors: int,
) -> str:
    """Why the run must stop before the failure event (or at it), or ``""``."""
    distinct = _distinct(population.u)
    below = population.g <= max(threshold, 0.0)
    ancestors = len(np.unique(population.ancestors[below]))
    if population.moved == 0.0:
        return f"no chain moved at level {level}"
    if level > 0 and distinct < min_distinct:
        return (
            f"only {distinct:.0%} of level {level}'s states are distinct (minimum "
            f"{min_distinct:.0%}): its chains are stuck"
        )
    if level > 0 and below.any() and ancestors < min_ancestors:
        return (
            f"the samples below level {level}'s threshold descend from {ancestors} "
            f"level-0 draws (minimum {min_ancestors}): the chains could not spread from "
            "their starts; an estimate would rest on that few independent draws"
        )
    if threshold <= 0.0:
        return ""
    if threshold >= previous:
        return f"the threshold did not decrease at level {level}: g has a plateau"
    if level == max_levels - 1:
        return f"max_levels={max_levels} reached above threshold 0 (last {threshold:.4g})"
    return ""


def _distinct(u: np.ndarray) -> float:
    """Fraction of distinct rows of ``u``, compared by a fixed projection (equal rows give
    equal values; distinct ones differ almost surely)."""
    key = u @ np.cos(np.arange(u.shape[1], dtype=float))
    return len(np.unique(key)) / len(key)


def _seeds(
    population: _Population, threshold: float, chains: int, rng: np.random.Generator
) -> _Population:
    """``chains`` samples below ``threshold`` (a random subset if ties give more)."""
    below = np.flatnonzero(population.g <= threshold)
    if len(below) > chains:
        below = np.sort(rng.choice(below, size=chains, replace=False))
    u, g = population.u[below], population.g[below]
    return _Population(u, g, len(below), population.scaling, population.ancestors[below])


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
        evaluations=n if population.evaluations is None else population.evaluations,
        moved=population.moved,
        distinct=_distinct(population.u),
        ancestors=len(np.unique(population.ancestors[hits])),
        block_acceptance=population.block_acceptance,
    )


def _result(
    records: list[LevelRecord],
    population: _Population,
    threshold: float,
    dim: int,
    p0: float,
    reason: str,
) -> RareEventResult:
    """Assemble the estimate; an unconverged run gets the empty statement ``(0, 1)``."""
    prior = records[-2].probability if len(records) > 1 else 1.0
    hits = population.g <= 0.0
    probability = prior * float(hits.mean())
    n0 = records[0].samples
    # The CoVs of this probability: a stopped run's last record is at its own threshold, so
    # its CoVs (diagnostics only) use that level's fraction below 0 instead.
    last = records[-1] if not reason else _record(records[-1].level, 0.0, population, records[:-1])
    levels = (*records[:-1], last)
    levelwise = math.sqrt(sum(r.cov**2 for r in levels)) if probability > 0 else math.inf
    ancestral = ancestral_cov(population.ancestors, hits, prior, n0)
    cov = max(levelwise, ancestral)
    # The lineages are the independent units (the level-0 draws): the CoV rests on them.
    dof = cov_dof(np.bincount(population.ancestors[hits], minlength=n0))
    converged = not reason
    # Not converged: no bound. P(g <= last threshold) bounds P(F) only as far as the chains
    # mixed, and on the simulator chains trapped in one lineage made it false (docs).
    ci95 = lognormal_ci(probability, cov, dof) if converged else (0.0, 1.0)
    if reason:
        log.warning("subset simulation not converged: %s", reason)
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
        samples_per_level=n0,
        p0=p0,
        failure_samples=population.u[hits],
        reason=reason,
        cov_levels=levelwise,
        cov_ancestral=ancestral,
        cov_dof=dof,
    )


# ----------------------------------------------------------------------------- uncertainty
def lognormal_ci(probability: float, cov: float, dof: float | None = None) -> tuple[float, float]:
    """95 % interval for ``p`` from an estimate taken as lognormal with mean ``p``, CoV ``cov``.

    ``ln p_hat ~ N(ln p - s^2 / 2, s^2)`` with ``s^2 = ln(1 + cov^2)``, inverted for ``p``:
    ``p_hat * exp(s^2 / 2 -+ q s)``. A product of level estimates is close to lognormal,
    and the interval stays positive and right-skewed as the estimate's distribution is. The
    quantile ``q`` is Student's t with ``dof`` degrees of freedom (:func:`cov_dof`: the CoV is
    estimated, not known), the normal 1.96 without.
    """
    return lognormal_bounds(probability, cov, 0.975, dof)


def lognormal_bounds(
    probability: float, cov: float, confidence: float, dof: float | None = None
) -> tuple[float, float]:
    """One-sided ``(lower, upper)`` bounds at ``confidence`` of the lognormal model of
    :func:`lognormal_ci`: ``p_hat * exp(s^2 / 2 -+ q_c s)``, ``q_c`` the ``confidence``
    quantile of Student's t with ``dof`` degrees of freedom (the CoV estimated from that many
    effective terms, :func:`cov_dof`), or of the standard normal when ``dof`` is ``None`` or
    infinite (a CoV taken as known)."""
    s2 = math.log1p(cov * cov)
    known = dof is None or not math.isfinite(dof)
    z = float(ndtri(confidence)) if known else float(stats.t.ppf(confidence, dof))
    s = math.sqrt(s2)
    centre = probability * math.exp(0.5 * s2)
    return centre * math.exp(-z * s), centre * math.exp(z * s)


def cov_dof(terms: np.ndarray) -> float:
    """Effective degrees of freedom of the CoV of a mean of the independent ``(n,)`` terms
    ``terms``: the variance estimate's own relative variance is ``(kappa - 1) / n`` with
    ``kappa`` the terms' kurtosis (not excess), that of a chi-square variance with ``nu`` =
    ``2 n / (kappa - 1)`` degrees of freedom (Satterthwaite's matching), at most ``n - 1``.

    Normal terms (kappa 3) give ``n - 1``, as Student's t has it; crude Monte Carlo
    indicators with ``k`` hits of ``n`` give ``2 n p (1 - p) / (1 - 2 p)^2``, about ``2 k``
    (a rare event's CoV rests on its few hits, not on ``n``). ``inf`` when the terms do not
    vary (nothing to estimate), ``nan`` with fewer than 2 terms."""
    x = np.asarray(terms, dtype=float)
    n = x.size
    if n < 2:
        return math.nan
    if np.all(x == x[0]):
        return math.inf
    d = x - x.mean()
    m2 = float(np.mean(d * d))
    kappa = float(np.mean(d**4)) / (m2 * m2)
    if kappa <= 1.0:
        return float(n - 1)
    return min(float(n - 1), 2.0 * n / (kappa - 1.0))


def chain_gamma(hits: np.ndarray) -> float:
    """Au & Beck's (2001) correlation factor of the indicators ``hits`` ``(steps, chains)``
    ``g <= b`` along the chains (row ``t`` the ``t``-th state of every chain, seeds in row 0).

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


def ancestral_cov(ancestors: np.ndarray, hits: np.ndarray, prior: float, n0: int) -> float:
    """CoV of ``p_hat`` from the genealogy of the final level (Chan & Lai 2013): ``ancestors``
    ``(N,)`` the level-0 draw (of ``n0``) each final-level sample descends from, ``hits``
    ``(N,)`` its failures ``g <= 0``, ``prior`` the earlier levels' product.

    Returns
    -------
    float
        ``p_hat = mean_a X_a`` exactly, with ``X_a = prior * F_a`` and ``F_a`` the failures
        descending from draw ``a``; the ``X_a`` are taken as independent (the level-0 draws
        are, and each lineage evolves by its own chains), so ``Var(p_hat) = sum_a (X_a -
        p_hat)^2 / (n0 (n0 - 1))``. ``inf`` without failures; 1 when all descend from one
        draw, which is what such an estimate is worth.
    """
    counts = np.bincount(ancestors[hits], minlength=n0).astype(float)
    x = prior * counts
    p = float(x.mean())
    if p <= 0.0 or n0 < 2:
        return math.inf
    return math.sqrt(float(np.sum((x - p) ** 2)) / (n0 * (n0 - 1))) / p
