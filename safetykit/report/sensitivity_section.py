"""Context of the report's sensitivity section, read from a frozen SensitivityResult.

Pure data: tables of the local derivatives, the Sobol and Morris indices, the single-fault
deltas, the agreement between model and simulator, and the three sensor rankings (safety,
availability, efficiency) with the model's and the simulator's shares side by side.
"""

from __future__ import annotations

from typing import Any

from safetykit.report import ablation_section
from safetykit.report.text import fmt, fmt_ci, mission_label
from safetykit.results import MorrisResult, SobolResult

OUTPUT_LABELS = {
    "expected_time": "E[T]",
    "expected_collisions": "E[CC]",
    "p_miss": "Pr(miss)",
    "time": "time",
    "collisions": "collisions",
}


def output_label(name: str) -> str:
    return OUTPUT_LABELS.get(name, name)


def sobol_results(sens: Any) -> list[tuple[str, SobolResult]]:
    """The Sobol analyses of a sensitivity result, labelled by what they ran on."""
    if sens is None:
        return []
    found = [
        ("model", sens.global_model),
        ("model over the simulator's factors", sens.model_like_sim),
        ("simulator", sens.simulation),
    ]
    return [(label, r) for label, r in found if isinstance(r, SobolResult)]


def morris_results(sens: Any) -> list[tuple[str, MorrisResult]]:
    """The Morris analyses of a sensitivity result (the screening pass, or the main one)."""
    if sens is None:
        return []
    found = [
        ("model screening", sens.screening),
        ("model", sens.global_model),
        ("simulator", sens.simulation),
    ]
    return [(label, r) for label, r in found if isinstance(r, MorrisResult)]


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
    tables = []
    for entry in sens.local:
        labels = [mission_label(i, d) for i, d in enumerate(entry.lengths_m)]
        names = list(dict.fromkeys(n for m in entry.missions for n in m))
        rows = []
        for name in names:
            cells = []
            for table in entry.missions:
                value = table.get(name)
                cells += [
                    fmt(None if value is None else value.time),
                    fmt(None if value is None else value.collisions),
                ]
            rows.append({"sensor": name, "cells": cells})
        sigmas = ", ".join(fmt(s, 3) for s in entry.sigmas_m)
        tables.append({"point": entry.point, "sigmas": sigmas, "missions": labels, "rows": rows})
    return tables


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
        "fault_modes": ablation_section.fault_modes(sens.fault_modes),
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
        "basis": e.basis,
    }


def rankings(r: Any) -> dict[str, Any] | None:
    """The three rankings as display tables (safety first: the headline), their
    provisional flag and the validation findings; ``None`` when the ranking was not run."""
    if r is None:
        return None
    groups = []
    for g in r.groups:
        groups.append(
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
        )
    return {
        "groups": groups,
        "safety": groups[0],
        "provisional": not r.converged,
        "findings": [f.text for f in r.findings],
        "count": len(r.safety.entries),
    }
