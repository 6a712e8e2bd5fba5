"""The report context's body sections: system, operating domain, analytic model, figures.

Pure data, like :mod:`safetykit.report.context`: display strings read from the Assessment
and its validated spec.
"""

from __future__ import annotations

from typing import Any

from safetykit.report import evidence
from safetykit.report import sensitivity_section as sensitivity_part
from safetykit.report.text import LONG_WORD, WAYPOINTS_SHOWN, fmt, mission_label


def _sweep(assessment: Any) -> Any:
    # Assessment gains a ``sweep`` field once assess.py runs the sweep (see sweep.py).
    return getattr(assessment, "sweep", None)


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
