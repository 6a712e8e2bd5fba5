"""Page 1 of the report context: the cover, the summary of the criteria, the diagnosis.

Pure data, like :mod:`safetykit.report.context`: display strings read from the Assessment.
"""

from __future__ import annotations

from typing import Any

from safetykit.report import sensitivity_section as sensitivity_part
from safetykit.report.text import (
    DESCRIPTION_MAX,
    METRIC_LABELS,
    STATUS_LABELS,
    cut,
    fmt,
    limit_text,
    mission_label,
)


# ----------------------------------------------------------------------------- cover, summary
def _cover(a: Any) -> dict[str, Any]:
    description, note = cut(a.spec.description.strip(), DESCRIPTION_MAX, "description")
    inconclusive = inconclusive_lines(a)
    return {
        "robot": a.spec.name,
        "description": description,
        "description_note": note + "; the spec listing (appendix) has it all" if note else "",
        "spec_path": a.spec_info.path,
        "sha256": a.spec_info.sha256,
        "site_map": _site_map(a.spec),
        "tool_version": a.tool_version,
        "date": a.run.started,
        "seed": a.run.seed,
        "variant": a.model.variant,
        "wall_s": fmt(a.run.wall_s, 3),
        "inconclusive": inconclusive[:INCONCLUSIVE_SHOWN],
        "inconclusive_more": max(0, len(inconclusive) - INCONCLUSIVE_SHOWN),
    }


def _site_map(spec: Any) -> tuple[str, str] | None:
    """The site map file (as the spec names it) and its sha256, or None without a map."""
    site = getattr(spec, "site", None)
    if site is None or spec.environment.map is None:
        return None
    return spec.environment.map, site.map.sha256


def criterion_rows(a: Any) -> list[dict[str, Any]]:
    """One display row per judged criterion (metric, source, mission, limit, value, bound)."""
    rows = []
    for c in a.criteria:
        if c.confidence is None:
            bound_label = "= value"
        else:
            side = "upper" if c.kind == "max" else "lower"
            bound_label = f"{c.confidence:.0%} {side}"
        rows.append(
            {
                "metric": METRIC_LABELS.get(c.metric, c.metric),
                "metric_key": c.metric,
                "source": c.source,
                "mission": mission_label(c.mission, c.length_m),
                "limit": limit_text(c.kind, c.limit),
                "value": fmt(c.value),
                "bound": fmt(c.bound),
                "bound_label": bound_label,
                "passed": c.passed,
                "status": c.status,
                "result": STATUS_LABELS[c.status],
                "episodes_needed": _episodes_needed(c),
                "note": c.note,
            }
        )
    return rows


def _episodes_needed(c: Any) -> str:
    """An inconclusive row's episodes per mission to decide, as text (empty if decided)."""
    if c.status != "inconclusive" or c.value is None:
        return ""
    if c.episodes_needed is None:
        return "more episodes would not decide"
    return f"{c.episodes_needed:,} episodes needed"


INCONCLUSIVE_SHOWN = 8
"""Inconclusive rows listed on the cover; the summary table has them all."""


def inconclusive_lines(a: Any) -> list[str]:
    """Page 1's sentences on the inconclusive rows: per evaluated row its bound against the
    limit and the episodes per mission that would decide it; the rows not evaluated grouped
    by their reason, one sentence per reason."""
    lines = []
    unevaluated: dict[str, list[str]] = {}
    for c in a.criteria:
        if c.status != "inconclusive":
            continue
        metric = METRIC_LABELS.get(c.metric, c.metric)
        if c.value is None:
            reason = c.note.removeprefix("not evaluated: ") or "not evaluated"
            unevaluated.setdefault(reason, []).append(f"{metric} ({c.source}, mission {c.mission})")
            continue
        side = "upper" if c.kind == "max" else "lower"
        level = "" if c.confidence is None else f"{c.confidence:.0%} "
        text = (
            f"{metric}, {c.source}, mission {mission_label(c.mission, c.length_m)}: {level}{side} "
            f"bound {fmt(c.bound)} against {limit_text(c.kind, c.limit)} (value {fmt(c.value)}, "
            f"opposite bound {fmt(c.opposite_bound)}); "
        )
        if c.episodes_needed is None:
            text += "more episodes would not decide (the estimate is at the limit)"
        else:
            text += f"about {c.episodes_needed:,} episodes per mission would decide"
        lines.append(text)
    for reason, rows in unevaluated.items():
        lines.append(f"{len(rows)} rows not evaluated ({reason}): {', '.join(rows)}")
    return lines


