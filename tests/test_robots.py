"""Every shipped robot in robots/ loads, assesses and renders (the brief's definition of done)."""

from __future__ import annotations

import json
import math
import re

import pytest
from conftest import robot_group

from safetykit.results import assessment_json
from safetykit.spec import builtin_robots, load_spec

NAMES = sorted(builtin_robots())


@pytest.mark.parametrize("name", NAMES)
def test_every_robot_loads_and_its_model_rows_are_judged(robots, name):
    """The fast tier's share of this file: the model alone, judged on every criterion it can
    decide; with perfect sensing Eq. 5 gives Eq. 3's T0 (the slow tests add the simulator,
    the sensitivity stage and the PDF)."""
    spec = load_spec(name)
    data = json.loads(assessment_json(robots.model_only(name)))
    model_rows = [c for c in data["criteria"] if c["source"] == "model"]
    model_metrics = {"p_miss", "time_overhead", "collisions_per_km"}
    expected = sum(c.metric in model_metrics for c in spec.acceptance) * len(spec.missions)
    assert len(model_rows) == expected and data["simulation"] is None
    perfect = all(s.error.sigma == 0 and s.error.bias == 0 for s in spec.sensors)
    for mission in data["model"]["missions"] if perfect else ():
        d, v = mission["length_m"], spec.body.cruise_speed
        t0 = (d / v) / (1 - math.pi * spec.obstacle_density * spec.roi_radius**2)
        assert mission["expected_time_s"] == pytest.approx(t0, rel=1e-12)


@pytest.fixture(params=[pytest.param(name, marks=robot_group(name)) for name in NAMES])
def assessed(request, robots):
    """(name, spec, the robot's shared quick assessment: conftest.QUICK, 16 episodes)."""
    return request.param, load_spec(request.param), robots.quick(request.param)


@pytest.mark.slow
def test_assessment_is_complete_and_consistent(assessed):
    _, spec, a = assessed
    data = json.loads(assessment_json(a))
    assert data["spec"]["path"] == f"robots/{spec.source_file.rsplit('/', 1)[-1]}"
    assert data["simulation"]["episodes"] == 16
    assert len(data["model"]["missions"]) == len(data["simulation"]["missions"])
    # Safety and efficiency have a model output, so they rank every sensor; availability has
    # only the simulator's (docs/results.md, ``ranking``).
    for group in ("safety", "efficiency"):
        assert {r["sensor"] for r in data["ranking"][group]} == set(spec.sensor_names)
    # Perfect sensing by default: Pr(miss) = 0, and Eq. 5 then gives Eq. 3's T0 exactly (the
    # warehouse AMR declares its sensors' errors, docs/sites.md).
    perfect = all(s.error.sigma == 0 and s.error.bias == 0 for s in spec.sensors)
    for mission in data["model"]["missions"] if perfect else ():
        assert mission["p_miss"] == 0.0
        assert mission["expected_time_s"] == mission["expected_time_perfect_s"]
        d, v = mission["length_m"], spec.body.cruise_speed
        t0 = (d / v) / (1 - math.pi * spec.obstacle_density * spec.roi_radius**2)
        assert mission["expected_time_s"] == pytest.approx(t0, rel=1e-12)
    # One criterion row per criterion, mission and source that provides the metric.
    sources = {"p_miss": 1, "success_rate": 1, "time_overhead": 2, "collisions_per_km": 2}
    sources["impact_speed_mps"] = 1  # the simulator's alone: the model has no impact speed
    expected_rows = sum(sources[c.metric] for c in spec.acceptance) * len(spec.missions)
    assert len(data["criteria"]) == expected_rows
    # Over the rows that count (docs/results.md, "Which rows count"): fail, else inconclusive
    # (also for a criterion and mission no counting row judges), else pass.
    counted = [c for c in data["criteria"] if c["counts_in_verdict"]]
    statuses = {c["status"] for c in counted}
    key = ("metric", "kind", "limit", "mission")
    judged = {tuple(c[k] for k in key) for c in counted}
    if {tuple(c[k] for k in key) for c in data["criteria"]} - judged:
        statuses.add("inconclusive")
    expected = next(v for v in ("fail", "inconclusive", "pass") if v in statuses | {"pass"})
    assert data["verdict"] == expected
    assert all(c["pass"] == (c["status"] == "pass") for c in data["criteria"])


@pytest.mark.slow
def test_report_renders_with_name_verdict_hash_and_whole_spec(assessed, robots):
    name, spec, a = assessed
    text, pages = robots.quick_pdf(name)
    assert spec.name in text
    assert a.verdict.upper() in text
    assert a.spec_info.sha256[:16] in text.replace("\n", "").replace(" ", "")
    assert 6 <= pages <= 40
    listed = re.sub(r"\s+", " ", text)
    # The hazard log: persons, fixed structure and one hazard per sensor (docs/guide.md).
    assert "Hazard log (ISO 3691-4, ISO 13849)" in listed
    assert all(f"Loss or degradation of {s}" in listed for s in spec.sensor_names)
    # The appendix lists the spec file line by line.
    lines = [re.sub(r"\s+", " ", line).strip() for line in a.spec_info.text.splitlines()]
    lines = [line for line in lines if line]
    assert len(lines) > 50 and [line for line in lines if line not in listed] == []
