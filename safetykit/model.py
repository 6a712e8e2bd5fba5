"""The closed-form traversal model (docs/model.md; paper Sec. III and IV-A), array in, array out.

Two variants: ``corrected`` (the default, errata E1-E9 fixed) and ``paper`` (the equations as
printed). :func:`evaluate` broadcasts every input together and never loops in Python, so the
sensitivity analysis can evaluate ~1e6 points in one call. Outside the validity domain the
raw numbers are kept next to ``valid`` flags; :func:`validity_reasons` says why, and the spec
level (:func:`model_for_spec`) reports such missions as ``None``.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy import special

from safetykit import fusion, persistence
from safetykit.results import MissionModel, ModelResult, SensorSensitivity
from safetykit.spec import RobotSpec

VARIANTS = ("corrected", "paper")
"""The two variants of docs/model.md, the pair an assessment compares."""
CALIBRATED_SWEEP_CONSTANT = 0.967
"""Sweep constant c of the ``calibrated`` variant [-]: ``corrected`` with c in place of pi in
Eq. 3, 5 and 6, ``D = 1 - c mu_O R (R + b_Y Pr(miss))`` (docs/model.md E2). Fitted to safetykit's
simulator (source digest :data:`CALIBRATION_SIMULATOR_DIGEST`) over the paper's whole experiment
grid by the full run of ``safetykit reproduce`` (docs/paper-validation.md). One constant is an
average there (chi^2/dof about 200; Exp. I alone gives 0.84, Exp. II 0.87, Exp. III 7.1), so
the study reports the one-constant family as rejected; the variant stays for comparison. It
moves with the simulator (earlier simulator versions gave 0.615, 1.07 and 1.45): re-fit it when
the simulator changes."""
CALIBRATED_SWEEP_CONSTANT_SE = 0.28
"""Standard error of :data:`CALIBRATED_SWEEP_CONSTANT` (inflated by sqrt(chi^2/dof)) [-]."""
CALIBRATION_SIMULATOR_DIGEST = "a7216850d51a"
""":func:`safetykit.paper.run.simulator_digest` of the simulator that
:data:`CALIBRATED_SWEEP_CONSTANT` was fitted on; a test fails when today's simulator differs."""
ALL_VARIANTS = (*VARIANTS, "calibrated", "persistent")
"""Every variant; ``persistent`` (safetykit/persistence/) is docs/model.md's fourth variant."""
R_OVER_D_WARNING = 0.1
"""R / d above this draws a warning: the model assumes R << d (docs/model.md, validity domain)."""

ArrayLike = float | np.ndarray


@dataclass(frozen=True)
class ModelInputs:
    """Inputs of the closed-form model; every field broadcasts against the others.

    Attributes
    ----------
    d : planned path length [m]. v : cruise speed [m/s]. tau : duty cycle [s].
    mu_O : obstacle density [1/m^2]. mu_R : obstacle mean radius [m].
    r_R, r_Y : red / yellow zone radius from the body outline [m], r_R < r_Y.
    mu_f, sigma_f : fused error mean and standard deviation [m] (the ``paper`` variant
        assumes zero-mean errors and ignores ``mu_f``, Eq. 8).
    k : gamma shape of obstacle clustering [-]; ``None`` is Poisson placement in
        ``corrected`` and k = 1 in ``paper`` (docs/model.md).
    ar_coefficient : AR(1) coefficient of the fused error per duty cycle [-], used by the
        ``persistent`` variant only (:func:`safetykit.persistence.channel_miss`).
    """

    d: ArrayLike
    v: ArrayLike
    tau: ArrayLike
    mu_O: ArrayLike
    mu_R: ArrayLike
    r_R: ArrayLike
    r_Y: ArrayLike
    mu_f: ArrayLike
    sigma_f: ArrayLike
    k: ArrayLike | None = None
    ar_coefficient: ArrayLike = 0.0


