"""The template context of the safety-case report, built from a frozen Assessment alone.

Pure data: plain dicts, lists and display strings, no HTML, no weasyprint, and no computation
beyond formatting. Every number shown comes from the Assessment (or from the validated spec's
own derived properties); the report never re-runs a model. Sections that a run switched off
come out as ``None`` and the templates say "not run in this assessment".

:func:`build_context` assembles, in page order: the cover, the criterion rows and the
summary of page 1 with the diagnosis; the safety argument (GSN) and the hazard log
(docs/guide.md, "The hazard log"); the system, the operating domain and the analytic model;
the model margins (docs/margins.md); the model against the simulator (docs/results.md,
``validation``: where the model disagrees on any mission and metric, page 1 says that the
simulator's evidence governs); the rare-event block (docs/rare-events.md: per mission the
estimate and its 95 % CI beside the crude Monte Carlo estimate, and the level-by-level
figure); the simulation; the sensitivity section (local derivatives, Sobol and Morris
indices, single-fault deltas, the fault-mode and ablation table of docs/sensors.md) and the
three sensor rankings.
"""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

from safetykit.judge.intervals import clopper_pearson_upper
from safetykit.report.assumptions import check_assumptions, summary
from safetykit.report.figures import rare_figure
from safetykit.report.hazards import RESIDUAL_LABELS, hazard_log
from safetykit.report.text import (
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
    fmt_ci,
    limit_text,
    listing,
    literal_tree,
    mission_label,
    morris_results,
    output_label,
    sobol_results,
)
from safetykit.results import MorrisResult, SobolResult
from safetykit.results.criteria import decided_by, uncounted_criteria


# ----------------------------------------------------------------------------- cover, summary
def _cover(a: Any) -> dict[str, Any]:
    spec = a.spec
    description, note = cut(spec.description.strip(), DESCRIPTION_MAX, "description")
    inconclusive = inconclusive_lines(a)
    mapped = spec.site is not None and spec.environment.map is not None
    return {
        "description": description,
        "description_note": note + "; the spec listing (appendix) has it all" if note else "",
        "spec_path": a.spec_info.path,
        "sha256": a.spec_info.sha256,
        "site_map": (spec.environment.map, spec.site.map.sha256) if mapped else None,
        "tool_version": a.tool_version,
        "date": a.run.started,
        "seed": a.run.seed,
        "variant": a.model.variant,
        "wall_s": fmt(a.run.wall_s, 3),
        "inconclusive": inconclusive[:INCONCLUSIVE_SHOWN],
        "inconclusive_more": max(0, len(inconclusive) - INCONCLUSIVE_SHOWN),
    }


def criterion_rows(a: Any) -> list[dict[str, Any]]:
    """One display row per judged criterion (metric, source, mission, limit, value, bound)."""
    return [
        {
            "metric": METRIC_LABELS.get(c.metric, c.metric),
            "source": c.source,
            "mission": mission_label(c.mission, c.length_m),
            "limit": limit_text(c.kind, c.limit),
            "value": fmt(c.value),
            "bound": fmt(c.bound),
            "bound_label": "= value" if c.confidence is None else _bound_side(c),
            "passed": c.passed,
            "status": c.status,
            "result": STATUS_LABELS[c.status],
            "counted": c.counts_in_verdict,
            "episodes_needed": _episodes_needed(c),
            "note": c.note,
        }
        for c in a.criteria
    ]


def _bound_side(c: Any) -> str:
    """The bound that judges a row: ``95% upper`` for a maximum, ``lower`` for a minimum
    without a confidence level; an impact-speed row's is the largest impact seen, once the
    episodes bound the probability of exceeding it by ``p_max`` (docs/results.md, "Impact
    speed")."""
    if c.p_max is not None:
        return f"largest seen, P(above) ≤ {fmt(c.p_max)} at {c.confidence:.0%}"
    side = "upper" if c.kind == "max" else "lower"
    return side if c.confidence is None else f"{c.confidence:.0%} {side}"


def _episodes_needed(c: Any) -> str:
    """An inconclusive row's episodes per mission to decide, as text (empty if decided)."""
    if c.status != "inconclusive" or c.value is None:
        return ""
    if c.episodes_needed is None:
        return "no number of episodes reaches 80% power"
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
        text = (
            f"{metric}, {c.source}, mission {mission_label(c.mission, c.length_m)}: "
            f"{_bound_side(c)} bound {fmt(c.bound)} against {limit_text(c.kind, c.limit)} "
            f"(value {fmt(c.value)}, opposite bound {fmt(c.opposite_bound)}); "
        )
        if c.p_max is not None:  # impact speed: no exceedance yet, too few episodes
            text = (
                f"{metric}, {c.source}, mission {mission_label(c.mission, c.length_m)}: "
                f"no impact above {fmt(c.limit)} m/s (largest {fmt(c.value)} m/s), but the "
                f"{c.confidence:.0%} upper bound of its probability per episode, "
                f"{fmt(c.exceedance_bound)}, is above p_max {fmt(c.p_max)}; "
            )
        if c.episodes_needed is None:
            text += "no number of episodes gives 80% power (the planning value is the limit)"
        else:
            planned = "half the limit" if c.kind == "max" else "midway from the limit to the best"
            text += (
                f"a fresh run (another seed) of about {c.episodes_needed:,} episodes per "
                f"mission passes it with 80% power if the true value were {planned}"
            )
        lines.append(text)
    for reason, rows in unevaluated.items():
        lines.append(f"{len(rows)} rows not evaluated ({reason}): {', '.join(rows)}")
    return lines


