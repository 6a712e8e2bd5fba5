"""Context of the fleet report (``fleet.pdf``): every robot, every mission, every criterion.

Like :mod:`safetykit.report.context`, pure data read from the frozen Assessments: an
overview row per robot, then per robot one row per mission (model and simulator side by
side) and one row per criterion row, with the criterion stated in full (metric, limit,
confidence) and its status. Nothing here computes a metric.
"""

from __future__ import annotations

from typing import Any

from safetykit.report.context import criterion_rows
from safetykit.report.text import (
    METRIC_LABELS,
    VERDICT_LABELS,
    fmt,
    limit_text,
    literal_tree,
    mission_label,
)


def criterion_statement(c: Any) -> str:
    """A criterion row's criterion in full, e.g. ``collisions per km ≤ 2 at 95 % confidence``."""
    text = f"{METRIC_LABELS.get(c.metric, c.metric)} {limit_text(c.kind, c.limit)}"
    return text if c.confidence is None else f"{text} at {c.confidence:.0%} confidence"


def _needed(c: Any) -> str:
    if c.status != "inconclusive":
        return ""
    if c.value is None:
        return "not evaluated"
    return "–" if c.episodes_needed is None else f"{c.episodes_needed:,}"


def _criteria(a: Any) -> list[dict[str, Any]]:
    """The safety case's criterion rows, each also with its criterion in full, the opposite
    bound and the episodes needed as the fleet table shows them."""
    rows = criterion_rows(a)
    for c, row in zip(a.criteria, rows, strict=True):
        row.update(
            criterion=criterion_statement(c), opposite=fmt(c.opposite_bound), needed=_needed(c)
        )
    return rows


def _missions(a: Any) -> list[dict[str, Any]]:
    sim = a.simulation.missions if a.simulation is not None else None
    rows = []
    for i, (planned, model) in enumerate(zip(a.spec.missions, a.model.missions, strict=True)):
        simulated = sim[i] if sim is not None else None
        rows.append(
            {
                "label": mission_label(i, model.length_m),
                "kind": "straight" if planned.waypoints is None else "waypoints",
                "time": fmt(model.expected_time_s),
                "collisions": fmt(model.expected_collisions),
                "p_miss": fmt(model.p_miss),
                "valid": model.valid,
                "sim_time": "not run" if simulated is None else fmt(simulated.time_mean_s),
                "sim_per_km": "not run" if simulated is None else fmt(simulated.collisions_per_km),
                "sim_success": "not run" if simulated is None else fmt(simulated.success_rate, 4),
            }
        )
    return rows


def _top_sensor(ranking) -> str:
    """The safety ranking's first sensor (``provisional`` when unconverged), or why none."""
    if ranking is None:
        return "not run"
    if not ranking.safety.entries:
        return "not ranked"
    first = ranking.safety.entries[0]
    return first.sensor + (" (provisional)" if first.provisional else "")


def fleet_robot(a: Any) -> dict[str, Any]:
    """One robot of the fleet report: the overview fields, its missions and its criteria."""
    statuses = [c.status for c in a.criteria]
    return {
        "robot": a.spec.name,
        "spec": a.spec_info.path,
        "sha": a.spec_info.sha256[:12],
        "verdict": VERDICT_LABELS[a.verdict],
        "verdict_key": a.verdict,
        "passed": statuses.count("pass"),
        "failed": statuses.count("fail"),
        "inconclusive": statuses.count("inconclusive"),
        "fused_sigma": fmt(a.model.fused_sigma_m),
        "top_sensor": _top_sensor(a.ranking),
        "simulated": "not run" if a.simulation is None else f"{a.simulation.episodes:,}",
        "missions": _missions(a),
        "criteria": _criteria(a),
    }


def build_fleet_context(assessments: list[Any]) -> dict[str, Any]:
    """Context of the fleet report: an overview row per robot, then each robot's missions
    and every criterion row in full, every string shown literally."""
    rows = [fleet_robot(a) for a in assessments]
    return literal_tree({"rows": rows, "count": len(assessments)})
