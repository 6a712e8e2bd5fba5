"""The persistent variant at the spec level: faults, E[T], E[CC], sensitivities (docs/model.md)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from safetykit.model import fusion
from safetykit.model.persistence.approach import (
    Errors,
    approach_miss,
    approach_readings,
    false_alarms,
    geometry_for_spec,
)
from safetykit.model.persistence.window import ar1_coefficient
from safetykit.results import MissionModel, ModelResult, SensorSensitivity
from safetykit.spec.controller import ControllerGains, quarter_turn_time

LATERAL_NODES = 8
"""Gauss-Legendre nodes over the obstacle's lateral offset."""
BACKUP_SPEED_FRAC = 0.5
"""``ControllerGains.backup_speed_frac`` (docs/simulator.md): a red false alarm backs up."""
APPROACH_SPEED_FRACTION = 0.901
"""Where the approach window's speed lies between the speed cap's bound for a reading at r_Y
(0) and the cruise speed (1) [-] (:func:`approach_speed_for_spec`). Fitted on the fitting half
of the model-validation grid by ``safetykit reproduce --model-grid`` (docs/model-validation.md)
on the simulator :data:`APPROACH_FIT_SIMULATOR_DIGEST`; re-fit it when the simulator changes."""
APPROACH_FIT_SIMULATOR_DIGEST = "93c1a03ebed1"
""":func:`safetykit.sim.behaviour_digest` of the simulator that :data:`APPROACH_SPEED_FRACTION`
was fitted on; a test fails when today's simulator differs (the history of the digest is that
of :data:`safetykit.model.variants.CALIBRATION_SIMULATOR_DIGEST`)."""


@dataclass(frozen=True)
class PersistentMission:
    """One mission of the persistent variant (docs/model.md); derivatives are ``(n,)``.

    ``p_miss`` averages the approach over the lateral offset, ``corridor`` is its half-width
    mu_R + body radius + r_R [m], ``false_alarm`` / ``false_alarm_red`` the per-cycle
    probability of a reading below r_Y / r_R with nothing there, ``loss`` the share of
    progress they cost per cycle, ``window`` the head-on window in cycles.
    """

    p_miss: float
    corridor: float
    window: int
    false_alarm: float
    false_alarm_red: float
    loss: float
    one_minus_pi_mu_R2: float
    D: float
    p_encounter: float
    R_over_d: float
    expected_time_perfect: float
    expected_time: float
    expected_collisions: float
    valid: bool
    d_time: np.ndarray | None
    d_collisions: np.ndarray | None


def errors_for_spec(spec, fused=None, sigmas=None, biases=None, faults=None) -> Errors:
    """The spec's sensor errors (or ``sigmas``/``biases`` overrides, metres) with ``faults``:
    ``{sensor index: fault}`` of mode ``bias``, ``stuck``, ``dropout`` (white) or ``noise``
    (when the sensor's own sigma is 0), metre units."""
    fused = fused or fusion.resolve(spec)
    n = len(spec.sensors)
    sig = np.array(spec.sigmas if sigmas is None else sigmas, dtype=float)
    mean = np.array(spec.biases if biases is None else biases, dtype=float)
    times = np.array([s.error.correlation_time for s in spec.sensors], dtype=float)
    loss, stuck = np.zeros(n), np.full(n, np.nan)
    for i, f in (faults or {}).items():
        if getattr(f, "units", "m") != "m" or f.mode not in ("bias", "stuck", "dropout", "noise"):
            raise ValueError(f"fault {f.mode} ({getattr(f, 'units', 'm')}): no closed form")
        if f.mode == "bias":
            mean[i] += f.value
        elif f.mode == "stuck":
            geom = geometry_for_spec(spec)
            stuck[i] = f.value - geom.ray_exit[geom.ray_sensor == i][0]
        elif f.mode == "dropout":
            if f.correlation_time:
                raise ValueError("dropout: only independent cycles (correlation_time 0)")
            loss[i] = f.p
        elif sig[i] == 0.0:
            sig[i], times[i] = f.sigma, f.correlation_time
        else:
            raise ValueError("a noise fault on a sensor with its own sigma is not AR(1)")
    corr = fused.correlation.matrix
    if spec.fusion.injection == "scaling":
        cov = corr @ np.diag(sig**2) @ corr
        sig = np.sqrt(np.diag(cov))
        safe = np.where(sig > 0, sig, 1.0)
        corr = np.where(np.outer(sig, sig) > 0, cov / np.outer(safe, safe), np.eye(n))
    phi = ar1_coefficient(spec.duty_cycle, times)
    weights, perception = fused.weights_normalised, spec.controller.perception
    return Errors(sig, mean, corr, phi, loss, stuck, weights, perception)


