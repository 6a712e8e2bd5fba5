"""The rare-event bounds treat their CoV as estimated: Student t quantiles with the effective
degrees of freedom of :func:`safetykit.rare.subset.cov_dof` (docs/rare-events.md, "Reading
the CoV").

Sources of truth: the closed forms of the degrees of freedom (Bernoulli indicators, normal
terms), Student's t against the normal quantile, and a Monte Carlo coverage bound.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from safetykit.rare import crude_monte_carlo
from safetykit.rare.subset import cov_dof, lognormal_bounds


def test_cov_dof_of_indicators_is_the_bernoulli_closed_form():
    # k hits of n: m2 = p (1 - p), m4 = p (1 - p) (1 - 3 p + 3 p^2), so kappa - 1 =
    # (1 - 2 p)^2 / (p (1 - p)) and nu = 2 n p (1 - p) / (1 - 2 p)^2, about 2 k.
    n, k = 1000, 5
    p = k / n
    x = np.r_[np.ones(k), np.zeros(n - k)]
    assert cov_dof(x) == pytest.approx(2 * n * p * (1 - p) / (1 - 2 * p) ** 2, rel=1e-12)
    assert cov_dof(x) == pytest.approx(2 * k, rel=0.03)
    # crude Monte Carlo states the same closed form: g(u) = 2 - u_0 fails with Phi(-2).
    result = crude_monte_carlo(lambda u: 2.0 - u[:, 0], 1, 400, np.random.default_rng(3))
    hits = round(result.probability * 400)
    q = hits / 400
    assert result.cov_dof == pytest.approx(2 * 400 * q * (1 - q) / (1 - 2 * q) ** 2)


def test_cov_dof_limits():
    # Terms that do not vary leave nothing to estimate; two-point symmetric terms (kappa 1)
    # and any terms are capped at n - 1, Student's t of a mean.
    assert cov_dof(np.full(10, 0.3)) == math.inf
    assert cov_dof(np.array([-1.0, 1.0] * 5)) == 9
    assert math.isnan(cov_dof(np.array([1.0])))


def test_t_bounds_are_wider_than_the_known_cov_bounds_by_the_t_quantile():
    # ln of the bound is ln p + s^2 / 2 + q s: the t quantile replaces z.
    p, cov, c = 1e-4, 0.3, 0.95
    s = math.sqrt(math.log1p(cov**2))
    upper_z = lognormal_bounds(p, cov, c)[1]
    upper_t = lognormal_bounds(p, cov, c, 4.0)[1]
    assert math.log(upper_t / upper_z) == pytest.approx(
        (stats.t.ppf(c, 4) - stats.norm.ppf(c)) * s, rel=1e-12
    )
    assert lognormal_bounds(p, cov, c, math.inf) == lognormal_bounds(p, cov, c)


def test_an_estimated_cov_needs_the_t_quantile_to_cover():
    # Mean of 5 normal terms (mean 1, sd 0.2) with the CoV estimated from them: the one-sided
    # 95 % lognormal bound with the normal quantile covers about 0.93 (20,000 replications:
    # 0.928; the plain normal bound of a t-distributed mean covers P(T_4 <= 1.645) = 0.91), with
    # t at cov_dof (4 here) about 0.96. Over 400 replications the t count is below 0.93 x 400
    # only 3.3 sd under its mean (p < 1e-3), and the normal count never exceeds it (its
    # bound is smaller in every replication), falling short in expectation by 14.
    rng = np.random.default_rng(23)
    x = rng.normal(1.0, 0.2, (400, 5))
    mean = x.mean(axis=1)
    cov = x.std(axis=1, ddof=1) / math.sqrt(5) / mean
    known = np.array([lognormal_bounds(m, v, 0.95)[1] for m, v in zip(mean, cov, strict=True)])
    estimated = np.array(
        [lognormal_bounds(m, v, 0.95, cov_dof(t))[1] for m, v, t in zip(mean, cov, x, strict=True)]
    )
    assert np.all(estimated >= known)
    assert np.mean(estimated >= 1.0) >= 0.93
    assert np.sum(known >= 1.0) < np.sum(estimated >= 1.0)
