"""The paper-validation study (safetykit reproduce): grid, sweep-constant fit, claims, outputs.

Sources of truth: the paper's Sec. IV experiment list (docs/robots.md, "The paper's
experiments"), docs/model.md E2 (the sweep constant), E11/E12/E14 (the readings run side by side),
and the model itself (the fit must recover a constant it generated). The end-to-end run uses
a reduced grid and a handful of episodes; the full run is not part of CI.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
from pathlib import Path

import numpy as np
import pytest

from safetykit.cli import main
from safetykit.paper import calibration
from safetykit.paper import claims as paper_claims
from safetykit.paper import grid as paper_grid
from safetykit.paper import results as paper_results
from safetykit.paper import run as reproduce
from safetykit.spec import load_spec

SOURCES = {"simulator", "corrected", "paper", "calibrated"}
VERDICT_WORDS = {"holds", "partly holds", "does not hold"}


# ----------------------------------------------------------------------------- the grid
def test_grid_covers_every_experiment_and_reading():
    grid = paper_grid.paper_grid()
    assert len({p.key for p in grid}) == len(grid)
    reported = [p for p in grid if p.reported]
    assert {p.figure for p in reported} == {"4a", "4b", "5", "6", "7c", "7ab"}
    # Exp. I: three robots at 20 boxes of 0.6 m; Khepera III over 4 sides x 4 counts
    assert {p.robot for p in reported if p.figure == "4a"} == {"khepera3", "pioneer3dx",
                                                                "pioneer3at"}  # fmt: skip
    assert len([p for p in reported if p.figure == "4b"]) == 16
    # Exp. II: sigma 1 m over d; sigma 0.1 .. 0.5 m
    assert sorted(p.x_value for p in reported if p.figure == "6") == [0.1, 0.2, 0.3, 0.4, 0.5]
    # Exp. III and IV: every Khepera sensor faulty / primary, plus the baseline
    assert len([p for p in reported if p.figure == "7c" and p.faulty]) == 9
    assert {p.injection for p in grid if p.figure == "7ab"} == {"scaling", "cholesky"}
    # readings side by side (E12, E14, radius), and the reported ones
    assert {p.arena for p in grid} == {"5x5", "25x25"}
    assert {p.radius for p in grid if p.figure == "4a"} == {"half-side", "half-diagonal"}
    assert {p.sigma_reading for p in grid if p.figure == "7c"} >= {"band", "metres", "raw"}
    assert all(p.arena == ("5x5" if p.robot == "khepera3" else "25x25") for p in reported)


def test_points_build_valid_specs_or_say_why_not():
    bases = {name: load_spec(name) for name in ("khepera3", "pioneer3dx", "pioneer3at")}
    for point in paper_grid.paper_grid():
        sim_spec, model_spec = paper_grid.model_spec(point, bases[point.robot])
        assert model_spec.obstacle_count == dict(point.updates)["environment.obstacles.count"]
        if sim_spec is None:  # only the Pioneers' 25 m^2 reading cannot be simulated
            assert point.robot != "khepera3" and point.arena == "5x5"


def test_correlated_readings_follow_the_papers_description():
    grid = {p.key: p for p in paper_grid.paper_grid()}
    ds0 = next(p for p in grid.values() if p.figure == "7ab" and p.faulty == "ds0"
               and p.injection == "cholesky" and p.reported is False and p.arena == "5x5"
               and p.sigma_reading == "band")  # fmt: skip
    sigmas = [v for k, v in ds0.updates if k.endswith("error.sigma")]
    band = paper_grid.SIGMA_READINGS["band"]
    # "ds1 gets 0.8 eps, ds2 0.6 eps, ...": marginals fade with the correlation to the primary
    assert sigmas[:5] == pytest.approx([band, 0.8 * band, 0.6 * band, 0.4 * band, 0.2 * band])


# ----------------------------------------------------------------------------- the fit
def test_fit_recovers_a_constant_the_model_generated():
    """docs/model.md E2: data from the model with c = 2.5 give back 2.5 within the fit's error."""
    rng = np.random.default_rng(20261213)
    points = [p for p in paper_grid.paper_grid() if p.reported and p.robot != "khepera3"]
    points += [p for p in paper_grid.paper_grid() if p.figure == "4b" and p.reported]
    bases = {name: load_spec(name) for name in ("khepera3", "pioneer3dx", "pioneer3at")}
    columns = []
    for point in points:
        spec = paper_grid.model_spec(point, bases[point.robot])[1]
        inputs = calibration.model.model_inputs_for_spec(spec)
        inputs = dataclasses.replace(inputs, mu_O=point.density)
        p_miss = float(calibration.model.evaluate(inputs).p_miss)
        time, _, ok = calibration.calibrated_time(inputs, p_miss, 2.5)
        if ok:
            se = 0.01 * time
            noisy = time + se * rng.standard_normal()
            R, b_Y = inputs.mu_R + inputs.r_Y, inputs.r_Y - inputs.r_R
            columns.append((inputs.d, inputs.v, inputs.mu_O, R, b_Y, p_miss, noisy, se))
    assert len(columns) >= 20
    fit = calibration.fit_sweep_constant(*calibration.fit_observations(*np.array(columns).T))
    assert abs(fit.constant - 2.5) < 3 * fit.std_error
    assert fit.std_error < 0.1
    assert fit.chi2_dof == pytest.approx(1.0, abs=0.6)


