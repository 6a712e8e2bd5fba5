"""Context of the report's model-against-simulator block, read from a frozen ValidationResult.

Pure data (docs/results.md, ``validation``): where the model disagrees with the simulator on
any mission and metric, page 1 says in one sentence that the model is not corroborated for
this robot and that the simulator's evidence governs, with a small table of the comparisons.
"""

from __future__ import annotations

from typing import Any

from safetykit.report.text import fmt, mission_label

METRIC_NAMES = {
    "time": "time [s]: E[T] / mean of arrived episodes",
    "collisions": "collisions per mission: E[CC] / red-zone entries",
    "success": "success: model (arrives) / success rate",
}
TABLE_ROWS = 6
"""At most this many rows on page 1: with more comparisons only the disagreeing ones."""


def _row(r: Any) -> dict[str, str]:
    return {
        "mission": mission_label(r.mission, r.length_m),
        "metric": METRIC_NAMES.get(r.metric, r.metric),
        "model": fmt(r.model, 4),
        "simulation": fmt(r.simulation, 4),
        "ci": f"[{fmt(r.ci95[0], 4)}, {fmt(r.ci95[1], 4)}]",
        "accepted": f"[{fmt(r.accepted[0], 4)}, {fmt(r.accepted[1], 4)}]",
        "agree": "yes" if r.agree else "no",
        "note": r.note,
    }


def validation(result: Any, variant: str) -> dict[str, Any] | None:
    """The block's context, or ``None`` when nothing was simulated (``--no-sim``)."""
    if result is None:
        return None
    rows, bad = result.rows, result.disagreements
    sentence = ""
    if bad:
        metrics = ", ".join(dict.fromkeys(r.metric for r in bad))
        sentence = (
            f"The model ({variant} variant) is not corroborated for this robot: it lies outside "
            f"the simulator's tolerance on {len(bad)} of {len(rows)} comparisons ({metrics}), "
            "so the simulator's evidence governs."
        )
    shown = rows if len(rows) <= TABLE_ROWS or not bad else bad
    return {
        "sentence": sentence,
        "total": len(rows),
        "agreeing": len(rows) - len(bad),
        "rows": [_row(r) for r in shown],
        "hidden": len(rows) - len(shown),
        "variant": variant,
    }
