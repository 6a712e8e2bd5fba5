"""The template context of the safety-case report, built from a frozen Assessment alone.

Pure data: plain dicts, lists and display strings, no HTML, no figures, no weasyprint, and
no computation beyond formatting. Every number shown comes from the Assessment (or from the
validated spec's own derived properties); the report never re-runs a model. Sections that
a run switched off come out as ``None`` and the templates say "not run in this assessment".

This module assembles the whole context (:func:`build_context`, :func:`build_fleet_context`);
its parts live in :mod:`~safetykit.report.context_cover` (page 1: cover, criterion rows,
inconclusive sentences, summary, diagnosis) and :mod:`~safetykit.report.context_sections`
(system, domain, analytic model, the figure list), and every name is importable from here as
before.
"""

from __future__ import annotations

from typing import Any

from safetykit.report import evidence
from safetykit.report import margins_section as margins_part
from safetykit.report import rare_section as rare_part
from safetykit.report import sensitivity_section as sensitivity_part
from safetykit.report import validation_section as validation_part
from safetykit.report.context_cover import (
    INCONCLUSIVE_SHOWN,
    _cover,
    _summary,
    criterion_rows,
    diagnosis_part,
    inconclusive_lines,
    ranking_rows,
)
from safetykit.report.context_sections import (
    FIGURE_ORDER,
    _analytic,
    _domain,
    _local_rows,
    _sweep,
    _system,
    figure_list,
)
from safetykit.report.text import (
    ASSUMPTIONS,
    DISPLAY_FLOOR,
    RUNNING_TITLE_MAX,
    SECTIONS,
    VERDICT_LABELS,
    applied_errata,
    cut,
    fmt,
    listing,
    literal_tree,
)

__all__ = [
    "FIGURE_ORDER",
    "INCONCLUSIVE_SHOWN",
    "build_context",
    "build_fleet_context",
    "criterion_rows",
    "diagnosis_part",
    "figure_list",
    "inconclusive_lines",
    "ranking_rows",
]


def build_context(a: Any) -> dict[str, Any]:
    """The full template context of the safety-case report of one Assessment.

    Parameters
    ----------
    a
        A frozen :class:`safetykit.results.Assessment`.

    Returns
    -------
    dict
        Plain data for ``templates/safety_case.html.j2`` (figures are added by the renderer,
        keyed like ``figures``).
    """
    rows = criterion_rows(a)
    figures = figure_list(a)
    spec_text, listing_note = listing(a.spec_info.text)
    context = {
        "robot": a.spec.name,
        "running_title": cut(a.spec.name, RUNNING_TITLE_MAX, "name")[0],
        "verdict": VERDICT_LABELS[a.verdict],
        "verdict_key": a.verdict,
        "sections": SECTIONS,
        "figures": figures,
        "cover": _cover(a),
        "summary": _summary(a, rows),
        "diagnosis": diagnosis_part(a),
        "argument": evidence.argument(a, rows, figures),
        "system": _system(a),
        "domain": _domain(a),
        "analytic": _analytic(a),
        "margins": margins_part.margins(getattr(a, "margins", None)),
        "validation": validation_part.validation(getattr(a, "validation", None), a.model.variant),
        "rare_event": rare_part.rare_event(a),
        "local": _local_rows(a),
        "simulation": evidence.simulation(a.simulation),
        "sensitivity": sensitivity_part.sensitivity(a.sensitivity),
        "ranking": ranking_rows(a),
        "limitations": {
            "assumptions": ASSUMPTIONS,
            "errata": applied_errata(a.model.variant),
            "not_run": [
                part
                for part, result in (
                    ("the simulation", a.simulation),
                    ("the sensitivity analysis", a.sensitivity),
                    ("the fused-sigma sweep", _sweep(a)),
                )
                if result is None
            ],
            "warnings": list(a.warnings),
        },
        "appendix": {
            "spec_text": spec_text,
            "listing_note": listing_note,
            "display_floor": f"{DISPLAY_FLOOR:g}",
            "spec_path": a.spec_info.path,
            "versions": sorted(a.run.versions.items()),
            "command": a.run.command or "(run from Python: no command line)",
            "stages": [(k, fmt(v, 3)) for k, v in a.run.stage_s.items()],
        },
    }
    # Every string shown literally: invisible and control characters as visible escapes.
    return literal_tree(context)


def build_fleet_context(assessments: list[Any]) -> dict[str, Any]:
    """Context of the fleet report: an overview row per robot, then each robot's missions
    and every criterion row in full (:mod:`safetykit.report.fleet`)."""
    from safetykit.report.fleet import fleet_context

    return literal_tree(fleet_context(assessments))
