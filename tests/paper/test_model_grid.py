"""The model-validation grid (docs/model-validation.md): split, fit, error table, rule, files.

Sources of truth: the split rule and the default rule as docs/model-validation.md states them,
hand arithmetic on constructed outcomes, a fraction the fit must recover from values it was
generated from, and the simulator digest the stored fraction names. The end-to-end run uses a
4-point grid and a handful of episodes; the full grid is not part of CI.
"""

from __future__ import annotations

import dataclasses
import json
import math

import pytest
from pypdf import PdfReader

from safetykit.cli import main
from safetykit.model import persistence
from safetykit.paper import modelgrid as analysis
from safetykit.paper import modelgrid as mg
from safetykit.paper import run as paper_run


# ----------------------------------------------------------------------------- the split
def test_grid_is_the_stated_factorial_and_its_split_is_fixed_disjoint_and_stratified():
    grid = mg.model_grid()
    # khepera3: 2 perceptions x 3 sigmas x 3 times x 2 biases x 2 densities; pioneer3dx: 1 x ...
    assert len(grid) == 72 + 36 == len({p.key for p in grid})
    assert grid == mg.model_grid()  # deterministic
    fit = {p.key for p in grid if p.half == "fit"}
    held = {p.key for p in grid if p.half == "held-out"}
    assert not fit & held and fit | held == {p.key for p in grid}
    for stratum in {(p.robot, p.perception) for p in grid}:
        mine = [p for p in grid if (p.robot, p.perception) == stratum]
        assert sum(p.half == "fit" for p in mine) == math.ceil(len(mine) / 2)
    # the rule is a seeded permutation: another seed gives another (equally sized) split
    other = mg.split([dataclasses.replace(p, half="") for p in grid], seed=1)
    assert [p.half for p in other] != [p.half for p in grid]
    assert sum(p.half == "fit" for p in other) == len(fit)


def test_a_point_sets_every_sensor_and_the_stated_keys():
    point = next(p for p in mg.model_grid() if p.robot == "khepera3" and p.perception == "fused")
    spec = point.spec()
    assert all(s.error.sigma == point.sigma_m for s in spec.sensors)
    assert all(s.error.bias == point.bias_m for s in spec.sensors)
    assert all(s.error.correlation_time == point.correlation_time_s for s in spec.sensors)
    assert spec.controller.perception == "fused"
    assert spec.environment.obstacles.count == point.obstacles
    assert [m.length_m for m in spec.missions] == [point.mission_m]


# ----------------------------------------------------------------------------- the fit
def _sim(collisions, time_s=10.0, timeouts=0, episodes=100, success=(0.9, 1.0)):
    return mg.SimValues(
        collisions,
        (collisions, collisions),
        time_s,
        (time_s, time_s),
        1.0,
        success,
        timeouts,
        episodes,
    )


def _toy_points():
    points = [
        mg.ModelGridPoint(f"p{i}", "khepera3", "nearest", 0.05, 1.0, 0.0, 10, 3.0) for i in range(4)
    ]
    halves = ("fit", "held-out", "fit", "held-out")
    return [dataclasses.replace(p, half=h) for p, h in zip(points, halves, strict=True)]


def _linear_model(slopes):
    """E[CC](f) = 0.01 + slope_i f at the nodes, for the points asked (by index)."""

    def evaluate(indices):
        return [
            [mg.Prediction(10.0, 0.01 + slopes[i] * f) for f in mg.FRACTION_NODES] for i in indices
        ]

    return evaluate


def test_fit_recovers_the_fraction_its_values_came_from():
    """The simulator equals the model at f = 0.4 at every fitting point: the fit returns 0.4
    with zero error (the interpolant is exact for values linear in f)."""
    points, slopes = _toy_points(), [0.1, 0.2, 0.05, 0.3]
    sims = [_sim(0.01 + s * 0.4) for s in slopes]
    fit, nodes = mg.fit_on_fitting_half(points, sims, _linear_model(slopes))
    assert fit.fraction == pytest.approx(0.4, abs=1e-4) and fit.objective_pct < 0.01
    assert fit.points == 2 and sorted(nodes) == [0, 2]  # only the fitting points evaluated