def test_fit_of_nothing_is_nan_not_an_error():
    fit = calibration.fit_sweep_constant(np.array([]), np.array([]), np.array([]))
    assert math.isnan(fit.constant) and fit.points == 0


# ----------------------------------------------------------------------------- claims
def _row(key, source, **values):
    fields = {f.name: None for f in dataclasses.fields(paper_results.SourceRow)}
    fields.update(point=key, source=source, valid=True, censored=False, note="")
    fields.update(values)
    return paper_results.SourceRow(**fields)


def test_claim_rules_give_a_verdict_word_on_synthetic_rows():
    """Every claim is judged from rows alone; a model that tracks the simulator passes 1-4."""
    grid = [p for p in paper_grid.paper_grid() if p.reported]
    rows = {}
    for p in grid:
        truth = 10.0 + p.x_value + p.box_side_m * 10  # grows with d, sigma, size, sensor
        extra = {"ds3": 9.0, "ds4": 8.0}.get(p.faulty, 1.0) if p.faulty else None
        rows[p.key, "simulator"] = _row(p.key, "simulator", time_s=truth,
                                        time_ci95=(truth - 0.1, truth + 0.1),
                                        collisions=p.x_value / 10, extra_time_s=extra,
                                        extra_time_ci95=None if extra is None else
                                        (extra - 0.5, extra + 0.5))  # fmt: skip
        for source in ("corrected", "paper"):
            model = truth * (0.9 + 0.002 * p.x_value)  # below, less so on longer paths
            rows[p.key, source] = _row(p.key, source, time_s=model, collisions=p.x_value / 10,
                                       time_error_pct=100 * (model - truth) / truth)  # fmt: skip
    claims = paper_claims.judge_claims(grid, rows)
    assert [c.number for c in claims] == [1, 2, 3, 4, 5, 6]
    assert all(c.verdict in VERDICT_WORDS and c.verdict_paper in VERDICT_WORDS for c in claims)
    assert [c.verdict for c in claims[:5]] == ["holds"] * 5
    assert all(c.numbers for c in claims)


# ----------------------------------------------------------------------------- end to end
def _small_grid():
    """A reduced grid: a few reported points of every figure plus the side-by-side readings."""

    def wanted(p) -> bool:
        if p.figure == "4a":  # both arenas and both radius readings
            return p.robot != "pioneer3at" and p.x_value in (2.0, 3.0, 5.0, 10.0, 15.0)
        if p.figure == "4b":
            return p.reported and p.x_value == 10 and p.box_side_m in (0.2, 0.6)
        if p.figure in ("5", "6"):
            return p.reported
        return (
            p.arena == "5x5"
            and p.faulty in (None, "ds0", "ds3", "ds4")
            and p.sigma_reading in ("none", "band")
            and p.injection != "cholesky"
        )

    return tuple(p for p in paper_grid.paper_grid() if wanted(p))


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    points = _small_grid()
    result = reproduce.run_validation(points, seed=3, episodes=4, quick=True, workers=1)
    folder = tmp_path_factory.mktemp("validation")
    return points, result, reproduce.write_outputs(result, folder)


def test_csv_has_one_row_per_point_and_source(small_run):
    points, result, written = small_run
    table = list(csv.DictReader(io.StringIO(Path(written[0]).read_text())))
    assert Path(written[0]).name == "paper-validation.csv"
    pairs = [(r["point"], r["source"]) for r in table]
    assert len(pairs) == len(set(pairs)) == 4 * len(points)
    assert {s for _, s in pairs} == SOURCES
    assert set(table[0]) == set(reproduce.CSV_COLUMNS)
    # Exp. III and IV run white (reported) and persistent errors side by side
    for experiment in ("III", "IV"):
        kinds = {(r["persistence"], r["reported"]) for r in table
                 if r["experiment"] == experiment and r["faulty"]}  # fmt: skip
        assert {("white", "true"), ("persistent", "false")} <= kinds
    # the Pioneer at 25 m^2 is reported as outside the model's domain, not dropped
    out = [r for r in table if r["robot"] == "pioneer3dx" and r["arena"] == "5x5"]
    assert out and all(r["valid"] == "false" and r["note"] for r in out)


