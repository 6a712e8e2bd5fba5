"""Rare-event estimators (safetykit.rare) against a closed-form rare event.

Source of truth: the linear limit state ``g(u) = beta - a.u / |a|`` in ``n = 100`` standard
normal dimensions, whose failure probability is exactly ``Phi(-beta)`` (the standard
high-dimensional benchmark of subset simulation), and the exact binomial interval of crude
Monte Carlo.
Budget: ``N = 2000`` per level, ``p0 = 0.1`` (the defaults): 9,200 evaluations at beta = 4.
Checks over many seeds use margins several standard errors wide, so they hold for (almost)
any seed set, not just the one written here; the whole module runs in a few seconds.
"""

from __future__ import annotations

import concurrent.futures
import json
import math

import numpy as np
import pytest
from scipy.stats import binomtest, norm

from safetykit.errors import DomainError, OptionError
from safetykit.rare import chain_gamma, crude_monte_carlo, lognormal_ci, subset_simulation
from safetykit.results.rare import LevelRecord, RareEventResult

DIM = 100
DIRECTION = np.linspace(1.0, 2.0, DIM) / np.linalg.norm(np.linspace(1.0, 2.0, DIM))
SEEDS = range(20)


def linear(beta: float):
    """``g(u) = beta - a.u`` with unit ``a``: ``P(g <= 0) = Phi(-beta)``, batched ``(n, DIM)``."""
    return lambda u: beta - u @ DIRECTION


@pytest.fixture(scope="module")
def beta4_runs() -> list[RareEventResult]:
    """Twenty independent subset simulations of ``Phi(-4) = 3.17e-5`` (shared, ~1 s)."""
    return [subset_simulation(linear(4.0), DIM, np.random.default_rng(s)) for s in SEEDS]


def test_beta4_ci_covers_the_exact_probability_with_cov_below_0_3(beta4_runs):
    """The issue's acceptance test: Phi(-4) inside the 95 % CI, CoV <= 0.3, in 100 dims."""
    result = beta4_runs[0]
    assert result.converged and result.method == "subset_simulation"
    assert result.ci95[0] <= norm.cdf(-4.0) <= result.ci95[1], result.ci95
    assert result.cov <= 0.3, result.cov
    assert result.evaluations == 2000 + (len(result.levels) - 1) * 1800


def test_beta4_ci_coverage_over_seeds(beta4_runs):
    """A 95 % interval covers about 19 of 20; at most 5 misses (P < 0.3 % at 93 % coverage)."""
    p = norm.cdf(-4.0)
    covered = sum(r.ci95[0] <= p <= r.ci95[1] for r in beta4_runs)
    assert covered >= 15, covered


def test_beta4_reported_cov_matches_the_spread_over_seeds(beta4_runs):
    """The gamma-corrected CoV is honest: mean reported CoV within [0.5, 2] x the empirical.

    Twenty estimates give the empirical CoV to about +-20 %; without the chain-correlation
    factor the reported CoV would be about 1.6 times too small (gamma ~ 1.8 per level).
    """
    estimates = np.array([r.probability for r in beta4_runs])
    empirical = estimates.std(ddof=1) / estimates.mean()
    reported = np.mean([r.cov for r in beta4_runs])
    assert 0.5 <= reported / empirical <= 2.0, (reported, empirical)
    assert abs(estimates.mean() / norm.cdf(-4.0) - 1.0) < 0.15  # mean within ~3 s.e.


def _crude_fraction(result: RareEventResult, p: float) -> float:
    """Evaluations over what crude MC needs for the same CoV, ``(1 - p) / (p cov^2)``."""
    return result.evaluations / ((1.0 - p) / (p * result.cov**2))


def test_beta4_costs_about_one_percent_of_crude_monte_carlo(beta4_runs):
    """At Phi(-4) subset simulation needs ~1.2 % of crude MC's evaluations for its CoV.

    The fraction ``E p cov^2`` does not depend on N (cov^2 ~ 1 / N): it is set by the
    chains' correlation (gamma ~ 1.3-2.5) and the fifth level, which only gains a factor
    0.32. 2 % here; the issue's 1 % is met at p = 1e-5 (next test).
    """
    fractions = [_crude_fraction(r, norm.cdf(-4.0)) for r in beta4_runs]
    assert np.mean(fractions) <= 0.02, np.mean(fractions)


