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
from safetykit.model.variants import CALIBRATED_SWEEP_CONSTANT_SE, CALIBRATION_SIMULATOR_DIGEST
from safetykit.paper import calibration, write_outputs
from safetykit.paper import claims as paper_claims
from safetykit.paper import grid as paper_grid
from safetykit.paper import results as paper_results
from safetykit.paper import run as reproduce
from safetykit.spec import load_spec

SOURCES = {"simulator", "corrected", "paper", "calibrated"}


# ----------------------------------------------------------------------------- the grid
def test_grid_covers_every_experiment_and_reading():
    grid = paper_grid.paper_grid()
    assert len({p.key for p in grid}) == len(grid)
    reported = [p for p in grid if p.reported]
    assert {p.figure for p in reported} == {"4a", "4b", "5", "6", "7c", "7ab"}
    # Exp. I: three robots at 20 boxes of 0.6 m; Khepera III over 4 sides x 4 counts
    assert {p.robot for p in reported if p.figure == "4a"} == {
        "khepera3",
        "pioneer3dx",
        "pioneer3at",
    }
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


@pytest.mark.slow
def test_points_build_valid_specs_or_say_why_not():
    bases = {name: load_spec(name) for name in ("khepera3", "pioneer3dx", "pioneer3at")}
    for point in paper_grid.paper_grid():
        sim_spec, model_spec = paper_grid.model_spec(point, bases[point.robot])
        assert model_spec.obstacle_count == dict(point.updates)["environment.obstacles.count"]
        if sim_spec is None:  # only the Pioneers' 25 m^2 reading cannot be simulated
            assert point.robot != "khepera3" and point.arena == "5x5"


def test_correlated_readings_follow_the_papers_description():
    grid = {p.key: p for p in paper_grid.paper_grid()}
    ds0 = next(
        p
        for p in grid.values()
        if p.figure == "7ab"
        and p.faulty == "ds0"
        and p.injection == "cholesky"
        and p.reported is False
        and p.arena == "5x5"
        and p.sigma_reading == "band"
    )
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


# Constructed rows whose verdicts follow from the rules in safetykit/paper/claims.py, one case
# per verdict word. The simulator's time t = 10 + x + 10 side grows with d, sigma and the box
# side (flat at 20 s on Fig. 4b in the "does not hold" case), its E[CC] is x / 10 with a CI
# of +/- 0.1 s on the time and +/- 0.5 s on the extra times.
_MODEL = {
    # (time, E[CC]) of the model from the simulator's (t, cc) at x, per figure
    "holds": {
        "4a": lambda t, cc, x: (t * (0.9 + 0.002 * x), cc),  # below its CI, less so with d
        "4b": lambda t, cc, x: (0.9 * t, cc),  # grows with the box side as the simulator
        "5": lambda t, cc, x: (0.95 * t, cc),  # same trends, same rounded counts
        "6": lambda t, cc, x: (0.95 * t, cc),
    },
    "partly holds": {
        "4a": lambda t, cc, x: (t * (0.9 - 0.002 * x), cc),  # below, but |error| grows with d
        "4b": lambda t, cc, x: (20.0, cc),  # flat: only the simulator grows
        # trends follow, counts 3 apart at d = 15, 20 (2 of 4 equal; Fig. 6's counts round to
        # zero on both sides: trivial, left out of claim 4)
        "5": lambda t, cc, x: (0.95 * t, cc + 3 * (x > 12)),
        "6": lambda t, cc, x: (100 - x, cc),  # E[T] falls (1 of 4 series off), counts equal
    },
    "does not hold": {
        "4a": lambda t, cc, x: (t * (1.1 + 0.002 * x), cc),  # above, |error| grows with d
        "4b": lambda t, cc, x: (20.0, cc),  # flat, and so is the simulator
        "5": lambda t, cc, x: (100 - x, 100 - cc),  # every trend reversed, no count equal
        "6": lambda t, cc, x: (100 - x, 100 - cc),
    },
}
_EXTRA = {
    # simulated extra time [s] per faulty sensor, (Fig. 7c, Fig. 7a/b); 1 s if not listed
    "holds": ({"ds3": 9.0, "ds4": 7.0},) * 2,  # ds3, ds4 on top, separated by their CIs
    # ds3, ds4 on top, but the CIs overlap the third (7c) and each other (7a/b)
    "partly holds": ({"ds3": 9.0, "ds4": 8.0, "ds0": 7.9}, {"ds3": 9.0, "ds4": 8.0}),
    # ds0, ds1 cost most; correlated errors rank ds1 last (rank correlation < 0.8)
    "does not hold": (
        {"ds0": 9.0, "ds1": 8.0},
        {"ds0": 20.0, "ds1": 1.0, **{f"ds{i}": float(i) for i in range(2, 9)}},
    ),
}


