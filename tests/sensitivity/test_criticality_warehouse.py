"""Criticality on warehouse_amr as shipped: a lost scanner outranks a slightly noisy one.

The issue's figure: on warehouse_amr a scanner losing 90 % of its readings ranks above one
with 2 mm of extra noise. The reason is the scenario's hazard, not a ceiling: the picker who
steps out into the robot's path at half of mission 0 comes from the robot's left, which the
front-left scanner covers (docs/simulator.md, "Path following"); with 90 % of its readings
lost the protective field fires too late and the robot hits the picker, while 2 mm of noise
on the rear-right scanner moves no field decision. Judged on the safety criterion alone
(collisions_per_km at most 0.5 per km) on the dose-response's paired levels.
"""

from __future__ import annotations

from pathlib import Path

import yaml

from safetykit.judge.criteria import judge_dose_level
from safetykit.sensitivity import dose, paired
from safetykit.sensitivity.criticality import judge_curve
from safetykit.spec import load_spec

ROOT = Path(__file__).resolve().parents[2]


def test_a_lost_scanner_ranks_above_a_slightly_noisy_one():
    path = ROOT / "robots" / "warehouse_amr.yaml"
    data = yaml.safe_load(path.read_text())
    data["environment"]["map"] = str(path.parent / data["environment"]["map"])
    scanners = {s["name"]: s for s in data["sensors"]}
    scanners["scanner_fl"]["faults"] = [
        {"mode": "dropout", "p": 0.9, "source": "choice: the issue's lost scanner"}
    ]
    scanners["scanner_rr"]["faults"] = [
        {"mode": "noise", "sigma": 0.002, "source": "choice: the issue's noisy scanner"}
    ]
    spec = load_spec(data)
    factors, _ = paired.paired_factors(spec)
    plans = [
        p
        for p in dose.plan_curves(spec, factors)
        if p.role != "margin" and p.sensor in ("scanner_fl", "scanner_rr")
    ]
    found = dose.dose_response(
        spec, plans, severities=(0, 1), episodes=16, seed=3, judge=judge_dose_level, workers=1
    )
    faults = {(p.sensor, p.mode): p.fault for p in plans}
    entries = {
        c.sensor: judge_curve(c, faults[(c.sensor, c.mode)], c.episodes) for c in found.curves
    }
    lost, noisy = entries["scanner_fl"], entries["scanner_rr"]
    assert lost.status == "critical"  # the envelope level fails collisions_per_km
    assert lost.effect["collisions"].value > 0.5  # most paired episodes hit the picker
    assert noisy.status != "critical"
    assert noisy.effect["collisions"].value == 0.0
    assert lost.order < noisy.order  # the safety ranking's order (rank_by_criticality)
