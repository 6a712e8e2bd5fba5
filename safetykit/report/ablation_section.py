"""Context of the report's fault-mode and ablation table, read from a frozen FaultModeStudy.

Pure data (docs/sensors.md, "Ablation"): per controller configuration its fault-free
baseline and its sensor ranking, whether switching the add-on off changes the ranking, and
the effect of every declared fault with every add-on on.
"""

from __future__ import annotations

from typing import Any

from safetykit.report.text import fmt, fmt_ci

METRIC_UNITS = {
    "extra_collisions": "extra red-zone entries per mission",
    "success_loss": "lost success rate",
    "extra_time_s": "extra mission time [s]",
}
SHOWN = 5  # sensors listed per ranking row


def _depends(k: int, c: Any, full: Any) -> str:
    if k == 0:
        return "–"
    if not (c.resolved or full.resolved):
        return "unresolved"
    return "yes" if c.depends else "no"


def _rows(configurations) -> list[dict[str, Any]]:
    rows = []
    for k, c in enumerate(configurations):
        ranked = [
            {"sensor": s, "score": fmt(c.scores[s], 3), "fault": c.worst[s]}
            for s in c.order[:SHOWN]
        ]
        base = c.baseline
        rows.append({
            "configuration": c.configuration,
            "baseline": (f"{fmt(base['time_s'], 3)} s, {fmt(base['collisions'], 3)} entries, "
                         f"success {fmt(base['success_rate'], 3)}"),
            "ranked": ranked,
            "rest": len(c.order) - SHOWN if len(c.order) > SHOWN else 0,
            "rho": "–" if c.rank_correlation is None else fmt(c.rank_correlation, 2),
            "depends": _depends(k, c, configurations[0]),
        })  # fmt: skip
    return rows


def fault_modes(study: Any) -> dict[str, Any] | None:
    """The ablation tables' context, or ``None`` when the study did not run."""
    if study is None:
        return None
    rankings = study.rankings or {study.metric: study.configurations}
    texts = study.dependences or {study.metric: study.dependence}
    tables = [
        {"metric": METRIC_UNITS.get(m, m), "dependence": texts[m], "rows": _rows(r)}
        for m, r in rankings.items()
    ]
    first = study.configurations[0].configuration
    effects = [
        {
            "sensor": e.sensor, "fault": e.fault,
            "collisions": fmt(e.extra_collisions, 3),
            "collisions_ci": fmt_ci(e.extra_collisions_ci95, 3),
            "success": fmt(e.success_change, 3), "success_ci": fmt_ci(e.success_change_ci95, 3),
            "time": fmt(e.extra_time_s, 3), "time_ci": fmt_ci(e.extra_time_ci95, 3),
            "blocked": fmt(e.blocked_s, 3),
        }
        for e in study.effects
        if e.configuration == first
    ]  # fmt: skip
    return {
        "episodes": study.episodes,
        "mission": study.mission,
        "threshold": fmt(study.threshold, 2),
        "tables": tables,
        "effects": effects,
        "first": first,
    }
