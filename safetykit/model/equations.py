"""The closed-form equations (docs/model.md; paper Sec. III and IV-A), array in, array out.

Eq. 3-6 one function each, :func:`evaluate` over a broadcast :class:`ModelInputs`, and the
validity domain (:func:`validity_reasons`). :mod:`safetykit.model` re-exports every name.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
from scipy import special

from safetykit.model import persistence
from safetykit.model.variants import CALIBRATED_SWEEP_CONSTANT, check_variant, sweep_constant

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
        ``persistent`` variant only (:func:`safetykit.model.persistence.channel_miss`).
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
    check_variant(variant)
    x, k = broadcast_inputs(inputs)
    d, v, tau, mu_O, mu_R, r_R, r_Y, mu_f, sigma_f = (x[name] for name in _FIELDS)
    R, b_Y = mu_R + r_Y, r_Y - r_R
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        free = 1.0 - np.pi * mu_O * R * R
        t0_constant = CALIBRATED_SWEEP_CONSTANT if variant == "calibrated" else np.pi
        t0 = expected_time_perfect(d, v, mu_O, R, t0_constant)
        p_oy = p_obstacle_yellow(mu_O, mu_R, R, k, variant)
        if variant == "persistent":  # the array form: one fused channel, head-on
            p_raw = persistence.channel_miss(b_Y, v, tau, mu_f, sigma_f, inputs.ar_coefficient)
        elif variant != "paper":
            p_raw = p_miss_corrected(b_Y, mu_f, sigma_f)
        else:
            p_raw = p_miss_paper_raw(b_Y, sigma_f, p_oy)
        p_used = np.clip(p_raw, 0.0, 1.0) if variant == "paper" else p_raw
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


def broadcast_inputs(inputs: ModelInputs) -> tuple[dict[str, np.ndarray], np.ndarray | None]:
    """The inputs as float arrays of one broadcast shape, and ``k`` (``None`` if absent)."""
    values = [np.asarray(getattr(inputs, name), dtype=float) for name in _FIELDS]
    if inputs.k is not None:
        values.append(np.asarray(inputs.k, dtype=float))
    arrays = np.broadcast_arrays(*values)
    k = arrays[len(_FIELDS)] if inputs.k is not None else None
    return dict(zip(_FIELDS, arrays[: len(_FIELDS)], strict=True)), k


def validity_reasons(outputs: ModelOutputs) -> Validity:
    """Human-readable reasons why one model point is invalid, and warnings that are not
    (a ValueError for ``outputs`` of more than one point).

    Invalid (docs/model.md, validity domain): ``1 - pi mu_O R^2 <= 0``, ``D <= 0``,
    ``p = pi v tau R mu_O > 1``, non-finite results. Warnings: ``R / d > 0.1``, a clipped
    ``paper`` miss probability.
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
