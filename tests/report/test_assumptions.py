"""The model's assumptions A1-A6 checked against the spec and the run (docs/model.md,
"Checking the assumptions"): each status follows from a fact of the spec or the evidence."""

from __future__ import annotations

from dataclasses import replace

import pytest
from conftest import robot_group

from safetykit.model.equations import R_OVER_D_WARNING
from safetykit.report.assumptions import AssumptionCheck, check_assumptions, summary
from safetykit.report.context import build_context
from safetykit.report.gsn import gsn_svg
from safetykit.report.text import ASSUMPTIONS


def by_id(a) -> dict:
    return {c.id: c for c in check_assumptions(a)}


def test_every_assumption_gets_a_status_and_a_reason(robots):
    checks = check_assumptions(robots.model_only("khepera3"))
    assert [c.id for c in checks] == list(ASSUMPTIONS) == ["A1", "A2", "A3", "A4", "A5", "A6"]
    assert all(c.status in ("checked", "violated", "assumed") and c.how for c in checks)
    # Without a simulation nothing compares E[CC] with red-zone entries, nor the model with
    # anything: A3 and A6 can only be assumed.
    assert (checks[2].status, checks[5].status) == ("assumed", "assumed")


def test_static_arena_and_range_dependent_noise(robots):
    checks = by_id(robots.model_only("khepera3"))
    # The Khepera III arena has static random obstacles only: the simulator draws them so.
    assert checks["A1"].status == "checked"
    # Its IR sensors read through a lookup table and its controller reacts to the nearest
    # reading (Algorithm 1): the model's white Gaussian fused error does not describe that.
    assert checks["A2"].status == "violated"
    assert "ds0" in checks["A2"].how and "nearest reading" in checks["A2"].how
    # R / d of the paper's missions is at most 0.0953 (3 m path): under the warning level.
    ratios = [m.domain["R_over_d"] for m in robots.model_only("khepera3").model.missions]
    assert max(ratios) <= R_OVER_D_WARNING and checks["A4"].status == "checked"
    assert checks["A5"].status == "checked"


def test_people_and_a_site_map_break_the_static_poisson_field(robots):
    a1 = by_id(robots.model_only("warehouse_amr"))["A1"]
    assert a1.status == "violated"
    assert "2 moving obstacles (person)" in a1.how and "site map" in a1.how
    text = build_context(robots.model_only("warehouse_amr"))["argument"]["contexts"][0]["text"]
    assert "plus 2 moving people" in text


def test_a_long_region_of_interest_is_reported_against_the_warning_level(robots):
    a = robots.model_only("khepera3")
    first = a.model.missions[0]
    long_roi = replace(first, domain={**first.domain, "R_over_d": 2 * R_OVER_D_WARNING})
    changed = replace(a, model=replace(a.model, missions=(long_roi, *a.model.missions[1:])))
    a4 = by_id(changed)["A4"]
    assert a4.status == "violated" and "erratum E4" in a4.how


@robot_group("khepera3")
def test_simulation_checks_a3_in_the_simulator_and_a6_stays_assumed(robots):
    a = robots.quick("khepera3")
    checks = by_id(a)
    collisions = [v for v in a.validation.rows if v.metric == "collisions"]
    expected = "checked" if all(v.agree for v in collisions) else "violated"
    assert collisions and checks["A3"].status == expected
    # Corroboration by the simulator never checks the simulator itself.
    assert checks["A6"].status == "assumed" and "not the simulator against the robot" in (
        checks["A6"].how
    )


def test_the_argument_shows_the_counts_and_the_fidelity_node(robots):
    a = robots.model_only("khepera3")
    arg = build_context(a)["argument"]
    assert arg["assumption"]["text"].startswith(
        f"Model assumptions and validity domain: {summary(check_assumptions(a)[:5])}"
    )
    assert arg["fidelity"]["id"] == "A6" and "no simulation ran" in arg["fidelity"]["text"]
    svg = gsn_svg(arg)
    assert svg.count("<ellipse") == 2  # both assumption ovals are drawn


@pytest.mark.parametrize(
    ("statuses", "expected"),
    [
        (("checked", "checked", "assumed"), "2 checked, 1 assumed"),
        (("violated",), "1 violated"),
        ((), ""),
    ],
)
def test_summary_counts_in_a_fixed_order(statuses, expected):
    checks = tuple(AssumptionCheck(f"A{i}", "s", s, "h") for i, s in enumerate(statuses))
    assert summary(checks) == expected
