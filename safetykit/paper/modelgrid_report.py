"""The model grid's files: ``model-validation.md`` and ``model-validation.json`` (docs/
model-validation.md), written from a :class:`~safetykit.paper.modelgrid.ModelGridResult`."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

from safetykit.paper import modelgrid_analysis as analysis
from safetykit.paper.modelgrid import LEVELS, SPLIT_SEED


def _md(value: float | None, digits: int = 3) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def _pct(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f}"


def error_table(result, half: str = "held-out") -> list[str]:
    """The error table of one half as Markdown lines (one row per variant)."""
    held, total = analysis.success_holds_one(result.outcomes, half)
    lines = [
        "| variant | E[CC] error % (points) | E[CC] bias % | time error % (points) | "
        "time bias % | outside domain | success |",
        "|---|---|---|---|---|---|---|",
    ]
    for e in result.errors:
        if e.half != half:
            continue
        success = (
            f"inside CI at {e.success_inside} of {e.success_points}"
            if e.success_inside is not None
            else f"not modelled (assumes 1; the CI holds 1 at {held} of {total})"
        )
        lines.append(
            f"| {e.variant} | {_pct(e.collisions_mre_pct)} ({e.collisions_points}) | "
            f"{_pct(e.collisions_bias_pct)} | {_pct(e.time_mape_pct)} ({e.time_points}) | "
            f"{_pct(e.time_bias_pct)} | {e.outside} | {success} |"
        )
    return lines


def stratum_table(result, half: str = "held-out") -> list[str]:
    """Per robot and perception rule: every variant's E[CC] error and time error [%]."""
    strata = analysis.stratum_errors(result.outcomes, half)
    variants = [e.variant for e in next(iter(strata.values()), ())]
    lines = [
        "| stratum | " + " | ".join(variants) + " |",
        "|---|" + "---|" * len(variants),
    ]
    for name, errors in strata.items():
        cells = [
            f"{_pct(e.collisions_mre_pct)} ({e.collisions_points}) / "
            f"{_pct(e.time_mape_pct)} ({e.time_points})"
            for e in errors
        ]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def _levels_lines() -> list[str]:
    from safetykit.paper.modelgrid import CORRELATION_TIMES

    lines = []
    for robot, lv in LEVELS.items():
        lines.append(
            f"- **{robot}** ({lv.mission_m:g} m mission; perception "
            f"{', '.join(lv.perceptions)}): sigma {', '.join(f'{s:g}' for s in lv.sigmas)} m, "
            f"bias {', '.join(f'{b:g}' for b in lv.biases)} m, correlation time "
            f"{', '.join(f'{t:g}' for t in CORRELATION_TIMES)} s, obstacles "
            f"{', '.join(str(n) for n in lv.obstacles)}"
        )
    return lines


def summary_lines(result) -> list[str]:
    """The fit, the held-out table and the rule's outcome: the section ``paper-validation.md``
    carries and the head of ``model-validation.md``."""
    fit, choice = result.fit, result.default
    verdict = (
        f"**{choice.variant}** is the default: {choice.reason}."
        if choice.corroborated
        else f"`corrected` stays the default: {choice.reason}."
    )
    kind = "QUICK run, " if result.quick else ""
    return [
        f"{len(result.outcomes)} points ({kind}{result.episodes} episodes each, seed "
        f"{result.seed}, simulator source {result.simulator_digest}, {result.wall_s:.0f} s). "
        f"Fitted on the fitting half: the persistent variant's approach-speed fraction, "
        f"{fit.note}.",
        "",
        "Held-out half:",
        "",
        *error_table(result, "held-out"),
        "",
        f"Default rule (fixed before the run): {choice.rule}. Outcome: {verdict}",
    ]


def pdf_section(result) -> dict[str, Any]:
    """The validation PDF's section on the grid: display strings, no computation."""
    held, total = analysis.success_holds_one(result.outcomes, "held-out")
    rows = []
    for e in result.errors:
        if e.half != "held-out":
            continue
        success = (
            f"inside CI at {e.success_inside} of {e.success_points}"
            if e.success_inside is not None
            else f"not modelled (CI holds 1 at {held} of {total})"
        )
        rows.append(
            {
                "variant": e.variant,
                "cc": f"{_pct(e.collisions_mre_pct)} ({e.collisions_points})",
                "cc_bias": _pct(e.collisions_bias_pct),
                "time": f"{_pct(e.time_mape_pct)} ({e.time_points})",
                "time_bias": _pct(e.time_bias_pct),
                "outside": e.outside,
                "success": success,
            }
        )
    choice = result.default
    return {
        "points": len(result.outcomes),
        "episodes": result.episodes,
        "quick": result.quick,
        "seed": result.seed,
        "digest": result.simulator_digest,
        "fit": result.fit.note,
        "rows": rows,
        "rule": choice.rule,
        "outcome": (
            f"{choice.variant} is the default: {choice.reason}."
            if choice.corroborated
            else f"corrected stays the default: {choice.reason}."
        ),
    }


def model_grid_markdown(result) -> str:
    """``model-validation.md``: the grid, the split, the fit, both halves' tables, the points."""
    lines = [
        "# Model validation: every variant against the simulator on a fixed grid",
        "",
        f"Generated by `{result.command or 'safetykit reproduce --model-grid'}` (started "
        f"{result.started}). The grid, the split rule (seeded permutation, seed {SPLIT_SEED}, "
        "within each robot and perception rule) and the default rule are fixed in "
        "`safetykit/paper/modelgrid.py` and `modelgrid_analysis.py`; docs/model-validation.md "
        "explains them. Levels:",
        "",
        *_levels_lines(),
        "",
    ]
    if result.quick:
        lines += ["**This comes from a quick run: its numbers are indicative only.**", ""]
    lines += [*summary_lines(result), "", "Held-out half per stratum, E[CC] error % (points) "
              "/ time error % (points):", "", *stratum_table(result, "held-out")]  # fmt: skip
    lines += ["", "Fitting half (in sample):", ""]
    lines += [*error_table(result, "fit"), "", "## Every point", ""]
    lines += [
        "| point | half | sim E[CC] [95 % CI] | sim time s | success | corrected | paper | "
        "calibrated | persistent | cruise window | persistent E[T] s |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for o in result.outcomes:
        s, p = o.sim, o.predictions
        cc = [_md(p[v].collisions) for v in analysis.VARIANTS]
        lines.append(
            f"| {o.point.key} | {o.point.half} | {s.collisions:.3f} [{s.collisions_ci95[0]:.3f}"
            f", {s.collisions_ci95[1]:.3f}] | {_md(s.time_s, 4)} | {s.success_rate:.3f} | "
            + " | ".join(cc)
            + f" | {_md(p['persistent'].time_s, 4)} |"
        )
    return "\n".join(lines) + "\n"


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def model_grid_json(result) -> str:
    """``model-validation.json``: the whole result (points, simulator values, predictions,
    fit, errors, rule), with the simulator digest at the top level."""
    data = _plain(result)
    data["schema"] = "safetykit.model-validation/1"
    data["default_rule"] = analysis.DEFAULT_RULE
    return json.dumps(data, indent=1, sort_keys=True) + "\n"


def write_model_grid(result, folder: Path) -> list[Path]:
    """Write ``model-validation.{md,json}`` atomically into ``folder``; the paths written."""
    from safetykit.results import write_atomic

    payloads = {
        folder / "model-validation.json": model_grid_json(result).encode("utf-8"),
        folder / "model-validation.md": model_grid_markdown(result).encode("utf-8"),
    }
    for path, payload in payloads.items():
        write_atomic(path, payload)
    return sorted(payloads)
