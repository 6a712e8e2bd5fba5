"""Cross-entropy importance sampling (safetykit.rare.importance) against closed forms.

Sources of truth: the linear limit state ``g(u) = beta - a.u`` with unit ``a`` in 100
standard-normal dimensions, ``P(g <= 0) = Phi(-beta)`` exactly; and its split form
``beta - (c z + sqrt(1 - c^2) w)``, ``z`` a unit combination of the 5 shifted coordinates,
``w`` of the 95 others, still standard normal, so still ``Phi(-beta)`` whatever ``c``: the
robot's case of a failure driven mostly, not only, by the few persistent coordinates. Checks
over seeds use binomial margins that hold for almost any seed set. The module runs in
seconds (the performance functions cost nothing).
"""

from __future__ import annotations

import concurrent.futures
import math

import numpy as np
import pytest
from scipy.stats import binom, norm

from safetykit.errors import OptionError
from safetykit.rare import importance_sampling
from safetykit.rare.importance import fit_mixture

DIM = 100
SHIFTED = np.arange(5)
A = np.linspace(1.0, 2.0, DIM) / np.linalg.norm(np.linspace(1.0, 2.0, DIM))
Z_DIR = np.linspace(1.0, 3.0, 5) / np.linalg.norm(np.linspace(1.0, 3.0, 5))
W_DIR = np.ones(DIM - 5) / math.sqrt(DIM - 5)
SEEDS = range(20)


def linear(beta: float):
    return lambda u: beta - u @ A


def split(beta: float, c: float):
    """Failure driven by the 5 shifted coordinates with weight ``c``, the rest ``sqrt(1-c^2)``."""
    return lambda u: beta - (c * (u[:, :5] @ Z_DIR) + math.sqrt(1 - c * c) * (u[:, 5:] @ W_DIR))


@pytest.mark.slow
def test_shifting_all_100_coordinates_is_mostly_refused():
    """A mixture fitted from 100 elite draws in 100 dimensions is noisy, and the weights'
    tail heavy: 17 of 20 runs at Phi(-4) were refused by the Pareto check (the others read
    0.36 to 0.84 of the exact value). Fewer than 8 of 20 refused has probability below 0.3 % even at
    a rate of 14/20. The many-coordinate case is subset simulation's (test_rare.py)."""
    runs = [importance_sampling(linear(4.0), DIM, np.random.default_rng(s)) for s in SEEDS]
    refused = [r for r in runs if not r.converged]
    assert len(refused) >= 8 and binom.cdf(7, 20, 0.7) < 0.003
    assert all(r.reason and r.ci95 == (0.0, 1.0) for r in refused)


@pytest.fixture(scope="module")
def driven_runs():
    """Twenty runs at p = 1e-5 with the failure driven by the 5 shifted coordinates (c = 1)."""
    return [
        importance_sampling(split(4.265, 1.0), DIM, np.random.default_rng(s), shift=SHIFTED)
        for s in SEEDS
    ]


@pytest.mark.slow
def test_shifted_failure_is_unbiased_cheap_and_its_cov_honest(driven_runs):
    p = norm.cdf(-4.265)
    estimates = np.array([r.probability for r in driven_runs])
    assert all(r.converged for r in driven_runs)
    cov = np.mean([r.cov for r in driven_runs])
    # The mean of 20 estimates is within 3 of its standard errors of the exact value.
    assert abs(estimates.mean() / p - 1.0) < 3 * cov / math.sqrt(len(estimates))
    # The reported CoV matches the spread (a sample CoV of 20 is within +-40 % at 99.9 %).
    spread = estimates.std(ddof=1) / estimates.mean()
    assert 0.6 < spread / cov < 1.4, (spread, cov)
    # 95 % intervals: fewer than 16 of 20 covering has probability < 0.3 %.
    covered = sum(r.ci95[0] <= p <= r.ci95[1] for r in driven_runs)
    assert covered >= 16 and binom.cdf(15, 20, 0.95) < 0.003
    # The target: CoV <= 0.3 at 1e-5 with at most 1 % of crude Monte Carlo's draws.
    for r in driven_runs:
        assert r.cov <= 0.3 and r.evaluations <= 0.01 * (1 - p) / (p * r.cov**2)


@pytest.mark.slow
def test_weighted_failures_give_conditional_means(driven_runs):
    """E[z | failure] = phi(beta) / Phi(-beta) for the standard-normal projection z."""
    r = driven_runs[0]
    u, w = r.failure_samples, r.failure_weights
    exact = norm.pdf(4.265) / norm.cdf(-4.265)
    assert abs(np.average(u[:, :5] @ Z_DIR, weights=w) - exact) < 0.05 * exact
    assert len(w) == len(u) and np.all(w > 0) and np.all(w <= 1 / 0.1 + 1e-12)


