"""Context parts of the report: the safety argument and the evidence sections.

Like :mod:`safetykit.report.context`, pure data read from the frozen results: nothing here
computes a metric, it only selects, groups and formats what the pipeline produced.
"""

from __future__ import annotations

from typing import Any

from safetykit.report.text import (
    METRIC_LABELS,
    SECTIONS,
    VERDICT_LABELS,
    fmt,
    fmt_ci,
    limit_text,
    mission_label,
)


# ----------------------------------------------------------------------------- argument
def _claim_status(rows: list[dict[str, Any]]) -> str:
    """``not met`` if a row fails, ``met`` if all pass, ``not evaluated`` if every other row
    was not evaluated, else ``inconclusive``."""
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


def argument(a: Any, rows: list[dict[str, Any]], figures: dict[str, Any]) -> dict[str, Any]:
    """Goal Structuring Notation nodes of the safety argument of one assessment."""
    spec, env = a.spec, a.spec.environment
    obstacles = env.obstacles
    amount = (
        f"{obstacles.count} {obstacles.shape} obstacles"
        if obstacles.count is not None
        else f"{obstacles.shape} obstacles at {fmt(obstacles.density)} per m²"
    )
    missions = ", ".join(fmt(m.length_m) + " m" for m in spec.missions)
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
        status = _claim_status(group)
        claims.append(
            {
                "id": f"G{n}",
                "text": f"{METRIC_LABELS.get(metric, metric)} {limit_text(kind, limit)} on every "
                f"mission ({', '.join(sources)})",
                "status": status,
                "passed": status == "met",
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
                f"{fmt(spec.obstacle_mean_radius)} m), static and unknown; cruise speed "
                f"{fmt(spec.body.cruise_speed)} m/s",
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
            "id": "A1–A6",
            "text": f"The model's assumptions and validity domain hold (Section "
            f"{SECTIONS['limitations']}); variant {a.model.variant}",
        },
        "claims": claims,
        "solutions": list(solutions.values()),
        "no_criteria": not claims,
        "figure": figures["gsn"],
    }


# ----------------------------------------------------------------------------- sweep
def sweep_summary(sweep: Any, spec: Any) -> dict[str, Any]:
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


def simulation(sim: Any) -> dict[str, Any] | None:
    """The simulation section, or ``None`` when the simulator was not run."""
    if sim is None:
        return None
    rows = [
        {
            "mission": mission_label(i, m.length_m),
            "success": fmt(m.success_rate, 4),
            "successes": m.successes,
            "timeouts": m.timeouts,
            "time": fmt(m.time_mean_s),
            "time_ci": fmt_ci(m.time_ci95),
            "collisions": fmt(m.collisions_mean),
            "collisions_ci": fmt_ci(m.collisions_ci95),
            "total": m.collisions_total,
            "per_km": fmt(m.collisions_per_km),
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