@dataclass(frozen=True)
class ModelOutputs:
    """Model outputs, arrays of the inputs' broadcast shape (0-d for scalar inputs).

    Attributes
    ----------
    expected_time_perfect : T0, Eq. 3 [s]. expected_time : E[T], Eq. 5 [s].
    expected_collisions : E[CC], Eq. 6 [-].
    p_obstacle_yellow : Pr(O_Y) [-] (reported; used only by ``paper``'s Eq. 4).
    p_miss : Pr(miss) as used in Eq. 5/6 [-]. p_miss_raw : before clipping [-].
    clipped : ``p_miss_raw`` was outside [0, 1] and was clipped (``paper`` only).
    valid_perfect : T0 is inside its domain (``one_minus_pi_mu_R2 > 0``, ``p <= 1``).
    valid : E[T] and E[CC] are inside the domain (also ``D > 0``, finite results).
    one_minus_pi_mu_R2 : 1 - pi mu_O R^2, Eq. 3 denominator [-].
    D : Eq. 5/6 denominator of the variant [-].
    p_encounter : per-cycle encounter count pi v tau R mu_O [-].
    R_over_d : R / d [-]; above 0.1 a warning, not invalidity.
    """

    expected_time_perfect: np.ndarray
    expected_time: np.ndarray
    expected_collisions: np.ndarray
    p_obstacle_yellow: np.ndarray
    p_miss: np.ndarray
    p_miss_raw: np.ndarray
    clipped: np.ndarray
    valid_perfect: np.ndarray
    valid: np.ndarray
    one_minus_pi_mu_R2: np.ndarray
    D: np.ndarray
    p_encounter: np.ndarray
    R_over_d: np.ndarray


@dataclass(frozen=True)
class Validity:
    """Why one model point is invalid (``reasons``) and what to be careful of (``warnings``)."""

    reasons: tuple[str, ...]
    warnings: tuple[str, ...]


def _check_variant(variant: str) -> None:
    if variant not in ALL_VARIANTS:
        raise ValueError(f"unknown model variant {variant!r}; use one of {ALL_VARIANTS}")


def sweep_constant(variant: str) -> float:
    """The constant c of ``D = 1 - c mu_O R (R + b_Y Pr(miss))`` [-] (docs/model.md E1, E2).

    pi for ``corrected``, 1 for ``paper`` (Eq. 5 as printed), the fitted
    :data:`CALIBRATED_SWEEP_CONSTANT` for ``calibrated``.
    """
    _check_variant(variant)
    constants = {"corrected": np.pi, "paper": 1.0, "persistent": np.pi}
    return constants.get(variant, CALIBRATED_SWEEP_CONSTANT)


# ----------------------------------------------------------------------------- equations
def expected_time_perfect(
    d: ArrayLike, v: ArrayLike, mu_O: ArrayLike, R: ArrayLike, constant: float = np.pi
):
    """Perfect-sensing expected traversal time, Eq. 3: ``T0 = (d / v) / (1 - pi mu_O R^2)``.

    Parameters are path length d [m], speed v [m/s], density mu_O [1/m^2], RoI radius
    R = mu_R + r_Y [m] and the sweep constant (pi in Eq. 3; the ``calibrated`` variant's c);
    returns T0 [s] (meaningful only where ``1 - pi mu_O R^2 > 0``).
    """
    # R * R (not R**2) rounds exactly as Eq. 5's R * (R + 0), so Pr(miss) = 0 gives T0 exactly.
    return (d / v) / (1.0 - constant * mu_O * R * R)


def p_obstacle_yellow(mu_O: ArrayLike, mu_R: ArrayLike, R: ArrayLike, k, variant: str):
    """Probability of an obstacle in the yellow band of area ``A_Y = 2 pi mu_R R`` (Sec. III-D).

    ``corrected`` (docs/model.md item 2, erratum E5): Poisson ``1 - exp(-mu_O A_Y)``, or negative
    binomial ``1 - (1 + mu_O A_Y / k)^(-k)`` for clustering shape k. ``paper`` (Sec. IV-A,
    Eq. 8): Gamma(shape k, scale mu_O / k) CDF at A_Y, k = 1 when ``None``. Returns [-].
    """
    area = 2.0 * np.pi * mu_R * R
    if variant == "paper":
        shape = 1.0 if k is None else k
        return special.gammainc(shape, area * shape / mu_O)
    if k is None:
        return -np.expm1(-mu_O * area)
    return -np.expm1(-k * np.log1p(mu_O * area / k))


