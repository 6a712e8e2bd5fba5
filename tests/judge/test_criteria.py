"""Acceptance criteria: confidence bounds from closed forms, rows per metric and source, the
three-valued status rules and ``episodes_needed`` on constructed inputs with known answers.

Sources of truth: the exact Poisson and Clopper-Pearson bounds' defining equations (scipy's
distributions), their closed forms at zero events / all successes, and the normal
approximation's closed form for a mean.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import stats

from safetykit.judge.criteria import (
    collision_power_at,
    exit_code,
    fleet_exit_code,
    judge_dose_level,
    model_rows,
    passes,
    simulation_rows,
    status_of,
)
from safetykit.judge.intervals import (
    clopper_pearson_lower,
    clopper_pearson_upper,
    poisson_lower,
    poisson_upper,
)
from safetykit.model import model_for_spec
from safetykit.model.fusion import resolve
from safetykit.results import MissionSimulation, verdict_of
from safetykit.results.rare import MissionRareEvent, RareEventResult
from safetykit.spec import parse_spec

MINIMAL = (Path(__file__).resolve().parents[1] / "data" / "minimal.yaml").read_text()


def test_poisson_upper_bound_of_zero_events_is_minus_log_alpha():
    # Closed form: P(N = 0 | mu) = exp(-mu) = 1 - c  =>  mu = -ln(1 - c).
    assert poisson_upper(0, 0.95) == pytest.approx(-math.log(0.05))


def test_poisson_upper_bound_has_its_coverage():
    # The exact bound u(k) satisfies P(N <= k | u) = 1 - c.
    for k in (1, 5, 40):
        assert stats.poisson.cdf(k, poisson_upper(k, 0.9)) == pytest.approx(0.1)


def test_clopper_pearson_all_successes_closed_form():
    # With n successes in n trials the one-sided lower bound is (1 - c)^(1/n).
    assert clopper_pearson_lower(200, 200, 0.95) == pytest.approx(0.05 ** (1 / 200))
    assert clopper_pearson_lower(0, 10, 0.95) == 0.0


def test_clopper_pearson_is_exact():
    # P(X >= k | p_low) = 1 - c for the exact lower bound.
    low = clopper_pearson_lower(90, 100, 0.95)
    assert stats.binom.sf(89, 100, low) == pytest.approx(0.05)


def test_passes_uses_the_limit_side():
    assert passes("max", 1.0, 1.0) and not passes("max", 1.0, 1.01)
    assert passes("min", 0.9, 0.95) and not passes("min", 0.9, 0.89)
    assert not passes("max", 1.0, None)


def _spec(extra_acceptance: str):
    text = MINIMAL.replace("  - {metric: p_miss, max: 0.01}\n", extra_acceptance)
    return parse_spec(text, "t.yaml")


def test_model_time_overhead_is_the_eq3_closed_form_at_perfect_sensing():
    spec = _spec("  - {metric: time_overhead, max: 0.5}\n")
    spec = spec.with_values({"sensors[0].error.sigma": 0.0, "sensors[1].error.sigma": 0.0})
    rows = model_rows(spec, model_for_spec(spec, "corrected", resolve(spec)))
    expected = 1 / (1 - math.pi * spec.obstacle_density * spec.roi_radius**2) - 1  # Eq. 3
    assert len(rows) == 1
    assert rows[0].value == pytest.approx(expected)
    assert rows[0].bound == rows[0].value and rows[0].passed


def test_model_collisions_per_km_is_eq6_over_distance():
    spec = _spec("  - {metric: collisions_per_km, max: 0.1}\n")
    model = model_for_spec(spec, "corrected", resolve(spec))
    (row,) = model_rows(spec, model)
    mission = model.missions[0]
    assert row.value == pytest.approx(mission.expected_collisions / 0.003)
    assert row.passed == (row.value <= 0.1)


def test_switched_off_simulation_rows_are_inconclusive_without_episodes_needed():
    # Not evaluated is not evidence either way: inconclusive (exit 4), and no number of
    # episodes can be stated without an observed rate.
    spec = _spec("  - {metric: success_rate, min: 0.9}\n  - {metric: p_miss, max: 1.0}\n")
    rows = simulation_rows(spec, None, np.random.default_rng(1))
    assert len(rows) == 1 and rows[0].source == "simulation"
    assert rows[0].value is None and not rows[0].passed
    assert rows[0].status == "inconclusive" and rows[0].episodes_needed is None
    assert "switched off" in rows[0].note
    assert exit_code(tuple(rows)) == 4
    assert exit_code(()) == 0


def test_model_rows_outside_the_validity_domain_are_inconclusive():
    # 150 cylinders of 0.3 m in 25 m^2, R = 0.15 + 0.1 m: 1 - pi mu_O R^2 = -0.18 < 0, so
    # Eq. 5 and 6 have no value.
    text = MINIMAL.replace("count: 10,", "count: 150,")
    text = text.replace("{metric: p_miss, max: 0.01}", "{metric: time_overhead, max: 0.5}")
    spec = parse_spec(text, "t.yaml")
    model = model_for_spec(spec, "corrected", resolve(spec))
    assert not model.missions[0].valid
    (row,) = model_rows(spec, model)
    assert row.status == "inconclusive" and row.value is None and row.episodes_needed is None
    assert not row.passed and row.note.startswith("not evaluated")


# ----------------------------------------------------------------------------- status rules
def test_poisson_lower_bound_has_its_coverage():
    # The exact lower bound l(k) satisfies P(N >= k | l) = 1 - c; l(0) = 0.
    for k in (1, 5, 40):
        assert stats.poisson.sf(k - 1, poisson_lower(k, 0.9)) == pytest.approx(0.1)
    assert poisson_lower(0, 0.95) == 0.0


def test_clopper_pearson_upper_is_exact():
    # P(X <= k | p_high) = 1 - c; all successes give 1.
    high = clopper_pearson_upper(90, 100, 0.95)
    assert stats.binom.cdf(90, 100, high) == pytest.approx(0.05)
    assert clopper_pearson_upper(10, 10, 0.95) == 1.0


@pytest.mark.parametrize(
    ("kind", "bound", "opposite", "status"),
    [
        ("max", 1.0, 0.5, "pass"),  # the upper bound meets the limit (equality included)
        ("max", 1.5, 0.9, "inconclusive"),  # upper above, lower below: neither
        ("max", 1.5, 1.0, "inconclusive"),  # the lower bound on the limit does not violate it
        ("max", 2.0, 1.2, "fail"),  # even the lower bound is above the limit
        ("min", 1.0, 1.5, "pass"),
        ("min", 0.5, 1.2, "inconclusive"),
        ("min", 0.5, 0.8, "fail"),  # even the upper bound is below the limit
        ("max", None, None, "inconclusive"),  # not evaluated
        # No conservative bound (an impact-speed row on too few episodes) cannot pass, but
        # an opposite bound beyond the limit still fails.
        ("max", None, 0.8, "inconclusive"),
        ("max", None, 1.2, "fail"),
    ],
)
def test_status_rules(kind, bound, opposite, status):
    assert status_of(kind, 1.0, bound, opposite) == status


def _criterion_row(status: str):
    spec = _spec("  - {metric: p_miss, max: 1.0}\n")
    (row,) = model_rows(spec, model_for_spec(spec, "corrected", resolve(spec)))
    return dataclasses.replace(row, status=status, passed=status == "pass")


def test_verdict_fail_beats_inconclusive_beats_pass():
    p, f, i = (_criterion_row(s) for s in ("pass", "fail", "inconclusive"))
    assert verdict_of((p, i, f)) == "fail" and exit_code((p, i, f)) == 1
    assert verdict_of((p, i)) == "inconclusive" and exit_code((p, i)) == 4
    assert verdict_of((p, p)) == "pass" and exit_code((p,)) == 0
    assert verdict_of(()) == "none"
    assert fleet_exit_code(["pass", "inconclusive", "fail"]) == 1
    assert fleet_exit_code(["pass", "inconclusive", "none"]) == 4
    assert fleet_exit_code(["none", "pass"]) == 0


# ----------------------------------------------------------------------------- simulator rows
LENGTH = 3.0  # MINIMAL's mission [m]
CRUISE = 0.25  # MINIMAL's cruise speed [m/s]


def _mission(episodes: int, successes: int | None = None, collisions=None, times=None):
    """A MissionSimulation with the per-episode outcomes the criteria read."""
    successes = episodes if successes is None else successes
    collisions = np.zeros(episodes, int) if collisions is None else np.asarray(collisions)
    times = np.full(episodes, LENGTH / CRUISE) if times is None else np.asarray(times, float)
    return MissionSimulation(
        length_m=LENGTH,
        episodes=episodes,
        successes=successes,
        timeouts=0,
        time_mean_s=float(times.mean()),
        time_ci95=None,
        collisions_mean=float(collisions.mean()),
        collisions_ci95=(0.0, 0.0),
        collisions_total=int(collisions.sum()),
        collisions_per_km=float(collisions.sum() / (episodes * LENGTH / 1000)),
        distance_total_m=episodes * LENGTH,
        success_rate=successes / episodes,
        contacts_total=0,
        min_clearance_m=0.01,
        timeout_s=5 * LENGTH / CRUISE,
        times_s=times,
        collisions=collisions,
        success=np.arange(episodes) < successes,
        travelled_m=np.full(episodes, LENGTH),
    )


def _judge(criterion: str, mission: MissionSimulation):
    spec = _spec(f"  - {criterion}\n")
    simulation = SimpleNamespace(missions=[mission], seed=7)
    (row,) = simulation_rows(spec, simulation, np.random.default_rng(0))
    return row


def _success_power(n: int, truth: float, limit: float, c: float = 0.95) -> float:
    """P(the Clopper-Pearson lower bound of n episodes >= limit | success rate truth),
    summed term by term over every count (the definition, independently of the code)."""
    k = np.arange(n + 1)
    lower = np.array([clopper_pearson_lower(int(j), n, c) for j in k])
    return float(stats.binom.pmf(k, n, truth)[lower >= limit].sum())


def test_zero_collisions_bound_is_the_rule_of_three_on_episodes():
    # 0 colliding episodes in n: the exact binomial bound of colliding episodes,
    # 1 - (1 - c)^(1/n) (Clopper-Pearson at 0), one collision each, over d metres: about
    # 3 / (n d) per km at 95 %.
    c, limit = 0.95, 2.0
    row = _judge(f"{{metric: collisions_per_km, max: {limit}, confidence: {c}}}", _mission(200))
    assert row.value == 0.0 and row.opposite_bound == 0.0
    assert row.bound == pytest.approx((1 - (1 - c) ** (1 / 200)) / (LENGTH / 1000), rel=1e-12)
    assert row.status == "inconclusive" and not row.passed
    assert "seed other than 7" in row.note and "80% power" in row.note


def test_zero_collisions_episodes_needed_has_its_power_and_the_old_rule_had_not():
    # Planned for a true rate of half the limit (1 per km, one collision per colliding
    # episode, as observed): colliding episodes K ~ Bin(n, L/2 d), and the row passes iff the
    # burst-aware bound of K meets L. The power at episodes_needed is >= 0.8 by the exact
    # sum, and a Monte Carlo of fresh runs judged by the row itself agrees (200 runs: the
    # estimate's sd is at most 0.029, so >= 0.7 fails only 3.5 sd below a power of 0.8).
    # The old rule (bounds at the observed zero rate: n = ceil(-ln(1 - c) / (L d)) = 500)
    # passes only with no collision at all: exp(-500 x 0.003 x 1) = exp(-1.5) = 0.22.
    c, limit = 0.95, 2.0
    criterion = f"{{metric: collisions_per_km, max: {limit}, confidence: {c}}}"
    needed = _judge(criterion, _mission(200)).episodes_needed
    km = LENGTH / 1000
    p = limit / 2 * km
    power = collision_power_at("max", limit, c, limit / 2, LENGTH, 1.0, 0.0)
    assert power(needed) >= 0.8
    rng = np.random.default_rng(11)
    passed = [
        _judge(criterion, _mission(needed, collisions=rng.random(needed) < p)).status == "pass"
        for _ in range(200)
    ]
    assert np.mean(passed) >= 0.7
    old = math.ceil(-math.log(1 - c) / (limit * km))
    assert old == 500 and math.exp(-old * km * limit / 2) == pytest.approx(0.2231, abs=1e-4)
    assert power(old) < 0.5 < 0.8 <= power(needed)


def test_bursty_collisions_widen_the_bound_beyond_poisson():
    # 5 of 100 episodes with 4 collisions each: 20 events. Bonferroni at 0.975 each: the
    # colliding episodes' Clopper-Pearson bound times the mean burst 4 (no spread: t term 0).
    # Wider than the exact Poisson bound of 20 independent events, which bursts invalidate.
    collisions = np.array([4] * 5 + [0] * 95)
    row = _judge("{metric: collisions_per_km, max: 30.0}", _mission(100, collisions=collisions))
    km = 100 * LENGTH / 1000
    assert row.value == pytest.approx(20 / km)
    assert row.bound == pytest.approx(clopper_pearson_upper(5, 100, 0.975) * 4 / (LENGTH / 1000))
    assert row.opposite_bound == pytest.approx(
        clopper_pearson_lower(5, 100, 0.975) * 4 / (LENGTH / 1000)
    )
    assert row.bound >= poisson_upper(20, 0.95) / km
    assert row.opposite_bound <= row.value <= row.bound


def _clustered(rng, n: int, p: float, burst: float) -> np.ndarray:
    """Per-episode collisions: an episode collides with probability p and then has a
    geometric burst of mean ``burst`` (one contact, several red-zone entries)."""
    return np.where(rng.random(n) < p, rng.geometric(1 / burst, n), 0)


def test_burst_aware_bound_covers_clustered_collisions_where_poisson_does_not():
    # 200 episodes of 3 m, colliding with p = 0.03, geometric bursts of mean 6: true rate
    # p x 6 / 0.003 = 60 per km. Each replication's one-sided 95 % bound covers it or not,
    # independently: the count over 80 replications is binomial. The burst-aware bound covers
    # with probability about 0.98 (2,000 replications: 0.978), so fewer than 64 (0.8) has
    # probability < 1e-6; the exact Poisson bound of the total count, which treats the
    # collisions as independent, covers about 0.65 (2,000 replications: 0.654), so 64 or more
    # has probability about 0.003. Bursts, not the bound's nominal level, decide its coverage.
    rng = np.random.default_rng(2024)
    n, p, burst, reps = 200, 0.03, 6.0, 80
    truth = p * burst / (LENGTH / 1000)
    criterion = "{metric: collisions_per_km, max: 100.0}"
    new = old = 0
    for _ in range(reps):
        collisions = _clustered(rng, n, p, burst)
        row = _judge(criterion, _mission(n, collisions=collisions))
        new += row.bound >= truth
        old += poisson_upper(collisions.sum(), 0.95) / (n * LENGTH / 1000) >= truth
    assert new >= 0.8 * reps
    assert old < 0.8 * reps


def test_straddling_clopper_pearson_bounds_are_inconclusive_with_the_powered_episodes():
    # 50 of 50 successes: lower bound (1 - c)^(1/50) = 0.9418 < 0.95 <= upper 1: neither.
    # episodes_needed plans for the midpoint of the limit and 1, a true rate of 0.975: the
    # smallest n found where P(CP lower >= 0.95 | 0.975) >= 0.8, by the exact sum.
    criterion = "{metric: success_rate, min: 0.95, confidence: 0.95}"
    row = _judge(criterion, _mission(50))
    assert row.bound == pytest.approx(0.05 ** (1 / 50)) and row.opposite_bound == 1.0
    assert row.status == "inconclusive"
    n = row.episodes_needed
    assert _success_power(n, 0.975, 0.95) >= 0.8
    # The bisection's n is the smallest up to the saw-tooth of a discrete count: well below
    # it (n / 1.25) the power is clearly short.
    assert _success_power(int(n / 1.25), 0.975, 0.95) < 0.8
    assert "true value were 0.975" in row.note


def test_a_rate_below_the_limit_is_inconclusive_until_it_fails():
    # 85 of 100 against min 0.9: the upper bound (0.906) still reaches the limit, so no fail
    # yet. At 200 episodes and the same rate the upper bound is below 0.9: it fails.
    criterion = "{metric: success_rate, min: 0.9}"
    row = _judge(criterion, _mission(100, successes=85))
    assert row.opposite_bound == pytest.approx(clopper_pearson_upper(85, 100, 0.95))
    assert row.opposite_bound > 0.9 > row.bound and row.status == "inconclusive"
    assert clopper_pearson_upper(170, 200, 0.95) < 0.9
    assert _judge(criterion, _mission(200, successes=170)).status == "fail"


def test_a_clearly_low_success_rate_fails():
    row = _judge("{metric: success_rate, min: 0.9}", _mission(100, successes=80))
    assert row.opposite_bound < 0.9 and row.status == "fail" and row.episodes_needed is None


def _overheads(n: int) -> np.ndarray:
    """``n`` time overheads spread evenly over [0.1, 0.7] (mean 0.4)."""
    return np.linspace(0.1, 0.7, n)


def test_time_episodes_needed_is_the_normal_power_closed_form():
    # Overheads spread over [0.1, 0.7] (mean 0.4, sd s) against max 0.45: inconclusive.
    # Planned for a true overhead of half the limit, 0.225: the bound mean + z_c s / sqrt(n)
    # meets the limit with probability Phi(0.225 sqrt(n) / s - z_c) >= 0.8 from
    # n = ceil(((z_c + z_0.8) s / 0.225)^2).
    criterion = "{metric: time_overhead, max: 0.45}"
    row = _judge(criterion, _mission(20, times=(1 + _overheads(20)) * 12))
    assert row.value == pytest.approx(0.4)
    assert row.status == "inconclusive"
    z, s = stats.norm.ppf(0.95), _overheads(20).std(ddof=1)
    assert row.episodes_needed == math.ceil(((z + stats.norm.ppf(0.8)) * s / 0.225) ** 2)


def test_an_alternative_on_the_limit_never_decides():
    # min 1.0 success: the midpoint of the limit and the best value is the limit itself, and
    # the Clopper-Pearson lower bound is below 1 at every n: no power anywhere.
    row = _judge("{metric: success_rate, min: 1.0}", _mission(100, successes=100))
    assert row.status == "inconclusive" and row.episodes_needed is None
    assert "no number of episodes" in row.note


# ----------------------------------------------------------------------------- rare-event rows
def _rare(p: float, cov: float, dof: float, converged: bool = True) -> MissionRareEvent:
    """A mission's rare-event estimate with one collision per colliding episode."""
    result = RareEventResult(
        method="importance_sampling",
        probability=p,
        cov=cov,
        ci95=(0.0, 1.0),
        ci_method="lognormal",
        evaluations=1000,
        levels=(),
        converged=converged,
        dim=3,
        samples_per_level=500,
        p0=0.1,
        cov_dof=dof,
    )
    return MissionRareEvent(
        mission=0,
        length_m=LENGTH,
        p_collision_per_episode=p,
        collisions_per_km=p / (LENGTH / 1000),
        collisions_per_km_ci95=(0.0, 0.0),
        collisions_given_collision=1.0,
        collisions_given_collision_sd=0.0,
        rerun_evaluations=0,
        seed=0,
        wall_s=0.0,
        result=result,
    )