def test_the_fit_never_sees_a_held_out_point():
    points, slopes = _toy_points(), [0.1, 0.2, 0.05, 0.3]
    sims = [_sim(0.01 + s * f) for s, f in zip(slopes, (0.4, 0.9, 0.6, 0.1), strict=True)]
    asked = []

    def evaluate(indices):
        asked.extend(indices)
        return _linear_model(slopes)(indices)

    base, _ = mg.fit_on_fitting_half(points, sims, evaluate)
    assert sorted(asked) == [0, 2]
    moved = list(sims)
    moved[1], moved[3] = _sim(5.0), _sim(0.5)  # held-out simulator values changed
    assert mg.fit_on_fitting_half(points, moved, evaluate)[0] == base
    moved[0] = _sim(0.01 + 0.1 * 0.8)  # a fitting value changed: the fit moves
    assert mg.fit_on_fitting_half(points, moved, evaluate)[0].fraction != base.fraction


def test_no_point_to_fit_keeps_the_cruise_speed():
    fit, nodes = mg.fit_on_fitting_half(_toy_points(), [_sim(0.0)] * 4, _linear_model([0] * 4))
    assert fit.fraction == 1.0 and fit.objective_pct is None and nodes == {}


# ----------------------------------------------------------------------------- the errors
def _outcome(point, sim, **cc_time):
    predictions = {v: mg.Prediction(*cc_time.get(v, (0.1, 10.0))[::-1]) for v in analysis.VARIANTS}
    return mg.PointOutcome(point, sim, predictions)


def test_error_table_arithmetic_on_constructed_outcomes():
    """Held-out points 1 and 3 (by hand): E[CC] 0.15 vs 0.10 (+50 %) and 0.03 vs 0.04 (-25 %):
    mean 37.5 %, bias 12.5 %; times 11 vs 10 (+10 %) and 9 vs 10 (-10 %): mean 10 %, bias 0.
    Fitting point 0 has E[CC] below the floor, fitting point 2 timed out on 10 % of its
    episodes: neither enters its metric."""
    p = _toy_points()
    outcomes = [
        _outcome(p[0], _sim(0.01), persistent=(0.5, 12.0)),
        _outcome(p[1], _sim(0.10), persistent=(0.15, 11.0)),
        _outcome(p[2], _sim(0.05, timeouts=10), persistent=(0.05, 20.0)),
        _outcome(p[3], _sim(0.04), persistent=(0.03, 9.0)),
    ]
    errors = {(e.variant, e.half): e for e in analysis.error_tables(outcomes)}
    held = errors["persistent", "held-out"]
    assert (held.collisions_points, held.time_points) == (2, 2)
    assert held.collisions_mre_pct == pytest.approx(37.5)
    assert held.collisions_bias_pct == pytest.approx(12.5)
    assert held.time_mape_pct == pytest.approx(10.0) and held.time_bias_pct == pytest.approx(0)
    assert held.success_inside is None  # not modelled
    fit = errors["persistent", "fit"]
    assert (fit.collisions_points, fit.time_points) == (1, 1)
    assert fit.collisions_mre_pct == pytest.approx(0.0) and fit.time_mape_pct == 20.0
    # corrected (0.1, 10 s everywhere): held-out |0.1-0.1|/0.1 = 0 and |0.1-0.04|/0.04 = 150 %
    assert errors["corrected", "held-out"].collisions_mre_pct == pytest.approx(75.0)
    assert analysis.success_holds_one(outcomes) == (2, 2)


def _errors(variant, cc, time_pct, half="held-out"):
    return analysis.VariantErrors(variant, half, 5, cc, 0.0, 5, time_pct, 0.0, 0, 5, None)