@dataclass(frozen=True)
class ApproachTerms:
    """What every mission of a spec shares: ``Pr(miss)``, the false alarms below r_Y and r_R
    and their sigma gradients (``None`` unless asked), the head-on window in cycles."""

    p_miss: float
    false_alarm: float
    false_alarm_red: float
    window: int
    dp: np.ndarray | None
    dq: np.ndarray | None
    dq_red: np.ndarray | None


def speed_cap_bound(spec) -> float:
    """The ``speed_cap`` add-on's forward speed for a reading at r_Y [m/s]:
    ``(1 - brake_margin) b_Y / T_turn`` (docs/simulator.md), at most the cruise speed; the
    cruise speed without the add-on."""
    v = spec.body.cruise_speed
    if "speed_cap" not in spec.controller.addons:
        return float(v)
    body, gains = spec.body, ControllerGains()
    axle = body.axle_track if body.axle_track is not None else 2.0 * body.radius
    band = spec.zones.yellow - spec.zones.red
    turn = quarter_turn_time(gains, body.max_speed, axle)
    return float(min(v, (1.0 - gains.brake_margin) * band / turn))


def approach_speed_for_spec(spec, fraction: float | None = None) -> float:
    """Speed through the approach window [m/s]: ``v_cap + f (v - v_cap)``, v_cap the
    :func:`speed_cap_bound`, v the cruise speed, f ``fraction`` (default the fitted
    :data:`APPROACH_SPEED_FRACTION`; docs/model.md, docs/model-validation.md)."""
    f = APPROACH_SPEED_FRACTION if fraction is None else float(fraction)
    low, v = speed_cap_bound(spec), float(spec.body.cruise_speed)
    return low + f * (v - low)


def approach_terms(spec, err: Errors, gradient: bool = False, approach_speed=None):
    """:class:`ApproachTerms` of a spec: the lateral average of :func:`approach_miss` (Gauss-
    Legendre over ``|y| < mu_R + body radius + r_R``) and :func:`false_alarms`;
    ``approach_speed`` [m/s] defaults to :func:`approach_speed_for_spec`."""
    geom = geometry_for_spec(spec)
    v_w, tau = approach_speed or approach_speed_for_spec(spec), spec.duty_cycle
    rho, r_R, r_Y = spec.obstacle_mean_radius, spec.zones.red, spec.zones.yellow
    half = rho + geom.body_radius + r_R
    x, wq = np.polynomial.legendre.leggauss(LATERAL_NODES)
    p_miss, dp = 0.0, np.zeros(err.sigma.size)
    for y0, wy in zip(half * x, wq / 2, strict=True):
        readings = approach_readings(geom, y0, rho, r_R, r_Y, v_w, tau)
        p, g = approach_miss(readings, r_Y, err, gradient)
        p_miss, dp = p_miss + wy * p, dp + wy * g
    mu_O = spec.obstacle_density
    (q, dq), (qr, dqr) = (false_alarms(t, err, geom, rho, mu_O, r_Y) for t in (r_Y, r_R))
    window = approach_readings(geom, 0.0, rho, r_R, r_Y, v_w, tau).shape[1]
    gradients = (dp, dq, dqr) if gradient else (None, None, None)
    return ApproachTerms(float(p_miss), q, qr, window, *gradients)


