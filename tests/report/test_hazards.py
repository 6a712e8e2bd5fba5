"""The hazard log (safetykit/report/hazards.py, templates/_hazards.html.j2; docs/guide.md,
"The hazard log"): each hazard's causes, mitigations, evidence and residual risk follow from
the spec and the results, read from constructed records on the shared model-only
assessments (no assessment is run here)."""

from __future__ import annotations

import re
from dataclasses import replace

import pytest

from safetykit.judge.intervals import clopper_pearson_upper
from safetykit.report import render_html, render_template, templates_dir
from safetykit.report.context import hazards_part
from safetykit.report.hazards import (
    NOT_COVERED,
    declared_mitigations,
    hazard_log,
    stopping_distance,
)
from safetykit.report.text import SECTIONS
from safetykit.results import (
    Criticality,
    Effect,
    MissionSimulation,
    SimulationResult,
)
from safetykit.results.simulated import ImpactSpeed
from safetykit.spec import builtin_robots, load_spec

NAMES = sorted(builtin_robots())


def _entry(sensor: str, mode: str, status: str, ratio: float | None) -> Criticality:
    margin = None if ratio is None else (0.01 * ratio, 0.02)
    return Criticality(
        sensor=sensor,
        mode=mode,
        envelope=0.02,
        unit="p",
        source="measured: field log",
        label=f"{mode} p = 0.02",
        margin=margin,
        margin_ratio=ratio,
        effect={"collisions": Effect(0.5, (0.1, 0.9))},
        status=status,  # type: ignore[arg-type]
        searched_to=0.04,
        episodes=16,
    )


def _mission(length_m: float, total: int, moving: int, episodes: int = 16) -> MissionSimulation:
    km = episodes * length_m / 1000
    return MissionSimulation(
        length_m=length_m,
        episodes=episodes,
        successes=episodes,
        timeouts=0,
        time_mean_s=40.0,
        time_ci95=(39.0, 41.0),
        collisions_mean=total / episodes,
        collisions_ci95=(0.0, 1.0),
        collisions_total=total,
        collisions_per_km=total / km,
        distance_total_m=km * 1000,
        success_rate=1.0,
        contacts_total=0,
        min_clearance_m=0.01,
        timeout_s=140.0,
        collisions_moving_total=moving,
        collisions_moving_mean=moving / episodes,
        collision_episodes=min(total, episodes),
        impact_speed_mps=ImpactSpeed(0.3, 0.55) if total else None,
    )


def _simulated(a, missions):
    sim = SimulationResult(16, 1000, 1.0, 3, 1, "numba", "test", tuple(missions))
    return replace(a, simulation=sim)


def _by_kind(log, kind):
    return next(h for h in log.hazards if h.kind == kind)


def test_the_stopping_distance_is_v2_over_2a_plus_v_tr(robots):
    spec = load_spec("warehouse_amr")
    v, a, t_r = spec.body.cruise_speed, spec.body.max_deceleration, spec.body.reaction_time
    assert (v, a, t_r) == (0.8, 1.0, 0.12)
    # 0.8^2 / (2 x 1.0) + 0.8 x 0.12 = 0.32 + 0.096 = 0.416 m (robots/warehouse_amr.yaml).
    assert stopping_distance(spec) == pytest.approx(v**2 / (2 * a) + v * t_r, rel=1e-12)
    assert stopping_distance(spec) == pytest.approx(0.416, rel=1e-12)
    stopping = next(m for m in declared_mitigations(spec) if m.name == "stopping distance")
    # The speed-dependent field at cruise: 0.416 + 0.1 margin = 0.516 m, inside b_Y = 0.55.
    assert "= 0.416 m, within the protective band b_Y = 0.516 m" in stopping.declared
    assert hazards_part(robots.model_only("warehouse_amr"))["stopping"] == "0.416"


def test_two_scanners_cover_each_other_and_single_rays_nobody():
    spec = load_spec("warehouse_amr")
    redundancy = {m.sensors[0]: m.declared for m in declared_mitigations(spec) if m.sensors}
    # scanner_fl spans the whole degrees -90..180 (271), scanner_rr 90..360: they share
    # -90..0 and 90..180 (91 + 91), the front sonars' -15..15 add 1..15: 197 of 271 = 73 %.
    assert redundancy["scanner_fl"].startswith("its directions are also seen by scanner_rr")
    assert "73% of its 270° sector" in redundancy["scanner_fl"]
    assert "all of its 30° sector" in redundancy["us_front_l"]
    # The Khepera III's infrared sensors are single rays in distinct directions.
    khepera = declared_mitigations(load_spec("khepera3"))
    assert all(m.declared.startswith("no other sensor") for m in khepera if m.sensors)


def test_a_critical_mode_is_a_cause_and_its_sensor_hazard_occurs(robots):
    a = robots.model_only("warehouse_amr")
    entries = (
        _entry("scanner_rr", "dropout", "critical", 0.5),
        _entry("scanner_fl", "noise", "not_critical", 1.5),
    )
    log = hazard_log(replace(a, criticality=entries))
    rr = next(h for h in log.hazards if h.sensor == "scanner_rr")
    assert [(c.sensor, c.mode, c.source) for c in rr.causes] == [
        ("scanner_rr", "dropout", "criticality")
    ]
    assert rr.residual == "occurs" and "margin ratio 0.5" in rr.residual_text
    assert [e.status for e in rr.evidence] == ["critical"]
    # The loss of detection is a cause of both collision hazards; the mode that is not
    # critical is not.
    for kind in ("person_in_path", "fixed_structure"):
        sensing = [c for c in _by_kind(log, kind).causes if c.source == "criticality"]
        assert [(c.sensor, c.mode) for c in sensing] == [("scanner_rr", "dropout")]
    fl = next(h for h in log.hazards if h.sensor == "scanner_fl")
    assert fl.residual == "bounded"
    # Each sensor hazard carries its own redundancy, not another sensor's.
    assert [m.sensors for m in fl.mitigations] == [("scanner_fl",)]


