"""Criticality against sourced envelopes and the safety ranking ordered by it, from
constructed dose-response ladders (safetykit/sensitivity/criticality.py,
docs/sensitivity-paired.md "Criticality"): each expected margin, ratio and status follows from
the stated rule by reading the ladder, so the assertions are exact."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
import yaml

from safetykit.judge.criteria import judge_dose_level
from safetykit.results import CriterionResult
from safetykit.results.criticality import (
    EFFECT_OUTPUTS,
    STATUS_ORDER,
    critical_sensors,
    worst_mode,
)
from safetykit.results.paired import DoseCurve, DoseLevel, Estimate
from safetykit.results.ranking import GroupRanking, RankedSensor, Rankings
from safetykit.sensitivity.criticality import (
    compare_sets,
    criticality,
    judge_curve,
    ranking_stability,
    safety_status,
    stability_runs,
    stability_seeds,
)
from safetykit.sensitivity.paired import paired_sensitivity
from safetykit.sensitivity.ranking import build_rankings, rank_by_criticality
from safetykit.spec import builtin_robot_dir, load_spec
from safetykit.spec.sensors import UNSTATED_SOURCE, BlindFault, DropoutFault, NoiseFault

MINIMAL = Path(__file__).resolve().parents[1] / "data" / "minimal.yaml"


def row(metric: str, status: str, needed: int | None = None) -> CriterionResult:
    return CriterionResult(
        metric,
        "simulation",
        "max",
        1.0,
        0.95,
        0,
        3.0,
        0.0,
        0.0,
        0.0,
        status,  # type: ignore[arg-type]
        status == "pass",
        needed,
    )


def curve(fault, ladder, mode=None, sensor="s", clearance=-0.01) -> DoseCurve:
    """A curve whose levels are ``ladder``: ``[(severity, collision status, time status)]``."""
    levels = []
    for severity, safety, other in ladder:
        rows = (
            row("collisions_per_km", safety, 500 if safety == "inconclusive" else None),
            row("time_overhead", other),
        )
        diff = {
            "collisions": Estimate(0.5 * severity, 0.0, severity),
            "min_clearance_m": Estimate(clearance * severity, 2 * clearance, 0.0),
            "impact_speed_mps": Estimate(0.1 * severity, 0.0, 0.2 * severity),
        }
        levels.append(DoseLevel(severity, severity, {}, diff, safety, rows))  # type: ignore[arg-type]
    mode = mode or fault.mode
    return DoseCurve(sensor, mode, mode, "m", 1.0, "factor", 8, tuple(levels))


NOISE = NoiseFault(mode="noise", sigma=0.02, source="datasheet: 1-sigma statistical error")
DROPOUT = DropoutFault(mode="dropout", p=0.25, source="measured: field log")


def test_a_failure_at_or_below_the_envelope_is_critical_with_the_bracket_below_it():
    # passes at 0.25 x, fails at 0.5 x: margin [0.25, 0.5] envelopes, ratio 0.25 < 1.
    c = judge_curve(
        curve(
            DROPOUT,
            [
                (0, "pass", "pass"),
                (0.25, "pass", "pass"),
                (0.5, "fail", "pass"),
                (1.0, "fail", "pass"),
            ],
        ),
        DROPOUT,
        8,
    )
    assert c.status == "critical"
    assert c.margin == pytest.approx((0.25 * 0.25, 0.5 * 0.25))  # in p, the mode's unit
    assert c.margin_ratio == pytest.approx(0.25)
    assert c.envelope == 0.25 and c.unit == "p" and c.source == "measured: field log"
    assert c.limiting_criterion == "collisions_per_km"
    # the effect is the paired difference at severity 1 (the envelope), signed
    assert c.effect["collisions"].value == 0.5 and c.effect["min_clearance_m"].value < 0
    assert c.effect["impact_speed_mps"].value == pytest.approx(0.1)  # the envelope's level
    assert c.effect["impact_speed_mps"].ci95 == pytest.approx((0.0, 0.2))


def test_lo_at_the_envelope_is_not_critical_and_a_straddle_is_inconclusive():
    holds = judge_curve(
        curve(NOISE, [(0, "pass", "pass"), (1.0, "pass", "fail"), (2.0, "fail", "fail")]), NOISE, 8
    )
    # the time row fails at 1 x but only safety rows decide a margin
    assert holds.status == "not_critical" and holds.margin_ratio == 1.0
    assert holds.margin == pytest.approx((0.02, 0.04))
    straddle = judge_curve(
        curve(
            NOISE,
            [
                (0, "pass", "pass"),
                (0.5, "pass", "pass"),
                (1.0, "inconclusive", "pass"),
                (2.0, "fail", "pass"),
            ],
        ),
        NOISE,
        8,
    )
    assert straddle.status == "inconclusive" and straddle.margin_ratio == 0.5
    assert straddle.margin == pytest.approx((0.01, 0.04))
    assert straddle.episodes_needed == 500  # from the envelope level's collision row
    beyond = judge_curve(
        curve(NOISE, [(0, "pass", "pass"), (0.5, "pass", "pass"), (1.0, "inconclusive", "pass")]),
        NOISE,
        8,
    )
    assert beyond.status == "inconclusive" and beyond.margin == (0.01, None)


def test_nothing_decided_or_a_failing_nominal_gives_no_margin():
    undecided = judge_curve(
        curve(NOISE, [(s, "inconclusive", "pass") for s in (0, 1, 2)]), NOISE, 8
    )
    assert undecided.margin is None and undecided.margin_ratio is None
    assert undecided.status == "inconclusive" and undecided.episodes_needed == 500
    nominal = judge_curve(curve(NOISE, [(s, "fail", "pass") for s in (0, 1)]), NOISE, 8)
    assert nominal.margin is None and nominal.status == "inconclusive"
    assert "nominal" in nominal.note
    # nothing passes below a failure: the lower end is 0 (nothing ruled out), ratio 0
    zero = judge_curve(curve(NOISE, [(0, "inconclusive", "pass"), (1.0, "fail", "pass")]), NOISE, 8)
    assert zero.margin == (0.0, 0.02) and zero.margin_ratio == 0.0 and zero.status == "critical"


def test_exposure_modes_have_an_envelope_of_the_whole_time_and_sources_default_to_choice():
    blind = BlindFault(mode="blind", fraction=0.3)
    c = judge_curve(
        curve(blind, [(0, "pass", "pass"), (0.5, "pass", "pass"), (1.0, "pass", "pass")]), blind, 8
    )
    assert (c.envelope, c.unit, c.status) == (1.0, "share of time", "not_critical")
    assert c.source == UNSTATED_SOURCE == "choice: not stated in the spec"


def test_status_is_critical_exactly_where_the_ratio_is_below_one_and_the_bracket_below():
    """Over every ladder of three levels after a passing nominal, the rule's three clauses."""
    statuses = ("pass", "fail", "inconclusive")
    seen = set()
    for a in statuses:
        for b in statuses:
            for d in statuses:
                ladder = [(0, "pass", "pass"), (0.5, a, "pass"), (1.0, b, "pass"), (2.0, d, "pass")]
                c = judge_curve(curve(NOISE, ladder), NOISE, 8)
                seen.add(c.status)
                hi = None if c.margin is None else c.margin[1]
                below = hi is not None and hi <= c.envelope + 1e-12
                assert (c.status == "critical") == (
                    c.margin_ratio is not None and c.margin_ratio < 1 and below
                )
                if c.status == "not_critical":
                    assert c.margin_ratio is not None and c.margin_ratio >= 1
                if c.status == "inconclusive" and c.margin_ratio is not None:
                    assert c.margin_ratio < 1 and not below  # the bracket straddles 1
    assert seen == set(STATUS_ORDER)