def test_p1e5_costs_at_most_one_percent_of_crude_monte_carlo():
    """Issue 14: near 1e-5, CoV <= 0.3 with at most 1 % of crude MC's evaluations (~0.5 %)."""
    beta = -norm.ppf(1e-5)
    runs = [subset_simulation(linear(beta), DIM, np.random.default_rng(s)) for s in range(10)]
    assert np.mean([r.cov for r in runs]) <= 0.3
    assert np.mean([_crude_fraction(r, 1e-5) for r in runs]) <= 0.01


def test_beta2_agrees_with_crude_monte_carlo_of_100000_draws():
    """Phi(-2) = 0.0228: subset simulation and 100,000 crude draws agree within their CIs."""
    subset = subset_simulation(linear(2.0), DIM, np.random.default_rng(1))
    crude = crude_monte_carlo(linear(2.0), DIM, 100_000, np.random.default_rng(2))
    assert subset.ci95[0] <= crude.ci95[1] and crude.ci95[0] <= subset.ci95[1]
    assert crude.ci95[0] <= norm.cdf(-2.0) <= crude.ci95[1]
    assert subset.ci95[0] <= norm.cdf(-2.0) <= subset.ci95[1]
    assert len(subset.levels) == 2 and crude.evaluations == 100_000
    # The failure samples are U given failure: all below 0, as many as the estimate says.
    assert np.all(linear(2.0)(crude.failure_samples) <= 0)
    assert len(crude.failure_samples) == round(crude.probability * 100_000)
    last = subset.levels[-1]
    assert len(subset.failure_samples) == round(last.conditional_probability * last.samples)
    assert np.all(linear(2.0)(subset.failure_samples) <= 0)


def test_same_seed_same_result_whatever_the_executor_hook():
    """Deterministic for a seed; map_fn and batch_size change where g runs, not the result."""
    g = linear(3.0)
    plain = subset_simulation(g, DIM, np.random.default_rng(7), n_per_level=500)
    again = subset_simulation(g, DIM, np.random.default_rng(7), n_per_level=500)
    with concurrent.futures.ThreadPoolExecutor(2) as pool:
        mapped = subset_simulation(g, DIM, np.random.default_rng(7), n_per_level=500,
                                   map_fn=pool.map, batch_size=13)  # fmt: skip
    assert plain == again == mapped
    assert plain != subset_simulation(g, DIM, np.random.default_rng(8), n_per_level=500)
    crude = crude_monte_carlo(g, DIM, 5000, np.random.default_rng(7), batch_size=700)
    assert crude == crude_monte_carlo(g, DIM, 5000, np.random.default_rng(7), map_fn=map)


def test_g_is_called_with_whole_populations_only():
    """Every call gets all chains at once: N at level 0, then p0 N per chain step."""
    sizes: list[int] = []

    def g(u):
        sizes.append(len(u))
        return 3.0 - u @ DIRECTION

    result = subset_simulation(g, DIM, np.random.default_rng(0), n_per_level=1000)
    assert sizes[0] == 1000 and set(sizes[1:]) == {100}
    assert sum(sizes) == result.evaluations
    assert len(sizes) == 1 + 9 * (len(result.levels) - 1)


def test_progress_is_called_once_per_level_in_order():
    calls: list[tuple[int, LevelRecord]] = []

    def progress(level: int, record: LevelRecord) -> None:
        calls.append((level, record))

    rng = np.random.default_rng(0)
    result = subset_simulation(linear(3.0), DIM, rng, n_per_level=500, progress=progress)
    assert [level for level, _ in calls] == list(range(len(result.levels)))
    assert tuple(record for _, record in calls) == result.levels
    thresholds = [r.threshold for r in result.levels]
    assert thresholds == sorted(thresholds, reverse=True) and thresholds[-1] == 0.0
    assert result.levels[0].acceptance_rate is None
    assert all(0.1 < r.acceptance_rate < 0.9 for r in result.levels[1:])


