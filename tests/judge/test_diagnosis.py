"""The diagnosis (docs/results.md, ``diagnosis``): every assessment judges its criteria again
on the spec with perfect sensing in the same worlds, and names each failing row's cause.

Kept fast: one short mission, a few dozen episodes, no sensitivity analysis (so the sensors
a ``sensing`` row names are every sensor with nominal error: the rule without a campaign).
"""

from __future__ import annotations

from dataclasses import replace
from io import BytesIO

import pypdf
import pytest

import safetykit
from safetykit.judge import diagnose
from safetykit.report import render_html, render_pdf
from safetykit.spec import builtin_robots, load_spec
from safetykit.spec.variants import noisy_sensors, perfect_sensing


@pytest.fixture(scope="module")
def khepera():
    return load_spec("khepera3")


def page_1(a) -> str:
    pdf = pypdf.PdfReader(BytesIO(render_pdf(render_html(a))))
    return " ".join(pdf.pages[0].extract_text().split()).lower()


@pytest.mark.parametrize("name", builtin_robots())
def test_perfect_sensing_zeroes_every_error_and_validates(name):
    # The variant is validated by with_values (it raises otherwise) and keeps the robot:
    # only the errors and the response noise go.
    spec = load_spec(name)
    perfect = perfect_sensing(spec)
    assert noisy_sensors(perfect) == ()
    for before, after in zip(spec.sensors, perfect.sensors, strict=True):
        assert (after.error.sigma, after.error.bias) == (0.0, 0.0)
        if after.response.kind == "lookup_table":
            assert all(row[2] == 0.0 for row in after.response.table)
            assert [r[:2] for r in after.response.table] == [r[:2] for r in before.response.table]
        if after.response.kind == "range_proportional":
            assert (after.response.a, after.response.b, after.response.c) == (0, 0, 0)
        assert (after.range, after.fov_deg, after.rays) == (
            before.range,
            before.fov_deg,
            before.rays,
        )
    assert perfect.environment == spec.environment and perfect.missions == spec.missions
    assert perfect.sigmas.max() == 0.0 and perfect.biases.max() == 0.0


@pytest.mark.slow
def test_a_time_limit_below_perfect_sensing_is_the_environment_or_controller(khepera):
    # The time overhead with perfect sensing is already ~0.12 (simulator) and 0.18 (model T0,
    # Eq. 3): a 2 % limit fails whatever the sensors, so no sensor may be named as the cause.
    limit = [{"metric": "time_overhead", "max": 0.02}]
    spec = khepera.with_values({"missions": [{"length": 3.0}], "acceptance": limit})
    a = safetykit.assess(spec, episodes=24, sensitivity=False)
    rows = a.diagnosis.criteria
    assert {(r.source, r.status) for r in rows} == {("model", "fail"), ("simulation", "fail")}
    assert all(
        r.cause == "environment_or_controller" and r.fails_with_perfect_sensing and r.sensors == ()
        for r in rows
    )
    assert "perfect sensing" in a.run.stage_s
    d = a.to_dict()["diagnosis"]
    assert [r["cause"] for r in d["criteria"]] == ["environment_or_controller"] * 2
    assert len(d["perfect_sensing"]["criteria"]) == 2
    assert len(a.to_frames()["diagnosis"]) == 2
    text = page_1(a)
    assert "fails with perfect sensing too" in text and "not the sensors" in text
    # Page 1 names no sensor beyond the spec's own description (which lists the ring).
    said = text[text.index("diagnosis (the same worlds") : text.index("spec file")]
    assert not any(name in said for name in spec.sensor_names) and "critical" not in text


@pytest.mark.slow
def test_a_long_bias_on_the_front_sensors_fails_only_through_sensing(khepera):
    # Perfect sensors except ds3 and ds4 reading 0.3 m long: the robot hits what is ahead.
    # With perfect sensing the same worlds give no collision (the bound passes the limit).
    front = {f"sensors[{i}].error.bias": 0.3 for i in (3, 4)}
    spec = perfect_sensing(khepera).with_values(
        front
        | {
            "missions": [{"length": 3.0}],
            "acceptance": [
                {"metric": "collisions_per_km", "max": 20.0},
                {"metric": "p_miss", "max": 0.01},
            ],
        }
    )
    a = safetykit.assess(spec, episodes=80, sensitivity=False)
    by = {(r.metric, r.source): r for r in a.diagnosis.criteria}
    sim = by["collisions_per_km", "simulation"]
    assert (sim.status, sim.perfect_status, sim.cause) == ("fail", "pass", "sensing")
    assert sim.sensors == ("ds3", "ds4") and not sim.fails_with_perfect_sensing
    # The model predicts several times the simulated red-zone entries (the validation's
    # collisions row disagrees), so its failing row does not count and is not diagnosed.
    model = by["collisions_per_km", "model"]
    assert (model.cause, model.sensors) == ("none", ())
    assert model.note == "not counted in the verdict: not diagnosed"
    text = page_1(a)
    assert "fails only through sensing: ds3, ds4" in text


def test_p_miss_fails_for_sigma_and_passes_at_zero_by_construction(khepera):
    # Model only (--no-sim): p_miss is 0 with perfect sensing (Eq. 3), so a failing p_miss row
    # is sensing, naming the noisy sensors with a fusion weight; simulator rows not evaluated.
    # Without a simulation no validation corroborates the model, so the row does not count in
    # the verdict and is not diagnosed (docs/results.md, "Which rows count"); marked as
    # counting, the same rows are diagnosed as sensing.
    limits = [{"metric": "p_miss", "max": 1e-6}, {"metric": "success_rate", "min": 0.9}]
    sigmas = {f"sensors[{i}].error.sigma": 0.05 for i in (3, 4)}
    noisy = khepera.with_values(sigmas | {"acceptance": limits})
    a = safetykit.assess(noisy, simulate=False, sensitivity=False)
    rows = {(r.metric, r.source, r.mission): r for r in a.diagnosis.criteria}
    row = rows["p_miss", "model", 0]
    assert (row.status, row.perfect_status, row.cause) == ("fail", "pass", "none")
    assert row.note == "not counted in the verdict: not diagnosed"
    counted = tuple(replace(c, counts_in_verdict=True) for c in a.criteria)
    d = diagnose(counted, a.diagnosis.perfect_sensing, simulated=False, noisy=("ds3", "ds4"))
    row = {(r.metric, r.source, r.mission): r for r in d.criteria}["p_miss", "model", 0]
    assert (row.status, row.perfect_status, row.cause) == ("fail", "pass", "sensing")
    assert set(row.sensors) <= set(noisy_sensors(noisy)) and {"ds3", "ds4"} <= set(row.sensors)
    assert all(r.cause == "none" for k, r in rows.items() if k[1] == "simulation")
    assert a.diagnosis.simulated is False and "perfect sensing" in a.run.stage_s
