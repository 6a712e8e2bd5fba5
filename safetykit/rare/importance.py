"""Importance sampling with a cross-entropy Gaussian mixture (docs/rare-events.md).

The failure probability ``p = P(g(U) <= 0)``, ``U ~ N(0, I_dim)``, as an average of
likelihood-weighted indicators over draws from a shifted density. Only the coordinates in
``shift`` are shifted (for a robot: the errors a sensor carries through the whole episode);
the others keep their standard-normal law, so the weight ``phi(u_S) / h(u_S)`` involves those
few coordinates only and stays well behaved however many the others are.

1. **Cross-entropy levels** (Rubinstein 1999; with a Gaussian mixture, Kurtz and Song 2013;
   Geyer et al. 2019). Level ``j`` draws ``n_per_level`` points from the mixture ``h_j =
   sum_k pi_k N(m_k, I)`` on the shifted coordinates (``h_0 = phi``: crude Monte Carlo), sets
   the threshold ``b_j`` at the ``rho``-quantile of ``g`` (or 0, whichever is larger) and
   refits the mixture to the points below it, weighted by ``w = phi / h_j``
   (:func:`fit_mixture`: weighted EM, at most ``components`` means). That is the mixture
   closest in cross-entropy to the ideal density ``phi 1[g <= b_j] / P(g <= b_j)``; one
   component per part of a failure domain with several (a robot that can turn into either
   side). It stops when ``b_j`` reaches 0.
2. **Final stage.** ``n_final`` fresh points from the defensive mixture ``alpha phi + (1 -
   alpha) h`` (Hesterberg 1995), each component drawing its share of the points, each point
   weighted by the whole mixture (the balance heuristic; Owen and Zhou 2000): ``w = phi /
   (alpha phi + (1 - alpha) h) <= 1 / alpha``. The estimate ``mean(w 1[g <= 0])`` is
   unbiased for any ``h``; its variance is the stratified sample variance of independent
   draws (no chain correlation, no genealogy).

Only the final stage enters the estimate: the levels choose ``h`` and nothing else, so an
unlucky level costs efficiency, never bias. A run whose levels do not reach 0 (shifting
these coordinates does not lead to failure; it stops there, without a final stage), whose
final stage has too few failures for its variance to be estimated, or whose weights have a
heavy tail (:func:`pareto_tail`: failure then depends on coordinates not shifted, or on a
region the mixture missed, and the sample CoV understates the spread), is not converged.
"""

from __future__ import annotations

import logging
import math

import numpy as np
from scipy import special, stats

from safetykit.errors import OptionError
from safetykit.rare.batching import MapFunction, PerformanceFunction, check_options, evaluate
from safetykit.rare.subset import ProgressCallback, cov_dof, lognormal_ci, quantile_threshold
from safetykit.results.rare import IMPORTANCE_SAMPLING, LevelRecord, RareEventResult

log = logging.getLogger(__name__)

#: Share of the final stage drawn from the standard normal itself (the defensive mixture).
DEFENSIVE = 0.1
#: Fewer failures than this in the final stage: its variance estimate is not trusted.
MIN_FAILURES = 10
#: Cross-entropy levels whose threshold does not beat the best so far before the run stops.
PATIENCE = 3
#: Most mixture components, and the elite points each needs at least.
COMPONENTS = 4
MIN_POINTS = 50
#: A mixture component with a smaller share of the elite's weight is dropped.
MIN_SHARE = 0.02
#: Most EM iterations of a mixture fit.
EM_STEPS = 200
#: Largest Pareto shape of the weights' tail for a converged estimate (Vehtari et al. 2024).
MAX_TAIL = 0.7