def _rare_row(method: str, rare: MissionRareEvent):
    spec = _spec(f"  - {{metric: collisions_per_km, max: 2.0, method: {method}}}\n")
    sim = SimpleNamespace(missions=[_mission(200)], seed=0)
    (row,) = simulation_rows(spec, sim, np.random.default_rng(0), (rare,))
    return row


def test_the_plan_chooses_the_rare_event_estimator_never_the_smaller_bound():
    # The crude row of 0 in 200 x 3 m: bound 4.96 per km (rule of three on episodes). A
    # converged estimate of 1e-4 per episode, CoV 0.2 on 20 degrees of freedom: the lognormal
    # upper bound with t_20 at 0.95.
    crude = _judge("{metric: collisions_per_km, max: 2.0}", _mission(200))
    s = math.sqrt(math.log1p(0.04))
    upper = 1e-4 * math.exp(s * s / 2 + stats.t.ppf(0.95, 20) * s) / (LENGTH / 1000)
    planned = _rare_row("rare_event", _rare(1e-4, 0.2, 20.0))
    assert planned.bound == pytest.approx(upper) and planned.status == "pass"
    assert "chosen by the plan" in planned.note and "check: crude bounds [0, 4.96]" in planned.note
    # A crude criterion stays crude, even where the rare-event bound is the tighter one: the
    # rare-event interval is a check in its note.
    unplanned = _rare_row("crude", _rare(1e-4, 0.2, 20.0))
    assert unplanned.bound == crude.bound and unplanned.status == "inconclusive"
    assert "check: rare-event bounds" in unplanned.note and "DISAGREE" not in unplanned.note
    # The planned estimator judges even where its bound is the looser one, and where its
    # interval lies beyond the crude one the note flags the disagreement.
    loose = _rare_row("rare_event", _rare(0.2, 0.1, 50.0))
    assert loose.bound > crude.bound and loose.status == "fail"
    assert "DISAGREE" in loose.note
    # An estimate that failed its own checks is not used: the crude bound judges.
    failed = _rare_row("rare_event", _rare(1e-4, 0.2, 20.0, converged=False))
    assert failed.bound == crude.bound and "not converged: judged on the crude bound" in failed.note


