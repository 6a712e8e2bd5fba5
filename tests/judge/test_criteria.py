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
    exit_code,
    fleet_exit_code,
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
    (row,) = simulation_rows(spec, SimpleNamespace(missions=[mission]), np.random.default_rng(0))
    return row


def test_zero_collisions_bound_is_the_exact_poisson_bound_and_episodes_needed_its_inverse():
    # 0 events in n episodes of d metres: P(N = 0 | mu) = 1 - c gives mu = -ln(1 - c), so the
    # bound is -ln(1 - c) / (n d) per km (about 3 / (n d) at 95 %), and it meets the limit L
    # from n = ceil(-ln(1 - c) / (L d)) episodes: 200 x 3 m at L = 2/km needs 500.
    c, limit = 0.95, 2.0
    row = _judge(f"{{metric: collisions_per_km, max: {limit}, confidence: {c}}}", _mission(200))
    assert row.value == 0.0 and row.opposite_bound == 0.0
    assert row.bound == pytest.approx(-math.log(1 - c) / (200 * LENGTH / 1000), rel=1e-12)
    assert row.status == "inconclusive" and not row.passed
    needed = math.ceil(-math.log(1 - c) / (limit * LENGTH / 1000))
    assert row.episodes_needed == needed == 500
    # Re-judged at that many episodes with the same (zero) rate: it passes; one fewer does not.
    criterion = f"{{metric: collisions_per_km, max: {limit}, confidence: {c}}}"
    assert _judge(criterion, _mission(needed)).status == "pass"
    assert _judge(criterion, _mission(needed - 1)).status == "inconclusive"


def test_bursty_collisions_take_the_outer_ends_of_poisson_and_bootstrap():
    # 5 episodes of 100 with 4 collisions each: 20 events. Bursts make the bootstrap wider
    # than Poisson on both sides; the row keeps the wider interval.
    collisions = np.array([4] * 5 + [0] * 95)
    row = _judge("{metric: collisions_per_km, max: 30.0}", _mission(100, collisions=collisions))
    km = 100 * LENGTH / 1000
    assert row.value == pytest.approx(20 / km)
    assert row.bound >= poisson_upper(20, 0.95) / km
    assert row.opposite_bound <= poisson_lower(20, 0.95) / km
    assert row.opposite_bound <= row.value <= row.bound


def test_straddling_clopper_pearson_bounds_are_inconclusive_until_episodes_needed():
    # 50 of 50 successes: lower bound (1 - c)^(1/50) = 0.9418 < 0.95 <= upper 1: neither.
    # With every episode a success the lower bound is (1 - c)^(1/n), which meets 0.95 from
    # n = ceil(ln(1 - c) / ln(0.95)) = ceil(58.4) = 59.
    criterion = "{metric: success_rate, min: 0.95, confidence: 0.95}"
    row = _judge(criterion, _mission(50))
    assert row.bound == pytest.approx(0.05 ** (1 / 50)) and row.opposite_bound == 1.0
    assert row.status == "inconclusive"
    assert row.episodes_needed == math.ceil(math.log(0.05) / math.log(0.95)) == 59
    assert _judge(criterion, _mission(59)).status == "pass"
    assert _judge(criterion, _mission(58)).status == "inconclusive"


def test_a_rate_below_the_limit_is_inconclusive_until_it_fails():
    # 85 of 100 against min 0.9: the upper bound (0.906) still reaches the limit, so no fail
    # yet; the observed rate is below it, so more episodes at 0.85 would fail it. At the
    # stated n the upper bound of 0.85 n successes is below 0.9, one episode fewer it is not.
    criterion = "{metric: success_rate, min: 0.9}"
    row = _judge(criterion, _mission(100, successes=85))
    assert row.opposite_bound == pytest.approx(clopper_pearson_upper(85, 100, 0.95))
    assert row.opposite_bound > 0.9 > row.bound and row.status == "inconclusive"
    n = row.episodes_needed
    assert n is not None and n > 100
    assert clopper_pearson_upper(0.85 * n, n, 0.95) < 0.9
    assert clopper_pearson_upper(0.85 * (n - 1), n - 1, 0.95) >= 0.9
    # Re-judged at a whole number of successes past n (a multiple of 20): it fails.
    m = 20 * math.ceil(n / 20)
    assert _judge(criterion, _mission(m, successes=m * 17 // 20)).status == "fail"


def test_a_clearly_low_success_rate_fails():
    row = _judge("{metric: success_rate, min: 0.9}", _mission(100, successes=80))
    assert row.opposite_bound < 0.9 and row.status == "fail" and row.episodes_needed is None


def _overheads(n: int) -> np.ndarray:
    """``n`` time overheads spread evenly over [0.1, 0.7] (mean 0.4)."""
    return np.linspace(0.1, 0.7, n)


def test_time_episodes_needed_is_the_normal_closed_form():
    # Overheads spread over [0.1, 0.7] (mean 0.4, sd s): the bootstrap bound of the mean is
    # about 0.4 + z s / sqrt(n), which meets the limit 0.45 from n = ceil((z s / 0.05)^2).
    criterion = "{metric: time_overhead, max: 0.45}"
    row = _judge(criterion, _mission(20, times=(1 + _overheads(20)) * 12))
    assert row.value == pytest.approx(0.4)
    assert row.status == "inconclusive"
    z, s = stats.norm.ppf(0.95), _overheads(20).std(ddof=1)
    n = row.episodes_needed
    assert n == math.ceil((z * s / 0.05) ** 2)
    # The same design at that size: the bootstrap bound lands on the limit (the normal form
    # approximates the bootstrap, within 1 % here); 10 % more episodes pass it.
    again = _judge(criterion, _mission(n, times=(1 + _overheads(n)) * 12))
    assert again.bound == pytest.approx(0.45, rel=0.01)
    more = math.ceil(1.1 * n)
    assert _judge(criterion, _mission(more, times=(1 + _overheads(more)) * 12)).status == "pass"


def test_an_estimate_on_the_limit_never_decides():
    # Exactly 90 % success against min 0.9: the bounds straddle the limit at every n.
    row = _judge("{metric: success_rate, min: 0.9}", _mission(100, successes=90))
    assert row.status == "inconclusive" and row.episodes_needed is None