def evaluate_spec(
    spec,
    mission: int = 0,
    fused=None,
    errors: Errors | None = None,
    gradient: bool = False,
    approach_speed: float | None = None,
    terms: ApproachTerms | None = None,
) -> PersistentMission:
    """The persistent variant for one mission of a spec (docs/model.md) -> PersistentMission.

    ``errors`` defaults to :func:`errors_for_spec`; ``gradient`` adds the exact local
    sensitivities; ``approach_speed`` [m/s] is the speed through the approach window (default
    :func:`approach_speed_for_spec`, between the speed cap's bound and the cruise speed by the
    fitted fraction; docs/model-validation.md); ``terms`` reuses
    :func:`approach_terms` computed for another mission of the same spec.
    """
    err = errors or errors_for_spec(spec, fused)
    t = terms or approach_terms(spec, err, gradient, approach_speed)
    d, v, tau = spec.missions[mission].length_m, spec.body.cruise_speed, spec.duty_cycle
    mu_O, rho = spec.obstacle_density, spec.obstacle_mean_radius
    r_R, r_Y = spec.zones.red, spec.zones.yellow
    R, b_Y = rho + r_Y, r_Y - r_R
    half = rho + spec.body.radius + r_R
    p_miss, q, qr, window = t.p_miss, t.false_alarm, t.false_alarm_red, t.window
    loss = q + BACKUP_SPEED_FRAC * qr
    free = 1.0 - np.pi * mu_O * R * R
    D = 1.0 - np.pi * mu_O * R * (R + b_Y * p_miss)
    e_t = (d / v) / (D * (1.0 - loss))
    e_cc = 2.0 * d * mu_O * half * p_miss / D
    p_enc = np.pi * v * tau * R * mu_O
    valid = bool(free > 0 and D > 0 and p_enc <= 1 and loss < 1 and np.isfinite(e_t + e_cc))
    d_time = d_coll = None
    if gradient and t.dp is not None and t.dq is not None and t.dq_red is not None:
        dt_dp = (d / v) * np.pi * mu_O * R * b_Y / (D * D * (1.0 - loss))
        dt_dloss = (d / v) / (D * (1.0 - loss) ** 2)
        d_time = dt_dp * t.dp + dt_dloss * (t.dq + BACKUP_SPEED_FRAC * t.dq_red)
        d_coll = 2.0 * d * mu_O * half * free / (D * D) * t.dp
    return PersistentMission(
        p_miss=float(p_miss),
        corridor=half,
        window=window,
        false_alarm=float(q),
        false_alarm_red=float(qr),
        loss=float(loss),
        one_minus_pi_mu_R2=float(free),
        D=float(D),
        p_encounter=float(p_enc),
        R_over_d=R / d,
        expected_time_perfect=(d / v) / free,
        expected_time=float(e_t),
        expected_collisions=float(e_cc),
        valid=valid,
        d_time=d_time,
        d_collisions=d_coll,
    )


def fused_ar_coefficient(spec, fused=None) -> float:
    """AR(1) coefficient of the fused error of the array form [-]: the sensors' phi weighted
    by ``(w_i sigma_i)^2`` (by ``w_i^2`` when every sigma is 0); exact when all are equal."""
    fused = fused or fusion.resolve(spec)
    times = [s.error.correlation_time for s in spec.sensors]
    phi = ar1_coefficient(spec.duty_cycle, times)
    w = fused.weights_normalised
    share = (w * spec.sigmas) ** 2 if np.any(spec.sigmas > 0) else w**2
    return float(phi @ share / share.sum()) if share.sum() > 0 else 0.0