def test_timed_out_episodes_are_censored_and_the_row_says_so():
    # 20 episodes: 18 arrive with overheads over [0.1, 0.7], 2 time out at 5 x the nominal
    # 12 s (overhead 4): their times are censored there. The row judges the restricted mean
    # E[min(T, 60 s)] / 12 - 1 (the mean of the capped times) and counts the censored.
    times = np.r_[(1 + _overheads(18)) * 12, [60.0, 60.0]]
    mission = dataclasses.replace(_mission(20, successes=18, times=times), timeouts=2)
    row = _judge("{metric: time_overhead, max: 2.0}", mission)
    assert row.censored == 2 and row.value == pytest.approx(times.mean() / 12 - 1)
    assert "2 of 20 episodes timed out" in row.note and "lower bound of the mean" in row.note
    assert _judge("{metric: success_rate, min: 0.5}", mission).censored is None
    assert _judge("{metric: time_overhead, max: 2.0}", _mission(20)).censored == 0


# ----------------------------------------------------------------------------- impact speed
IMPACT = "{metric: impact_speed_mps, max: 0.3, confidence: 0.95}"


def _impacts(largest) -> MissionSimulation:
    """A mission whose episodes' largest impact speeds [m/s] are ``largest`` (0: no entry)."""
    largest = np.asarray(largest, dtype=float)
    collisions = (largest > 0).astype(int)
    return dataclasses.replace(
        _mission(largest.size, collisions=collisions), impact_speed_max=largest
    )


