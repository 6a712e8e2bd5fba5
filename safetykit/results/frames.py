"""An :class:`~safetykit.results.Assessment` as tidy pandas tables (``Assessment.to_frames``).

One row per record, one column per value, units in the column names (``time_mean_s``,
``length_m``; no suffix for a dimensionless value or a count). Intervals are split into
``*_lo`` and ``*_hi`` columns; a missing value is ``NaN`` (``None`` in an object column).
Every frame is always present: a stage that was switched off gives an empty frame with its
columns, so scripts can select columns without checking what ran. The tables are read from
the results objects only, nothing is recomputed (docs/results.md names the fields).

Frames
------
criteria : one row per criterion, mission and source (the fields of ``CriterionResult``).
ranking : one row per group (safety, availability, efficiency) and sensor, each group in
    rank order: the score's source (``basis``), the model's and the simulator's share side
    by side, ``agree`` and ``provisional``.
model, model_alternative : one row per mission, the judged and the other model variant.
local_sensitivity : one row per mission and sensor: the judged variant's exact derivatives.
simulation : one row per simulated mission.
sobol, morris : long format, one row per analysis, output and factor.
faults : one row per fault campaign, sensor, source and mission.
sweep : long format, one row per mission, source (model or simulation) and sweep point.
diagnosis : one row per criterion row: its cause, the perfect-sensing status and value.
margins : one row per sensor (and one ``fused``): the model margins of docs/margins.md.
validation : one row per mission and metric: model against simulator (docs/results.md).
rare_event : one row per mission: the subset-simulation collision estimate (docs/rare-events.md).
criticality : one row per sensor and fault mode: envelope, source, margin bracket, ratio,
    status and the paired effects at the envelope (docs/results.md, ``criticality``).
"""

from __future__ import annotations

from dataclasses import fields
from typing import TYPE_CHECKING, Any

from safetykit.results.analytic import ModelResult
from safetykit.results.criteria import CriterionResult
from safetykit.results.indices import MorrisResult, SensitivityResult, SobolResult
from safetykit.results.simulated import SimulationResult
from safetykit.results.sweeps import SweepResult

if TYPE_CHECKING:
    import pandas as pd

    from safetykit.results.assessment import Assessment


def _columns(names: str) -> tuple[str, ...]:
    """A frame's fixed columns, written as one space-separated string."""
    return tuple(names.split())


MODEL_COLUMNS = _columns(
    "variant mission length_m expected_time_perfect_s expected_time_s expected_collisions "
    "p_obstacle_yellow p_miss p_miss_raw valid warnings"
)
LOCAL_COLUMNS = _columns(
    "variant mission length_m sensor dtime_dsigma_s_per_m dcollisions_dsigma_per_m"
)
SIMULATION_COLUMNS = _columns(
    "mission length_m episodes successes timeouts success_rate time_mean_s time_ci95_lo_s "
    "time_ci95_hi_s collisions_mean collisions_ci95_lo collisions_ci95_hi "
    "collisions_total collisions_per_km contacts_total distance_total_m min_clearance_m "
    "timeout_s"
)
RANKING_COLUMNS = _columns(
    "group rank sensor score score_lo score_hi critical basis provisional tied_with "
    "model_output model_share model_lo model_hi simulation_output simulation_share "
    "simulation_lo simulation_hi agree"
)
SOBOL_COLUMNS = _columns(
    "analysis target mission samples output factor S1 S1_conf ST ST_conf noise "
    "informative converged"
)
MORRIS_COLUMNS = _columns(
    "analysis target mission trajectories output factor mu_star mu_star_conf sigma informative"
)
FAULT_COLUMNS = _columns(
    "campaign sigma_m sensor source mission length_m extra_time_s extra_time_ci95_lo_s "
    "extra_time_ci95_hi_s extra_collisions extra_collisions_ci95_lo "
    "extra_collisions_ci95_hi"
)
SWEEP_COLUMNS = _columns(
    "mission length_m source scale fused_sigma_m time_s time_ci95_lo_s time_ci95_hi_s "
    "collisions collisions_ci95_lo collisions_ci95_hi p_miss success_rate"
)
_MODEL_VALUES = MODEL_COLUMNS[MODEL_COLUMNS.index("expected_time_perfect_s") : -2]
_SIMULATION_TOTALS = SIMULATION_COLUMNS[SIMULATION_COLUMNS.index("collisions_total") :]
#: The analyses of a SensitivityResult, by the name its JSON gives them.
ANALYSES = ("model", "screening", "model_like_sim", "simulation")


