"""The report's criticality table and stability finding (templates/_criticality.html.j2),
from constructed records: an unstable critical set must be reported as not settled and name
the sensors that move; a stable one must not claim more than was decided."""

from __future__ import annotations

import re
from types import SimpleNamespace

from safetykit.report.context import criticality_part
from safetykit.report.render import render_template, templates_dir
from safetykit.results.criticality import Criticality, Effect, RankingStability


def _entry(sensor: str, status: str, margin, ratio) -> Criticality:
    effect = {"collisions": Effect(0.25, (0.0, 0.5)), "min_clearance_m": Effect(-0.01, (-0.02, 0))}
    return Criticality(
        sensor,
        "dropout",
        0.9,
        "p",
        "measured: field log",
        "dropout p = 0.9",
        margin,
        ratio,
        effect,
        status,
        0.9,
        8,
        None if status != "inconclusive" else 216,
    )  # type: ignore[arg-type]


def _text(stable: bool) -> tuple[dict, str]:
    entries = (
        _entry("scanner_fl", "critical", (0.45, 0.9), 0.5),
        _entry("scanner_rr", "inconclusive", None, None),
    )
    sets = (("scanner_fl",), ("scanner_fl",), ("scanner_fl",) if stable else ("scanner_rr",))
    moved = () if stable else ("scanner_fl", "scanner_rr")
    stability = RankingStability((1, 2, 3), sets, stable, moved, 8)
    part = criticality_part(SimpleNamespace(criticality=entries, ranking_stability=stability))
    html = render_template("_criticality.html.j2", templates_dir(), {"criticality": part})
    return part, " ".join(re.sub(r"<[^>]+>", " ", html).split())


def test_the_table_shows_envelope_source_margin_ratio_effects_and_status():
    part, text = _text(stable=True)
    assert part["counts"] == {"critical": 1, "not_critical": 0, "inconclusive": 1}
    row = part["rows"][0]
    assert (row["envelope"], row["margin"], row["ratio"]) == ("0.9 p", "[0.45, 0.9]", "0.5")
    assert row["source"] == "measured: field log" and row["status"] == "CRITICAL"
    assert "+0.25 [0, 0.5]" in row["collisions"]
    assert "about 216 episodes" in text and "Stable critical set" in text
    assert "1 of 2 modes are inconclusive" in text  # stable only on what was decided


def test_an_unstable_set_is_not_stated_as_settled_and_names_the_movers():
    _, text = _text(stable=False)
    assert "Unstable critical set: the safety ranking is not settled" in text
    assert "move between seeds: scanner_fl, scanner_rr" in text
    assert "seed 3: scanner_rr" in text


def test_no_dose_response_means_no_section():
    assert criticality_part(SimpleNamespace(criticality=None, ranking_stability=None)) is None
