"""The validation study's analysis: the one pass from simulator rows to errors and claims.

:func:`analyse` builds every variant's model row at every grid point (the ``corrected`` and
``paper`` variants evaluate the closed-form model, docs/model.md; the ``calibrated`` one is
``corrected`` with the fitted sweep constant, :func:`calibrated_time`; each row carries its
error against the simulator's row at the same point), fits the sweep constant, summarises the
variants' errors (:class:`VariantError`), reads the readings and judges the claims; no I/O.

The sweep constant fit (docs/model.md E2).

docs/model.md E2 leaves open which sweep width a simulator supports. Every variant's denominator
has the form ``D = 1 - c mu_O R (R + b_Y Pr(miss))`` (``corrected``: c = pi, Eq. 3 and 5;
``paper``: c = 1 with the printed Pr(miss)). Solving ``T = (d / v) / D`` for c turns each
simulated point into a linear observation through the origin,

    y = 1 - (d / v) / T_sim = c x,   x = mu_O R (R + b_Y Pr(miss)),

with ``se_y = (d / v) se_T / T_sim^2`` (delta method). :func:`fit_sweep_constant` is the
weighted least-squares slope; its standard error is inflated by sqrt(chi^2 / dof) when the
points scatter more than their CIs allow. The ``calibrated`` variant is ``corrected`` with the
fitted c; its error is reported in-sample and leave-one-experiment-out.

One constant for every experiment is a model (the one-constant family); :func:`calibrate` tests
it before anything is called warranted: the fit is *adequate* when the chi-square of its
residuals (dof = points - 1, the simulator's CIs as errors) has a p-value of at least
:data:`ADEQUATE_P` and the per-experiment constants agree (their 95 % CIs share a value).
An inadequate fit rejects the family, whatever its error: no single c describes the simulator.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from safetykit import model
from safetykit.paper import grid as paper_grid
from safetykit.paper.claims import Claim, judge_claims
from safetykit.paper.grid import EXPERIMENTS
from safetykit.paper.results import Z95, SourceRow
from safetykit.spec import RobotSpec

CLEAR_Z = 3.0
"""The fitted constant must lie at least this many standard errors from pi, ..."""
CLEAR_REDUCTION = 0.25
"""... and cut the cross-validated time error of ``corrected`` by at least this fraction."""
ADEQUATE_P = 0.05
"""The one-constant fit is adequate when its chi-square p-value is at least this, ..."""
MIN_SE_Y = 1e-4
"""Floor of se_y: a point whose episodes all took the same time still has rounding error."""


@dataclass(frozen=True)
class SweepFit:
    """A weighted least-squares fit of y = c x. ``chi2_dof`` is the reduced chi-square."""

    constant: float
    std_error: float
    points: int
    chi2_dof: float


@dataclass(frozen=True)
class Calibration:
    """The fitted sweep constant c over the whole grid (reported readings) and its verdict.

    ``per_experiment`` holds ``(experiment, c, se, points)``; ``held_out`` the constants fitted
    without each experiment; ``warranted`` applies :data:`CLEAR_Z` and :data:`CLEAR_REDUCTION`;
    ``observations`` the fitted points ``(experiment, x, y, se_y)`` (for the report's figure);
    ``cv_mape_pct`` the leave-one-experiment-out time error of ``calibrated`` and
    ``corrected_mape_pct`` that of ``corrected`` over the same points [%]. ``chi2_p`` is the
    fit's chi-square p-value, ``experiments_agree`` whether the per-experiment constants' 95 %
    CIs share a value, ``adequate`` both (:data:`ADEQUATE_P`); without an adequate fit the
    one-constant family is rejected and ``warranted`` is false.
    """

    constant: float | None
    std_error: float | None
    ci95: tuple[float, float] | None
    points: int
    chi2_dof: float | None
    z_vs_pi: float | None
    per_experiment: tuple[tuple[str, float, float, int], ...]
    held_out: tuple[tuple[str, float], ...]
    warranted: bool
    rule: str
    note: str
    observations: tuple[tuple[str, float, float, float], ...] = ()
    cv_mape_pct: float | None = None
    corrected_mape_pct: float | None = None
    chi2_p: float | None = None
    experiments_agree: bool | None = None
    adequate: bool = False

    @property
    def verdict(self) -> str:
        """``warranted``, ``rejected`` (the one-constant family) or ``not needed``."""
        if self.warranted:
            return "warranted"
        return "not needed" if self.adequate else "rejected"


# ----------------------------------------------------------------------------- the fit
def fit_sweep_constant(x: np.ndarray, y: np.ndarray, se_y: np.ndarray) -> SweepFit:
    """Weighted least-squares slope of ``y = c x`` through the origin.

    Parameters
    ----------
    x : ``(n,)`` regressors mu_O R (R + b_Y Pr(miss)) [-].
    y : ``(n,)`` observations 1 - (d / v) / T_sim [-].
    se_y : ``(n,)`` their standard errors [-] (floored at :data:`MIN_SE_Y`).

    Returns
    -------
    SweepFit
        c, its standard error (times sqrt(chi^2 / dof) when that exceeds 1), n, chi^2 / dof.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    w = 1.0 / np.maximum(np.asarray(se_y, float), MIN_SE_Y) ** 2
    sxx = float(np.sum(w * x * x))
    if x.size == 0 or sxx <= 0:
        return SweepFit(math.nan, math.nan, int(x.size), math.nan)
    c = float(np.sum(w * x * y) / sxx)
    dof = max(x.size - 1, 1)
    chi2_dof = float(np.sum(w * (y - c * x) ** 2) / dof)
    se = math.sqrt(1.0 / sxx) * math.sqrt(max(chi2_dof, 1.0))
    return SweepFit(c, se, int(x.size), chi2_dof)


def fit_observations(d, v, mu_O, R, b_Y, p_miss, time_s, time_se):
    """``(x, y, se_y)`` of :func:`fit_sweep_constant` from model inputs and simulated times."""
    d, v, time_s = (np.asarray(a, float) for a in (d, v, time_s))
    free = d / v
    x = np.asarray(mu_O) * np.asarray(R) * (np.asarray(R) + np.asarray(b_Y) * np.asarray(p_miss))
    return x, 1.0 - free / time_s, free * np.asarray(time_se, float) / time_s**2


def calibrated_time(inputs: model.ModelInputs, p_miss, constant: float):
    """E[T] [s], E[CC] [-] and validity with sweep constant c in Eq. 3, 5 and 6.

    ``D = 1 - c mu_O R (R + b_Y Pr(miss))``, ``Pr(miss)`` the ``corrected`` one; valid where
    the ``corrected`` geometry is and ``D > 0``.
    """
    R, b_Y = inputs.mu_R + inputs.r_Y, inputs.r_Y - inputs.r_R
    D = 1.0 - constant * inputs.mu_O * R * (R + b_Y * p_miss)
    if not D > 0:
        return None, None, False
    return (inputs.d / inputs.v) / D, 2.0 * inputs.d * inputs.mu_O * R * p_miss / D, True


# ----------------------------------------------------------------------------- calibration
def _fit_points(points, models, sims):
    """Reported points usable for the fit: simulated, not censored, corrected geometry valid."""
    usable = {}
    for p in points:
        sim, mp = sims[p.key], models[p.key]
        if p.reported and sim.valid and not sim.censored and bool(mp.corrected.valid_perfect):
            usable.setdefault(p.sim_key, p)  # a configuration counts once (Exp. III baseline)
    return list(usable.values())


def _observations(points, models, sims) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    columns = []
    for p in points:
        i, sim = models[p.key].inputs, sims[p.key]
        se = (sim.time_ci95[1] - sim.time_ci95[0]) / (2 * Z95)
        pm = float(models[p.key].corrected.p_miss)
        columns.append((i.d, i.v, i.mu_O, i.mu_R + i.r_Y, i.r_Y - i.r_R, pm, sim.time_s, se))
    return fit_observations(*np.array(columns, dtype=float).reshape(-1, 8).T)


def _fit(points, models, sims) -> SweepFit:
    return fit_sweep_constant(*_observations(points, models, sims))


def calibrate(points, models, sims, corrected_cv_mape: float | None) -> Calibration:
    """Fit c over the grid, per experiment and leave-one-experiment-out; judge the need."""
    usable = _fit_points(points, models, sims)
    x, y, se_y = _observations(usable, models, sims)
    fit = fit_sweep_constant(x, y, se_y)
    per, held = [], []
    for experiment in EXPERIMENTS:
        inside = [p for p in usable if p.experiment == experiment]
        if inside:
            f = _fit(inside, models, sims)
            per.append((experiment, f.constant, f.std_error, f.points))
            rest = _fit([p for p in usable if p.experiment != experiment], models, sims)
            held.append((experiment, rest.constant))
    rule = (
        f"the one-constant fit is adequate when its chi^2 (dof = points - 1) has p >= "
        f"{ADEQUATE_P:g} and the per-experiment constants' 95 % CIs share a value, else the "
        f"one-constant family is rejected; calibrated is warranted when the fit is adequate, c "
        f"lies more than {CLEAR_Z:g} standard errors from pi and it cuts the "
        f"leave-one-experiment-out time error of corrected by at least {CLEAR_REDUCTION:.0%}"
    )
    if not math.isfinite(fit.constant):
        return Calibration(
            None, None, None, 0, None, None, (), (), False, rule, "no usable simulated point"
        )
    cv, errors = dict(held), []  # |time error| [%] of calibrated, each experiment held out
    for p in usable:
        mp, sim = models[p.key], sims[p.key]
        c = cv.get(p.experiment, fit.constant)
        t, _, ok = calibrated_time(mp.inputs, float(mp.corrected.p_miss), c)
        if ok:
            errors.append(abs(100.0 * (t - sim.time_s) / sim.time_s))
    cv_mape = float(np.mean(errors)) if errors else math.nan
    z = (fit.constant - math.pi) / fit.std_error if fit.std_error > 0 else math.inf
    better = corrected_cv_mape is not None and cv_mape <= (1 - CLEAR_REDUCTION) * corrected_cv_mape
    p_value, agree = fit_p_value(fit), constants_agree(per)
    adequate = p_value >= ADEQUATE_P and agree
    warranted = adequate and abs(z) > CLEAR_Z and bool(better)
    note = (
        f"c = {fit.constant:.4g} +- {fit.std_error:.2g} from {fit.points} points "
        f"(chi^2/dof {fit.chi2_dof:.3g}, p = {p_value:.2g}; per-experiment constants "
        f"{'agree' if agree else 'disagree'}); {abs(z):.1f} standard errors from pi; "
        f"cross-validated time error {cv_mape:.3g} % against corrected's "
        f"{corrected_cv_mape if corrected_cv_mape is not None else math.nan:.3g} %"
    )
    if not adequate:
        note += "; the one-constant family is rejected"
    half = Z95 * fit.std_error
    observations = tuple(
        (p.experiment, float(a), float(b), float(c))
        for p, a, b, c in zip(usable, x, y, se_y, strict=True)
    )
    return Calibration(
        constant=fit.constant,
        std_error=fit.std_error,
        ci95=(fit.constant - half, fit.constant + half),
        points=fit.points,
        chi2_dof=fit.chi2_dof,
        z_vs_pi=z,
        per_experiment=tuple(per),
        held_out=tuple(held),
        warranted=warranted,
        rule=rule,
        note=note,
        observations=observations,
        cv_mape_pct=cv_mape,
        corrected_mape_pct=corrected_cv_mape,
        chi2_p=p_value,
        experiments_agree=agree,
        adequate=adequate,
    )


def fit_p_value(fit: SweepFit) -> float:
    """p-value of the fit's chi-square, ``chi2_dof * dof`` on ``dof = points - 1`` (scipy).

    1 for a single point (nothing to scatter); NaN without a fit.
    """
    if not math.isfinite(fit.chi2_dof):
        return math.nan
    dof = fit.points - 1
    return 1.0 if dof < 1 else float(stats.chi2.sf(fit.chi2_dof * dof, dof))


def constants_agree(per_experiment: Sequence[tuple[str, float, float, int]]) -> bool:
    """The per-experiment constants ``(experiment, c, se, points)`` agree: their 95 % CIs
    ``c +- 1.96 se`` share a value (the largest lower end is at most the smallest upper end).
    Non-finite constants are left out; fewer than two agree trivially."""
    usable = [(c, se) for _, c, se, _ in per_experiment if math.isfinite(c) and math.isfinite(se)]
    if len(usable) < 2:
        return True
    return max(c - Z95 * se for c, se in usable) <= min(c + Z95 * se for c, se in usable)


MODEL_SOURCES = ("corrected", "paper", "calibrated")


# ----------------------------------------------------------------------------- model rows
@dataclass(frozen=True)
class _ModelPoint:
    inputs: model.ModelInputs
    corrected: model.ModelOutputs
    paper: model.ModelOutputs


def _model_point(point: paper_grid.GridPoint, spec: RobotSpec) -> _ModelPoint:
    mu_R = point.box_side_m * paper_grid.RADIUS_FACTORS[point.radius]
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


def model_row(point, mp, source, constant, sim: SourceRow, base_time=None) -> SourceRow:
    """One model source's row, with its errors against the simulator row ``sim``.

    Extra time = E[T] (Eq. 5) of the point minus ``base_time``, that of its fault-free
    baseline in the same variant: the printed variant's Eq. 5 at Pr(miss) = 0 is not Eq. 3's
    T0 (erratum E1), so mixing the two would give it negative extra times.
    """
    time, cc, p_miss, ok, note = _values(point, mp, source, constant)
    comparable = sim.valid and not sim.censored
    error = 100.0 * (time - sim.time_s) / sim.time_s if comparable and ok else None
    cc_error = cc - sim.collisions if comparable and cc is not None else None
    eq5 = _eq5_time(mp, source, constant) if ok and base_time is not None else None
    extra = None if eq5 is None else eq5 - base_time
    return SourceRow(
        point.key,
        source,
        ok,
        False,
        note,
        time_s=time,
        collisions=cc,
        extra_time_s=extra,
        p_miss=p_miss,
        time_error_pct=error,
        collisions_error=cc_error,
    )


def _eq5_time(mp: _ModelPoint, source: str, constant: float | None) -> float | None:
    """E[T] of Eq. 5 in one variant (T0 only in ``corrected``/``calibrated`` at Pr(miss) 0)."""
    if source == "calibrated":
        if constant is None or not math.isfinite(constant):
            return None
        return calibrated_time(mp.inputs, float(mp.corrected.p_miss), constant)[0]
    out = mp.corrected if source == "corrected" else mp.paper
    return float(out.expected_time) if bool(out.valid) else None


def _model_rows(points, models, sims, constant) -> dict[tuple[str, str], SourceRow]:
    """Every model source's row, keyed ``(point key, source)``."""
    rows: dict[tuple[str, str], SourceRow] = {}
    for source in MODEL_SOURCES:
        for p in points:
            base = _eq5_time(models[p.baseline], source, constant) if p.baseline else None
            rows[p.key, source] = model_row(p, models[p.key], source, constant, sims[p.key], base)
    return rows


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
        variant=variant,
        scope=scope,
        evaluation=evaluation,
        points=len(errors),
        time_mape_pct=mape,
        time_bias_pct=float(np.mean(errors)) if errors else None,
        time_max_abs_pct=float(np.max(np.abs(errors))) if errors else None,
        collisions_mae=float(np.mean(cc)) if cc else None,
    )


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
            model_row(p, models[p.key], "calibrated", cv[p.experiment], sims[p.key])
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
        points = tuple(
            dataclasses.replace(p, baseline=None) if p.baseline in missing else p for p in points
        )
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
