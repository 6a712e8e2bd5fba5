"""Model against simulator (safetykit.judge.validation) and the paper study's honesty rules.

Sources of truth: the agreement rule of docs/results.md (``validation``: the simulator's CI
widened by max(tolerance x |mean|, floor)), worked by hand on constructed results; the
paper-study rules stated in safetykit/paper/claims.py and calibration.py (direction, trivial
comparisons, paired extra times, an adequate one-constant fit), each on constructed data whose
verdict follows from the rule alone.
"""

from __future__ import annotations

import dataclasses
import json
import math
from types import SimpleNamespace

import numpy as np
import pytest

import safetykit
from safetykit.judge import intervals, validation
from safetykit.paper import calibration
from safetykit.paper import claims as paper_claims
from safetykit.paper import grid as paper_grid
from safetykit.paper import results as paper_results
from safetykit.paper import run as reproduce
from safetykit.report import context as validation_section
from safetykit.report import render_template as _render
from safetykit.report import templates_dir
from safetykit.results.analytic import MissionModel, ModelResult
from safetykit.results.simulated import MissionSimulation, SimulationResult
from safetykit.spec import load_spec

CONTRACT_KEYS = {"mission", "metric", "model", "simulation", "ci95", "agree"}
TOLERANCE = SimpleNamespace(time=0.1, collisions=0.25, success=0.05)
TAU = 0.032


# ----------------------------------------------------------------------------- constructed
def _model(time=10.0, collisions=0.0, valid=True) -> ModelResult:
    mission = MissionModel(
        length_m=2.0,
        expected_time_perfect_s=time,
        expected_time_s=time if valid else None,
        expected_collisions=collisions if valid else None,
        p_obstacle_yellow=0.1,
        p_miss=0.0,
        p_miss_raw=0.0,
        valid=valid,
        warnings=(),
        sensitivity={},
    )
    return ModelResult("corrected", 0.0, 0.0, 1.0, 1.0, None, (mission,))


def _simulation(*, episodes=1000, successes=1000, time_ci=(9.5, 10.5), collisions=0):
    mean = collisions / episodes
    mission = MissionSimulation(
        length_m=2.0,
        episodes=episodes,
        successes=successes,
        timeouts=episodes - successes,
        time_mean_s=sum(time_ci) / 2,
        time_ci95=time_ci,
        collisions_mean=mean,
        collisions_ci95=(mean, mean),
        collisions_total=collisions,
        collisions_per_km=1000 * mean / 2.0,
        distance_total_m=2.0 * episodes,
        success_rate=successes / episodes,
        contacts_total=0,
        min_clearance_m=0.01,
        timeout_s=50.0,
        times_s=np.zeros(episodes),
        collisions=np.zeros(episodes),
        success=np.ones(episodes, bool),
        travelled_m=np.zeros(episodes),
    )
    return SimulationResult(episodes, 0, 0.0, 0, 1, "numpy", "bootstrap", (mission,))


def _rows(model, simulation):
    result = validation.validate(model, simulation, TOLERANCE, TAU)
    return {r.metric: r for r in result.rows}


def test_time_agrees_within_the_widened_ci_and_not_beyond():
    """Simulated mean 10 s, CI [9.5, 10.5], tolerance 10 %: accepted [8.5, 11.5] s."""
    assert _rows(_model(time=11.49), _simulation())["time"].agree
    row = _rows(_model(time=11.51), _simulation())["time"]
    assert not row.agree and row.accepted == pytest.approx((8.5, 11.5))
    assert not _rows(_model(time=8.49), _simulation())["time"].agree


def test_near_zero_collisions_use_the_rule_of_three_and_the_floor():
    """No collision in 1000 episodes: CI [0, 3/1000] (rule of three), widened by the floor
    0.01 (0.25 x 0 is nothing): accepted [-0.01, 0.013]. Without the floor the model's
    0.012 would disagree with a simulator that cannot resolve it."""
    row = _rows(_model(collisions=0.012), _simulation())["collisions"]
    assert row.ci95 == pytest.approx((0.0, 0.003)) and row.accepted == pytest.approx((-0.01, 0.013))
    assert row.agree and row.floor == validation.FLOORS["collisions"]
    assert not _rows(_model(collisions=0.014), _simulation())["collisions"].agree
    bare = validation.compare(0, 2.0, "collisions", "corrected", 0.012, 0.0, (0.0, 0.003), 0.25, 0)
    assert not bare.agree


def test_large_collision_counts_use_the_relative_tolerance():
    """500 collisions in 1000 episodes (mean 0.5, CI [0.5, 0.5] as built): widened by
    0.25 x 0.5 = 0.125, more than the floor."""
    sim = _simulation(collisions=500)
    assert _rows(_model(collisions=0.62), sim)["collisions"].agree
    assert not _rows(_model(collisions=0.63), sim)["collisions"].agree