def p_miss_corrected(b_Y: ArrayLike, mu_f: ArrayLike, sigma_f: ArrayLike):
    """Miss probability, docs/model.md item 3: ``P(e > b_Y) = 1 - Phi((b_Y - mu_f) / sigma_f)``.

    Computed as ``ndtr((mu_f - b_Y) / sigma_f)``, accurate far into the upper tail. At
    ``sigma_f = 0`` the limit: 1 if ``mu_f > b_Y`` else 0. Inputs [m], result [-].
    """
    positive = sigma_f > 0
    safe = np.where(positive, sigma_f, 1.0)
    return np.where(positive, special.ndtr((mu_f - b_Y) / safe), (mu_f > b_Y) * 1.0)


def p_miss_paper_raw(b_Y: ArrayLike, sigma_f: ArrayLike, p_oy: ArrayLike):
    """Miss probability as printed, Eq. 4 / Eq. 8: ``(1 - Phi(b_Y / sigma_f)) / Pr(O_Y)``.

    Zero-mean errors; can exceed 1 (erratum E6). 0 at ``sigma_f = 0``. Result [-].
    """
    positive = sigma_f > 0
    tail = np.where(positive, special.ndtr(-b_Y / np.where(positive, sigma_f, 1.0)), 0.0)
    return tail / p_oy


def sweep_denominator(mu_O, R, b_Y, p_miss, variant: str):
    """Eq. 5/6 denominator D [-].

    ``corrected`` keeps the pi of Eq. 3 (erratum E1): ``1 - pi mu_O R (R + b_Y Pr(miss))``;
    ``paper`` as printed: ``1 - mu_O R (R + b_Y Pr(miss))``; ``calibrated``: the fitted
    :data:`CALIBRATED_SWEEP_CONSTANT` in place of pi (:func:`sweep_constant`).
    """
    factor = sweep_constant(variant)
    return 1.0 - factor * mu_O * R * (R + b_Y * p_miss)


def expected_time(d: ArrayLike, v: ArrayLike, D: ArrayLike):
    """Expected traversal time with imperfect sensing, Eq. 5: ``E[T] = (d / v) / D`` [s]."""
    return (d / v) / D


def expected_collisions(d, mu_O, R, p_miss, D):
    """Expected red-zone entries, Eq. 6: ``E[CC] = 2 d mu_O R Pr(miss) / D`` [-]."""
    return 2.0 * d * mu_O * R * p_miss / D


# ----------------------------------------------------------------------------- evaluation
def evaluate(inputs: ModelInputs, variant: str = "corrected") -> ModelOutputs:
    """Evaluate the model (docs/model.md, Eq. 3-6) at every broadcast point of ``inputs``.

    ``variant`` is ``corrected``, ``paper`` or ``calibrated`` (``corrected`` with the fitted
    sweep constant in Eq. 3, 5 and 6; its T0 uses that constant too, so Pr(miss) = 0 still
    gives T0; its validity domain is ``corrected``'s). Returns raw values everywhere with
    ``valid`` / ``valid_perfect`` flags; where a flag is false the values are not usable and
    must not be reported as results.
    """
    _check_variant(variant)
    x, k = _broadcast(inputs)
    d, v, tau, mu_O, mu_R, r_R, r_Y, mu_f, sigma_f = (x[name] for name in _FIELDS)
    R, b_Y = mu_R + r_Y, r_Y - r_R
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        free = 1.0 - np.pi * mu_O * R * R
        t0_constant = CALIBRATED_SWEEP_CONSTANT if variant == "calibrated" else np.pi
        t0 = expected_time_perfect(d, v, mu_O, R, t0_constant)
        p_oy = p_obstacle_yellow(mu_O, mu_R, R, k, variant)
        if variant == "persistent":  # the array form: one fused channel, head-on
            p_raw = persistence.channel_miss(b_Y, v, tau, mu_f, sigma_f, inputs.ar_coefficient)
            p_used = p_raw
        elif variant != "paper":
            p_raw = p_miss_corrected(b_Y, mu_f, sigma_f)
            p_used = p_raw
        else:
            p_raw = p_miss_paper_raw(b_Y, sigma_f, p_oy)
            p_used = np.clip(p_raw, 0.0, 1.0)
        D = sweep_denominator(mu_O, R, b_Y, p_used, variant)
        e_t = expected_time(d, v, D)
        e_cc = expected_collisions(d, mu_O, R, p_used, D)
        p_enc = np.pi * v * tau * R * mu_O
        valid_perfect = (free > 0) & (p_enc <= 1) & np.isfinite(t0)
        valid = valid_perfect & (D > 0) & np.isfinite(e_t) & np.isfinite(e_cc)
        values = {
            "expected_time_perfect": t0,
            "expected_time": e_t,
            "expected_collisions": e_cc,
            "p_obstacle_yellow": p_oy,
            "p_miss": p_used,
            "p_miss_raw": p_raw,
            "clipped": (p_raw > 1) | (p_raw < 0),
            "valid_perfect": valid_perfect,
            "valid": valid,
            "one_minus_pi_mu_R2": free,
            "D": D,
            "p_encounter": p_enc,
            "R_over_d": R / d,
        }
    return ModelOutputs(**{name: np.asarray(value) for name, value in values.items()})