def test_claims_and_errors_in_the_result(small_run):
    _, result, _ = small_run
    assert [c.number for c in result.claims] == [1, 2, 3, 4, 5, 6]
    assert all(c.verdict in paper_claims.VERDICTS for c in result.claims)
    assert {e.variant for e in result.errors} == {"corrected", "paper", "calibrated"}
    assert result.calibration.rule and result.run.quick


def test_pdf_has_the_figure_captions_and_the_summary(small_run):
    pypdf = pytest.importorskip("pypdf")
    _, result, written = small_run
    pdf = next(p for p in written if p.suffix == ".pdf")
    text = " ".join(page.extract_text() for page in pypdf.PdfReader(str(pdf)).pages)
    text = " ".join(text.split())
    for caption in ("Fig. 4a redrawn", "Fig. 4b redrawn", "Fig. 5 redrawn", "Fig. 6 redrawn",
                    "Fig. 7a, b redrawn", "Fig. 7c redrawn", "Sweep constant fit"):  # fmt: skip
        assert caption in text
    assert "QUICK RUN" in text
    markdown = next(p for p in written if p.suffix == ".md").read_text()
    assert (
        markdown.count("\n| ") >= 6 and "safetykit reproduce --out reports/validation" in markdown
    )


def test_cli_runs_quick_on_a_tiny_grid(tmp_path, monkeypatch, capsys):
    tiny = tuple(p for p in _small_grid() if p.figure in ("4a", "7c"))[:6]
    monkeypatch.setattr(reproduce, "paper_grid", lambda: tiny)
    code = main(["reproduce", "--quick", "--episodes", "3", "--workers", "1",
                 "--out", str(tmp_path)])  # fmt: skip
    assert code == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "paper-validation.csv", "paper-validation.md", "paper-validation.pdf"]  # fmt: skip
    assert "The paper's claims" in capsys.readouterr().out


def test_cli_rejects_bad_options_with_one_line(tmp_path, capsys):
    assert main(["reproduce", "--episodes", "1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:")
    assert not list(tmp_path.iterdir())


# ----------------------------------------------------------------------------- the variant
def test_calibrated_variant_is_corrected_with_the_fitted_constant():
    """model.evaluate(..., "calibrated") is the formula the validation fit uses, and T0 at
    Pr(miss) = 0 (docs/model.md: a miss probability of zero gives back T0)."""
    model = calibration.model
    spec = load_spec("pioneer3dx").with_values({"sensors[0].error.sigma": 0.4})
    inputs = model.model_inputs_for_spec(spec, "corrected")
    out = model.evaluate(inputs, "calibrated")
    corrected = model.evaluate(inputs, "corrected")
    c = model.CALIBRATED_SWEEP_CONSTANT
    time, collisions, ok = calibration.calibrated_time(inputs, float(corrected.p_miss), c)
    assert ok and float(out.expected_time) == pytest.approx(time, rel=1e-12)
    assert float(out.expected_collisions) == pytest.approx(collisions, rel=1e-12)
    assert float(out.p_miss) == float(corrected.p_miss)
    perfect = model.evaluate(dataclasses.replace(inputs, sigma_f=0.0), "calibrated")
    assert float(perfect.expected_time) == float(perfect.expected_time_perfect)
    assert model.sweep_constant("corrected") == math.pi and model.sweep_constant("paper") == 1
    assert model.CALIBRATED_SWEEP_CONSTANT_SE > 0


def test_calibrated_sensitivities_are_the_exact_derivatives():
    model = calibration.model
    spec = load_spec("khepera3").with_values({"sensors[3].error.sigma": 0.05})
    fused = model.fusion.resolve(spec)
    inputs = model.model_inputs_for_spec(spec, "calibrated", 0, fused)
    sigmas = spec.sigmas
    rho, w = fused.correlation.matrix, fused.weights_normalised
    d_time, d_cc = model.local_sensitivities(inputs, "calibrated", w, sigmas, rho, "cholesky")
    h = 1e-6
    up, down = sigmas.copy(), sigmas.copy()
    up[3] += h
    down[3] -= h

    def at(s):
        sigma_f = model.fusion.fused_sigma(w, s, rho, "cholesky")
        out = model.evaluate(dataclasses.replace(inputs, sigma_f=sigma_f), "calibrated")
        return float(out.expected_time), float(out.expected_collisions)

    (t1, c1), (t0, c0) = at(up), at(down)
    assert d_time[3] == pytest.approx((t1 - t0) / (2 * h), rel=1e-4)
    assert d_cc[3] == pytest.approx((c1 - c0) / (2 * h), rel=1e-4)


def test_spec_accepts_the_calibrated_variant():
    spec = load_spec("khepera3").with_values({"model.variant": "calibrated"})
    result = calibration.model.model_for_spec(spec)
    assert result.variant == "calibrated" and result.missions[0].valid