def test_impact_row_without_an_exceedance_in_enough_episodes_passes():
    # 100 episodes, 10 with an impact, the fastest at 0.25 m/s < 0.3: k = 0. The
    # Clopper-Pearson upper bound of 0 in 100 at 0.95 is 1 - 0.05^(1/100) = 0.0295 <= the
    # default p_max 1 - 0.95: pass, the bound the largest impact seen.
    largest = np.r_[np.linspace(0.05, 0.25, 10), np.zeros(90)]
    row = _judge(IMPACT, _impacts(largest))
    assert row.status == "pass" and row.passed and row.episodes_needed is None
    assert row.value == row.bound == row.opposite_bound == pytest.approx(0.25)
    assert row.exceeding == 0 and row.p_max == 0.05
    assert row.exceedance_bound == pytest.approx(1 - 0.05 ** (1 / 100), rel=1e-12)
    # The same evidence against a smaller tolerated probability (0.01 needs 299 episodes).
    strict = _judge(IMPACT.replace("}", ", p_max: 0.01}"), _impacts(largest))
    assert strict.status == "inconclusive" and strict.bound is None


@pytest.mark.parametrize(
    ("c", "p_max", "expected"), [(0.95, None, 59), (0.95, 0.01, 299), (0.99, 0.05, 90)]
)
def test_impact_row_on_too_few_episodes_is_inconclusive_with_the_closed_form_n(c, p_max, expected):
    # k = 0 in 20 episodes: the upper bound 1 - (1 - c)^(1/20) is above p_max. Planned at
    # half the limit (no impact above it), a fresh run passes with probability 1 from the
    # smallest n with (1 - p_max)^n <= 1 - c: n = ceil(ln(1 - c) / ln(1 - p_max)) (59 for
    # 0.05 at 0.95, 299 for 0.01 at 0.95, 90 for 0.05 at 0.99), and that many episodes
    # without an exceedance pass while one fewer do not.
    tolerated = 1 - c if p_max is None else p_max
    text = f"{{metric: impact_speed_mps, max: 0.3, confidence: {c}"
    text += "}" if p_max is None else f", p_max: {p_max}}}"
    row = _judge(text, _impacts(np.zeros(20)))
    assert row.status == "inconclusive" and row.bound is None and row.value == 0.0
    needed = math.ceil(math.log(1 - c) / math.log(1 - tolerated))
    assert row.episodes_needed == needed == expected
    assert _judge(text, _impacts(np.full(needed, 0.2))).status == "pass"
    assert _judge(text, _impacts(np.full(needed - 1, 0.2))).status == "inconclusive"


