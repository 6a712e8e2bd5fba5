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
from safetykit.rare import (
    ancestral_cov,
    chain_gamma,
    crude_monte_carlo,
    lognormal_ci,
    subset_simulation,
)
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
    """The exact probability Phi(-4) inside the 95 % CI, CoV <= 0.3, in 100 dims."""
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
    """The reported CoV is honest: its mean within [0.6, 1.6] x the spread of 20 seeds.

    Twenty estimates give the empirical CoV to a relative sd of about 1 / sqrt(2 * 19) =
    0.16 (more for the skewed estimates: about 0.2), so [0.6, 1.6] is a band of 2.5 to 3
    of its sds for a CoV that is right on average (40 seeds: 0.222 reported, 0.229
    empirical). Both estimates it takes the larger of are honest here: the levels' (chain
    correlation included; without gamma about 1.6 times too small) and the genealogy's.
    """
    estimates = np.array([r.probability for r in beta4_runs])
    empirical = estimates.std(ddof=1) / estimates.mean()
    reported = np.mean([r.cov for r in beta4_runs])
    assert 0.6 <= reported / empirical <= 1.6, (reported, empirical)
    for part in ("cov_levels", "cov_ancestral"):
        assert 0.6 <= np.mean([getattr(r, part) for r in beta4_runs]) / empirical <= 1.6
    assert all(r.cov == max(r.cov_levels, r.cov_ancestral) for r in beta4_runs)
    assert abs(estimates.mean() / norm.cdf(-4.0) - 1.0) < 0.15  # mean within ~3 s.e.


def _crude_fraction(result: RareEventResult, p: float) -> float:
    """Evaluations over what crude MC needs for the same CoV, ``(1 - p) / (p cov^2)``."""
    return result.evaluations / ((1.0 - p) / (p * result.cov**2))


def test_beta4_costs_about_one_percent_of_crude_monte_carlo(beta4_runs):
    """At Phi(-4) subset simulation needs ~1.2 % of crude MC's evaluations for its CoV.

    The fraction ``E p cov^2`` does not depend on N (cov^2 ~ 1 / N): it is set by the
    chains' correlation (gamma ~ 1.3-2.5) and the fifth level, which only gains a factor
    0.32. 2 % here; 1 % is met at p = 1e-5 (next test).
    """
    fractions = [_crude_fraction(r, norm.cdf(-4.0)) for r in beta4_runs]
    assert np.mean(fractions) <= 0.02, np.mean(fractions)


def test_p1e5_costs_at_most_one_percent_of_crude_monte_carlo():
    """docs/rare-events.md: near 1e-5, CoV <= 0.3 with at most 1 % of crude MC's evaluations
    (the cost ratio E p cov^2 / (1 - p) is 0.6 % there)."""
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
        mapped = subset_simulation(
            g, DIM, np.random.default_rng(7), n_per_level=500, map_fn=pool.map, batch_size=13
        )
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
    clamped = subset_simulation(
        lambda u: np.maximum(g(u), -0.2), DIM, np.random.default_rng(3), n_per_level=500
    )
    assert clamped == subset_simulation(g, DIM, np.random.default_rng(3), n_per_level=500)


def test_a_plateau_above_zero_stops_without_a_bound():
    """g never below 0.5 on a plateau: the level stalls, the run says why, and no bound."""
    g = linear(3.0)
    result = subset_simulation(
        lambda u: np.maximum(g(u), 0.5), DIM, np.random.default_rng(0), n_per_level=500
    )
    assert not result.converged and result.probability == 0.0 and math.isinf(result.cov)
    assert "distinct" in result.reason or "did not decrease" in result.reason, result.reason
    assert result.ci95 == (0.0, 1.0)


class FirstPopulationOnly:
    """``g = beta - a.u`` on the level-0 points, 10 anywhere else: a failure region of measure
    zero, so no Markov chain can ever leave its seed (deterministic in ``u``: a lookup)."""

    def __init__(self, beta: float) -> None:
        self.beta, self.known = beta, None

    def __call__(self, u: np.ndarray) -> np.ndarray:
        if self.known is None:
            self.known = {row.tobytes() for row in u}
            return self.beta - u @ DIRECTION
        return np.where([row.tobytes() in self.known for row in u], -1.0, 10.0)


