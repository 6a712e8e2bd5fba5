"""The sweep constant fit of the validation study (docs/model.md E2) and its verdict.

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

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from safetykit import model
from safetykit.paper.results import Z95

EXPERIMENTS = ("I", "II", "III", "IV")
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
    if not points:
        return SweepFit(math.nan, math.nan, 0, math.nan)
    return fit_sweep_constant(*_observations(points, models, sims))


def _time_errors(points, models, sims, constant_for) -> list[tuple[str, float]]:
    """(experiment, time error %) of the calibrated variant, constant chosen per point."""
    out = []
    for p in points:
        c = constant_for(p)
        t, _, ok = calibrated_time(models[p.key].inputs, float(models[p.key].corrected.p_miss), c)
        if ok:
            out.append((p.experiment, 100.0 * (t - sims[p.key].time_s) / sims[p.key].time_s))
    return out


def calibrate(points, models, sims, corrected_cv_mape: float | None) -> Calibration:
    """Fit c over the grid, per experiment and leave-one-experiment-out; judge the need."""
    usable = _fit_points(points, models, sims)
    fit = _fit(usable, models, sims)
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
        return Calibration(None, None, None, 0, None, None, (), (), False, rule,
                           "no usable simulated point")  # fmt: skip
    cv = dict(held)
    errors = _time_errors(usable, models, sims, lambda p: cv.get(p.experiment, fit.constant))
    cv_mape = float(np.mean([abs(e) for _, e in errors])) if errors else math.nan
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
    x, y, se_y = _observations(usable, models, sims)
    observations = tuple(
        (p.experiment, float(a), float(b), float(c))
        for p, a, b, c in zip(usable, x, y, se_y, strict=True)
    )
    return Calibration(
        constant=fit.constant, std_error=fit.std_error,
        ci95=(fit.constant - half, fit.constant + half), points=fit.points,
        chi2_dof=fit.chi2_dof, z_vs_pi=z, per_experiment=tuple(per), held_out=tuple(held),
        warranted=warranted, rule=rule, note=note, observations=observations,
        cv_mape_pct=cv_mape, corrected_mape_pct=corrected_cv_mape, chi2_p=p_value,
        experiments_agree=agree, adequate=adequate,
    )  # fmt: skip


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