def test_collisions_with_people_are_the_person_hazards_evidence(robots):
    a = robots.model_only("warehouse_amr")
    row = next(
        c
        for c in a.criteria
        if c.source == "simulation" and c.metric == "collisions_per_km" and c.mission == 0
    )
    judged = replace(row, value=6.7, bound=20.0, opposite_bound=1.0, status="fail", passed=False)
    missions = [_mission(27.8, 3, 2), _mission(39.2, 0, 0), _mission(30.9, 0, 0)]
    b = replace(_simulated(a, missions), criteria=(judged,))
    log = hazard_log(b)
    person = _by_kind(log, "person_in_path")
    sim = [e for e in person.evidence if e.source == "simulation"]
    assert sim[0].finding.startswith("2 red-zone entries with a moving obstacle in 16 episodes")
    assert "of 3 in all" in sim[0].finding and "max 0.55 m/s" in sim[0].finding
    assert person.residual == "occurs"
    assert person.residual_text.startswith("in simulation: 2 collisions with a moving")
    # The criterion row is evidence with its own status and whether it counts.
    rows = [e for e in person.evidence if e.source == "criterion"]
    assert [(e.status, e.counts_in_verdict) for e in rows] == [("fail", True)]
    # The other red-zone entry hit fixed structure.
    structure = _by_kind(log, "fixed_structure")
    assert structure.residual == "occurs" and "1 collision with fixed structure" in (
        structure.residual_text
    )


def test_no_collision_is_bounded_by_the_rule_of_three(robots):
    a = robots.model_only("warehouse_amr")
    missions = [_mission(27.8, 0, 0, 400), _mission(39.2, 0, 0, 400), _mission(30.9, 0, 0, 400)]
    person = _by_kind(hazard_log(_simulated(a, missions)), "person_in_path")
    # No collision in 400 episodes of 27.8 m: P(an episode collides) <= 1 - 0.05^(1/400),
    # one collision each, over 27.8 m: 0.269/km, within the spec's 0.5/km.
    bound = clopper_pearson_upper(0, 400, 0.95) / 0.0278
    assert bound == pytest.approx((1 - 0.05 ** (1 / 400)) / 0.0278, rel=1e-9)
    assert f"rate <= {bound:.3g}/km on mission 0" in person.residual_text
    assert person.residual == "bounded"
    # 16 episodes cannot bound it below 0.5/km: inconclusive, and the text says why.
    short = [_mission(27.8, 0, 0), _mission(39.2, 0, 0), _mission(30.9, 0, 0)]
    person = _by_kind(hazard_log(_simulated(a, short)), "person_in_path")
    assert person.residual == "inconclusive"
    assert "(16 episodes per mission bound the rate no lower)" in person.residual_text


def test_without_people_or_a_simulation_nothing_is_claimed(robots):
    log = hazard_log(robots.model_only("khepera3"))
    person, structure = log.hazards[:2]
    assert person.residual == "not_assessed" and "no person" in person.residual_text
    assert structure.residual == "not_assessed" and not structure.evidence
    assert all(h.residual == "not_assessed" for h in log.hazards[2:])
    assert "not exercised" in log.safety_functions[0].exercised
    assert log.not_covered == NOT_COVERED


@pytest.mark.parametrize("name", NAMES)
def test_every_robot_renders_its_hazard_log(robots, name):
    a = robots.model_only(name)
    context = {"hazards": hazards_part(a), "S": SECTIONS}
    html = render_template("_hazards.html.j2", templates_dir(), context)
    text = " ".join(re.sub(r"<[^>]+>", " ", html).split())
    assert "Hazard log (ISO 3691-4, ISO 13849)" in text
    assert "H1. Person in the path" in text and "H2. Collision with fixed structure" in text
    for i, sensor in enumerate(a.spec.sensor_names, start=3):
        assert f"H{i}. Loss or degradation of {sensor}" in text
    assert "diagnostic coverage (DC)" in text and "common cause failure" in text


def test_the_report_includes_the_hazard_log(robots):
    html = render_html(robots.model_only("warehouse_amr"))
    argument, system = html.index('id="argument"'), html.index('id="system"')
    assert argument < html.index('id="hazards"') < system


def test_a_path_follower_declares_its_field_sets_and_who_is_outside_the_safety_function():
    """warehouse_amr (path_follow): each scanner's field set is a mitigation of its own,
    reaching as far as its top-speed protective polygon's farthest vertex from the body
    centre (robot frame: 1.895 m ahead, 0.34 m aside), and the ultrasonic sensors, which
    carry no field set, are named as outside the safety function."""
    found = {m.name: m for m in declared_mitigations(load_spec("warehouse_amr"))}
    fields = found["protective field set of scanner_fl"]
    assert f"{(1.895**2 + 0.34**2) ** 0.5:.3g} m" in fields.declared
    assert "3 speed cases" in fields.declared
    outside = found["sensors outside the safety function"]
    assert outside.sensors == ("us_front_l", "us_front_r", "us_rear_l", "us_rear_r")
    assert "path following" in found["controller"].declared