def assessment_frames(assessment: Assessment) -> dict[str, pd.DataFrame]:
    """Every table of ``assessment`` by name (see the module docstring for the columns)."""
    criteria_columns = tuple(f.name for f in fields(CriterionResult))
    sensitivity = assessment.sensitivity
    return {
        "criteria": _frame([_record(c) for c in assessment.criteria], criteria_columns),
        "ranking": _frame(_ranking_rows(assessment.ranking), RANKING_COLUMNS),
        "model": _frame(_model_rows(assessment.model), MODEL_COLUMNS),
        "model_alternative": _frame(_model_rows(assessment.alternative_model), MODEL_COLUMNS),
        "local_sensitivity": _frame(_local_rows(assessment.model), LOCAL_COLUMNS),
        "simulation": _frame(_simulation_rows(assessment.simulation), SIMULATION_COLUMNS),
        "sobol": _frame(_sobol_rows(sensitivity), SOBOL_COLUMNS),
        "morris": _frame(_morris_rows(sensitivity), MORRIS_COLUMNS),
        "faults": _frame(_fault_rows(sensitivity), FAULT_COLUMNS),
        "sweep": _frame(_sweep_rows(assessment.sweep), SWEEP_COLUMNS),
        "diagnosis": _frame(_diagnosis_rows(assessment), DIAGNOSIS_COLUMNS),
        "margins": _frame(_margin_rows(assessment), MARGIN_COLUMNS),
        "validation": _frame(_validation_rows(assessment), VALIDATION_COLUMNS),
        "rare_event": _frame(_rare_rows(assessment), RARE_EVENT_COLUMNS),
        "criticality": _frame(_criticality_rows(assessment), CRITICALITY_COLUMNS),
    }


CRITICALITY_COLUMNS = _columns(
    "sensor mode envelope unit source margin_lo margin_hi margin_ratio status "
    "collisions_change collisions_change_ci95_lo collisions_change_ci95_hi "
    "clearance_change_m clearance_change_ci95_lo_m clearance_change_ci95_hi_m "
    "episodes episodes_needed note"
)


def _criticality_rows(assessment: Assessment) -> list[dict[str, Any]]:
    rows = []
    for c in getattr(assessment, "criticality", None) or ():
        row = {k: getattr(c, k) for k in ("sensor", "mode", "envelope", "unit", "source")}
        row |= _interval("margin", c.margin) | {"margin_ratio": c.margin_ratio}
        row["status"] = c.status
        hits, clearance = c.effect.get("collisions"), c.effect.get("min_clearance_m")
        row["collisions_change"] = None if hits is None else hits.value
        row |= _interval("collisions_change_ci95", None if hits is None else hits.ci95)
        row["clearance_change_m"] = None if clearance is None else clearance.value
        ci = None if clearance is None else clearance.ci95
        row |= _interval("clearance_change_ci95", ci, "_m")
        rows.append(row | {"episodes": c.episodes, "episodes_needed": c.episodes_needed})
        rows[-1]["note"] = c.note
    return rows


RARE_EVENT_COLUMNS = _columns(
    "mission length_m p_collision_per_episode cov ci95_lo ci95_hi collisions_per_km "
    "collisions_per_km_ci95_lo collisions_per_km_ci95_hi evaluations levels converged "
    "method"
)


def _rare_rows(assessment: Assessment) -> list[dict[str, Any]]:
    rows = []
    for r in getattr(assessment, "rare_event", None) or ():
        d = r.to_dict()
        row = {"mission": r.mission, "length_m": r.length_m}
        row |= {"p_collision_per_episode": r.p_collision_per_episode, "cov": r.cov}
        row |= _interval("ci95", r.ci95) | {"collisions_per_km": r.collisions_per_km}
        row |= _interval("collisions_per_km_ci95", r.collisions_per_km_ci95)
        row |= {"evaluations": d["evaluations"], "levels": len(d["levels"])}
        rows.append(row | {"converged": r.converged, "method": d["method"]})
    return rows


VALIDATION_COLUMNS = _columns(
    "mission length_m metric variant model simulation ci95_lo ci95_hi tolerance floor "
    "accepted_lo accepted_hi agree note"
)


def _validation_rows(assessment: Assessment) -> list[dict[str, Any]]:
    validation = getattr(assessment, "validation", None)
    rows = []
    for r in () if validation is None else validation.rows:
        row = {k: getattr(r, k) for k in ("mission", "length_m", "metric", "variant", "model")}
        row |= {"simulation": r.simulation, **_interval("ci95", r.ci95)}
        row |= {"tolerance": r.tolerance, "floor": r.floor, **_interval("accepted", r.accepted)}
        rows.append(row | {"agree": r.agree, "note": r.note})
    return rows