def test_a_plateau_below_zero_changes_nothing():
    """Clearance clamped at 0 gives g = -r_R on every collision: same estimate, same levels."""
    g = linear(3.0)
    clamped = subset_simulation(lambda u: np.maximum(g(u), -0.2), DIM, np.random.default_rng(3),
                                n_per_level=500)  # fmt: skip
    assert clamped == subset_simulation(g, DIM, np.random.default_rng(3), n_per_level=500)


def test_a_plateau_above_zero_stops_with_an_upper_bound_only():
    """g never below 0.5 on a plateau: the thresholds stall, the run says so, bound >= truth."""
    g = linear(3.0)
    result = subset_simulation(lambda u: np.maximum(g(u), 0.5), DIM, np.random.default_rng(0),
                               n_per_level=500)  # fmt: skip
    assert not result.converged and result.probability == 0.0 and math.isinf(result.cov)
    assert result.ci95[0] == 0.0 and result.ci95[1] >= norm.cdf(-2.5)


def test_max_levels_reached_gives_a_conservative_bound():
    result = subset_simulation(linear(4.0), DIM, np.random.default_rng(0), max_levels=2)
    assert not result.converged and len(result.levels) == 2
    assert result.ci95[0] == 0.0 and result.ci95[1] >= norm.cdf(-4.0)


def test_chain_gamma_limits():
    """Independent states: gamma ~ 0; chains that never move: gamma = L - 1 (Au & Beck)."""
    rng = np.random.default_rng(0)
    assert chain_gamma(rng.random((10, 5000)) < 0.1) < 0.05
    frozen = np.repeat(rng.random((1, 5000)) < 0.1, 10, axis=0)
    assert chain_gamma(frozen) == pytest.approx(9.0)
    assert chain_gamma(np.ones((10, 50), dtype=bool)) == 0.0


def test_lognormal_ci_is_the_normal_interval_for_a_small_cov():
    low, high = lognormal_ci(1e-4, 0.01)
    assert low == pytest.approx(1e-4 * (1 - 1.96 * 0.01), rel=1e-3)
    assert high == pytest.approx(1e-4 * (1 + 1.96 * 0.01), rel=1e-3)
    assert lognormal_ci(1e-4, 1.0)[0] > 0.0


def test_crude_monte_carlo_is_binomial_with_clopper_pearson():
    result = crude_monte_carlo(linear(1.0), DIM, 2000, np.random.default_rng(0), batch_size=300)
    k = round(result.probability * 2000)
    exact = binomtest(k, 2000).proportion_ci(method="exact")
    assert result.ci95 == (exact.low, exact.high) and result.ci_method == "clopper-pearson"
    assert result.cov == pytest.approx(math.sqrt((1 - k / 2000) / k))
    none = crude_monte_carlo(linear(10.0), DIM, 1000, np.random.default_rng(0))
    assert none.probability == 0.0 and math.isinf(none.cov)
    assert none.ci95[0] == 0.0 and none.ci95[1] == pytest.approx(1 - 0.025 ** (1 / 1000))


def test_to_dict_is_plain_json_with_the_contract_names(beta4_runs):
    data = beta4_runs[0].to_dict()
    assert {"cov", "ci95", "evaluations", "levels", "method", "probability"} <= set(data)
    assert json.loads(json.dumps(data)) == data
    assert data["levels"][1]["gamma"] > 0 and data["levels"][0]["acceptance_rate"] is None


@pytest.mark.parametrize(
    ("kwargs", "error"),
    [
        ({"n_per_level": 2005}, OptionError),  # p0 N not whole
        ({"n_per_level": 1000, "p0": 0.3}, OptionError),  # 300 does not divide 1000
        ({"p0": 0.7}, OptionError),
        ({"max_levels": 0}, OptionError),
        ({"batch_size": 0}, OptionError),
    ],
)
def test_bad_options_are_refused(kwargs, error):
    with pytest.raises(error):
        subset_simulation(linear(3.0), DIM, np.random.default_rng(0), **kwargs)


@pytest.mark.parametrize(
    "g", [lambda u: np.full(len(u) + 1, 1.0), lambda u: np.where(u[:, 0] > 0, np.nan, 1.0)]
)
def test_a_performance_function_of_the_wrong_shape_or_not_finite_is_refused(g):
    with pytest.raises(DomainError):
        subset_simulation(g, DIM, np.random.default_rng(0), n_per_level=100)