_FIELDS = ("d", "v", "tau", "mu_O", "mu_R", "r_R", "r_Y", "mu_f", "sigma_f")


def _broadcast(inputs: ModelInputs) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
    """The inputs as float arrays of one broadcast shape, and ``k`` (``None`` if absent)."""
    values = [np.asarray(getattr(inputs, name), dtype=float) for name in _FIELDS]
    if inputs.k is not None:
        values.append(np.asarray(inputs.k, dtype=float))
    arrays = np.broadcast_arrays(*values)
    k = arrays[len(_FIELDS)] if inputs.k is not None else None
    return dict(zip(_FIELDS, arrays[: len(_FIELDS)], strict=True)), k


def validity_reasons(outputs: ModelOutputs) -> Validity:
    """Human-readable reasons why one model point is invalid, and warnings that are not.

    Invalid (docs/model.md, validity domain): ``1 - pi mu_O R^2 <= 0``, ``D <= 0``,
    ``p = pi v tau R mu_O > 1``, non-finite results. Warnings: ``R / d > 0.1``, a clipped
    ``paper`` miss probability.

    Raises
    ------
    ValueError
        ``outputs`` holds more than one point.
    """
    if np.size(outputs.valid) != 1:
        raise ValueError("validity_reasons takes the outputs of a single model point")
    value = {
        f.name: float(np.ravel(getattr(outputs, f.name))[0]) for f in dataclasses.fields(outputs)
    }
    reasons = []
    free, D, p_enc = value["one_minus_pi_mu_R2"], value["D"], value["p_encounter"]
    if not free > 0:
        reasons.append(
            f"1 - pi mu_O R^2 = {free:.4g} <= 0: obstacles (with the yellow zone) cover the "
            "path, Eq. 3 does not apply"
        )
    if not D > 0:
        reasons.append(f"D = {D:.4g} <= 0: the Eq. 5/6 denominator is not positive")
    if not p_enc <= 1:
        reasons.append(f"p = pi v tau R mu_O = {p_enc:.4g} > 1 obstacle encounters per cycle")
    if not reasons and not value["valid"]:
        reasons.append("the model's results are not finite")
    warnings = []
    if value["R_over_d"] > R_OVER_D_WARNING:
        warnings.append(
            f"R / d = {value['R_over_d']:.3g} > {R_OVER_D_WARNING}: the model assumes R << d "
            "and underestimates the time of short paths (erratum E4)"
        )
    if value["clipped"]:
        warnings.append(
            f"raw Pr(miss) = {value['p_miss_raw']:.4g} lies outside [0, 1] (Eq. 4 divides by "
            "Pr(O_Y), erratum E6) and was clipped"
        )
    if reasons:
        reasons.append("the analytical model does not apply here")
    return Validity(tuple(reasons), tuple(warnings))


# ----------------------------------------------------------------------------- sensitivities
def _normal_pdf(z):
    return np.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi)