def test_success_tests_the_models_arrival_assumption():
    """The model predicts success 1. 700 of 1000 arrived: Wilson CI about [0.67, 0.73],
    widened by 0.05 x 0.7 = 0.035, excludes 1; 1000 of 1000 includes it."""
    row = _rows(_model(), _simulation(successes=700))["success"]
    assert row.model == 1.0 and not row.agree and row.ci95[1] < 0.75
    lo, hi = intervals.wilson_interval(700, 1000)
    assert lo < 0.7 < hi and hi - lo == pytest.approx(2 * 1.96 * math.sqrt(0.21 / 1000), rel=0.02)
    assert _rows(_model(), _simulation())["success"].agree


def test_no_row_where_the_model_is_outside_its_domain_and_none_without_simulation():
    assert _rows(_model(valid=False), _simulation()) == {}
    assert validation.validate(_model(), None, TOLERANCE, TAU) is None


def test_json_rows_have_the_contract_keys():
    result = validation.validate(_model(time=12.0), _simulation(), TOLERANCE, TAU)
    data = json.loads(json.dumps(result.to_dict()))
    assert [r["metric"] for r in data] == ["time", "collisions", "success"]
    for row in data:
        assert set(row) >= CONTRACT_KEYS and isinstance(row["agree"], bool)
        assert len(row["ci95"]) == 2 and row["mission"] == 0
    assert [r["agree"] for r in data] == [False, True, True]


def test_page_one_says_the_model_is_not_corroborated_where_it_disagrees():
    bad = validation.validate(_model(time=12.0), _simulation(), TOLERANCE, TAU)
    context = validation_section.validation(bad, "corrected")
    assert "not corroborated" in context["sentence"]
    assert "simulator's evidence governs" in context["sentence"]
    html = _render("_validation.html.j2", templates_dir(), {"validation": context})
    assert "not corroborated" in html and "<table" in html
    good = validation.validate(_model(), _simulation(), TOLERANCE, TAU)
    assert validation_section.validation(good, "corrected")["sentence"] == ""
    assert validation_section.validation(None, "corrected") is None


@pytest.mark.slow
def test_assess_wires_validation_and_no_sim_gives_none():
    spec = load_spec("tests/data/minimal.yaml")
    off = safetykit.assess(spec, simulate=False, sensitivity=False)
    assert off.validation is None and off.to_dict()["validation"] is None
    frame = off.to_frames()["validation"]
    assert frame.empty and {"metric", "model", "simulation", "agree"} <= set(frame.columns)
    on = safetykit.assess(spec, episodes=5, sensitivity=False, quick=True, workers=1)
    rows = on.to_dict()["validation"]
    sim = on.simulation.missions[0]
    assert {r["metric"] for r in rows} <= {"time", "collisions", "success"}
    assert all(set(r) >= CONTRACT_KEYS for r in rows)
    by_metric = {r["metric"]: r for r in rows}
    assert by_metric["collisions"]["simulation"] == sim.collisions_mean
    assert by_metric["collisions"]["model"] == on.model.missions[0].expected_collisions
    assert len(on.to_frames()["validation"]) == len(rows)


# ----------------------------------------------------------------------------- paper rules
def _row(key, source, **values):
    fields = {f.name: None for f in dataclasses.fields(paper_results.SourceRow)}
    fields.update(point=key, source=source, valid=True, censored=False, note="")
    return paper_results.SourceRow(**(fields | values))


def _fig4a_rows(grid, factor):
    """Fig. 4a rows: the simulator at 10 + d s (CI +- 0.1 s), the model at factor(d) times it."""
    rows = {}
    for p in grid:
        t = 10.0 + p.x_value
        rows[p.key, "simulator"] = _row(p.key, "simulator", time_s=t, time_ci95=(t - 0.1, t + 0.1))
        m = t * factor(p.x_value)
        for source in ("corrected", "paper"):
            rows[p.key, source] = _row(p.key, source, time_s=m, time_error_pct=100 * (m / t - 1))
    return rows


def test_wrong_direction_does_not_earn_partly():
    """Claim 1 says the model underestimates. Above the CI everywhere with errors shrinking
    with d (the old rule's 'partly') does not hold; below at every point with errors growing
    is partly."""
    grid = [p for p in paper_grid.paper_grid() if p.reported and p.figure == "4a"]
    above = paper_claims._claim_1(grid, _fig4a_rows(grid, lambda d: 1.2 - 0.002 * d), "corrected")
    assert above[0] == paper_claims.NOT and "above it at" in above[1]
    below = paper_claims._claim_1(grid, _fig4a_rows(grid, lambda d: 0.8 - 0.002 * d), "corrected")
    assert below[0] == paper_claims.PARTLY