def test_safety_status_reads_only_safety_rows():
    assert safety_status([row("time_overhead", "fail")]) == "none"
    assert safety_status([row("collisions_per_km", "pass"), row("success_rate", "fail")]) == "pass"


def _entry(sensor: str, score: float) -> RankedSensor:
    return RankedSensor(
        sensor, 1, score, (score, score), False, None, None, None, "simulation", False
    )


def _rankings(entries) -> Rankings:
    group = GroupRanking(
        "safety", "simulation", None, "min_clearance_m", tuple(entries), True, "share"
    )
    other = replace(group, group="availability")
    return Rankings(group, other, replace(group, group="efficiency"), True)


def test_the_safety_ranking_follows_criticality_not_the_share():
    """The dropout scanner (critical at its measured envelope) ranks above the noise one
    (not critical at its datasheet envelope) although the noise one has the larger share;
    an inconclusive sensor sits between; availability is untouched."""
    dropout = judge_curve(
        curve(DROPOUT, [(0, "pass", "pass"), (0.5, "fail", "pass")], sensor="scanner_rr"),
        DROPOUT,
        8,
    )
    noise = judge_curve(
        curve(NOISE, [(0, "pass", "pass"), (1.0, "pass", "pass")], sensor="scanner_fl"), NOISE, 8
    )
    sonar = judge_curve(
        curve(
            NOISE,
            [(0, "pass", "pass"), (0.5, "pass", "pass"), (1.0, "inconclusive", "pass")],
            sensor="us",
        ),
        NOISE,
        8,
    )
    found = (noise, dropout, sonar)
    shares = [_entry("scanner_fl", 0.9), _entry("scanner_rr", 0.05), _entry("us", 0.3)]
    ranked = rank_by_criticality(_rankings(shares), found)
    safety = ranked.safety.entries
    assert [e.sensor for e in safety] == ["scanner_rr", "us", "scanner_fl"]
    assert [e.rank for e in safety] == [1, 2, 3]
    assert [e.critical for e in safety] == [True, False, False]
    assert [e.criticality for e in safety] == ["critical", "inconclusive", "not_critical"]
    assert safety[0].score == 0.05  # the share stays as supporting evidence
    assert ranked.availability == _rankings(shares).availability
    assert ranked.safety.critical == critical_sensors(found) == ("scanner_rr",)
    assert worst_mode(found, "us") is sonar