def _row_name(c: Any) -> str:
    """``simulation collisions_per_km, mission 0 (3 m) (fail)``: a row named on page 1 by its
    results-file names."""
    return f"{c.source} {c.metric}, mission {mission_label(c.mission, c.length_m)} ({c.status})"


def verdict_basis(a: Any) -> dict[str, Any]:
    """Page 1's statement of what the verdict rests on (docs/results.md, "Which rows
    count"): the counting rows that decided it (``decided_by``), the criteria no counting row
    judges (``undecided``), and the rows that did not count, each with why (``not_counted``)."""
    # The criteria no counting row judges decide an inconclusive verdict, nothing else.
    undecided = [
        f"{metric} {limit_text(kind, limit)}, mission {mission}"
        for metric, kind, limit, mission in uncounted_criteria(a.criteria)
        if a.verdict == "inconclusive"
    ]
    not_counted = [
        f"{_row_name(c)}: {c.note.rpartition('not counted in the verdict: ')[2]}"
        for c in a.criteria
        if not c.counts_in_verdict
    ]
    return {
        "decided_by": [_row_name(c) for c in decided_by(a.criteria)],
        "undecided": undecided,
        "not_counted": not_counted,
    }


def _summary(a: Any, rows: list[dict[str, Any]], ranking: dict | None) -> dict[str, Any]:
    # Safety's top three here; the three rankings are in the sensitivity section.
    safety = None if ranking is None else ranking["safety"]
    return {
        "criteria": rows,
        "passed": sum(r["passed"] for r in rows),
        "failed": sum(r["status"] == "fail" for r in rows),
        "inconclusive": sum(r["status"] == "inconclusive" for r in rows),
        "total": len(rows),
        "spec_criteria": len(a.spec.acceptance),
        "top_sensors": None if safety is None else safety["rows"][:3],
        "critical_count": None if safety is None else sum(r["critical"] for r in safety["rows"]),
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
    d = a.diagnosis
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
            "so run more episodes (a fresh run with another seed) before looking for a cause"
        )
    elif undiagnosed:
        parts.append(f"{len(undiagnosed)} other row(s) undiagnosed (inconclusive either way)")
    sentence = "; ".join(parts) + "." if parts else ""
    return {
        "sentence": sentence[:1].upper() + sentence[1:],
        "not_sensing": bool(env) and not sensing,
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
            else ("site", site_label(spec)),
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


def _derivative_rows(names: Any, tables: Any) -> list[dict[str, Any]]:
    """Per sensor its local derivatives of E[T] and E[CC] in each mission's table (a dash
    where a table has no entry for it)."""
    rows = []
    for name in names:
        cells = []
        for table in tables:
            entry = table.get(name)
            cells += ["–", "–"] if entry is None else [fmt(entry.time), fmt(entry.collisions)]
        rows.append({"sensor": name, "cells": cells})
    return rows


def _local_rows(a: Any) -> dict[str, Any]:
    missions = a.model.missions
    return {
        "missions": [mission_label(i, m.length_m) for i, m in enumerate(missions)],
        "rows": _derivative_rows(a.spec.sensor_names, [m.sensitivity for m in missions]),
    }


def _analytic(a: Any) -> dict[str, Any]:
    sweep = a.sweep
    return {
        "variant": a.model.variant,
        "alternative": a.alternative_model.variant,
        "rows": _model_rows(a.model),
        "alternative_rows": _model_rows(a.alternative_model),
        "sweep": None if sweep is None else sweep_summary(sweep),
    }


# ----------------------------------------------------------------------------- figures
def figure_list(a: Any) -> dict[str, dict[str, Any]]:
    """The figures this report shows, numbered in document order, with their captions."""
    name = a.spec.name
    sweep, sim, sens = a.sweep, a.simulation, a.sensitivity
    captions = {  # in document order
        "gsn": (True, f"Safety argument for {name} in Goal Structuring Notation."),
        "robot": (True, robot_caption(a)),
        "correlation": (
            sweep is not None,
            "Correlation matrix of the sensor range errors, as used by the fusion.",
        ),
        "curves": (sweep is not None, curves_caption(sweep)),
        "margins": (
            a.margins is not None,
            "Model margins per sensor (others nominal): the largest sigma and positive bias at "
            "which every model criterion passes (bars; hatched: beyond the searched range) "
            "against the nominal (black tick).",
        ),
        "arena": (has_trajectories(sim), arena_caption(sim, a.spec)),
        "times": (has_times(sim), "Histogram of simulated traversal times, mission 0."),
        "sobol": (
            bool(sobol_results(sens)),
            "Sobol first-order (S1) and total (ST) indices with 95 % confidence whiskers.",
        ),
        "morris": (
            bool(morris_results(sens)),
            "Morris screening: mean absolute elementary effect mu* against its spread sigma.",
        ),
    }
    shown = [(key, caption) for key, (on, caption) in captions.items() if on]
    return {
        key: {"number": n, "caption": caption, "label": f"Figure {n}"}
        for n, (key, caption) in enumerate(shown, start=1)
    }


# ----------------------------------------------------------------------------- argument
def _claim_status(rows: list[dict[str, Any]]) -> str:
    """Over the rows that count in the verdict (docs/results.md, "Which rows count"):
    ``not met`` if a row fails, ``met`` if all pass, ``not evaluated`` if every other row
    was not evaluated, else ``inconclusive`` (also when no row counts)."""
    rows = [r for r in rows if r["counted"]]
    if not rows:
        return "inconclusive"
    if any(r["status"] == "fail" for r in rows):
        return "not met"
    if all(r["passed"] for r in rows):
        return "met"
    if all(r["passed"] or r["value"] == "–" for r in rows):
        return "not evaluated"
    return "inconclusive"


def _where(spec: Any) -> str:
    """The operating domain's floor: the walled arena, or the site (:func:`site_label`)."""
    env = spec.environment
    if spec.site is None:
        return f"{fmt(env.arena.width)} m × {fmt(env.arena.height)} m walled arena"
    return site_label(spec)


def _movers(spec: Any) -> str:
    """``", plus 2 moving people"`` (and ``" and 1 parked pallet"``, ...) when the spec has
    moving obstacles, else ``""``."""
    movers = spec.environment.moving_obstacles
    if not movers:
        return ""
    parked = sum(m.count for m in movers if m.motion.kind == "parked")
    moving = [m for m in movers if m.motion.kind != "parked"]
    count = sum(m.count for m in moving)
    people = all(m.kind == "person" for m in moving)
    parts = []
    if count:
        noun = ("person" if count == 1 else "people") if people else "obstacles"
        parts.append(f"{count} moving {noun}")
    if parked:
        kinds = {m.kind for m in movers if m.motion.kind == "parked"}
        noun = "pallet" if kinds == {"pallet"} else "obstacle"
        parts.append(f"{parked} parked {noun}{'' if parked == 1 else 's'} (for a while)")
    return ", plus " + " and ".join(parts)


def _corroboration(a: Any) -> str:
    """How far the simulator corroborates the model, in a few words."""
    if a.validation is None:
        return "no simulation ran"
    rows = a.validation.rows
    return f"model vs simulator: {sum(r.agree for r in rows)} of {len(rows)} rows agree"


def argument(a: Any, rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Goal Structuring Notation nodes of the safety argument of one assessment."""
    spec, env = a.spec, a.spec.environment
    obstacles = env.obstacles
    amount = (
        f"{obstacles.count} {obstacles.shape} obstacles"
        if obstacles.count is not None
        else f"{obstacles.shape} obstacles at {fmt(obstacles.density)} per m²"
    )
    missions = ", ".join(fmt(m.length_m) + " m" for m in spec.missions)
    checks = check_assumptions(a)
    solutions = {
        "model": {
            "id": "Sn1",
            "text": f"Analytical model ({a.model.variant}), Section {SECTIONS['analytic']}",
            "run": True,
        },
        "simulation": {
            "id": "Sn2",
            "text": f"Simulation, Section {SECTIONS['simulation']}"
            + ("" if a.simulation is not None else " (not run)"),
            "run": a.simulation is not None,
        },
    }
    claims = []
    groups: dict[tuple, list[dict[str, Any]]] = {}
    for criterion, row in zip(a.criteria, rows, strict=True):
        groups.setdefault((criterion.metric, criterion.kind, criterion.limit), []).append(row)
    for n, ((metric, kind, limit), group) in enumerate(groups.items(), start=2):
        sources = list(dict.fromkeys(r["source"] for r in group))
        claims.append(
            {
                "id": f"G{n}",
                "text": f"{METRIC_LABELS.get(metric, metric)} {limit_text(kind, limit)} on every "
                f"mission ({', '.join(sources)})",
                "status": _claim_status(group),
                "rows": f"{sum(r['passed'] for r in group)} of {len(group)} rows pass",
                "evidence": [solutions[s] for s in sources if s in solutions],
            }
        )
    scope = (
        f"{spec.name} is acceptably safe on its {len(spec.missions)} specified missions "
        f"({missions}) in the specified operating domain"
    )
    return {
        "goal": {"id": "G1", "text": scope, "verdict": VERDICT_LABELS[a.verdict]},
        "contexts": [
            {
                "id": "C1",
                "text": f"Operating domain: {_where(spec)}, {amount} (mu_R "
                f"{fmt(spec.obstacle_mean_radius)} m), static and unknown{_movers(spec)}; "
                f"cruise speed {fmt(spec.body.cruise_speed)} m/s",
            },
            {
                "id": "C2",
                "text": (
                    f"Acceptably safe = the {len(spec.acceptance)} acceptance criteria of "
                    f"{a.spec_info.path} (sha256 {a.spec_info.sha256[:12]}…), each judged on "
                    "its conservative confidence bound"
                    if spec.acceptance
                    else f"{a.spec_info.path} (sha256 {a.spec_info.sha256[:12]}…) states no "
                    "acceptance criteria: 'acceptably safe' is not defined"
                ),
            },
        ],
        "strategy": {
            "id": "S1",
            "text": "Argue over each acceptance criterion, for every mission and every source "
            "that evaluates it (closed-form model, simulator)",
        },
        "assumption": {
            "id": "A1–A5",
            "text": f"Model assumptions and validity domain: {summary(checks[:5])} (Section "
            f"{SECTIONS['limitations']}); variant {a.model.variant}",
        },
        "fidelity": {
            "id": "A6",
            "text": f"Simulator fidelity: {checks[5].status}; {_corroboration(a)} (Section "
            f"{SECTIONS['limitations']})",
        },
        "claims": claims,
        "solutions": list(solutions.values()),
        "no_criteria": not claims,
    }


# ----------------------------------------------------------------------------- hazard log
def hazards_part(a: Any) -> dict[str, Any]:
    """The hazard log (:func:`safetykit.report.hazards.hazard_log`) as template data, with
    the residual-risk labels and the count of hazards per residual status."""
    log = hazard_log(a)
    counts = {k: sum(h.residual == k for h in log.hazards) for k in RESIDUAL_LABELS}
    return {
        **asdict(log),
        "labels": RESIDUAL_LABELS,
        "counts": [(RESIDUAL_LABELS[k], n) for k, n in counts.items() if n],
        "stopping": fmt(log.stopping_distance_m, 3),
    }


# ----------------------------------------------------------------------------- sweep
def sweep_summary(sweep: Any) -> dict[str, Any]:
    """What the fused-sigma sweep covered, and its simulated points next to the model's."""
    mission = sweep.missions[0]
    points = []
    if sweep.sim_fused_sigma_m is not None and mission.sim_time_mean_s is not None:
        grid = list(sweep.fused_sigma_m)
        for j, sigma in enumerate(sweep.sim_fused_sigma_m):
            # The simulated points lie on the model grid; look the model value up, if present.
            index = next(
                (i for i, s in enumerate(grid) if abs(s - sigma) <= 1e-12 + 1e-9 * sigma), None
            )
            points.append(
                {
                    "sigma": fmt(sigma),
                    "model_time": fmt(None if index is None else mission.expected_time_s[index]),
                    "sim_time": fmt(mission.sim_time_mean_s[j]),
                    "sim_time_ci": fmt_ci(mission.sim_time_ci95[j], 3),
                    "model_collisions": fmt(
                        None if index is None else mission.expected_collisions[index]
                    ),
                    "sim_collisions": fmt(mission.sim_collisions_mean[j]),
                    "sim_collisions_ci": fmt_ci(mission.sim_collisions_ci95[j], 3),
                    "success": fmt(mission.sim_success_rate[j], 3),
                }
            )
    return {
        "top": fmt(sweep.fused_sigma_m[-1]),
        "band": fmt(sweep.yellow_band_m),
        "points": len(sweep.fused_sigma_m),
        "profile": (
            "the spec's own sigmas"
            if sweep.profile_source == "spec"
            else "equal sigmas for every sensor (the spec's sigmas are all zero)"
        ),
        "episodes": sweep.sim_episodes_per_point,
        "mission": mission_label(0, mission.length_m),
        "sim_points": points,
        "spec_sigma": fmt(sweep.spec_fused_sigma_m),
    }


def curves_caption(sweep: Any) -> str:
    if sweep is None:
        return ""
    sim = (
        f", simulator means with 95 % CIs ({sweep.sim_episodes_per_point} episodes per point)"
        if sweep.sim_fused_sigma_m is not None
        else " (simulator not run)"
    )
    return (
        f"Expected traversal time E[T] and expected collisions E[CC] of mission "
        f"{sweep.sim_mission or 0} against the fused sigma, every sensor's sigma scaled: model "
        f"({sweep.variant}){sim}."
    )


def robot_caption(a: Any) -> str:
    colour = (
        "sensors coloured by criticality (safety ranking score)"
        if a.ranking is not None
        else "ranking not run: sensors in one colour"
    )
    return f"Top view of {a.spec.name}: body, red and yellow zones, sensor rays; {colour}."


# ----------------------------------------------------------------------------- simulation
def has_times(sim: Any) -> bool:
    return sim is not None and len(getattr(sim.missions[0], "times_s", ())) > 0


def has_trajectories(sim: Any) -> bool:
    return sim is not None and any(t.mission == 0 for t in sim.trajectories)


def arena_caption(sim: Any, spec: Any = None) -> str:
    """The caption of the sample episodes: in the walled arena, or on the site (the map file
    and its sha256 prefix named, docs/sites.md)."""
    if not has_trajectories(sim):
        return ""
    shown = min(4, sum(t.mission == 0 for t in sim.trajectories))
    site = None if spec is None else spec.site
    if site is None:
        return (
            f"Sample simulated episodes of mission 0 ({shown} shown, each in its own random "
            "world): obstacles, planned and driven paths, start, goal and red-zone entries "
            "(collisions)."
        )
    return (
        f"Sample simulated episodes of mission 0 ({shown} shown, each with its own random "
        f"obstacles) on the {site_label(spec)}: occupied cells dark, unknown grey, walls and "
        "racks filled, keep-out areas hatched, stations labelled; the episode's obstacles, "
        "planned and driven paths, the robot's footprint at the start (turned to its first "
        "heading), goal and red-zone entries (collisions)."
    )


def site_label(spec: Any) -> str:
    """``W m × H m site map FILE (sha256 PREFIX…) with N polygons``, or without a map
    ``W m × H m walled arena with N polygons``."""
    site, env = spec.site, spec.environment
    size = f"{fmt(env.arena.width)} m × {fmt(env.arena.height)} m"
    polygons = f"{len(site.shapes)} polygon{'s' if len(site.shapes) != 1 else ''}"
    if env.map is None:
        return f"{size} walled arena with {polygons}"
    return f"{size} site map {env.map} (sha256 {site.map.sha256[:12]}…) with {polygons}"


def _impact(speed: Any) -> str:
    """``"0.21 / 0.23"``: the mean and largest impact speed [m/s], ``–`` without entries."""
    return "–" if speed is None else f"{fmt(speed.mean, 3)} / {fmt(speed.max, 3)}"


def simulation(sim: Any) -> dict[str, Any] | None:
    """The simulation section, or ``None`` when the simulator was not run."""
    if sim is None:
        return None
    rows = [
        {
            "mission": mission_label(i, m.length_m),
            "success": fmt(m.success_rate, 4),
            "timeouts": m.timeouts,
            "time": fmt(m.time_mean_s),
            "time_ci": fmt_ci(m.time_ci95),
            "collisions": fmt(m.collisions_mean),
            "collisions_ci": fmt_ci(m.collisions_ci95),
            "total": m.collisions_total,
            "per_km": fmt(m.collisions_per_km),
            "impact": _impact(m.impact_speed_mps),
            "contacts": m.contacts_total,
            "clearance": fmt(m.min_clearance_m, 3),
            "timeout": fmt(m.timeout_s),
        }
        for i, m in enumerate(sim.missions)
    ]
    return {
        "episodes": sim.episodes,
        "robot_steps": f"{sim.robot_steps:,}",
        "wall_s": fmt(sim.wall_s, 3),
        "engine": sim.engine,
        "workers": sim.workers,
        "seed": sim.seed,
        "ci_method": sim.ci_method,
        "rows": rows,
    }


def _margin(value: float | None, m: Any, criteria: Any) -> str:
    """A model margin; ``> x`` when no criterion fails up to x, the searched range's end."""
    if value is None:
        return f"> {fmt(m.searched_to_m, 3)}" if criteria else "–"
    return fmt(value, 4)


def _bracket(entry: Any, key: str) -> str:
    """A simulator bracket ``[lo, hi]``: lo the largest level that passed, hi the smallest
    that failed; ``–`` for an end not found (the notes say why)."""
    found = (entry or {}).get(key)
    return fmt_ci(found, 3) if found else "–"


def margins(result: Any) -> dict[str, Any] | None:
    """The margins section's context, or ``None`` when the margins were not computed."""
    if result is None:
        return None
    rows = [
        {
            "sensor": m.sensor,
            "sigma_nominal": fmt(m.sigma_nominal_m, 4),
            "sigma_max": _margin(m.sigma_max_m, m, result.criteria),
            "bias_nominal": fmt(m.bias_nominal_m, 4),
            "bias_max": _margin(m.bias_max_m, m, result.criteria),
            "limiting": m.limiting_criterion or "–",
            "bias_limiting": m.bias_limiting_criterion or "–",
            "sim_sigma": _bracket(result.simulation.get(m.sensor), "sigma_max_m"),
            "sim_bias": _bracket(result.simulation.get(m.sensor), "bias_max_m"),
        }
        for m in result.model
    ]
    fused = result.fused
    return {
        "variant": result.variant,
        "criteria": ", ".join(result.criteria) or "none",
        "has_criteria": bool(result.criteria),
        "rows": rows,
        "fused_sigma_max": fmt(fused.sigma_max_m, 4),
        "fused_nominal": fmt(fused.sigma_nominal_m, 4),
        "fused_scale": fmt(fused.scale, 3),
        "fused_limiting": fused.limiting_criterion or "–",
        "fused_notes": list(fused.notes),
        "notes": list(result.notes),
        "simulated": bool(result.simulation),
    }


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
        "ci": fmt_ci(r.ci95),
        "accepted": fmt_ci(r.accepted),
        "agree": "yes" if r.agree else "no",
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
        "rows": [_row(r) for r in shown],
        "hidden": len(rows) - len(shown),
        "variant": variant,
    }


def _crude(simulation: Any, mission: int, confidence: float = 0.95) -> dict[str, str]:
    """The crude estimate of ``P(collision per episode)`` and its one-sided upper bound."""
    if simulation is None or mission >= len(simulation.missions):
        return {"p": "–", "upper": "–", "per_km": "–", "episodes": "–"}
    m = simulation.missions[mission]
    k, n = m.collision_episodes, m.episodes
    return {
        "p": fmt(k / n, 3),
        "upper": fmt(clopper_pearson_upper(k, n, confidence), 3),
        "per_km": fmt(m.collisions_per_km, 3),
        "episodes": f"{n:,}",
    }


def rare_event(a: Any) -> dict[str, Any] | None:
    """The block's context, or ``None`` when no rare-event estimate ran."""
    results = a.rare_event
    if not results:
        return None
    rows = []
    for r in results:
        ok = r.converged  # an unconverged run has no estimate and no interval
        rows.append(
            {
                "mission": str(r.mission + 1),
                "p": fmt(r.p_collision_per_episode if ok else None, 3),
                "ci": fmt_ci(r.ci95 if ok else (None, None), 3),
                "cov": fmt(r.cov if ok else None, 2),
                "per_km": fmt(r.collisions_per_km if ok else None, 3),
                "per_km_ci": fmt_ci(r.collisions_per_km_ci95 if ok else (None, None), 3),
                "episodes": f"{r.result.evaluations + r.rerun_evaluations:,}",
                "levels": str(len(r.result.levels)),
                "method": r.result.method.replace("_", " "),
                "converged": "yes" if ok else "no (see below)",
                "crude": _crude(a.simulation, r.mission),
            }
        )
    stopped = [
        f"mission {r.mission + 1}: {r.result.reason or 'not converged'}"
        for r in results
        if not r.converged
    ]
    fallbacks = [f"mission {r.mission + 1}: {r.fallback}" for r in results if r.fallback]
    return {
        "rows": rows,
        "figure": rare_figure(results),
        "stopped": stopped,
        "fallbacks": fallbacks,
    }


def _index(value: float | None, conf: float | None) -> str:
    """A Sobol index and its CI half-width, both to three decimals (indices lie in [0, 1])."""
    if value is None:
        return "–"
    shown = f"{value + 0.0:.3f}".replace("-0.000", "0.000")
    return f"{shown} ± {conf:.3f}" if conf is not None else shown


def _sobol_table(label: str, result: SobolResult) -> dict[str, Any]:
    outputs = [name for name, out in result.outputs.items() if out.informative]
    rows = []
    for factor in result.factors:
        cells = []
        for name in outputs:
            idx = result.outputs[name].indices[factor]
            cells += [_index(idx.S1, idx.S1_conf), _index(idx.ST, idx.ST_conf)]
        rows.append({"factor": factor, "cells": cells})
    notes = [
        f"{output_label(name)}: {out.note}"
        for name, out in result.outputs.items()
        if out.note or not out.converged
    ]
    episodes = (
        f", {result.episodes_per_point} episodes per point" if result.episodes_per_point else ""
    )
    return {
        "title": f"Sobol indices, {label}",
        "setup": f"N = {result.samples}, {result.evaluations} evaluations, mission "
        f"{result.mission}{episodes}; ± is the {result.conf_level:.0%} bootstrap half-width",
        "outputs": [output_label(n) for n in outputs],
        "rows": rows,
        "notes": notes + list(result.warnings),
    }


def _morris_table(label: str, result: MorrisResult) -> dict[str, Any]:
    outputs = [name for name in result.outputs if result.informative.get(name, True)]
    rows = []
    for factor in result.factors:
        cells = []
        for name in outputs:
            idx = result.outputs[name][factor]
            cells += [f"{fmt(idx.mu_star, 3)} ± {fmt(idx.mu_star_conf, 2)}", fmt(idx.sigma, 3)]
        rows.append({"factor": factor, "cells": cells})
    return {
        "title": f"Morris screening, {label}",
        "setup": f"{result.trajectories} trajectories, {result.levels} levels, mission "
        f"{result.mission}",
        "outputs": [output_label(n) for n in outputs],
        "rows": rows,
        "notes": list(result.warnings),
    }


def _local(sens: Any) -> list[dict[str, Any]]:
    return [
        {
            "point": entry.point,
            "sigmas": ", ".join(fmt(s, 3) for s in entry.sigmas_m),
            "missions": [mission_label(i, d) for i, d in enumerate(entry.lengths_m)],
            "rows": _derivative_rows(
                dict.fromkeys(n for m in entry.missions for n in m), entry.missions
            ),
        }
        for entry in sens.local
    ]


def _faults(campaign: Any) -> dict[str, Any] | None:
    if campaign is None:
        return None
    # Pivot: one row per faulty sensor, one column pair per (source, mission).
    columns = list(dict.fromkeys((e.source, e.mission, e.length_m) for e in campaign.effects))
    cells: dict[str, dict[tuple, dict[str, str]]] = {}
    for e in campaign.effects:
        cells.setdefault(e.sensor, {})[(e.source, e.mission, e.length_m)] = {
            "time": fmt(e.extra_time_s),
            "time_ci": "" if e.extra_time_ci95 is None else fmt_ci(e.extra_time_ci95, 3),
            "collisions": fmt(e.extra_collisions),
            "collisions_ci": (
                "" if e.extra_collisions_ci95 is None else fmt_ci(e.extra_collisions_ci95, 3)
            ),
        }
    empty = {"time": "–", "time_ci": "", "collisions": "–", "collisions_ci": ""}
    rows = [
        {"sensor": sensor, "cells": [by.get(c, empty) for c in columns]}
        for sensor, by in cells.items()
    ]
    baseline = [
        (key, f"time {fmt(t)} s, collisions {fmt(c)}") for key, (t, c) in campaign.baseline.items()
    ]
    return {
        "kind": campaign.kind,
        "sigma": fmt(campaign.sigma_m),
        "reading": campaign.reading,
        "episodes": campaign.episodes,
        "baseline": baseline,
        "columns": [f"{source}, mission {mission_label(i, d)}" for source, i, d in columns],
        "rows": rows,
    }


def sensitivity(sens: Any) -> dict[str, Any] | None:
    """The global sensitivity section, or ``None`` when it was not run."""
    if sens is None:
        return None
    sobol = [_sobol_table(label, r) for label, r in sobol_results(sens)]
    shown = [out.note for _, r in sobol_results(sens) for out in r.outputs.values() if out.note]
    return {
        "method": sens.method,
        "target": sens.target,
        "samples": sens.samples,
        "mission": sens.mission,
        "local": _local(sens),
        "sobol": sobol,
        "morris": [_morris_table(label, r) for label, r in morris_results(sens)],
        "single_fault": _faults(sens.single_fault),
        "correlated_fault": _faults(sens.correlated_fault),
        "fault_modes": fault_modes(sens.fault_modes),
        "agreement": [{"output": output_label(g.output), "text": g.text} for g in sens.agreement],
        "warnings": [w for w in sens.warnings if not any(note in w for note in shown)],
    }


# ----------------------------------------------------------------------------- rankings
GROUP_TITLES = {
    "safety": "Safety: which sensors are critical",
    "availability": "Availability: success and timeouts",
    "efficiency": "Efficiency: traversal time",
}
AGREE_LABELS = {True: "yes", False: "NO", None: "–"}


def _side_text(side: Any, missing: str) -> tuple[str, str]:
    if side is None:
        return missing, ""
    if side.share is None:
        return "did not vary", ""
    return fmt(side.share, 3), fmt_ci(side.ci95, 3)


def _ranking_row(e: Any) -> dict[str, Any]:
    model, model_ci = _side_text(e.model, "not modelled")
    sim, sim_ci = _side_text(e.simulation, "not run")
    return {
        "rank": e.rank,
        "sensor": e.sensor,
        "score": fmt(e.score, 3),
        "interval": fmt_ci(e.ci95, 3),
        "critical": bool(e.critical),
        "tied": ", ".join(e.tied_with),
        "model": model,
        "model_ci": model_ci,
        "model_rank": "" if e.model is None or e.model.rank is None else e.model.rank,
        "sim": sim,
        "sim_ci": sim_ci,
        "sim_rank": "" if e.simulation is None or e.simulation.rank is None else e.simulation.rank,
        "agree": AGREE_LABELS[e.agree],
        "disagree": e.agree is False,
    }


def rankings(r: Any) -> dict[str, Any] | None:
    """The three rankings as display tables (safety first: the headline), their
    provisional flag and the validation findings; ``None`` when the ranking was not run."""
    if r is None:
        return None
    groups = [
        {
            "name": g.group,
            "title": GROUP_TITLES[g.group],
            "basis": g.basis,
            "model_output": output_label(g.model_output) if g.model_output else "",
            "simulation_output": g.simulation_output or "",
            "provisional": not g.converged,
            "note": g.note,
            "rule": g.rule,
            "critical": list(g.critical),
            "rows": [_ranking_row(e) for e in g.entries],
        }
        for g in r.groups
    ]
    return {
        "groups": groups,
        "safety": groups[0],
        "provisional": not r.converged,
        "findings": [f.text for f in r.findings],
        "count": len(r.safety.entries),
    }


# ----------------------------------------------------------------------------- criticality
CRITICALITY_LABELS = {
    "critical": "CRITICAL",
    "not_critical": "not critical",
    "inconclusive": "inconclusive",
}


def _effect_text(effect: Any, digits: int = 3) -> str:
    if effect is None:
        return "–"
    return f"{effect.value:+.{digits}g} {fmt_ci(effect.ci95, digits)}"


def _criticality_row(c: Any) -> dict[str, Any]:
    if c.margin is None:
        margin = "–"
    else:
        hi = "beyond " + fmt(c.searched_to, 3) if c.margin[1] is None else fmt(c.margin[1], 3)
        margin = f"[{fmt(c.margin[0], 3)}, {hi}]"
    return {
        "sensor": c.sensor,
        "mode": c.mode,
        "envelope": f"{fmt(c.envelope, 3)} {c.unit}",
        "source": c.source,
        "margin": margin,
        "ratio": "–" if c.margin_ratio is None else fmt(c.margin_ratio, 3),
        "collisions": _effect_text(c.effect.get("collisions")),
        "clearance": _effect_text(c.effect.get("min_clearance_m")),
        "impact": _effect_text(c.effect.get("impact_speed_mps")),
        "status": CRITICALITY_LABELS[c.status],
        "critical": c.status == "critical",
        "note": c.note,
    }


def criticality_part(a: Any) -> dict[str, Any] | None:
    """The criticality table (per sensor and fault mode, against its sourced envelope) and
    the ranking-stability finding; ``None`` when the dose-response did not run."""
    entries = getattr(a, "criticality", None)
    if entries is None:
        return None
    stability = getattr(a, "ranking_stability", None)
    counts = {k: sum(e.status == k for e in entries) for k in CRITICALITY_LABELS}
    needed = [e.episodes_needed for e in entries if e.episodes_needed]
    part: dict[str, Any] = {
        "rows": [_criticality_row(e) for e in entries],
        "counts": counts,
        "episodes": entries[0].episodes if entries else 0,
        "needed": max(needed) if needed else None,
        "stability": None,
    }
    if stability is not None:
        sets = [", ".join(s) or "none" for s in stability.critical_sets]
        part["stability"] = {
            "stable": stability.stable,
            "moved": ", ".join(stability.moved),
            "seeds": list(zip(stability.seeds, sets, strict=True)),
            "episodes": stability.episodes,
            "note": stability.note,
            "undecided": counts["inconclusive"],
        }
    return part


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
    return [
        {
            "configuration": c.configuration,
            "baseline": f"{fmt(c.baseline['time_s'], 3)} s, {fmt(c.baseline['collisions'], 3)} "
            f"entries, success {fmt(c.baseline['success_rate'], 3)}",
            "ranked": [
                {"sensor": s, "score": fmt(c.scores[s], 3), "fault": c.worst[s]}
                for s in c.order[:SHOWN]
            ],
            "rest": max(0, len(c.order) - SHOWN),
            "rho": fmt(c.rank_correlation, 2),
            "depends": _depends(k, c, configurations[0]),
        }
        for k, c in enumerate(configurations)
    ]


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
            "sensor": e.sensor,
            "fault": e.fault,
            "collisions": fmt(e.extra_collisions, 3),
            "collisions_ci": fmt_ci(e.extra_collisions_ci95, 3),
            "success": fmt(e.success_change, 3),
            "success_ci": fmt_ci(e.success_change_ci95, 3),
            "time": fmt(e.extra_time_s, 3),
            "time_ci": fmt_ci(e.extra_time_ci95, 3),
            "blocked": fmt(e.blocked_s, 3),
        }
        for e in study.effects
        if e.configuration == first
    ]
    return {
        "episodes": study.episodes,
        "mission": study.mission,
        "threshold": fmt(study.threshold, 2),
        "tables": tables,
        "effects": effects,
        "first": first,
    }