def model_for_spec(spec, fused=None, errors: Errors | None = None) -> ModelResult:
    """The persistent variant of every mission (docs/model.md) as a :class:`ModelResult`.

    Local sensitivities are exact (analytic orthant derivatives) with ``cholesky`` injection
    and no dropout; otherwise omitted with a warning.
    """
    fused = fused or fusion.resolve(spec)
    err = errors or errors_for_spec(spec, fused)
    warnings = list(fused.warnings)
    exact = spec.fusion.injection == "cholesky" and not np.any(err.loss > 0)
    exact = exact and (err.perception == "nearest" or np.ptp(err.phi) == 0)
    if not exact:
        warnings.append("persistent variant: no local sensitivities for this error structure")
    missions = []
    terms = approach_terms(spec, err, gradient=exact)  # the same for every mission
    for index, plan in enumerate(spec.missions):
        out = evaluate_spec(spec, index, fused, err, gradient=exact, terms=terms)
        sens = {}
        if out.valid and out.d_time is not None and out.d_collisions is not None:
            for name, t, c in zip(spec.sensor_names, out.d_time, out.d_collisions, strict=True):
                sens[name] = SensorSensitivity(float(t), float(c))
        missions.append(
            MissionModel(
                length_m=float(plan.length_m),
                expected_time_perfect_s=out.expected_time_perfect
                if out.one_minus_pi_mu_R2 > 0 and out.p_encounter <= 1
                else None,
                expected_time_s=out.expected_time if out.valid else None,
                expected_collisions=out.expected_collisions if out.valid else None,
                p_obstacle_yellow=_p_obstacle_yellow(spec),
                p_miss=out.p_miss,
                p_miss_raw=out.p_miss,
                valid=out.valid,
                warnings=_reasons(out),
                sensitivity=sens,
                domain=_domain(out),
            )
        )
    return ModelResult(
        variant="persistent",
        fused_sigma_m=fused.fused_sigma_m,
        fused_bias_m=fused.fused_bias_m,
        weight_sum=fused.weight_sum,
        correlation_min_eigenvalue=fused.correlation.min_eigenvalue,
        correlation_repair_distance=fused.correlation.repair_distance,
        missions=tuple(missions),
        warnings=tuple(warnings),
    )


def _p_obstacle_yellow(spec) -> float:
    """``corrected``'s Pr(O_Y) (docs/model.md item 2): reported, not used."""
    area = 2.0 * np.pi * spec.obstacle_mean_radius * spec.roi_radius
    k = spec.environment.obstacles.clustering_k
    if k is None:
        return float(-np.expm1(-spec.obstacle_density * area))
    return float(-np.expm1(-k * np.log1p(spec.obstacle_density * area / k)))


def _domain(out: PersistentMission) -> dict[str, float]:
    return {
        "one_minus_pi_mu_O_R2": out.one_minus_pi_mu_R2,
        "D": out.D,
        "p_encounter": out.p_encounter,
        "R_over_d": out.R_over_d,
        "window_cycles": float(out.window),
        "false_alarm_per_cycle": out.false_alarm,
        "red_false_alarm_per_cycle": out.false_alarm_red,
        "false_alarm_progress_loss": out.loss,
    }


def _reasons(out: PersistentMission) -> tuple[str, ...]:
    reasons = []
    if not out.one_minus_pi_mu_R2 > 0:
        reasons.append(f"1 - pi mu_O R^2 = {out.one_minus_pi_mu_R2:.4g} <= 0: Eq. 3 does not apply")
    if not out.D > 0:
        reasons.append(f"D = {out.D:.4g} <= 0: the Eq. 5/6 denominator is not positive")
    if not out.p_encounter <= 1:
        reasons.append(f"p = {out.p_encounter:.4g} > 1 obstacle encounters per cycle")
    if not out.loss < 1:
        reasons.append(f"false alarms cost {out.loss:.3g} >= 1 of every cycle's progress")
    if reasons or not out.valid:
        reasons.append("the analytical model does not apply here")
    if out.R_over_d > 0.1:
        reasons.append(f"R / d = {out.R_over_d:.3g} > 0.1: the model assumes R << d (erratum E4)")
    return tuple(reasons)
