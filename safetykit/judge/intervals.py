"""The one home of the binomial and Poisson interval formulas the verdicts rest on.

One-sided exact bounds (Clopper-Pearson for a proportion, the chi-square form for a Poisson
mean) at a confidence ``c``, and the two-sided Wilson interval the model validation uses.
"""

from __future__ import annotations

from scipy import stats


def poisson_upper(count: float, confidence: float) -> float:
    """Exact one-sided upper bound of a Poisson mean given ``count`` events:
    ``chi2.ppf(c, 2 k + 2) / 2`` (``-ln(1 - c)`` for ``k = 0``); ``count`` may be fractional
    (an expected count, for planning)."""
    return float(stats.chi2.ppf(confidence, 2 * count + 2) / 2)


def poisson_lower(count: float, confidence: float) -> float:
    """Exact one-sided lower bound of a Poisson mean: ``chi2.ppf(1 - c, 2 k) / 2``, 0 at 0."""
    if count <= 0:
        return 0.0
    return float(stats.chi2.ppf(1 - confidence, 2 * count) / 2)


def clopper_pearson_lower(successes: float, trials: float, confidence: float) -> float:
    """Exact one-sided lower bound of a binomial proportion: ``beta.ppf(1 - c, k, n - k + 1)``."""
    if successes <= 0:
        return 0.0
    return float(stats.beta.ppf(1 - confidence, successes, trials - successes + 1))


def clopper_pearson_upper(successes: float, trials: float, confidence: float) -> float:
    """Exact one-sided upper bound of a binomial proportion: ``beta.ppf(c, k + 1, n - k)``."""
    if successes >= trials:
        return 1.0
    return float(stats.beta.ppf(confidence, successes + 1, trials - successes))


def wilson_interval(successes: int, episodes: int) -> tuple[float, float]:
    """Two-sided Wilson 95 % interval of a binomial proportion (scipy.stats.binomtest)."""
    ci = stats.binomtest(int(successes), int(episodes)).proportion_ci(0.95, method="wilson")
    return float(ci.low), float(ci.high)