@pytest.mark.slow
def test_failure_partly_outside_the_shift_is_flagged_as_heavy_tailed():
    """c = 0.8: the weights' tail is heavy and the mixture's levels wander; the checks refuse
    most runs (40 of 40 measured by benchmarks/rare_event.py --importance, 36 of 40 at rho
    0.1; fewer than 10 of 20 has probability below 0.4 % even at a rate of 30 / 40)."""
    runs = [
        importance_sampling(split(4.265, 0.8), DIM, np.random.default_rng(s), shift=SHIFTED)
        for s in SEEDS
    ]
    refused = [r for r in runs if not r.converged]
    assert len(refused) >= 10 and binom.cdf(9, 20, 30 / 40) < 0.005
    assert all(r.ci95 == (0.0, 1.0) and r.reason for r in refused)
    heavy = [r for r in refused if "heavy-tailed" in r.reason]
    assert all(r.tail_index > 0.7 for r in heavy)


def two_sided(beta: float):
    """Failure when either of two orthogonal unit projections of the 5 shifted coordinates
    exceeds ``beta`` (a robot turning into either side): ``p = 1 - (1 - Phi(-beta))^2``."""
    a = np.zeros(DIM)
    a[:5] = Z_DIR
    b = np.zeros(DIM)
    b[:5] = [3.0, -1.0, 0.5, -2.0, 1.0]
    b -= (b @ a) * a
    b /= np.linalg.norm(b)
    return lambda u: beta - np.maximum(u @ a, u @ b)


@pytest.mark.slow
def test_two_failure_regions_need_two_components():
    """One Gaussian finds one region and reports half the probability with a confident CI
    (0 of 19 covering in a measurement at rho 0.1), or sits between the two and never
    reaches failure; the mixture finds both."""
    p = 1.0 - (1.0 - norm.cdf(-4.5)) ** 2
    for rho in (0.1, 0.2):
        one = importance_sampling(
            two_sided(4.5), DIM, np.random.default_rng(0), shift=SHIFTED, components=1, rho=rho
        )
        assert (one.converged and one.ci95[1] < p) or not one.converged
    runs = [
        importance_sampling(two_sided(4.5), DIM, np.random.default_rng(s), shift=SHIFTED)
        for s in range(10)
    ]
    assert all(r.converged for r in runs)
    # 95 % intervals: fewer than 8 of 10 covering has probability < 1.2 %.
    assert sum(r.ci95[0] <= p <= r.ci95[1] for r in runs) >= 8
    assert abs(np.mean([r.probability for r in runs]) / p - 1.0) < 0.1


def test_mixture_fit_recovers_separated_means():
    rng = np.random.default_rng(3)
    centres = np.array([[4.0, 0.0, 0.0], [0.0, -4.0, 1.0]])
    z = np.vstack(
        [rng.standard_normal((300, 3)) + centres[0], rng.standard_normal((100, 3)) + centres[1]]
    )
    means, shares = fit_mixture(z, np.ones(len(z)), 2, np.random.default_rng(0))
    assert shares.sum() == pytest.approx(1.0)
    # Each centre has a fitted mean within 0.5 (standard errors ~0.06 and 0.1), shares 3:1
    # (binomial sd of 300 in 400: 0.02).
    for centre, share in zip(centres, (0.75, 0.25), strict=True):
        near = np.linalg.norm(means - centre, axis=1) < 0.5
        assert near.sum() == 1 and shares[near][0] == pytest.approx(share, abs=0.06)
    # With room for four, every component still sits on one of the two clusters.
    four, _ = fit_mixture(z, np.ones(len(z)), 4, np.random.default_rng(0))
    gaps = np.linalg.norm(four[:, None] - centres[None], axis=2).min(axis=1)
    assert np.all(gaps < 2.0)
    one, only = fit_mixture(z, np.ones(len(z)), 1, np.random.default_rng(0))
    np.testing.assert_allclose(one[0], z.mean(axis=0)) and only.tolist() == [1.0]


def test_no_failure_through_the_shifted_coordinates_is_not_converged():
    """If g does not depend on the shifted coordinates, the levels stall: no estimate."""
    g = lambda u: 4.5 - u[:, 50]  # noqa: E731
    r = importance_sampling(g, DIM, np.random.default_rng(1), shift=SHIFTED, n_per_level=500)
    assert not r.converged and "stopped falling" in r.reason
    assert r.ci95 == (0.0, 1.0)


@pytest.mark.slow
def test_same_seed_same_result_whatever_the_executor():
    g = split(3.5, 0.9)
    a = importance_sampling(g, DIM, np.random.default_rng(7), shift=SHIFTED)
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        b = importance_sampling(
            g, DIM, np.random.default_rng(7), shift=SHIFTED, map_fn=pool.map, batch_size=128
        )
    assert a == b
    assert a.to_dict()["levels"][-1]["shift"] > 2.0


@pytest.mark.parametrize(
    "options",
    [
        {"rho": 0.0},
        {"rho": 0.7},
        {"defensive": 1.0},
        {"max_levels": 0},
        {"shift": np.array([DIM])},
        {"shift": np.array([], dtype=int)},
    ],
)
def test_options_outside_their_range_are_refused(options):
    with pytest.raises(OptionError):
        importance_sampling(linear(3.0), DIM, np.random.default_rng(0), **options)
