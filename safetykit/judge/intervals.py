"""The one home of the binomial and Poisson interval formulas the verdicts rest on.

One-sided exact bounds (Clopper-Pearson for a proportion, the chi-square form for a Poisson
mean) at a confidence ``c``, the burst-aware bounds of a collision rate (colliding episodes
times the mean burst size), and the two-sided Wilson interval the model validation uses.
"""

from __future__ import annotations

import math

import numpy as np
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


def burst_mean_bounds(bursts: np.ndarray, confidence: float) -> tuple[float, float]:
    """One-sided ``(lower, upper)`` bounds at ``confidence`` of the mean burst size, the mean
    collision count of an episode with at least one, from the ``(k,)`` counts ``bursts`` of
    the colliding episodes: Student's t, ``mean -/+ t_{k-1, c} s / sqrt(k)``, the lower end
    at least 1 (a colliding episode has at least one collision). One burst: ``(1, b)``, its
    size standing for the mean (there is no spread to estimate); none: ``(1, 1)``."""
    k = int(bursts.size)
    if k == 0:
        return 1.0, 1.0
    mean = float(bursts.mean())
    if k == 1:
        return 1.0, mean
    half = float(stats.t.ppf(confidence, k - 1)) * float(bursts.std(ddof=1)) / math.sqrt(k)
    return max(1.0, mean - half), mean + half


def burst_rate_bounds(
    colliding: int, episodes: int, burst: tuple[float, float], confidence: float
) -> tuple[float, float]:
    """One-sided ``(lower, upper)`` bounds at ``confidence`` of the mean collisions per
    episode when collisions come in bursts (docs/results.md, ``criteria``): the episodes are
    the independent units, the rate is ``P(collision in an episode) x E[burst size]``, and
    the bounds are the product of the Clopper-Pearson bounds of ``colliding`` of
    ``episodes`` and the bounds ``burst`` of the mean burst size
    (:func:`burst_mean_bounds`), each at ``1 - (1 - c) / 2`` (Bonferroni: both hold together
    with probability at least ``c``). With no colliding episode there is no burst to size:
    the upper bound is the Clopper-Pearson bound at ``c`` itself of colliding episodes (the
    rule of three on episodes, about ``3 / n``), one collision each; the lower bound 0."""
    if colliding <= 0:
        return 0.0, clopper_pearson_upper(0, episodes, confidence)
    each = 1.0 - (1.0 - confidence) / 2.0
    low = clopper_pearson_lower(colliding, episodes, each) * burst[0]
    high = clopper_pearson_upper(colliding, episodes, each) * burst[1]
    return low, high