def importance_sampling(
    g: PerformanceFunction,
    dim: int,
    rng: np.random.Generator,
    *,
    shift: np.ndarray | None = None,
    n_per_level: int = 1000,
    n_final: int = 2000,
    rho: float = 0.2,
    max_levels: int = 10,
    defensive: float = DEFENSIVE,
    components: int = COMPONENTS,
    min_failures: int = MIN_FAILURES,
    progress: ProgressCallback | None = None,
    map_fn: MapFunction | None = None,
    batch_size: int | None = None,
) -> RareEventResult:
    """Estimate ``P(g(U) <= 0)``, ``U ~ N(0, I_dim)``, by cross-entropy importance sampling.

    Parameters
    ----------
    g, rng, map_fn, batch_size
        As in :func:`~safetykit.rare.subset_simulation` (``g`` deterministic in ``u``).
    shift
        Indices of the coordinates whose mean is shifted; ``None`` shifts all of them.
    n_per_level, n_final
        Draws per cross-entropy level, and of the final stage (the only ones the estimate
        uses).
    rho
        Fraction of a level's draws below its threshold (the elite).
    defensive
        Share ``alpha`` of the final stage drawn from the standard normal (``0 <= alpha <
        1``; 0 is plain importance sampling with unbounded weights).
    components
        Most components of the mixture (:func:`fit_mixture`): a failure domain with several
        parts (a robot turning into either side) needs one per part.
    min_failures
        Fewest failures in the final stage for a converged estimate.
    progress
        ``progress(level, record)`` after each level and after the final stage.

    Returns
    -------
    RareEventResult
        ``method`` ``importance_sampling``; ``probability`` the final stage's weighted mean,
        ``cov`` its standard error over it, ``ci95`` lognormal from ``cov``; ``levels`` the
        cross-entropy levels then the final stage (threshold 0), each with the norm of its
        mean shift; ``failure_samples`` and ``failure_weights`` the final stage's failures
        and their weights (a weighted sample of ``U`` given failure).
    """
    check_options(dim, n_per_level, batch_size)
    check_options(dim, n_final, batch_size)
    if not 0.0 < rho <= 0.5 or round(rho * n_per_level) < 2:
        raise OptionError(f"rho must be in (0, 0.5] with rho * n_per_level >= 2, got {rho}")
    if not 0.0 <= defensive < 1.0:
        raise OptionError(f"defensive must be in [0, 1), got {defensive}")
    if max_levels < 1 or min_failures < 1 or components < 1:
        raise OptionError("max_levels, min_failures and components must be at least 1")
    idx = np.arange(dim) if shift is None else np.unique(np.asarray(shift, dtype=np.intp))
    if len(idx) == 0 or idx[0] < 0 or idx[-1] >= dim:
        raise OptionError(f"shift must name coordinates 0 to {dim - 1}, got {len(idx)} indices")
    elite = round(rho * n_per_level)
    means, shares = np.zeros((1, len(idx))), np.ones(1)
    records: list[LevelRecord] = []
    best, stale, reason = math.inf, 0, ""
    while True:
        level = len(records)
        u, w, parts = _draw(rng, n_per_level, dim, idx, means, shares)
        values = evaluate(g, u, map_fn, batch_size)
        threshold = max(quantile_threshold(values, elite), 0.0)
        below = values <= threshold
        records.append(_level_record(level, threshold, w * below, parts, means, records))
        if progress is not None:
            progress(level, records[-1])
        means, shares = fit_mixture(u[below][:, idx], w[below], components, rng)
        if threshold <= 0.0:
            break
        stale = 0 if threshold < best else stale + 1
        best = min(best, threshold)
        if stale >= PATIENCE:
            reason = (
                f"the cross-entropy thresholds stopped falling at {best:.4g} (levels "
                f"{level - PATIENCE + 1} to {level}): shifting these coordinates does not "
                "lead to failure"
            )
            break
        if level == max_levels - 1:
            reason = f"max_levels={max_levels} reached above threshold 0 (last {threshold:.4g})"
            break
    if reason:  # no final stage: its draws could not make the run converge
        return _result(u, w, parts, values, records, reason, dim, rho)
    # The final stage, from the defensive mixture.
    mix_means = np.vstack([np.zeros((1, len(idx))), means])
    mix_shares = np.concatenate([[defensive], (1.0 - defensive) * shares])
    u, w, parts = _draw(rng, n_final, dim, idx, mix_means, mix_shares)
    values = evaluate(g, u, map_fn, batch_size)
    failed = values <= 0.0
    tail = pareto_tail(w[failed])
    limit = min(1.0 - 1.0 / math.log10(n_final), MAX_TAIL)
    if failed.sum() < min_failures:
        reason = (
            f"the final stage has {int(failed.sum())} failures in {n_final} draws (minimum "
            f"{min_failures}): too few to estimate its variance"
        )
    elif tail > limit:
        reason = (
            f"the final stage's weights are heavy-tailed (Pareto shape {tail:.2f} > "
            f"{limit:.2f}): its CoV would understate the spread; failure depends on more "
            "than the shifted coordinates, or on a region the mixture missed"
        )
    records.append(_level_record(len(records), 0.0, w * failed, parts, means, records))
    if progress is not None:
        progress(records[-1].level, records[-1])
    return _result(u, w, parts, values, records, reason, dim, rho, tail)