def local_sensitivities(
    inputs: ModelInputs,
    variant: str,
    weights: np.ndarray,
    sigmas: np.ndarray,
    rho: np.ndarray,
    injection: str,
) -> tuple[np.ndarray, np.ndarray]:
    """Local sensitivities ``dE[T]/dsigma_i`` [s/m] and ``dE[CC]/dsigma_i`` [1/m] per sensor.

    ``corrected`` (docs/model.md item 6, Eq. 7 corrected): the exact derivatives,
    ``dM/dsigma_i = dM/dPm * dPm/dsigma_f * dsigma_f/dsigma_i`` with
    ``dE[T]/dPm = (d/v) pi mu_O R b_Y / D^2``, ``dE[CC]/dPm = 2 d mu_O R (1 - pi mu_O R^2) / D^2``,
    ``dPm/dsigma_f = phi(z) z / sigma_f`` (0 at ``sigma_f = 0``, its limit from above) and the
    injection-aware :func:`safetykit.fusion.fused_sigma_gradient`.

    ``paper``: Eq. 7 as printed, ``w_i E[T]^2 v mu_O R / d * dPm/dsigma_f`` with
    ``dPm/dsigma_f = b_Y phi(b_Y / sigma_f) / (sigma_f^2 Pr(O_Y))``, raw weights and no b_Y
    factor (errata E7, E8): this is *not* the derivative of the paper's E[T]. The paper prints
    no collision sensitivity; here the same printed chain (``w_i``, printed dPm/dsigma_f) is
    applied to the paper's Eq. 6, ``dE[CC]/dPm = 2 d mu_O R (1 - mu_O R^2) / D^2``. Both are 0
    where Pr(miss) was clipped and at ``sigma_f = 0``.

    Parameters
    ----------
    inputs : model inputs; ``inputs.sigma_f`` is replaced by
        ``fused_sigma(weights, sigmas, rho, injection)`` so that value and gradient agree.
    variant : ``corrected``, ``paper`` or ``calibrated`` (exact, like ``corrected``).
    weights : ``(n,)`` weights as the variant uses them (normalised / raw) [-].
    sigmas : ``(..., n)`` per-sensor standard deviations [m], broadcast against ``inputs``.
    rho : ``(n, n)`` correlation matrix [-].
    injection : ``cholesky`` or ``scaling`` (docs/model.md E11); unused by ``paper``.

    Returns
    -------
    tuple of numpy.ndarray
        ``(dET_dsigma, dECC_dsigma)``, each ``(..., n)``; raw values, mask them with
        ``evaluate(...).valid``.
    """
    _check_variant(variant)
    w = np.asarray(weights, dtype=float)
    s = np.asarray(sigmas, dtype=float)
    sigma_f = fusion.fused_sigma(w, s, rho, injection)
    inputs = dataclasses.replace(inputs, sigma_f=sigma_f)
    out = evaluate(inputs, variant)
    x, _ = _broadcast(inputs)
    d, v, mu_O, mu_R, r_R, r_Y, mu_f, sigma_f = (
        x[name] for name in ("d", "v", "mu_O", "mu_R", "r_R", "r_Y", "mu_f", "sigma_f")
    )
    R, b_Y, D2 = mu_R + r_Y, r_Y - r_R, out.D**2
    positive = sigma_f > 0
    safe = np.where(positive, sigma_f, 1.0)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        if variant != "paper":  # corrected and calibrated: exact derivatives with c
            c = sweep_constant(variant)
            dt_dpm = (d / v) * c * mu_O * R * b_Y / D2
            dc_dpm = 2.0 * d * mu_O * R * (1.0 - c * mu_O * R * R) / D2
            z = (b_Y - mu_f) / safe
            dpm_ds = np.where(positive, _normal_pdf(z) * z / safe, 0.0)
            if variant == "persistent":
                phi = inputs.ar_coefficient
                dpm_ds = persistence.channel_miss_dsigma(b_Y, v, inputs.tau, mu_f, sigma_f, phi)
            ds_dsi = fusion.fused_sigma_gradient(w, s, rho, injection)
        else:
            dt_dpm = out.expected_time**2 * v * mu_O * R / d
            dc_dpm = 2.0 * d * mu_O * R * (1.0 - mu_O * R**2) / D2
            printed = b_Y * _normal_pdf(b_Y / safe) / (safe**2 * out.p_obstacle_yellow)
            dpm_ds = np.where(positive & ~out.clipped, printed, 0.0)
            ds_dsi = np.broadcast_to(w, s.shape)
        chain = dpm_ds[..., None] * ds_dsi
        return dt_dpm[..., None] * chain, dc_dpm[..., None] * chain