def build_context(a: Any) -> dict[str, Any]:
    """The template context of the safety-case report of one frozen
    :class:`safetykit.results.Assessment`: plain data for ``templates/safety_case.html.j2``
    (the renderer adds the figures, keyed like ``figures``)."""
    rows, ranking = criterion_rows(a), rankings(a.ranking)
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
        "verdict_basis": verdict_basis(a),
        "summary": _summary(a, rows, ranking),
        "diagnosis": diagnosis_part(a),
        "argument": argument(a, rows),
        "hazards": hazards_part(a),
        "system": _system(a),
        "domain": _domain(a),
        "analytic": _analytic(a),
        "margins": margins(a.margins),
        "validation": validation(a.validation, a.model.variant),
        "rare_event": rare_event(a),
        "local": _local_rows(a),
        "simulation": simulation(a.simulation),
        "sensitivity": sensitivity(a.sensitivity),
        "ranking": ranking,
        "criticality": criticality_part(a),
        "limitations": {
            "assumptions": [vars(c) for c in check_assumptions(a)],
            "errata": applied_errata(a.model.variant),
            "not_run": [
                part
                for part, result in (
                    ("the simulation", a.simulation),
                    ("the sensitivity analysis", a.sensitivity),
                    ("the fused-sigma sweep", a.sweep),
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