def test_default_rule_picks_the_lowest_passing_error_or_keeps_corrected():
    errors = [
        _errors("corrected", 30.0, 5.0),
        _errors("persistent", 20.0, 8.0),
        _errors("calibrated", 10.0, 12.0),
        _errors("paper", 24.0, 9.0),
        _errors("persistent, cruise window", 1.0, 1.0),  # a reference, not a candidate
        _errors("corrected", 1.0, 1.0, half="fit"),
    ]  # in sample: ignored
    choice = analysis.default_variant(errors)
    assert (choice.variant, choice.corroborated) == ("persistent", True)
    none = analysis.default_variant([_errors("persistent", 26.0, 5.0), errors[2]])
    assert (none.variant, none.corroborated) == ("corrected", False)
    assert "not corroborated" in none.reason and none.rule == analysis.DEFAULT_RULE


# ----------------------------------------------------------------------------- provenance
def test_approach_fraction_was_fitted_on_todays_simulator():
    """The persistent variant's approach-speed fraction is only the fit of the simulator it
    names."""
    recorded = persistence.APPROACH_FIT_SIMULATOR_DIGEST
    today = paper_run.simulator_digest()
    assert 0.0 <= persistence.APPROACH_SPEED_FRACTION <= 1.0
    assert today == recorded, (
        f"safetykit.model.persistence.APPROACH_SPEED_FRACTION was fitted on simulator source "
        f"{recorded}, today's simulator is {today}. Re-fit: run `.venv/bin/safetykit reproduce "
        "--model-grid --out reports/validation` (not --quick), copy f from the fit line of "
        "reports/validation/model-validation.md into APPROACH_SPEED_FRACTION "
        "(safetykit/model/persistence/mission.py), the simulator digest into "
        "APPROACH_FIT_SIMULATOR_DIGEST, and the file to docs/model-validation.md."
    )


# ----------------------------------------------------------------------------- a real run
def _tiny_grid():
    points = [
        mg.ModelGridPoint(f"pioneer3dx/T{t:g}/n{n}", "pioneer3dx", "nearest", 0.3, t, 0.0, n, 10.0)
        for t in (1.0, 2.0)
        for n in (20, 40)
    ]
    return mg.split(points)


@pytest.mark.slow
def test_cli_model_grid_writes_both_studies_with_the_digest(tmp_path, monkeypatch, capsys):
    """``reproduce --model-grid`` on a 2-point paper grid and the 4-point Pioneer grid."""
    paper = tuple(p for p in paper_run.paper_grid() if p.figure == "4a" and p.reported)[:2]
    monkeypatch.setattr("safetykit.paper.paper_grid", lambda: paper)
    monkeypatch.setattr(mg, "model_grid", _tiny_grid)
    code = main(
        [
            "reproduce",
            "--quick",
            "--episodes",
            "3",
            "--workers",
            "1",
            "--model-grid",
            "--out",
            str(tmp_path),
        ]
    )
    assert code == 0
    names = sorted(p.name for p in tmp_path.iterdir())
    assert names == [
        "model-validation.json",
        "model-validation.md",
        "paper-validation.csv",
        "paper-validation.md",
        "paper-validation.pdf",
    ]
    assert "The model-validation grid" in (tmp_path / "paper-validation.md").read_text()
    pdf = PdfReader(str(tmp_path / "paper-validation.pdf"))
    pdf_text = " ".join(page.extract_text() for page in pdf.pages).replace("\n", " ")
    assert "held-out half" in pdf_text and paper_run.simulator_digest() in pdf_text.replace(" ", "")
    assert "model grid:" in capsys.readouterr().out
    data = json.loads((tmp_path / "model-validation.json").read_text())
    assert data["simulator_digest"] == paper_run.simulator_digest()
    assert len(data["outcomes"]) == 4 and data["episodes"] == mg.QUICK_EPISODES
    assert 0.0 <= data["fit"]["fraction"] <= 1.0
    assert {e["half"] for e in data["errors"]} == {"fit", "held-out"}
    for o in data["outcomes"]:  # the Pioneer's speed cap does not bind: both windows agree
        a, b = o["predictions"]["persistent"], o["predictions"]["persistent, cruise window"]
        assert a == b
    text = (tmp_path / "model-validation.md").read_text()
    assert "not modelled" in text and analysis.DEFAULT_RULE in text and "QUICK" in text
    assert text.count("| pioneer3dx/T") == 4 and "| pioneer3dx/nearest |" in text  # points, stratum