@pytest.mark.slow
def test_claim_on_all_zero_comparisons_is_not_evaluable():
    """Claim 4 on Fig. 5 and 6 points where model and simulator both count 0.00-0.04
    collisions (CIs below 0.5): every comparison rounds to zero, nothing is at stake."""
    grid = [p for p in paper_grid.paper_grid() if p.reported and p.figure in ("5", "6")]
    rows = {}
    for p in grid:
        cc = 0.01 * (p.x_value % 5)
        t = 20.0 + p.x_value
        ci = (0.0, cc + 0.01)
        rows[p.key, "simulator"] = _row(
            p.key,
            "simulator",
            time_s=t,
            time_ci95=(t - 1, t + 1),
            collisions=cc,
            collisions_ci95=ci,
        )
        for source in ("corrected", "paper"):
            rows[p.key, source] = _row(p.key, source, time_s=t, collisions=cc / 2)
    verdict, numbers = paper_claims._claim_4(grid, rows, "corrected")
    assert verdict == paper_claims.NOT_EVALUABLE and "trivial" in numbers
    assert paper_claims.trivial(0.4, 0.3, (0.1, 0.49))
    assert not paper_claims.trivial(0.4, 0.3, (0.1, 0.6))  # the CI reaches a count of one
    # one point at stake (simulator 1.2 collisions, model 1.1): the claim is judged on it alone
    p = grid[0]
    rows[p.key, "simulator"] = dataclasses.replace(
        rows[p.key, "simulator"], collisions=1.2, collisions_ci95=(0.9, 1.5)
    )
    for source in ("corrected", "paper"):
        rows[p.key, source] = dataclasses.replace(rows[p.key, source], collisions=1.1)
    assert paper_claims._claim_4(grid, rows, "corrected")[0] == paper_claims.HOLDS


def test_extra_time_is_paired_over_arrived_episodes_and_timeouts_are_their_own_column():
    """Baseline: all four arrive in 10 s, the fifth times out. With the fault: 12, 13, a
    timeout (50 s), 11 and an arrival at 30 s where the baseline timed out. Pairs that
    arrived in both: 2, 3, 1 s -> +2 s over 3 pairs; one added timeout; the restricted
    difference over all five (2 + 3 + 40 + 1 - 20) / 5 = 5.2 s mixes the timeout in."""
    base = SimpleNamespace(
        times_s=np.array([10.0, 10, 10, 10, 50]),
        timeout_s=50.0,
        success=np.array([True, True, True, True, False]),
    )
    fault = SimpleNamespace(
        times_s=np.array([12.0, 13, 50, 11, 30]),
        timeout_s=50.0,
        success=np.array([True, True, False, True, True]),
    )
    extra, ci, pairs, added = reproduce.paired_extra(fault, base)
    assert extra == pytest.approx(2.0) and pairs == 3 and added == 1
    assert ci[0] < 2.0 < ci[1]
    restricted = reproduce.restricted_times(fault) - reproduce.restricted_times(base)
    assert restricted.mean() == pytest.approx(5.2)
    none_arrived = SimpleNamespace(
        times_s=np.full(5, 50.0), timeout_s=50.0, success=np.zeros(5, bool)
    )
    assert reproduce.paired_extra(none_arrived, base) == (None, None, 0, 4)


def _fit_grid():
    grid = [p for p in paper_grid.paper_grid() if p.reported and p.figure in ("4a", "4b", "6")]
    bases = {name: load_spec(name) for name in ("khepera3", "pioneer3dx", "pioneer3at")}
    return grid, {p.key: paper_grid.model_spec(p, bases[p.robot])[1] for p in grid}


def _sims(grid, specs, constant_of):
    """Simulator rows exactly on the calibrated model with constant ``constant_of(point)``,
    CI +- 0.2 % of the time."""
    sims = {}
    for p in grid:
        inputs = dataclasses.replace(
            calibration.model.model_inputs_for_spec(specs[p.key]),
            mu_O=p.density,
            mu_R=p.box_side_m * 0.5,
        )
        p_miss = float(calibration.model.evaluate(inputs).p_miss)
        t, _, ok = calibration.calibrated_time(inputs, p_miss, constant_of(p))
        t = t if ok else 100.0
        sims[p.key] = _row(
            p.key,
            "simulator",
            time_s=t,
            time_ci95=(0.998 * t, 1.002 * t),
            collisions=0.0,
            collisions_ci95=(0.0, 0.0),
        )
    return sims


@pytest.mark.slow
def test_a_rejected_one_constant_fit_is_not_warranted():
    """Exp. I generated with c = 1.5, Exp. II with c = 6: each experiment's constant is exact
    and far from pi, but no single c fits both (chi^2 p ~ 0, the per-experiment CIs are
    disjoint): the family is rejected. The same grid generated with one c = 1.5 fits exactly
    (chi^2 0, p = 1) and is warranted."""
    grid, specs = _fit_grid()
    split = calibration.analyse(
        tuple(grid), specs, _sims(grid, specs, lambda p: 1.5 if p.experiment == "I" else 6.0)
    ).calibration
    per = {e: c for e, c, _, _ in split.per_experiment}
    assert per["I"] == pytest.approx(1.5, rel=1e-3) and per["II"] == pytest.approx(6.0, rel=1e-3)
    assert split.chi2_p < 1e-6 and split.experiments_agree is False
    assert not split.adequate and not split.warranted and split.verdict == "rejected"
    one = calibration.analyse(tuple(grid), specs, _sims(grid, specs, lambda p: 1.5)).calibration
    assert one.constant == pytest.approx(1.5, rel=1e-6) and one.chi2_p == pytest.approx(1.0)
    assert one.adequate and one.warranted and one.verdict == "warranted"
