"""Context of the comparison page (``compare.pdf``) from a :class:`safetykit.compare.Comparison`.

Pure data, like :mod:`safetykit.report.context`: display strings read from the comparison,
nothing recomputed. One criteria table per design option against the baseline (file A),
the ranking changes and the margin changes (or a note that the files have none).
"""

from __future__ import annotations

from typing import Any

from safetykit.report.text import (
    METRIC_LABELS,
    STATUS_LABELS,
    VERDICT_LABELS,
    fmt,
    fmt_ci,
    limit_text,
    literal_tree,
    mission_label,
)


def signed(delta: float | int | None) -> str:
    """A change with its sign (``+0.1``, ``-2``); a dash when it cannot be formed."""
    text = fmt(delta)
    return f"+{text}" if delta is not None and text not in ("0", "–") and delta > 0 else text


def _status(cell: Any) -> str:
    if cell is None:
        return "absent"
    text = STATUS_LABELS[cell.status]
    if cell.status == "inconclusive" and cell.episodes_needed is not None:
        text += f" ({cell.episodes_needed:,} episodes needed)"
    return text if cell.counts_in_verdict else f"{text}, not counted"


def _criterion(change: Any, labels: list[str]) -> str:
    """The metric and its limit(s): one limit if the files agree, else each file's."""
    limits = {
        label: limit_text(c.kind, c.limit)
        for label, c in zip(labels, change.cells, strict=True)
        if c is not None
    }
    shown = set(limits.values())
    limit = (
        next(iter(shown))
        if len(shown) == 1
        else ", ".join(f"{text} ({label})" for label, text in limits.items())
    )
    name = METRIC_LABELS.get(change.metric, change.metric)
    return f"{name} {limit}" + (f" (#{change.occurrence + 1})" if change.occurrence else "")


def _mission(change: Any) -> str:
    length = next((c.length_m for c in change.cells if c is not None and c.length_m), None)
    return str(change.mission) if length is None else mission_label(change.mission, length)


def criteria_tables(comparison: Any) -> list[dict[str, Any]]:
    """One table per design option after the baseline: its rows against the baseline's."""
    labels = [o.label for o in comparison.options]
    tables = []
    for k in range(1, len(labels)):
        rows = []
        for change in comparison.criteria:
            base, cell = change.cells[0], change.cells[k]
            rows.append(
                {
                    "criterion": _criterion(change, labels),
                    "source": change.source,
                    "mission": _mission(change),
                    "base_value": fmt(None if base is None else base.value),
                    "value": fmt(None if cell is None else cell.value),
                    "value_delta": signed(change.value_deltas[k]),
                    "base_bound": fmt(None if base is None else base.bound),
                    "bound": fmt(None if cell is None else cell.bound),
                    "bound_delta": signed(change.bound_deltas[k]),
                    "base_status": _status(base),
                    "status": _status(cell),
                    "status_key": "absent" if cell is None else cell.status,
                    "changed": "->" in change.status_changes[k],
                }
            )
        tables.append({"base": labels[0], "label": labels[k], "rows": rows})
    return tables


def _margin(value: Any) -> str:
    """A margin leaf: a number, a ``[lo, hi]`` interval, or a list of numbers of any length."""
    if isinstance(value, list):
        return fmt_ci(value) if len(value) == 2 else "[" + ", ".join(fmt(v) for v in value) + "]"
    return fmt(value)


def compare_context(comparison: Any) -> dict[str, Any]:
    """The template context of ``templates/compare.html.j2`` (every string made literal)."""
    labels = [o.label for o in comparison.options]
    rankings: dict[str, list[dict[str, Any]]] = {}
    for change in comparison.ranking:
        rankings.setdefault(change.ranking, []).append(
            {
                "sensor": change.sensor,
                "ranks": [fmt(r) for r in change.ranks],
                "deltas": [signed(d) for d in change.rank_deltas[1:]],
            }
        )
    context = {
        "labels": labels,
        "others": labels[1:],
        "options": [
            {
                "label": o.label,
                "path": o.path,
                "spec": o.spec_name,
                "spec_path": o.spec_path,
                "sha": o.sha256[:12],
                "seed": fmt(o.seed),
                "episodes": fmt(o.episodes),
                "verdict": VERDICT_LABELS.get(o.verdict, o.verdict),
                "verdict_key": o.verdict,
            }
            for o in comparison.options
        ],
        "criteria": criteria_tables(comparison),
        "rankings": [{"name": name, "rows": rows} for name, rows in rankings.items()],
        "margins": [
            {
                "key": m.key,
                "cells": [_margin(v) for v in m.values],
                "deltas": [signed(d) for d in m.deltas[1:]],
            }
            for m in comparison.margins
        ],
        "notes": list(comparison.notes),
    }
    return literal_tree(context)
