"""The paper-validation document: its HTML and PDF, the template's data read from the result.

Everything here reads a frozen :class:`safetykit.paper.run.ValidationResult` and formats it;
nothing is recomputed (the error percentages, the fit and the verdicts are all in the result).
The HTML goes through the same jinja2 environment (autoescape, ``StrictUndefined``) and the
same confined weasyprint renderer as the safety case.

The figures (Fig. 4-7 redrawn, the fit, their captions and styles) moved to
:mod:`safetykit.paper.figures_plots`; their names stay importable from here.
"""

from __future__ import annotations

import math
from typing import Any

from safetykit.paper.figures_plots import (
    CAPTIONS,
    MODEL_STYLE,
    ROBOT_NAMES,
    SENSORS,
    SIM_STYLE,
    Z,
    _rows,
    calibration_figure,
    draw_figures,
    fig4a,
    fig4b,
    fig7ab,
    fig7c,
)

__all__ = [
    "CAPTIONS",
    "MODEL_STYLE",
    "ROBOT_NAMES",
    "SENSORS",
    "SIM_STYLE",
    "TEMPLATE",
    "Z",
    "calibration_figure",
    "draw_figures",
    "fig4a",
    "fig4b",
    "fig7ab",
    "fig7c",
    "fmt",
    "validation_context",
    "validation_html",
    "validation_pdf",
]

TEMPLATE = "paper_validation.html.j2"


# ----------------------------------------------------------------------------- documents
def fmt(value: float | None, digits: int = 3, suffix: str = "") -> str:
    """A number for display: ``digits`` significant digits, ``-`` for missing or NaN."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:.{digits}g}{suffix}"


def _ci(ci: tuple[float, float] | None, digits: int = 3) -> str:
    return "-" if ci is None else f"[{fmt(ci[0], digits)}, {fmt(ci[1], digits)}]"


def _point_rows(result: Any) -> list[dict[str, str]]:
    rows = _rows(result)
    out = []
    for p in result.points:
        if not p.reported:
            continue
        sim = rows[p.key, "simulator"]
        entry = {
            "figure": p.figure, "robot": p.robot,
            "where": f"{p.group} {p.faulty or ''} {p.x_label}={p.x_value:g}".strip(),
            "sim": f"{fmt(sim.time_s, 4)} {_ci(sim.time_ci95, 4)}" if sim.valid else sim.note,
            "success": fmt(sim.success_rate, 3), "flag": "timeouts" if sim.censored else "",
            "sim_cc": fmt(sim.collisions, 3), "extra": fmt(sim.extra_time_s, 3),
        }  # fmt: skip
        for source in MODEL_STYLE:
            row = rows[p.key, source]
            entry[source] = fmt(row.time_s, 4) if row.valid else "out of domain"
            entry[f"{source}_err"] = fmt(row.time_error_pct, 3)
        entry["corrected_cc"] = fmt(rows[p.key, "corrected"].collisions, 3)
        out.append(entry)
    return out


def validation_context(result: Any) -> dict[str, Any]:
    """The template's data: display strings read from the result, no computation."""
    cal, run = result.calibration, result.run
    verdict_class = {"holds": "pass", "partly holds": "warn", "does not hold": "fail"}
    return {
        "run": run,
        "quick": run.quick,
        "points": len(result.points),
        "reported_points": sum(p.reported for p in result.points),
        "claims": [
            {
                "c": c,
                "css": verdict_class.get(c.verdict, ""),
                "css_paper": verdict_class.get(c.verdict_paper, ""),
            }
            for c in result.claims
        ],  # fmt: skip
        "errors": [
            {
                "e": e,
                "mape": fmt(e.time_mape_pct, 3),
                "bias": fmt(e.time_bias_pct, 3),
                "max": fmt(e.time_max_abs_pct, 3),
                "cc": fmt(e.collisions_mae, 3),
            }
            for e in result.errors
        ],  # fmt: skip
        "calibration": {
            "c": cal,
            "constant": fmt(cal.constant, 4),
            "se": fmt(cal.std_error, 2),
            "ci": _ci(cal.ci95, 4),
            "chi2": fmt(cal.chi2_dof, 3),
            "z": fmt(None if cal.z_vs_pi is None else abs(cal.z_vs_pi), 3),
            "cv": fmt(cal.cv_mape_pct, 3),
            "corrected": fmt(cal.corrected_mape_pct, 3),
            "per": [(e, fmt(c, 3), fmt(s, 2), n) for e, c, s, n in cal.per_experiment],
            "held": [(e, fmt(c, 3)) for e, c in cal.held_out],
        },
        "decisions": result.decisions,
        "readings": [
            {"r": r, "corrected": fmt(r.corrected_mape_pct, 3), "paper": fmt(r.paper_mape_pct, 3)}
            for r in result.readings
        ],
        "point_rows": _point_rows(result),
    }


def validation_html(result: Any, templates=None, model_grid: Any = None) -> str:
    """The validation document's HTML (self-contained: figures as ``data:`` URIs).

    Raises
    ------
    ReportError
        A template is missing or broken, or a figure cannot be drawn.
    """
    from safetykit.errors import ReportError
    from safetykit.report.render import _render, templates_dir

    try:
        context = validation_context(result)
        context["figure_uris"] = draw_figures(result)
        context["captions"] = CAPTIONS
        context["model_grid"] = None
        if model_grid is not None:
            from safetykit.paper.modelgrid_report import pdf_section

            context["model_grid"] = pdf_section(model_grid)
    except Exception as exc:
        raise ReportError(
            f"cannot build the validation report: {type(exc).__name__}: {exc}"
        ) from exc
    return _render(TEMPLATE, templates or templates_dir(), context)


def validation_pdf(result: Any, templates=None, model_grid: Any = None) -> bytes:
    """The validation document as PDF bytes (the caller writes them atomically); with
    ``model_grid`` it carries the fixed grid's held-out error table (docs/model-validation.md)."""
    from safetykit.report.render import render_pdf

    return render_pdf(validation_html(result, templates, model_grid), templates)