def ranking_rows(a: Any) -> dict[str, Any] | None:
    """The three sensor rankings as display tables (safety first, the headline), or
    ``None`` when they were not run (:func:`.sensitivity_section.rankings`)."""
    return sensitivity_part.rankings(a.ranking)


def _summary(a: Any, rows: list[dict[str, Any]]) -> dict[str, Any]:
    ranking = ranking_rows(a)
    top = critical = safety = None
    if ranking is not None:  # safety's top three; the three rankings in the sensitivity section
        safety = ranking["safety"]
        top = safety["rows"][:3]
        critical = sum(r["critical"] for r in safety["rows"])
    return {
        "criteria": rows,
        "passed": sum(r["passed"] for r in rows),
        "failed": sum(r["status"] == "fail" for r in rows),
        "inconclusive": sum(r["status"] == "inconclusive" for r in rows),
        "total": len(rows),
        "spec_criteria": len(a.spec.acceptance),
        "top_sensors": top,
        "critical_count": critical,
        "safety_ranking": safety,
        "severity_ceiling_m": float(a.spec.sensitivity.sigma_bounds[1]),
        "dense": len(rows) + sum(bool(r["note"]) for r in rows) > 34,
    }


# ----------------------------------------------------------------------------- diagnosis
def _rows_text(rows: Any) -> str:
    """``metric (source, missions 0, 2)`` per metric and source, in the rows' order."""
    groups: dict[tuple[str, str], list[str]] = {}
    for r in rows:
        groups.setdefault((r.metric, r.source), []).append(str(r.mission))
    return ", ".join(
        f"{METRIC_LABELS.get(m, m)} ({src}, mission{'s' if len(ms) > 1 else ''} {', '.join(ms)})"
        for (m, src), ms in groups.items()
    )


def diagnosis_part(a: Any) -> dict[str, Any] | None:
    """Page 1's diagnosis sentence (``sentence``) and whether the failures are about sensing
    (``not_sensing``: every diagnosed failing row fails with perfect sensing too), or
    ``None`` when the run has no diagnosis (docs/results.md, ``diagnosis``)."""
    d = getattr(a, "diagnosis", None)
    if d is None:
        return None
    env, sensing = d.by_cause("environment_or_controller"), d.by_cause("sensing")
    undiagnosed = [r for r in d.criteria if r.note.startswith("undiagnosed")]
    parts = []
    if env:
        parts.append(
            f"fails with perfect sensing too ({_rows_text(env)}): the environment or the "
            "controller, not the sensors, causes it: revise the controller (its add-ons, "
            "speeds, zones) or the operating environment and mission (clutter, obstacle "
            "density, timeout); better sensors will not fix it"
        )
    if sensing:
        parts.append(
            f"fails only through sensing: {', '.join(d.blamed_sensors)} "
            f"({_rows_text(sensing)}): reduce these sensors' errors (calibration, better or "
            "redundant sensors) and reassess"
        )
    if undiagnosed and not (env or sensing):
        parts.append(
            "no failing row is diagnosed: with perfect sensing the rows stay inconclusive, "
            "so run more episodes before looking for a cause"
        )
    elif undiagnosed:
        parts.append(f"{len(undiagnosed)} other row(s) undiagnosed (inconclusive either way)")
    sentence = "; ".join(parts) + "." if parts else ""
    return {
        "sentence": sentence[:1].upper() + sentence[1:],
        "not_sensing": bool(env) and not sensing,
        "simulated": d.simulated,
    }