def test_equal_criticality_falls_back_to_the_share_and_ties():
    undecided = [
        judge_curve(
            curve(NOISE, [(0, "inconclusive", "pass"), (1.0, "inconclusive", "pass")], sensor=s),
            NOISE,
            8,
        )
        for s in ("a", "b")
    ]
    ranked = rank_by_criticality(_rankings([_entry("a", 0.1), _entry("b", 0.7)]), undecided)
    assert [e.sensor for e in ranked.safety.entries] == ["b", "a"]
    assert [e.rank for e in ranked.safety.entries] == [1, 1]  # criticality does not separate them
    assert ranked.safety.entries[0].tied_with == ("a",)
    assert rank_by_criticality(_rankings([_entry("a", 0.1)]), None) == _rankings([_entry("a", 0.1)])


def test_stability_sets_and_seeds():
    names = ("ds2", "ds3", "ds4")
    assert compare_sets(names, [("ds3",), ("ds3",), ("ds3",)])[:2] == (True, ())
    stable, moved, note = compare_sets(names, [("ds3",), ("ds3", "ds4"), ("ds2", "ds3")])
    assert (stable, moved) == (False, ("ds2", "ds4")) and "not settled" in note
    seeds = stability_seeds(41)
    assert seeds[0] == 41 and len(set(seeds)) == 3 and seeds == stability_seeds(41)
    assert all(isinstance(s, int) for s in seeds)


# ----------------------------------------------------------------------------- on the simulator
def _warehouse(dropout: dict, noise: dict):
    data = yaml.safe_load((builtin_robot_dir() / "warehouse_amr.yaml").read_text("utf-8"))
    data["environment"]["map"] = str(builtin_robot_dir() / data["environment"]["map"])
    data["sensors"][0]["faults"] = [dropout]
    data["sensors"][1]["faults"] = [noise]
    return load_spec(data)