def test_an_impact_above_the_limit_fails_whatever_the_episodes():
    # One episode of 1000 entered the red zone at 0.5 m/s > 0.3: a counterexample. The
    # probability bound, 0.0047, is below p_max 0.05, but "no impact above 0.3 m/s" is
    # refuted by the observation itself: fail. So it is on 10 episodes, too few to pass.
    largest = np.r_[0.5, 0.2, np.zeros(998)]
    row = _judge(IMPACT, _impacts(largest))
    assert row.status == "fail" and row.value == row.opposite_bound == 0.5
    assert row.exceeding == 1 and row.exceedance_bound == pytest.approx(
        clopper_pearson_upper(1, 1000, 0.95)
    )
    assert row.exceedance_bound < row.p_max and "counterexample" in row.note
    few = _judge(IMPACT, _impacts(np.r_[0.5, np.zeros(9)]))
    assert few.status == "fail" and few.bound is None and few.episodes_needed is None
    # Exactly at the limit is not above it.
    assert _judge(IMPACT, _impacts(np.r_[0.3, np.zeros(99)])).status == "pass"


def test_impact_row_without_recorded_speeds():
    # No red-zone entry and nothing recorded: no episode can exceed the limit (k = 0);
    # entries without their speeds: not evaluated, inconclusive, nothing planned.
    assert _judge(IMPACT, _mission(100)).status == "pass"
    row = _judge(IMPACT, _mission(100, collisions=np.r_[1, np.zeros(99, int)]))
    assert row.status == "inconclusive" and row.value is None and row.episodes_needed is None


def test_impact_speed_has_no_model_row():
    spec = _spec(f"  - {IMPACT}\n")
    assert model_rows(spec, model_for_spec(spec, "corrected", resolve(spec))) == []


def test_dose_levels_are_not_judged_on_impact_speed():
    # One impact above the limit in a dose level's few paired episodes is a counterexample to
    # the robot, not evidence against the fault (docs/results.md, "Impact speed"): a level is
    # judged on the other simulator criteria alone, here success, which 40 of 40 pass.
    spec = _spec(f"  - {IMPACT}\n  - {{metric: success_rate, min: 0.5}}\n")
    mission = _impacts(np.r_[0.5, np.zeros(39)])
    assert _judge(IMPACT, mission).status == "fail"
    rows, status = judge_dose_level(spec, mission, 2, np.random.default_rng(0))
    assert [r.metric for r in rows] == ["success_rate"] and rows[0].mission == 2
    assert status == "pass"