# ----------------------------------------------------------------------------- spec level
def _variant_fusion(fused: fusion.FusedErrors, variant: str) -> tuple[np.ndarray, float, float]:
    """Weights, fused sigma and fused bias as the variant uses them (raw weights in paper)."""
    if variant == "paper":
        return fused.weights_raw, fused.raw_fused_sigma_m, fused.raw_fused_bias_m
    return fused.weights_normalised, fused.fused_sigma_m, fused.fused_bias_m


def model_inputs_for_spec(
    spec: RobotSpec,
    variant: str | None = None,
    mission_index: int = 0,
    fused: fusion.FusedErrors | None = None,
) -> ModelInputs:
    """Scalar :class:`ModelInputs` of one mission of a spec (variant defaults to the spec's)."""
    variant = variant or spec.model.variant
    fused = fused or fusion.resolve(spec)
    _, sigma_f, mu_f = _variant_fusion(fused, variant)
    return ModelInputs(
        d=spec.missions[mission_index].length_m,
        v=spec.body.cruise_speed,
        tau=spec.duty_cycle,
        mu_O=spec.obstacle_density,
        mu_R=spec.obstacle_mean_radius,
        r_R=spec.zones.red,
        r_Y=spec.zones.yellow,
        mu_f=mu_f,
        sigma_f=sigma_f,
        k=spec.environment.obstacles.clustering_k,
        ar_coefficient=persistence.fused_ar_coefficient(spec, fused),
    )


def model_for_spec(
    spec: RobotSpec, variant: str | None = None, fused: fusion.FusedErrors | None = None
) -> ModelResult:
    """The closed-form model of every mission of a spec (docs/model.md), one variant.

    ``variant`` defaults to ``spec.model.variant``; ``fused`` (the spec's
    :func:`safetykit.fusion.resolve`) is computed if not given. Missions outside the validity
    domain have ``valid`` false, ``None`` times and collisions, no sensitivities and the
    reasons in their ``warnings``.
    """
    variant = variant or spec.model.variant
    _check_variant(variant)
    fused = fused or fusion.resolve(spec)
    if variant == "persistent":  # per sensor, per cycle: docs/model.md, the persistent variant
        result = persistence.model_for_spec(spec, fused)
        extra = simulator_only_warnings(spec)
        return dataclasses.replace(result, warnings=result.warnings + extra) if extra else result
    _, sigma_f, mu_f = _variant_fusion(fused, variant)
    missions = tuple(
        _mission_model(spec, variant, index, fused) for index in range(len(spec.missions))
    )
    warnings = list(fused.warnings)
    if variant == "paper" and mu_f != 0:
        warnings.append(
            f"the paper variant assumes zero-mean errors (Eq. 8): fused bias {mu_f:.4g} m ignored"
        )
    warnings += simulator_only_warnings(spec)
    return ModelResult(
        variant=variant,
        fused_sigma_m=float(sigma_f),
        fused_bias_m=float(mu_f),
        weight_sum=fused.weight_sum,
        correlation_min_eigenvalue=fused.correlation.min_eigenvalue,
        correlation_repair_distance=fused.correlation.repair_distance,
        missions=missions,
        warnings=tuple(warnings),
    )


def simulator_only_warnings(spec: RobotSpec) -> tuple[str, ...]:
    """What the spec declares outside the model's domain, which only the simulator covers
    (docs/model.md assumes static obstacles, an instant stop and the fixed yellow band)."""
    found = []
    body, env = spec.body, spec.environment
    if body.reaction_time is not None or body.max_deceleration is not None:
        found.append(
            "body.reaction_time, body.max_deceleration: the model stops at once; braking is "
            "outside its domain, the simulator governs (docs/simulator.md)"
        )
    if spec.zones.protective_field.kind != "fixed":
        found.append(
            "zones.protective_field: the model uses the fixed yellow band; the speed-dependent "
            "field is outside its domain, the simulator governs (docs/simulator.md)"
        )
    if env.map is not None or env.polygons:
        found.append(
            "environment.map, environment.polygons: the model counts the random obstacles "
            "only; the site's racks and walls are outside its domain, the simulator governs "
            "(docs/sites.md)"
        )
    if body.footprint.kind != "disc":
        found.append(
            f"body.footprint: the model sweeps the {body.footprint.kind}'s circumscribed disc "
            "(conservative); the simulator uses the outline (docs/sites.md)"
        )
    if getattr(env, "moving_obstacles", ()):
        found.append(
            "environment.moving_obstacles: the model assumes static obstacles; moving ones "
            "are outside its domain, the simulator governs (docs/simulator.md)"
        )
    return tuple(found)


