"""Which criteria rows count in the verdict (docs/results.md, "Which rows count").

Source of truth: the stated rules. Simulator rows count; a model row counts only where the
validation of its mission agrees for every metric of ``CORROBORATED_BY`` (p_miss: time and
collisions); never in the calibrated variant, never without a validation; the verdict is
taken over the counting rows, and a criterion with no counting row is inconclusive.
"""

from __future__ import annotations

import dataclasses
from types import SimpleNamespace

import pytest

from safetykit.judge.criteria import CORROBORATED_BY, count_in_verdict, exit_code
from safetykit.report.context import verdict_basis
from safetykit.results import CriterionResult, verdict_of
from safetykit.results.criteria import MODEL_METRICS, decided_by, uncounted_criteria
from safetykit.results.validation import ValidationResult, ValidationRow


def row(metric="time_overhead", source="model", status="pass", mission=0) -> CriterionResult:
    return CriterionResult(
        metric=metric,
        source=source,
        kind="max",
        limit=0.5,
        confidence=None if source == "model" else 0.95,
        mission=mission,
        length_m=3.0,
        value=0.2,
        bound=0.2,
        opposite_bound=0.2,
        status=status,
        passed=status == "pass",
        episodes_needed=None,
    )


def check(metric: str, agree: bool, mission: int = 0, variant="corrected") -> ValidationRow:
    return ValidationRow(
        mission=mission,
        length_m=3.0,
        metric=metric,
        variant=variant,
        model=1.0,
        simulation=1.0,
        ci95=(0.9, 1.1),
        tolerance=0.1,
        floor=0.0,
        accepted=(0.8, 1.2),
        agree=agree,
    )


def validation(**agree: bool) -> ValidationResult:
    return ValidationResult(tuple(check(m, a) for m, a in agree.items()))


@pytest.mark.parametrize(
    ("metric", "agree", "counts"),
    [
        ("time_overhead", {"time": True, "collisions": False}, True),
        ("time_overhead", {"time": False, "collisions": True}, False),
        ("collisions_per_km", {"time": False, "collisions": True}, True),
        ("collisions_per_km", {"time": True}, False),  # no collisions row: not corroborated
        ("p_miss", {"time": True, "collisions": True}, True),
        ("p_miss", {"time": True, "collisions": False}, False),
        ("p_miss", {"time": False, "collisions": True}, False),
    ],
)
def test_a_model_row_counts_only_where_its_validation_metrics_agree(metric, agree, counts):
    (out,) = count_in_verdict([row(metric)], "corrected", validation(**agree))
    assert out.counts_in_verdict is counts
    assert out.status == "pass"  # the status is kept either way
    assert ("not counted in the verdict" in out.note) is not counts


def test_the_mapping_covers_every_model_metric():
    assert set(CORROBORATED_BY) == set(MODEL_METRICS)


def test_validation_of_another_mission_does_not_corroborate():
    v = ValidationResult((check("time", True, mission=1),))
    (out,) = count_in_verdict([row("time_overhead", mission=0)], "corrected", v)
    assert not out.counts_in_verdict and "no validation of time on mission 0" in out.note


def test_no_validation_and_the_calibrated_variant_never_count():
    (none,) = count_in_verdict([row()], "corrected", None)
    assert not none.counts_in_verdict and "switched off" in none.note
    agreeing = ValidationResult((check("time", True, variant="calibrated"),))
    (cal,) = count_in_verdict([row()], "calibrated", agreeing)
    assert not cal.counts_in_verdict and "calibrated variant judges nothing" in cal.note


def test_simulator_rows_always_count():
    (sim,) = count_in_verdict([row(source="simulation", status="fail")], "calibrated", None)
    assert sim.counts_in_verdict and sim.note == ""


def test_the_verdict_is_taken_over_the_counting_rows():
    uncounted_fail = dataclasses.replace(
        row(status="fail", metric="time_overhead"), counts_in_verdict=False
    )
    sim_pass = row(source="simulation", status="pass")
    # The model's failing row does not count; the simulator's passing row decides.
    assert verdict_of((uncounted_fail, sim_pass)) == "pass" and exit_code((sim_pass,)) == 0
    assert decided_by((uncounted_fail, sim_pass)) == (sim_pass,)
    # A criterion with no counting row (p_miss without corroboration) is inconclusive, even
    # if its row fails: exit 4, never 1.
    p_miss = dataclasses.replace(row("p_miss", status="fail"), counts_in_verdict=False)
    assert verdict_of((p_miss, sim_pass)) == "inconclusive"
    assert exit_code((p_miss, sim_pass)) == 4
    assert uncounted_criteria((p_miss, sim_pass)) == (("p_miss", "max", 0.5, 0),)
    # A counting failure still fails, and it alone decided.
    sim_fail = row(source="simulation", status="fail")
    assert verdict_of((p_miss, sim_pass, sim_fail)) == "fail"
    assert decided_by((p_miss, sim_pass, sim_fail)) == (sim_fail,)


def test_page_1_names_the_deciding_rows_and_the_uncounted_ones():
    # The report's page 1 reads the rows alone: the counting failure decided, the model row
    # that does not count is listed with its reason (the note's tail).
    sim_fail = row(source="simulation", status="fail")
    (model,) = count_in_verdict([row()], "corrected", None)
    basis = verdict_basis(SimpleNamespace(criteria=(model, sim_fail), verdict="fail"))
    assert basis["decided_by"] == ["simulation time_overhead, mission 0 (3 m) (fail)"]
    assert basis["undecided"] == []
    (line,) = basis["not_counted"]
    assert line.startswith("model time_overhead, mission 0 (3 m) (pass): no validation")