def _constructed_rows(grid, case):
    rows = {}
    for p in grid:
        flat = case == "does not hold" and p.figure == "4b"
        truth, cc = (20.0 if flat else 10.0 + p.x_value + 10 * p.box_side_m), p.x_value / 10
        extra = None
        if p.figure in ("7c", "7ab") and p.faulty:
            extra = _EXTRA[case][p.figure == "7ab"].get(p.faulty, 1.0)
        rows[p.key, "simulator"] = _row(
            p.key,
            "simulator",
            time_s=truth,
            time_ci95=(truth - 0.1, truth + 0.1),
            collisions=cc,
            extra_time_s=extra,
            extra_time_ci95=None if extra is None else (extra - 0.5, extra + 0.5),
        )
        rule = _MODEL[case].get(p.figure, lambda t, cc, x: (t, cc))
        model, model_cc = rule(truth, cc, p.x_value)
        for source in ("corrected", "paper"):
            rows[p.key, source] = _row(
                p.key,
                source,
                time_s=model,
                collisions=model_cc,
                time_error_pct=100 * (model - truth) / truth,
            )
    return rows


@pytest.mark.parametrize("case", ["holds", "partly holds", "does not hold"])
def test_claim_rules_give_the_constructed_verdict(case):
    """Each rule of claims.py on rows built to meet it fully, in part, or not at all: all six
    claims get that verdict in both variants (5 and 6 judge the simulator alone)."""
    grid = [p for p in paper_grid.paper_grid() if p.reported]
    claims = paper_claims.judge_claims(grid, _constructed_rows(grid, case))
    assert [c.number for c in claims] == [1, 2, 3, 4, 5, 6]
    assert [(c.verdict, c.verdict_paper) for c in claims] == [(case, case)] * 6
    assert all(c.numbers for c in claims)


def test_claim_rules_say_not_evaluated_without_their_points():
    grid = [p for p in paper_grid.paper_grid() if p.reported and p.figure in ("4a", "4b")]
    claims = paper_claims.judge_claims(grid, _constructed_rows(grid, "holds"))
    assert [c.verdict for c in claims] == ["holds", "holds"] + [paper_claims.UNKNOWN] * 4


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
    return points, result, write_outputs(result, folder)


@pytest.mark.slow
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
        kinds = {
            (r["persistence"], r["reported"])
            for r in table
            if r["experiment"] == experiment and r["faulty"]
        }
        assert {("white", "true"), ("persistent", "false")} <= kinds
    # claims 5 and 6 are run again under Algorithm 1 without add-ons, never reported; the
    # extra times of fault points carry their pairs and added timeouts
    plain = [r for r in table if r["controller"] == "algorithm1"]
    assert plain and all(r["reported"] == "false" for r in plain)
    faulty = [r for r in table if r["source"] == "simulator" and r["faulty"] and r["extra_pairs"]]
    assert faulty and all(int(r["extra_pairs"]) <= int(r["episodes"]) for r in faulty)
    # the Pioneer at 25 m^2 is reported as outside the model's domain, not dropped
    out = [r for r in table if r["robot"] == "pioneer3dx" and r["arena"] == "5x5"]
    assert out and all(r["valid"] == "false" and r["note"] for r in out)


