"""The validation study's model rows: every variant's numbers at every grid point.

The ``corrected`` and ``paper`` variants evaluate the closed-form model (docs/model.md); the
``calibrated`` one is ``corrected`` with the fitted sweep constant
(:func:`safetykit.paper.calibration_fit.calibrated_time`). Each row carries its error against
the simulator's row at the same point.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from safetykit import model
from safetykit.paper import grid as paper_grid
from safetykit.paper.calibration_fit import calibrated_time
from safetykit.paper.results import SourceRow
from safetykit.spec import RobotSpec

MODEL_SOURCES = ("corrected", "paper", "calibrated")


# ----------------------------------------------------------------------------- model rows
@dataclass(frozen=True)
class _ModelPoint:
    inputs: model.ModelInputs
    corrected: model.ModelOutputs
    paper: model.ModelOutputs


def _model_point(point: paper_grid.GridPoint, spec: RobotSpec) -> _ModelPoint:
    mu_R = point.box_side_m * (0.5 if point.radius == "half-side" else math.sqrt(0.5))
    outputs = {}
    for variant in ("corrected", "paper"):
        inputs = model.model_inputs_for_spec(spec, variant)
        inputs = dataclasses.replace(inputs, mu_R=mu_R, mu_O=point.density)
        outputs[variant] = (inputs, model.evaluate(inputs, variant))
    return _ModelPoint(outputs["corrected"][0], outputs["corrected"][1], outputs["paper"][1])


def _values(point: paper_grid.GridPoint, mp: _ModelPoint, source: str, constant: float | None):
    """``(time, collisions, p_miss, valid, note)`` of one model source at one point."""
    if source == "calibrated":
        if constant is None or not math.isfinite(constant):
            return None, None, None, False, "no sweep constant could be fitted"
        p_miss = float(mp.corrected.p_miss)
        t, cc, ok = calibrated_time(mp.inputs, p_miss, constant)
        ok = ok and bool(mp.corrected.valid_perfect)
        note = "" if ok else "outside the model's validity domain (D <= 0 or 1 - pi mu_O R^2 <= 0)"
        return (t if ok else None), (cc if ok else None), p_miss, ok, note
    out = mp.corrected if source == "corrected" else mp.paper
    validity = model.validity_reasons(out)
    ok = bool(out.valid_perfect if point.perfect else out.valid)
    time = float(out.expected_time_perfect if point.perfect else out.expected_time)
    note = "; ".join(validity.reasons + validity.warnings)
    cc = float(out.expected_collisions) if bool(out.valid) else None
    return (time if ok else None), (cc if ok else None), float(out.p_miss), ok, note


def model_row(point, mp, source, constant, sim: SourceRow, base_time) -> SourceRow:
    """One model source's row, with its errors against the simulator row ``sim``."""
    time, cc, p_miss, ok, note = _values(point, mp, source, constant)
    comparable = sim.valid and not sim.censored
    error = 100.0 * (time - sim.time_s) / sim.time_s if comparable and ok else None
    cc_error = cc - sim.collisions if comparable and cc is not None else None
    extra = time - base_time if time is not None and base_time is not None else None
    return SourceRow(
        point=point.key, source=source, valid=ok, censored=False, note=note, time_s=time,
        time_ci95=None, collisions=cc, collisions_ci95=None, extra_time_s=extra,
        extra_time_ci95=None, p_miss=p_miss, success_rate=None, timeouts=None, episodes=None,
        time_error_pct=error, collisions_error=cc_error,
    )  # fmt: skip


def _eq5_time(mp: _ModelPoint, source: str, constant: float | None) -> float | None:
    """E[T] of Eq. 5 in one variant (T0 only in ``corrected``/``calibrated`` at Pr(miss) 0)."""
    if source == "calibrated":
        if constant is None or not math.isfinite(constant):
            return None
        return calibrated_time(mp.inputs, float(mp.corrected.p_miss), constant)[0]
    out = mp.corrected if source == "corrected" else mp.paper
    return float(out.expected_time) if bool(out.valid) else None


def _model_rows(points, models, sims, constant) -> dict[tuple[str, str], SourceRow]:
    """Every model source's row. Extra time = E[T] (Eq. 5) of the point minus that of its
    fault-free baseline, in the same variant: the printed variant's Eq. 5 at Pr(miss) = 0 is
    not Eq. 3's T0 (erratum E1), so mixing the two would give it negative extra times."""
    rows: dict[tuple[str, str], SourceRow] = {}
    for source in MODEL_SOURCES:
        for p in points:
            base = _eq5_time(models[p.baseline], source, constant) if p.baseline else None
            rows[p.key, source] = model_row(p, models[p.key], source, constant, sims[p.key],
                                            base)  # fmt: skip
            if base is not None and rows[p.key, source].valid:
                extra = _eq5_time(models[p.key], source, constant)
                rows[p.key, source] = dataclasses.replace(
                    rows[p.key, source], extra_time_s=None if extra is None else extra - base
                )
    return rows
