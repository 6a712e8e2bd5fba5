"""The validation study's analysis: the one pass from simulator rows to errors and claims.

This module holds :func:`analyse` (model rows of every variant, the sweep constant fit, the
variants' errors, the readings and the claims, no I/O) and the variants' error summary
(:class:`VariantError`, :func:`variant_errors`). Its parts live next to it:

- :mod:`safetykit.paper.calibration_fit`: the sweep constant fit (docs/model.md E2), its
  adequacy and verdict (:class:`Calibration`, :func:`calibrate`, :func:`fit_sweep_constant`,
  :func:`calibrated_time` ...);
- :mod:`safetykit.paper.calibration_rows`: every variant's model row at every grid point
  (:func:`model_row`, :data:`MODEL_SOURCES`).

Their public names stay importable from here.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from safetykit import model as model
from safetykit.paper import grid as paper_grid
from safetykit.paper.calibration_fit import (
    ADEQUATE_P,
    CLEAR_REDUCTION,
    CLEAR_Z,
    EXPERIMENTS,
    MIN_SE_Y,
    Calibration,
    SweepFit,
    _fit_points,
    calibrate,
    calibrated_time,
    constants_agree,
    fit_observations,
    fit_p_value,
    fit_sweep_constant,
)
from safetykit.paper.calibration_rows import (
    MODEL_SOURCES,
    _model_point,
    _model_rows,
    model_row,
)
from safetykit.paper.claims import Claim, judge_claims
from safetykit.paper.results import SourceRow
from safetykit.spec import RobotSpec

__all__ = [
    "ADEQUATE_P",
    "CLEAR_REDUCTION",
    "CLEAR_Z",
    "EXPERIMENTS",
    "MIN_SE_Y",
    "MODEL_SOURCES",
    "Analysis",
    "Calibration",
    "Claim",
    "SweepFit",
    "VariantError",
    "analyse",
    "calibrate",
    "calibrated_time",
    "constants_agree",
    "fit_observations",
    "fit_p_value",
    "fit_sweep_constant",
    "model",
    "model_row",
    "variant_errors",
]


@dataclass(frozen=True)
class VariantError:
    """Time and collision error of one variant over the comparable reported points.

    ``evaluation`` is ``in-sample`` or ``cross-validated`` (calibrated, leave one experiment
    out). Time errors are (model - simulator) / simulator [%]; collision errors model -
    simulator [-].
    """

    variant: str
    scope: str
    evaluation: str
    points: int
    time_mape_pct: float | None
    time_bias_pct: float | None
    time_max_abs_pct: float | None
    collisions_mae: float | None


@dataclass(frozen=True)
class Analysis:
    rows: tuple[SourceRow, ...]
    calibration: Calibration
    errors: tuple[VariantError, ...]
    readings: tuple[paper_grid.ReadingError, ...]
    claims: tuple[Claim, ...]


# ----------------------------------------------------------------------------- errors
def _summary(variant, scope, evaluation, rows: Sequence[SourceRow]) -> VariantError:
    errors = [r.time_error_pct for r in rows if r.time_error_pct is not None]
    cc = [abs(r.collisions_error) for r in rows if r.collisions_error is not None]
    mape = float(np.mean(np.abs(errors))) if errors else None
    return VariantError(
        variant=variant, scope=scope, evaluation=evaluation, points=len(errors),
        time_mape_pct=mape, time_bias_pct=float(np.mean(errors)) if errors else None,
        time_max_abs_pct=float(np.max(np.abs(errors))) if errors else None,
        collisions_mae=float(np.mean(cc)) if cc else None,
    )  # fmt: skip


def variant_errors(points, rows, models, sims, held_out) -> tuple[VariantError, ...]:
    """Errors of every variant over the reported points, overall and per experiment.

    The ``calibrated`` variant is also scored leave-one-experiment-out: each experiment with
    the constant fitted to the others (``held_out``).
    """
    cv = {e: c for e, c in held_out if math.isfinite(c)}
    out = []
    for scope in ("all", *EXPERIMENTS):
        unique: dict[str, paper_grid.GridPoint] = {}
        for p in points:  # a configuration counts once per scope (Exp. III's baseline)
            if p.reported and scope in ("all", p.experiment):
                unique.setdefault(p.sim_key + p.radius, p)
        chosen = list(unique.values())
        if not chosen:
            continue
        for source in MODEL_SOURCES:
            out.append(_summary(source, scope, "in-sample", [rows[p.key, source] for p in chosen]))
        cv_rows = [
            model_row(p, models[p.key], "calibrated", cv[p.experiment], sims[p.key], None)
            for p in chosen
            if p.experiment in cv
        ]
        if cv_rows:
            out.append(_summary("calibrated", scope, "cross-validated", cv_rows))
    return tuple(out)


# ----------------------------------------------------------------------------- pipeline
def analyse(
    points: tuple[paper_grid.GridPoint, ...],
    specs: Mapping[str, RobotSpec],
    sims: Mapping[str, SourceRow],
) -> Analysis:
    """Model rows of every variant, the fit, errors, readings and claims (one pass, no I/O)."""
    models = {p.key: _model_point(p, specs[p.key]) for p in points}
    missing = {p.baseline for p in points if p.baseline} - set(models)
    if missing:  # a fault point without its baseline in the grid: no extra time
        points = tuple(dataclasses.replace(p, baseline=None) if p.baseline in missing else p
                       for p in points)  # fmt: skip
    first = _model_rows(points, models, sims, None)
    corrected = [first[p.key, "corrected"] for p in _fit_points(points, models, sims)]
    corrected_mape = _summary("corrected", "all", "in-sample", corrected).time_mape_pct
    cal = calibrate(points, models, sims, corrected_mape)
    rows = _model_rows(points, models, sims, cal.constant)
    ordered = []
    for p in points:
        ordered.append(sims[p.key])
        ordered.extend(rows[p.key, source] for source in MODEL_SOURCES)
    errors = variant_errors(points, rows, models, sims, cal.held_out)
    readings = paper_grid.reading_errors(points, rows, sims)
    claims = judge_claims(points, {**rows, **{(k, "simulator"): v for k, v in sims.items()}})
    return Analysis(tuple(ordered), cal, errors, readings, claims)