@pytest.mark.slow
def test_claims_and_errors_in_the_result(small_run):
    """What the reduced grid decides by construction; the rest is four episodes of noise, so
    the verdicts of claims 1, 3 and 4 are only checked to be the rules applied to the rows."""
    points, result, _ = small_run
    claims = {c.number: c for c in result.claims}
    assert list(claims) == [1, 2, 3, 4, 5, 6]
    rows = {(r.point, r.source): r for r in result.rows}
    assert paper_claims.judge_claims(points, rows) == result.claims
    assert all(c.verdict in paper_claims.VERDICTS for c in result.claims)
    # Fig. 4b at two box sides, Fig. 7c with ds0, ds3, ds4 faulty and Fig. 7a/b (scaling) with
    # them primary, all in the Khepera's 5 x 5 m arena, which always simulates: claims 2, 5 and
    # 6 are judged. Claims 5 and 6 rest on the simulator alone: one verdict for both variants.
    for number in (2, 5, 6):
        assert claims[number].verdict != paper_claims.UNKNOWN
    for number in (5, 6):
        assert claims[number].verdict_paper == claims[number].verdict
        assert claims[number].verdict_algorithm1 in paper_claims.VERDICTS
        assert claims[number].verdict_algorithm1 != paper_claims.UNKNOWN
        settings = {r.setting for r in claims[number].extra}
        assert len(settings) == 2 and any("Algorithm 1" in s for s in settings)
    assert all(claims[n].verdict_algorithm1 is None for n in (1, 2, 3, 4))
    # The model's E[T] grows with the box side in both variants (larger obstacles: longer
    # detours), so claim 2 holds at least in part whatever the simulator's noise.
    sides = sorted({p.box_side_m for p in points if p.figure == "4b"})
    assert len(sides) == 2
    for variant in ("corrected", "paper"):
        small, large = (
            np.mean(
                [
                    rows[p.key, variant].time_s
                    for p in points
                    if p.figure == "4b" and p.box_side_m == side
                ]
            )
            for side in sides
        )
        assert large > small
    assert paper_claims.NOT not in (claims[2].verdict, claims[2].verdict_paper)
    assert {e.variant for e in result.errors} == {"corrected", "paper", "calibrated"}
    assert result.calibration.rule and result.run.quick


@pytest.mark.slow
def test_pdf_has_the_figure_captions_and_the_summary(small_run):
    pypdf = pytest.importorskip("pypdf")
    _, result, written = small_run
    pdf = next(p for p in written if p.suffix == ".pdf")
    text = " ".join(page.extract_text() for page in pypdf.PdfReader(str(pdf)).pages)
    text = " ".join(text.split())
    for caption in (
        "Fig. 4a redrawn",
        "Fig. 4b redrawn",
        "Fig. 5 redrawn",
        "Fig. 6 redrawn",
        "Fig. 7a, b redrawn",
        "Fig. 7c redrawn",
        "Sweep constant fit",
    ):
        assert caption in text
    assert "QUICK RUN" in text
    markdown = next(p for p in written if p.suffix == ".md").read_text()
    assert (
        markdown.count("\n| ") >= 6 and "safetykit reproduce --out reports/validation" in markdown
    )
    assert "Algorithm 1, no add-ons" in markdown and "added timeouts" in markdown
    assert "not evaluable" in markdown and result.calibration.verdict in markdown
    assert "Algorithm 1 without add-ons" in text and "added timeouts" in text


@pytest.mark.slow
def test_cli_runs_quick_on_a_tiny_grid(tmp_path, monkeypatch, capsys):
    tiny = tuple(p for p in _small_grid() if p.figure in ("4a", "7c"))[:6]
    monkeypatch.setattr("safetykit.paper.paper_grid", lambda: tiny)
    code = main(
        ["reproduce", "--quick", "--episodes", "3", "--workers", "1", "--out", str(tmp_path)]
    )
    assert code == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "paper-validation.csv",
        "paper-validation.md",
        "paper-validation.pdf",
    ]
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
    assert CALIBRATED_SWEEP_CONSTANT_SE > 0


def test_calibration_constant_was_fitted_on_todays_simulator():
    """The ``calibrated`` variant's constant is only the fit of the simulator it names."""
    recorded = CALIBRATION_SIMULATOR_DIGEST
    today = reproduce.simulator_digest()
    assert len(today) == 12 and today == recorded, (
        f"safetykit.model.CALIBRATED_SWEEP_CONSTANT was fitted on simulator source {recorded}, "
        f"today's simulator is {today}. Re-fit: run `.venv/bin/safetykit reproduce --out "
        "reports/validation` (the full run, not --quick), copy c and its standard error from "
        "the 'sweep constant' section of reports/validation/paper-validation.md into "
        "CALIBRATED_SWEEP_CONSTANT and CALIBRATED_SWEEP_CONSTANT_SE (safetykit/model/variants.py), "
        "its 'simulator source' digest into CALIBRATION_SIMULATOR_DIGEST, and the file to "
        "docs/paper-validation.md."
    )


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