def test_chains_that_cannot_move_are_reported_not_converged():
    """Every proposal leaves {g <= b}: the level's states are copies of its seeds."""
    result = subset_simulation(
        FirstPopulationOnly(3.0), DIM, np.random.default_rng(0), n_per_level=500
    )
    assert not result.converged and result.reason == "no chain moved at level 1"
    assert result.levels[-1].moved == 0.0 and result.levels[-1].acceptance_rate == 0.0
    assert result.ci95 == (0.0, 1.0) and len(result.levels) == 2


def test_chains_that_barely_move_are_reported_not_converged():
    """g = frac(1e6 u_0) - 1e-4, P(g <= 0) ~ 1e-4: every move lands uniformly in [0, 1),
    so a level at threshold b accepts a fraction ~b of its moves and its states are mostly
    copies (~19 % distinct at level 1, ~11 % at level 2): the distinct-state check stops it.
    Without that check, the genealogy check does: by level 2 the few states below its
    threshold come from a handful of the 50 level-0 seeds (expected ~4, minimum 10)."""

    def rough(u: np.ndarray) -> np.ndarray:
        return np.mod(1e6 * u[:, 0], 1.0) - 1e-4

    result = subset_simulation(
        rough, DIM, np.random.default_rng(0), n_per_level=500, min_distinct=0.25
    )
    assert not result.converged and "distinct" in result.reason, result.reason
    assert len(result.levels) <= 3 and result.levels[-1].distinct < 0.25
    assert result.ci95 == (0.0, 1.0)
    collapsed = subset_simulation(
        rough, DIM, np.random.default_rng(0), n_per_level=500, min_distinct=0.0
    )
    assert not collapsed.converged and "level-0 draws" in collapsed.reason, collapsed.reason
    assert collapsed.ci95 == (0.0, 1.0) and len(collapsed.levels) <= 4


def test_max_levels_reached_gives_no_bound():
    """Stopped above threshold 0: not converged, why, and no bound that could be false."""
    result = subset_simulation(linear(4.0), DIM, np.random.default_rng(0), max_levels=2)
    assert not result.converged and len(result.levels) == 2
    assert result.reason.startswith("max_levels=2 reached") and result.ci95 == (0.0, 1.0)
    assert result.levels[-1].threshold > 0.0  # the records do not show the failure event


def test_blocks_move_in_turn_and_the_estimate_stays_right():
    """Two blocks: step 1 moves coordinates 0-49 only, step 2 only 50-99; still Phi(-3)."""
    calls: list[np.ndarray] = []

    def g(u):
        calls.append(u.copy())
        return 3.0 - u @ DIRECTION

    blocks = [np.arange(50), np.arange(50, 100)]
    result = subset_simulation(g, DIM, np.random.default_rng(2), n_per_level=1000, blocks=blocks)
    level0_tails = {row[50:].tobytes() for row in calls[0]}
    assert all(row[50:].tobytes() in level0_tails for row in calls[1])  # block 1 untouched
    assert not any(row[:50].tobytes() in {r[:50].tobytes() for r in calls[0]} for row in calls[1])
    assert all(
        row[:50].tobytes()
        in {r[:50].tobytes() for r in calls[1]} | {r[:50].tobytes() for r in calls[0]}
        for row in calls[2]
    )
    # Within four lognormal sds of the exact value (fails with probability ~1e-4).
    s = math.sqrt(math.log1p(result.cov**2))
    assert result.converged and abs(math.log(result.probability / norm.cdf(-3.0))) < 4 * s
    with pytest.raises(OptionError, match="blocks"):
        subset_simulation(g, DIM, np.random.default_rng(0), blocks=[np.arange(60)])


def test_ancestral_cov_limits():
    """Level 0 alone: the binomial CoV with N - 1; all failures from one draw: exactly 1."""
    n, hits = 1000, np.zeros(1000, dtype=bool)
    hits[:37] = True
    p = 37 / n
    assert ancestral_cov(np.arange(n), hits, 1.0, n) == pytest.approx(
        math.sqrt((1 - p) / ((n - 1) * p))
    )
    assert ancestral_cov(np.full(n, 5), hits, 1e-3, n) == pytest.approx(1.0)
    assert math.isinf(ancestral_cov(np.arange(n), np.zeros(n, dtype=bool), 1.0, n))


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