def _mission_model(
    spec: RobotSpec, variant: str, index: int, fused: fusion.FusedErrors
) -> MissionModel:
    """One mission's :class:`MissionModel`; ``None`` values outside the validity domain."""
    weights, _, _ = _variant_fusion(fused, variant)
    inputs = model_inputs_for_spec(spec, variant, index, fused)
    out = evaluate(inputs, variant)
    validity = validity_reasons(out)
    valid, valid_perfect = bool(out.valid), bool(out.valid_perfect)
    sensitivity: dict[str, SensorSensitivity] = {}
    if valid:
        d_time, d_collisions = local_sensitivities(
            inputs, variant, weights, spec.sigmas, fused.correlation.matrix, spec.fusion.injection
        )
        sensitivity = {
            name: SensorSensitivity(float(t), float(c))
            for name, t, c in zip(spec.sensor_names, d_time, d_collisions, strict=True)
        }
    return MissionModel(
        length_m=float(spec.missions[index].length_m),
        expected_time_perfect_s=float(out.expected_time_perfect) if valid_perfect else None,
        expected_time_s=float(out.expected_time) if valid else None,
        expected_collisions=float(out.expected_collisions) if valid else None,
        p_obstacle_yellow=float(out.p_obstacle_yellow),
        p_miss=float(out.p_miss),
        p_miss_raw=float(out.p_miss_raw),
        valid=valid,
        warnings=validity.reasons + validity.warnings,
        sensitivity=sensitivity,
        domain={
            "one_minus_pi_mu_O_R2": float(out.one_minus_pi_mu_R2),
            "D": float(out.D),
            "p_encounter": float(out.p_encounter),
            "R_over_d": float(out.R_over_d),
        },
    )


def model_outputs_for_sigmas(
    spec: RobotSpec,
    sigmas: np.ndarray,
    variant: str | None = None,
    mission_index: int = 0,
    overrides: Mapping[str, ArrayLike] | None = None,
    fused: fusion.FusedErrors | None = None,
) -> ModelOutputs:
    """The model of one mission for many sensor-sigma vectors at once (for Sobol analysis).

    Parameters
    ----------
    spec : a validated robot spec; its correlation, injection and weights are used.
    sigmas : ``(m, n)`` per-sensor standard deviations [m], one row per evaluation.
    variant : ``corrected`` or ``paper``; defaults to ``spec.model.variant``.
    mission_index : which of ``spec.missions``.
    overrides : optional ``(m,)`` arrays (or scalars) replacing :class:`ModelInputs` fields
        other than ``sigma_f``, e.g. ``{"mu_O": counts / spec.arena_area}``.
    fused : the spec's resolved fusion, computed if not given.

    Returns
    -------
    ModelOutputs
        Arrays of shape ``(m,)``.
    """
    variant = variant or spec.model.variant
    fused = fused or fusion.resolve(spec)
    overrides = dict(overrides or {})
    allowed = {f.name for f in dataclasses.fields(ModelInputs)} - {"sigma_f"}
    if unknown := sorted(set(overrides) - allowed):
        raise ValueError(f"cannot override {unknown}; overridable inputs: {sorted(allowed)}")
    weights, _, _ = _variant_fusion(fused, variant)
    sigma_f = fusion.fused_sigma(weights, sigmas, fused.correlation.matrix, spec.fusion.injection)
    inputs = model_inputs_for_spec(spec, variant, mission_index, fused)
    return evaluate(dataclasses.replace(inputs, sigma_f=sigma_f, **overrides), variant)