MARGIN_COLUMNS = _columns(
    "source sensor sigma_nominal_m sigma_max_m limiting_criterion limiting_mission "
    "bias_nominal_m bias_max_m bias_limiting_criterion bias_limiting_mission "
    "searched_to_m notes"
)


def _margin_rows(assessment: Assessment) -> list[dict[str, Any]]:
    margins = getattr(assessment, "margins", None)
    if margins is None:
        return []
    rows: list[dict[str, Any]] = []
    for m in margins.model:
        row = {k: v for k, v in m.to_dict().items() if k != "notes"}
        rows.append({"source": "model", "sensor": m.sensor, **row, "notes": "; ".join(m.notes)})
    f = margins.fused
    row = {"source": "model", "sensor": "fused", "sigma_nominal_m": f.sigma_nominal_m}
    row |= {"sigma_max_m": f.sigma_max_m, "limiting_criterion": f.limiting_criterion}
    row |= {"limiting_mission": f.limiting_mission, "searched_to_m": f.searched_to_m}
    rows.append(row | {"notes": "; ".join(f.notes)})
    return rows


DIAGNOSIS_COLUMNS = _columns(
    "metric source mission status fails_with_perfect_sensing cause sensors "
    "perfect_sensing_status perfect_sensing_value note"
)


def _diagnosis_rows(assessment: Assessment) -> list[dict[str, Any]]:
    diagnosis = getattr(assessment, "diagnosis", None)
    if diagnosis is None:
        return []
    key = lambda c: (c.metric, c.source, c.mission, c.kind, c.limit)  # noqa: E731
    values = {key(c): c.value for c in diagnosis.perfect_sensing}
    rows = []
    for r, c in zip(diagnosis.criteria, assessment.criteria, strict=True):
        row = r.to_dict()
        row["sensors"] = ", ".join(r.sensors)
        row["perfect_sensing_value"] = values.get(key(c))
        rows.append(row)
    return rows


def _frame(rows: list[dict[str, Any]], columns: tuple[str, ...]) -> pd.DataFrame:
    """The rows as a frame: the fixed columns first, then any a row adds (``share_*``)."""
    import pandas as pd  # only when tables are asked for

    extra = [k for row in rows for k in row if k not in columns]
    return pd.DataFrame.from_records(rows, columns=[*columns, *dict.fromkeys(extra)])


def _record(obj: Any) -> dict[str, Any]:
    return {f.name: getattr(obj, f.name) for f in fields(obj)}


def _interval(prefix: str, ci: Any, unit: str = "") -> dict[str, Any]:
    lo, hi = (None, None) if ci is None else ci
    return {f"{prefix}_lo{unit}": lo, f"{prefix}_hi{unit}": hi}


def _model_rows(model: ModelResult) -> list[dict[str, Any]]:
    rows = []
    for index, m in enumerate(model.missions):
        row = {"variant": model.variant, "mission": index, "length_m": m.length_m}
        row |= {c: getattr(m, c) for c in _MODEL_VALUES}
        row |= {"valid": m.valid, "warnings": "; ".join(m.warnings)}
        row |= {f"domain_{k}": v for k, v in m.domain.items()}
        rows.append(row)
    return rows


def _local_rows(model: ModelResult) -> list[dict[str, Any]]:
    return [
        {
            "variant": model.variant,
            "mission": index,
            "length_m": m.length_m,
            "sensor": sensor,
            "dtime_dsigma_s_per_m": s.time,
            "dcollisions_dsigma_per_m": s.collisions,
        }
        for index, m in enumerate(model.missions)
        for sensor, s in m.sensitivity.items()
    ]


def _simulation_rows(simulation: SimulationResult | None) -> list[dict[str, Any]]:
    if simulation is None:
        return []
    rows = []
    for index, m in enumerate(simulation.missions):
        row: dict[str, Any] = {"mission": index, "length_m": m.length_m, "episodes": m.episodes}
        row |= {"successes": m.successes, "timeouts": m.timeouts, "success_rate": m.success_rate}
        row |= {"time_mean_s": m.time_mean_s, **_interval("time_ci95", m.time_ci95, "_s")}
        row |= {"collisions_mean": m.collisions_mean}
        row |= _interval("collisions_ci95", m.collisions_ci95)
        row |= {c: getattr(m, c) for c in _SIMULATION_TOTALS}
        rows.append(row)
    return rows


def _side(prefix: str, side: Any) -> dict[str, Any]:
    if side is None:
        return {f"{prefix}_output": None, f"{prefix}_share": None}
    return {f"{prefix}_output": side.output, f"{prefix}_share": side.share} | _interval(
        prefix, side.ci95
    )