@pytest.mark.slow
def test_warehouse_scanners_dropout_and_noise_get_sourced_criticality_entries():
    """The issue's case on the simulator, at a tiny budget (32 points x 2 episodes, 8 paired
    episodes per level, severities 0, 0.5, 1): a scanner with a measured 90 % dropout, the other
    with a datasheet 2 mm noise, the rangers on their kinds' envelopes. Every sensor has an
    entry per mode with its source; status, margin and ratio obey the rule (critical exactly
    where the ratio is below 1 with the bracket below the envelope); the safety ranking is
    ordered by it. (Whether the dropout scanner ranks first is the evidence's to say: at this
    budget no level of either scanner fails or passes the collision criterion, and then the
    Sobol share orders them; docs/sensitivity-paired.md, "Criticality".)"""
    dropout = {"mode": "dropout", "p": 0.9, "source": "measured: field log"}
    noise = {"mode": "noise", "sigma": 0.002, "source": "datasheet: 1-sigma statistical error"}
    spec = _warehouse(dropout, noise)
    budget = {"points": 32, "episodes": 2, "dose_episodes": 8, "severities": (0, 0.5, 1.0)}
    paired = paired_sensitivity(spec, seed=5, judge=judge_dose_level, workers=1, **budget)
    found = criticality(paired)
    assert found is not None
    modes = {(c.sensor, c.mode): c for c in found}
    assert {s for s, _ in modes} == set(spec.sensor_names)
    assert modes[("scanner_fl", "dropout")].source == "measured: field log"
    assert modes[("scanner_fl", "dropout")].envelope == 0.9
    assert modes[("scanner_rr", "noise")].source.startswith("datasheet:")
    assert modes[("us_front_l", "noise")].source.startswith("datasheet:")
    assert modes[("us_front_l", "dropout")].source.startswith("choice:")
    for c in found:
        hi = None if c.margin is None else c.margin[1]
        below = hi is not None and hi <= c.envelope + 1e-12
        ratio_below = c.margin_ratio is not None and c.margin_ratio < 1
        assert (c.status == "critical") == (ratio_below and below)
        if c.status == "inconclusive" and c.margin_ratio is not None:
            assert ratio_below and not below
        assert set(c.effect) == set(EFFECT_OUTPUTS)  # collisions, clearance, impact speed
    rankings = rank_by_criticality(build_rankings(spec.sensor_names, None, paired), found)
    keys = [(worst_mode(found, e.sensor).order, -e.score) for e in rankings.safety.entries]
    assert keys == sorted(keys)
    assert [e.sensor for e in rankings.safety.entries if e.critical] == list(
        critical_sensors([worst_mode(found, e.sensor) for e in rankings.safety.entries])
    )


def test_ranking_stability_reruns_the_envelopes_on_fresh_seeds():
    """A two-sensor spec (infrared, so each takes its kind's noise and dropout envelope) with a
    collision criterion: the first set is the ranking's, the two others come from fresh seeds,
    ``stable`` is their agreement, and the same call gives the same record."""
    data = yaml.safe_load(MINIMAL.read_text("utf-8"))
    data["acceptance"] = [{"metric": "collisions_per_km", "max": 2.0, "confidence": 0.95}]
    spec = load_spec(data)
    budget = {"points": 16, "episodes": 2, "dose_episodes": 4, "severities": (0, 1.0)}
    paired = paired_sensitivity(spec, seed=2, judge=judge_dose_level, workers=1, **budget)
    found = criticality(paired)
    assert found is not None and len(found) == 4  # 2 sensors x (noise, dropout)
    first = ranking_stability(spec, paired, found, judge=judge_dose_level, quick=True, workers=1)
    again = ranking_stability(spec, paired, found, judge=judge_dose_level, quick=True, workers=1)
    assert first == again
    assert paired.dose is not None and first.seeds == stability_seeds(paired.dose.seed)
    assert first.critical_sets[0] == critical_sensors(found)
    assert first.stable == (len(set(first.critical_sets)) == 1)
    assert first.episodes == 8  # the quick dose-response's episodes
    assert stability_runs(spec, quick=True) == 2 * (1 + 4) * 8


def test_between_equal_modes_the_worse_effect_at_the_envelope_is_the_worst_mode():
    ladder = [(0, "inconclusive", "pass"), (1.0, "inconclusive", "pass")]
    mild = judge_curve(curve(NOISE, ladder, clearance=-0.01), NOISE, 8)
    harsh = judge_curve(curve(DROPOUT, ladder, clearance=-0.05), DROPOUT, 8)
    assert mild.order == harsh.order  # neither decided: the same status and no ratio
    assert worst_mode((mild, harsh), "s") is harsh  # it takes more clearance at its envelope
