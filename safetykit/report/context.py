"""The template context of the safety-case report, built from a frozen Assessment alone.

Pure data: plain dicts, lists and display strings, no HTML, no figures, no weasyprint, and
no computation beyond formatting. Every number shown comes from the Assessment (or from the
validated spec's own derived properties); the report never re-runs a model. Sections that
a run switched off come out as ``None`` and the templates say "not run in this assessment".
"""

from __future__ import annotations

from typing import Any

from safetykit.report import evidence
from safetykit.report import margins_section as margins_part
from safetykit.report import rare_section as rare_part
from safetykit.report import sensitivity_section as sensitivity_part
from safetykit.report import validation_section as validation_part
from safetykit.report.text import (
    ASSUMPTIONS,
    DESCRIPTION_MAX,
    DISPLAY_FLOOR,
    LONG_WORD,
    METRIC_LABELS,
    RUNNING_TITLE_MAX,
    SECTIONS,
    STATUS_LABELS,
    VERDICT_LABELS,
    WAYPOINTS_SHOWN,
    applied_errata,
    cut,
    fmt,
    limit_text,
    listing,
    literal_tree,
    mission_label,
)


def _sweep(assessment: Any) -> Any:
    # Assessment gains a ``sweep`` field once assess.py runs the sweep (see sweep.py).
    return getattr(assessment, "sweep", None)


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


# ----------------------------------------------------------------------------- system, domain
def _system(a: Any) -> dict[str, Any]:
    spec = a.spec
    ranks = {r.sensor: r.rank for r in a.ranking.headline} if a.ranking is not None else {}
    body = spec.body
    return {
        "body": [
            ("body radius", f"{fmt(body.radius)} m"),
            ("drive", body.drive),
            ("max speed", f"{fmt(body.max_speed)} m/s"),
            ("cruise speed v", f"{fmt(body.cruise_speed)} m/s"),
            ("duty cycle tau", f"{fmt(spec.duty_cycle)} s"),
        ],
        "zones": [
            ("red zone r_R (from the outline)", f"{fmt(spec.zones.red)} m"),
            ("yellow zone r_Y (from the outline)", f"{fmt(spec.zones.yellow)} m"),
            ("yellow band b_Y = r_Y - r_R", f"{fmt(spec.yellow_band)} m"),
        ],
        "sensors": [
            {
                "name": s.name,
                "kind": s.kind,
                "pose": f"({fmt(s.x, 3)}, {fmt(s.y, 3)}) m, {fmt(s.heading_deg, 4)}°",
                "range": fmt(s.range),
                "beam": "1 ray" if s.fov_deg == 0 else f"{s.rays} rays over {fmt(s.fov_deg)}°",
                "weight": fmt(s.weight, 3),
                "sigma": fmt(s.error.sigma),
                "bias": fmt(s.error.bias),
                "rank": ranks.get(s.name, "-"),
            }
            for s in spec.sensors
        ],
        "fusion": [
            ("correlation", spec.fusion.correlation_kind),
            ("injection", spec.fusion.injection),
            ("repair", spec.fusion.repair),
            ("weight sum", fmt(a.model.weight_sum, 6)),
            ("correlation min eigenvalue", fmt(a.model.correlation_min_eigenvalue)),
            ("repair distance", fmt(a.model.correlation_repair_distance)),
            (f"fused sigma ({a.model.variant})", f"{fmt(a.model.fused_sigma_m)} m"),
            (f"fused bias ({a.model.variant})", f"{fmt(a.model.fused_bias_m)} m"),
        ],
        "has_correlation": _sweep(a) is not None,
        "fixed_layout": any(
            len(word) > LONG_WORD for s in spec.sensors for word in f"{s.name} {s.kind}".split()
        ),
    }


def _validity(result: Any) -> list[dict[str, Any]]:
    return [
        {
            "mission": mission_label(i, m.length_m),
            "valid": m.valid,
            "state": "inside the validity domain" if m.valid else "OUTSIDE the validity domain",
            "notes": list(m.warnings),
        }
        for i, m in enumerate(result.missions)
    ]


def _waypoints(points: Any) -> str:
    """A mission's waypoints as text: the first :data:`WAYPOINTS_SHOWN` and the count."""
    if points is None:
        return ""
    text = " → ".join(f"({fmt(x, 3)}, {fmt(y, 3)})" for x, y in points[:WAYPOINTS_SHOWN])
    if len(points) > WAYPOINTS_SHOWN:
        text += f" → … ({len(points):,} waypoints in all; the spec listing has them)"
    return text


