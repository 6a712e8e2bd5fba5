"""The uncertainty of a subset-simulation estimate (docs/rare-events.md, "Reading the CoV").

Two estimates of the coefficient of variation and the lognormal interval built from it:

- :func:`chain_gamma`: Au & Beck's (2001) correlation factor of one level's chains, which
  gives each level's CoV; their quadrature sum treats the levels as independent.
- :func:`ancestral_cov`: the genealogical (Chan & Lai 2013; Lee & Whiteley 2018) estimate,
  which groups the final failures by the level-0 draw they descend from. It sees what the
  level-wise CoV cannot: the levels are correlated through their seeds, and a chain that
  cannot leave its seed's neighbourhood (the robot's world placement) keeps every later level
  tied to the few level-0 draws that started it.
"""

from __future__ import annotations

import math

import numpy as np

#: Standard normal quantile of a two-sided 95 % interval.
Z95 = 1.959963984540054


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


def ancestral_cov(ancestors: np.ndarray, hits: np.ndarray, prior: float, n0: int) -> float:
    """CoV of ``p_hat`` from the genealogy of the final level (Chan & Lai 2013).

    Parameters
    ----------
    ancestors
        ``(N,)`` index of the level-0 draw each final-level sample descends from.
    hits
        ``(N,)`` failure indicators ``g <= 0`` of the final level.
    prior
        Product of the earlier levels' conditional probabilities.
    n0
        Level-0 population size.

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
