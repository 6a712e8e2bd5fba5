"""Local sensitivities of the closed-form model per sensor sigma (docs/model.md item 6, Eq. 7).

The exact derivatives of ``corrected``, ``calibrated`` and ``persistent``, and the ``paper``
variant's Eq. 7 as printed; :mod:`safetykit.model` re-exports :func:`local_sensitivities`.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from safetykit.model import fusion, persistence
from safetykit.model.equations import ModelInputs, broadcast_inputs, evaluate
from safetykit.model.variants import check_variant, sweep_constant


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
    injection-aware :func:`safetykit.model.fusion.fused_sigma_gradient`.

    ``paper``: Eq. 7 as printed, ``w_i E[T]^2 v mu_O R / d * dPm/dsigma_f`` with
    ``dPm/dsigma_f = b_Y phi(b_Y / sigma_f) / (sigma_f^2 Pr(O_Y))``, raw weights and no b_Y
    factor (errata E7, E8): this is *not* the derivative of the paper's E[T]. The paper prints
    no collision sensitivity; here the same printed chain (``w_i``, printed dPm/dsigma_f) is
    applied to the paper's Eq. 6, ``dE[CC]/dPm = 2 d mu_O R (1 - mu_O R^2) / D^2``. Both are 0
    where Pr(miss) was clipped and at ``sigma_f = 0``. ``calibrated`` and ``persistent`` are
    exact, like ``corrected``.

    ``weights`` ``(n,)`` [-] as the variant uses them (normalised / raw); ``sigmas``
    ``(..., n)`` [m] broadcast against ``inputs``, whose ``sigma_f`` is replaced by
    ``fused_sigma(weights, sigmas, rho, injection)`` so that value and gradient agree;
    ``injection`` (docs/model.md E11) is unused by ``paper``. Returns ``(dET_dsigma,
    dECC_dsigma)``, each ``(..., n)``: raw values, to be masked with ``evaluate(...).valid``.
    """
    check_variant(variant)
    w = np.asarray(weights, dtype=float)
    s = np.asarray(sigmas, dtype=float)
    sigma_f = fusion.fused_sigma(w, s, rho, injection)
    inputs = dataclasses.replace(inputs, sigma_f=sigma_f)
    out = evaluate(inputs, variant)
    x, _ = broadcast_inputs(inputs)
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