def _draw(
    rng: np.random.Generator,
    n: int,
    dim: int,
    idx: np.ndarray,
    means: np.ndarray,
    shares: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``n`` points from the mixture ``sum_k shares_k N(means_k, I)`` on the coordinates
    ``idx`` (standard normal elsewhere), ``round(n shares_k)`` from component ``k``; their
    weights ``phi / h`` with ``h`` the mixture at the fractions actually drawn (the balance
    heuristic with a fixed allocation: unbiased), and each point's component."""
    counts = np.diff(np.round(np.cumsum(np.concatenate([[0.0], shares])) * n)).astype(int)
    parts = np.repeat(np.arange(len(shares)), counts)
    u = rng.standard_normal((n, dim))
    u[:, idx] += means[parts]
    log_ratio = special.logsumexp(_log_terms(u[:, idx], means, counts / n), axis=1)  # log(h / phi)
    return u, np.exp(-log_ratio), parts


def _log_terms(z: np.ndarray, means: np.ndarray, shares: np.ndarray) -> np.ndarray:
    """``log(shares_k N(z; means_k, I) / phi(z))`` for each row and component."""
    with np.errstate(divide="ignore"):
        return z @ means.T - 0.5 * np.sum(means**2, axis=1) + np.log(shares)


def fit_mixture(
    z: np.ndarray, w: np.ndarray, components: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Means and shares of the mixture of unit-covariance Gaussians that minimises the
    cross-entropy to the weighted sample ``(z, w)``: weighted EM (Kurtz and Song 2013; Geyer
    et al. 2019) from a weighted k-means++ start, at most ``components`` of them; a
    component whose share falls below :data:`MIN_SHARE` is dropped. One component is the
    weighted mean."""
    p = w / w.sum()
    k = max(1, min(components, len(z) // MIN_POINTS))
    means = z[[rng.choice(len(z), p=p)]]
    while len(means) < k:  # k-means++: the next start far from those chosen, by weight
        d2 = np.min(np.sum((z[:, None, :] - means[None]) ** 2, axis=2), axis=1) * p
        if d2.sum() <= 0:
            break
        means = np.vstack([means, z[rng.choice(len(z), p=d2 / d2.sum())]])
    shares = np.full(len(means), 1.0 / len(means))
    for _ in range(EM_STEPS):
        log_r = _log_terms(z, means, shares)
        r = np.exp(log_r - special.logsumexp(log_r, axis=1, keepdims=True)) * p[:, None]
        mass = r.sum(axis=0)
        keep = mass >= MIN_SHARE
        new = (r[:, keep].T @ z) / mass[keep, None]
        done = keep.all() and np.allclose(new, means, atol=1e-6)
        means, shares = new, mass[keep] / mass[keep].sum()
        if done:
            break
    return means, shares


def _level_record(
    level: int,
    threshold: float,
    x: np.ndarray,
    parts: np.ndarray,
    means: np.ndarray,
    records: list[LevelRecord],
) -> LevelRecord:
    """A level's record: ``x = w 1[g <= threshold]``, its mean the estimate of ``P(g <=
    threshold)`` (unbiased at every level, the mixture being fixed before the draws)."""
    n = len(x)
    p = float(x.mean())
    cov = _stratified_cov(x, parts, p)
    before = records[-1].probability if records else 1.0
    return LevelRecord(
        level=level,
        threshold=threshold,
        conditional_probability=p / before if before > 0 else 0.0,
        probability=p,
        cov=cov,
        gamma=0.0,
        acceptance_rate=None,
        scale=None,
        samples=n,
        evaluations=n,
        shift=float(np.max(np.linalg.norm(means, axis=1))),
    )


def _stratified_cov(x: np.ndarray, parts: np.ndarray, p: float) -> float:
    """CoV of ``mean(x)`` over independent strata ``parts`` of fixed sizes: ``sqrt(sum_k
    (n_k / n)^2 var_k / n_k) / p``."""
    n = len(x)
    var = 0.0
    for k in np.unique(parts):
        part = x[parts == k]
        if len(part) > 1:
            var += (len(part) / n) ** 2 * float(part.var(ddof=1)) / len(part)
    return math.sqrt(var) / p if p > 0 else math.inf


def _result(
    u: np.ndarray,
    w: np.ndarray,
    parts: np.ndarray,
    values: np.ndarray,
    records: list[LevelRecord],
    reason: str,
    dim: int,
    rho: float,
    tail: float | None = None,
) -> RareEventResult:
    """The result from the last draws (the final stage, or the last level of a run whose
    levels stopped above 0: its estimate of ``P(g <= 0)`` is then a diagnostic, no bound)."""
    failed = values <= 0.0
    x = w * failed
    probability = float(x.mean())
    cov = _stratified_cov(x, parts, probability)
    dof = cov_dof(x)  # the final stage's independent weighted indicators
    converged = not reason
    if reason:
        log.warning("importance sampling not converged: %s", reason)
    return RareEventResult(
        method=IMPORTANCE_SAMPLING,
        probability=probability,
        cov=cov,
        ci95=lognormal_ci(probability, cov, dof) if converged and probability > 0 else (0.0, 1.0),
        ci_method="lognormal",
        evaluations=sum(r.evaluations for r in records),
        levels=tuple(records),
        converged=converged,
        dim=dim,
        samples_per_level=records[0].samples,
        p0=rho,
        failure_samples=u[failed],
        failure_weights=w[failed],
        reason=reason,
        tail_index=tail,
        cov_dof=dof,
    )


def pareto_tail(weights: np.ndarray) -> float:
    """Shape ``k`` of a generalised Pareto fitted to the largest weights (the diagnostic of
    Pareto-smoothed importance sampling, Vehtari et al. 2024): the ``M = min(n / 5, 3
    sqrt(n))`` largest, as excesses over the next one, by maximum likelihood
    (:func:`scipy.stats.genpareto.fit`). ``k < 0.5``: finite variance, the CoV is reliable;
    ``k > 0.7``: the variance estimate is not. ``nan`` with fewer than 25 weights."""
    w = np.sort(np.asarray(weights, dtype=float))
    m = int(min(0.2 * len(w), 3.0 * math.sqrt(len(w))))
    if len(w) < 25 or m < 5:
        return math.nan
    excess = w[-m:] - w[-m - 1]
    if not np.any(excess > 0):
        return -math.inf
    shape, _, _ = stats.genpareto.fit(excess, floc=0.0)
    return float(shape)