def _domain(a: Any) -> dict[str, Any]:
    spec = a.spec
    env = spec.environment
    obstacles = env.obstacles
    if obstacles.count is not None:
        amount = f"{obstacles.count} obstacles"
    else:
        amount = f"density {fmt(obstacles.density)} per m²"
    clustering = obstacles.clustering_k
    return {
        "environment": [
            ("arena", f"{fmt(env.arena.width)} m × {fmt(env.arena.height)} m, walled")
            if spec.site is None
            else ("site", evidence.site_label(spec)),
            ("obstacles", f"{amount}, {obstacles.shape}, static, unknown to the planner"),
            ("obstacle mean radius mu_R", f"{fmt(spec.obstacle_mean_radius)} m"),
            ("obstacle density mu_O", f"{fmt(spec.obstacle_density)} per m²"),
            ("size spread", fmt(obstacles.size_spread)),
            (
                "placement",
                "Poisson (uniform)" if clustering is None else f"clustered, gamma k = {clustering}",
            ),
            ("region of interest R = mu_R + r_Y", f"{fmt(spec.roi_radius)} m"),
        ],
        "missions": [
            {
                "label": mission_label(i, m.length_m),
                "kind": "straight path" if m.waypoints is None else f"{len(m.waypoints)} waypoints",
                "length": fmt(m.length_m),
                "waypoints": _waypoints(m.waypoints),
            }
            for i, m in enumerate(spec.missions)
        ],
        "site": spec.site is not None,
        "variant": a.model.variant,
        "alternative": a.alternative_model.variant,
        "validity": _validity(a.model),
        "alternative_validity": _validity(a.alternative_model),
        "warnings": list(a.warnings),
    }


# ----------------------------------------------------------------------------- analytic
def _model_rows(result: Any) -> list[dict[str, Any]]:
    return [
        {
            "mission": mission_label(i, m.length_m),
            "t0": fmt(m.expected_time_perfect_s),
            "time": fmt(m.expected_time_s),
            "collisions": fmt(m.expected_collisions),
            "p_oy": fmt(m.p_obstacle_yellow),
            "p_miss": fmt(m.p_miss),
            "p_miss_raw": fmt(m.p_miss_raw),
            "valid": "yes" if m.valid else "NO",
        }
        for i, m in enumerate(result.missions)
    ]


def _local_rows(a: Any) -> dict[str, Any]:
    missions = [
        (mission_label(i, m.length_m), m.sensitivity) for i, m in enumerate(a.model.missions)
    ]
    rows = []
    for name in a.spec.sensor_names:
        cells = []
        for _, table in missions:
            entry = table.get(name)
            cells += [
                fmt(None if entry is None else entry.time),
                fmt(None if entry is None else entry.collisions),
            ]
        rows.append({"sensor": name, "cells": cells})
    return {"missions": [label for label, _ in missions], "rows": rows}


def _analytic(a: Any) -> dict[str, Any]:
    sweep = _sweep(a)
    return {
        "variant": a.model.variant,
        "alternative": a.alternative_model.variant,
        "rows": _model_rows(a.model),
        "alternative_rows": _model_rows(a.alternative_model),
        "sweep": None if sweep is None else evidence.sweep_summary(sweep, a.spec),
    }


# ----------------------------------------------------------------------------- figures
FIGURE_ORDER = (
    "gsn", "robot", "correlation", "curves", "margins", "arena", "times", "sobol", "morris",
)  # fmt: skip


def figure_list(a: Any) -> dict[str, dict[str, Any]]:
    """The figures this report shows, numbered in document order, with their captions."""
    name = a.spec.name
    sweep, sim, sens = _sweep(a), a.simulation, a.sensitivity
    captions = {
        "gsn": (True, f"Safety argument for {name} in Goal Structuring Notation."),
        "robot": (True, evidence.robot_caption(a)),
        "correlation": (
            sweep is not None,
            "Correlation matrix of the sensor range errors, as used by the fusion.",
        ),
        "curves": (sweep is not None, evidence.curves_caption(sweep)),
        "margins": (
            getattr(a, "margins", None) is not None,
            "Model margins per sensor (others nominal): the largest sigma and positive bias at "
            "which every model criterion passes (bars; hatched: beyond the searched range) "
            "against the nominal (black tick).",
        ),
        "arena": (evidence.has_trajectories(sim), evidence.arena_caption(sim, a.spec)),
        "times": (evidence.has_times(sim), "Histogram of simulated traversal times, mission 0."),
        "sobol": (
            bool(sensitivity_part.sobol_results(sens)),
            "Sobol first-order (S1) and total (ST) indices with 95 % confidence whiskers.",
        ),
        "morris": (
            bool(sensitivity_part.morris_results(sens)),
            "Morris screening: mean absolute elementary effect mu* against its spread sigma.",
        ),
    }
    shown = [key for key in FIGURE_ORDER if captions[key][0]]
    return {
        key: {"number": n, "caption": captions[key][1], "label": f"Figure {n}"}
        for n, key in enumerate(shown, start=1)
    }


# ----------------------------------------------------------------------------- whole report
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