def _ranking_rows(ranking: Any) -> list[dict[str, Any]]:
    rows = []
    for group in () if ranking is None else ranking.groups:
        for e in group.entries:
            row = {"group": group.group, "rank": e.rank, "sensor": e.sensor, "score": e.score}
            row |= _interval("score", e.ci95) | {"critical": e.critical, "basis": e.basis}
            row |= {"provisional": e.provisional, "tied_with": ", ".join(e.tied_with)}
            row |= _side("model", e.model) | _side("simulation", e.simulation)
            rows.append(row | {"agree": e.agree})
    return rows


def _analyses(sensitivity: SensitivityResult | None) -> list[tuple[str, Any]]:
    if sensitivity is None:
        return []
    found = {
        "model": sensitivity.global_model,
        "screening": sensitivity.screening,
        "model_like_sim": sensitivity.model_like_sim,
        "simulation": sensitivity.simulation,
    }
    return [(name, found[name]) for name in ANALYSES if found[name] is not None]


def _sobol_rows(sensitivity: SensitivityResult | None) -> list[dict[str, Any]]:
    rows = []
    for name, result in _analyses(sensitivity):
        if not isinstance(result, SobolResult):
            continue
        head = {"analysis": name, "target": result.target, "mission": result.mission}
        head["samples"] = result.samples
        for output, out in result.outputs.items():
            for factor, ix in out.indices.items():
                row = {**head, "output": output, "factor": factor}
                row |= {"S1": ix.S1, "S1_conf": ix.S1_conf, "ST": ix.ST, "ST_conf": ix.ST_conf}
                row |= {"noise": ix.noise, "informative": out.informative}
                rows.append(row | {"converged": out.converged})
    return rows


def _morris_rows(sensitivity: SensitivityResult | None) -> list[dict[str, Any]]:
    rows = []
    for name, result in _analyses(sensitivity):
        if not isinstance(result, MorrisResult):
            continue
        head = {"analysis": name, "target": result.target, "mission": result.mission}
        head["trajectories"] = result.trajectories
        for output, per_factor in result.outputs.items():
            for factor, ix in per_factor.items():
                row = {**head, "output": output, "factor": factor, "mu_star": ix.mu_star}
                row |= {"mu_star_conf": ix.mu_star_conf, "sigma": ix.sigma}
                rows.append(row | {"informative": result.informative.get(output)})
    return rows


def _fault_rows(sensitivity: SensitivityResult | None) -> list[dict[str, Any]]:
    if sensitivity is None:
        return []
    rows = []
    for name in ("single_fault", "correlated_fault"):
        campaign = getattr(sensitivity, name)
        for e in () if campaign is None else campaign.effects:
            row = {"campaign": name, "sigma_m": campaign.sigma_m, "sensor": e.sensor}
            row |= {"source": e.source, "mission": e.mission, "length_m": e.length_m}
            row |= {"extra_time_s": e.extra_time_s}
            row |= _interval("extra_time_ci95", e.extra_time_ci95, "_s")
            row |= {"extra_collisions": e.extra_collisions}
            rows.append(row | _interval("extra_collisions_ci95", e.extra_collisions_ci95))
    return rows


def _sweep_rows(sweep: SweepResult | None) -> list[dict[str, Any]]:
    if sweep is None:
        return []
    rows = []
    for index, m in enumerate(sweep.missions):
        head = {"mission": index, "length_m": m.length_m}
        for point, (scale, sigma) in enumerate(zip(sweep.scale, sweep.fused_sigma_m, strict=True)):
            row = {**head, "source": "model", "scale": scale, "fused_sigma_m": sigma}
            row |= {"time_s": m.expected_time_s[point]}
            row |= {"collisions": m.expected_collisions[point], "p_miss": m.p_miss[point]}
            rows.append(row)
        if m.sim_time_mean_s is None or sweep.sim_scale is None or sweep.sim_fused_sigma_m is None:
            continue
        points = zip(sweep.sim_scale, sweep.sim_fused_sigma_m, strict=True)
        for point, (scale, sigma) in enumerate(points):
            row = {**head, "source": "simulation", "scale": scale, "fused_sigma_m": sigma}
            row |= {"time_s": m.sim_time_mean_s[point]}
            row |= _interval("time_ci95", _at(m.sim_time_ci95, point), "_s")
            row |= {"collisions": _at(m.sim_collisions_mean, point)}
            row |= _interval("collisions_ci95", _at(m.sim_collisions_ci95, point))
            rows.append(row | {"success_rate": _at(m.sim_success_rate, point)})
    return rows


def _at(values: tuple[Any, ...] | None, index: int) -> Any:
    return None if values is None else values[index]
