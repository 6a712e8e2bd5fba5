"""Fused sensor error: correlation forms, PSD check and repair, fused statistics, sampling.

Fused error ``e = sum_i w_i e_i``, sensor errors of mean ``mu_i`` (bias) and std ``sigma_i``
correlated through ``rho`` (docs/model.md "Sensor fusion"; paper Sec. III-E, IV-C.4). Two
injections (docs/model.md E11), ``D = diag(sigma)``, ``z ~ N(0, I)``:
``cholesky``: ``e = mu + sigma * (L z)``, ``L L^T = rho``, ``Cov = D rho D`` (``E_c = L E``);
``scaling``: sensor i's draw ``sigma_i z_i`` reaches sensor j as ``rho[i, j] sigma_i z_i``,
``Cov = rho D^2 rho`` (one faulty sensor p: ``e_j = rho[p, j] eps``, "ds1 gets 0.8 eps").
Array functions take ``sigma`` of shape ``(..., n)`` and broadcast over the leading axes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.linalg

from safetykit.errors import SpecError

if TYPE_CHECKING:
    from safetykit.spec import RobotSpec

CORRELATION_KINDS = ("independent", "matrix", "circulant", "toeplitz")
INJECTIONS = ("cholesky", "scaling")
SYMMETRY_TOL = 1e-9
"""Largest accepted ``|C - C^T|`` entry and ``|diag(C) - 1|``."""
PSD_TOL = 1e-10
"""A matrix whose smallest eigenvalue is below ``-PSD_TOL`` is not positive semi-definite."""
WEIGHT_SUM_TOL = 1e-3
"""Weights whose sum is further than this from 1 get a warning (docs/model.md, item 6)."""


class CorrelationError(ValueError):
    """A correlation matrix that is malformed, or not PSD and not to be repaired."""


@dataclass(frozen=True)
class Correlation:
    """A checked (and possibly repaired) correlation matrix of the sensor errors.

    Attributes
    ----------
    matrix : ``(n, n)`` symmetric, unit-diagonal, positive semi-definite [-].
    min_eigenvalue : smallest eigenvalue of ``matrix``, after any repair [-].
    repaired : ``matrix`` is the nearest correlation matrix to a non-PSD input.
    repair_distance : Frobenius distance from the input if repaired, else ``None`` [-].
    """

    matrix: np.ndarray
    min_eigenvalue: float
    repaired: bool
    repair_distance: float | None


@dataclass(frozen=True)
class FusedErrors:
    """A spec's fusion section resolved into numbers (see :func:`resolve`).

    Attributes
    ----------
    correlation : the checked correlation matrix.
    weights_raw : ``(n,)`` weights as written [-] (the ``paper`` variant uses these).
    weights_normalised : ``(n,)`` weights over their sum [-] (``corrected``, the simulator).
    weight_sum : sum of the raw weights [-].
    fused_bias_m, fused_sigma_m : fused error mean and std with normalised weights [m].
    raw_fused_bias_m, raw_fused_sigma_m : the same with raw weights [m].
    warnings : notes for the report (weight sum off 1, correlation repaired).
    """

    correlation: Correlation
    weights_raw: np.ndarray
    weights_normalised: np.ndarray
    weight_sum: float
    fused_bias_m: float
    fused_sigma_m: float
    raw_fused_bias_m: float
    raw_fused_sigma_m: float
    warnings: tuple[str, ...]


# ----------------------------------------------------------------------------- correlation
def correlation_matrix(kind: str, values, n: int) -> np.ndarray:
    """The ``(n, n)`` correlation matrix of a spec's ``fusion.correlation`` for n sensors:
    symmetric, unit diagonal, entries in [-1, 1] (else :class:`CorrelationError`); PSD not yet
    checked.

    ``kind`` ``independent`` is the identity (``values`` None), ``matrix`` the full matrix
    ``values``; from a first row ``values`` of length n, ``circulant`` is
    ``C[i, j] = row[(j - i) mod n]`` (the paper's "rotational permutations") and ``toeplitz``
    ``C[i, j] = row[|i - j|]``.
    """
    if kind == "independent":
        return np.eye(n)
    if kind not in CORRELATION_KINDS:
        raise CorrelationError(f"unknown correlation kind {kind!r}; use one of {CORRELATION_KINDS}")
    try:
        data = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise CorrelationError(f"{kind} correlation values are not a numeric array") from exc
    if kind == "matrix":
        if data.shape != (n, n):
            raise CorrelationError(f"correlation matrix must be {n} x {n}, got shape {data.shape}")
        matrix = data
    else:
        if data.shape != (n,):
            raise CorrelationError(
                f"{kind} first row must have {n} entries (one per sensor), got shape {data.shape}"
            )
        if kind == "circulant":
            offsets = (np.arange(n)[None, :] - np.arange(n)[:, None]) % n
            matrix = data[offsets]
        else:
            matrix = scipy.linalg.toeplitz(data)
    validate_correlation(matrix, hint=_HINTS.get(kind, ""))
    return matrix


_HINTS = {
    "circulant": " (a circulant first row starts with the diagonal 1 and needs row[k] =="
    " row[n - k]; rows made with roll(row, i) of a row peaking mid-way are a known mistake)",
    "toeplitz": " (a toeplitz first row starts with the diagonal 1)",
}


def validate_correlation(matrix: np.ndarray, hint: str = "") -> None:
    """Check everything but PSD: finite, entries in [-1, 1], unit diagonal, symmetric.

    Raises :class:`CorrelationError` naming every problem found (tolerance ``SYMMETRY_TOL``).
    """
    if not np.all(np.isfinite(matrix)):
        raise CorrelationError("correlation matrix has non-finite entries" + hint)
    problems = []
    outside = np.abs(matrix) > 1.0
    if outside.any():
        i, j = np.argwhere(outside)[0]
        problems.append(f"entries outside [-1, 1] (C[{i},{j}] = {matrix[i, j]:.6g})")
    diagonal_error = np.abs(np.diag(matrix) - 1.0)
    if diagonal_error.max() > SYMMETRY_TOL:
        i = int(np.argmax(diagonal_error))
        problems.append(f"diagonal entries are not 1 (C[{i},{i}] = {matrix[i, i]:.6g})")
    asymmetry = np.abs(matrix - matrix.T)
    if asymmetry.max() > SYMMETRY_TOL:
        i, j = np.unravel_index(int(np.argmax(asymmetry)), matrix.shape)
        problems.append(
            f"not symmetric (C[{i},{j}] = {matrix[i, j]:.6g} but C[{j},{i}] = {matrix[j, i]:.6g})"
        )
    if problems:
        raise CorrelationError("invalid correlation matrix: " + "; ".join(problems) + hint)


def nearest_correlation(
    matrix: np.ndarray, tol: float = 1e-12, max_iterations: int = 10_000
) -> np.ndarray:
    """Nearest correlation matrix in the Frobenius norm (Higham 2002).

    Alternating projections onto the PSD cone and the unit-diagonal matrices, with Dykstra's
    correction on the (non-affine) PSD projection, N. J. Higham, "Computing the nearest
    correlation matrix - a problem from finance", IMA J. Numer. Anal. 22 (2002), Alg. 3.3.
    The last iterate is projected onto the PSD cone and rescaled to a unit diagonal, so the
    result is PSD and unit-diagonal to rounding even if ``max_iterations`` is reached; it is
    ``matrix`` itself (to rounding) if that already is one. Iterations stop at a relative
    change of ``tol`` between iterates.
    """
    target = 0.5 * (matrix + matrix.T)
    y = target.copy()
    correction = np.zeros_like(target)
    x = target
    for _ in range(max_iterations):
        shifted = y - correction
        x_new = _project_psd(shifted)
        correction = x_new - shifted
        y_new = x_new.copy()
        np.fill_diagonal(y_new, 1.0)
        scale = max(float(np.linalg.norm(y_new)), 1.0)
        change = max(
            np.linalg.norm(x_new - x) / scale,
            np.linalg.norm(y_new - y) / scale,
            np.linalg.norm(y_new - x_new) / scale,
        )
        x, y = x_new, y_new
        if change <= tol:
            break
    psd = _project_psd(y)
    root = np.sqrt(np.clip(np.diag(psd), np.finfo(float).tiny, None))
    result = psd / np.outer(root, root)
    result = 0.5 * (result + result.T)
    np.fill_diagonal(result, 1.0)
    return result


def _project_psd(matrix: np.ndarray) -> np.ndarray:
    """Nearest PSD matrix in the Frobenius norm: negative eigenvalues set to 0."""
    eigenvalues, vectors = np.linalg.eigh(matrix)
    return (vectors * np.clip(eigenvalues, 0.0, None)) @ vectors.T


def check_correlation(matrix: np.ndarray, repair: str = "none") -> Correlation:
    """Check a matrix that passed :func:`validate_correlation` for positive semi-definiteness.

    A smallest eigenvalue below ``-PSD_TOL`` raises :class:`CorrelationError` with ``repair``
    ``none``; with ``nearest`` the matrix is replaced by :func:`nearest_correlation`.
    """
    if repair not in ("none", "nearest"):
        raise CorrelationError(f"unknown repair {repair!r}; use 'none' or 'nearest'")
    min_eigenvalue = float(np.linalg.eigvalsh(matrix)[0])
    if min_eigenvalue >= -PSD_TOL:
        return Correlation(np.array(matrix, dtype=float), min_eigenvalue, False, None)
    if repair == "none":
        raise CorrelationError(
            "correlation matrix is not positive semi-definite (smallest eigenvalue "
            f"{min_eigenvalue:.6g}); fix it or set fusion.repair: nearest"
        )
    repaired = nearest_correlation(matrix)
    distance = float(np.linalg.norm(repaired - matrix))
    return Correlation(repaired, float(np.linalg.eigvalsh(repaired)[0]), True, distance)


def correlation_factor(rho: np.ndarray) -> np.ndarray:
    """A square ``L`` with ``L L^T = rho`` [-]: Cholesky, or for a PSD but singular ``rho``
    (perfectly correlated sensors) the eigen-factor ``V sqrt(Lambda)``.

    In the eigen-factor, eigenvalues below ``n eps max(Lambda)`` (what ``eigh`` returns for an
    exact zero) are set to zero: their square roots, about ``sqrt(eps)`` = 1.5e-8, would
    otherwise give perfectly correlated sensors errors that differ at that relative size.
    """
    try:
        return np.linalg.cholesky(rho)
    except np.linalg.LinAlgError:
        eigenvalues, vectors = np.linalg.eigh(rho)
        floor = rho.shape[0] * np.finfo(float).eps * max(float(eigenvalues.max()), 0.0)
        return vectors * np.sqrt(np.where(eigenvalues > floor, eigenvalues, 0.0))


# ----------------------------------------------------------------------------- weights
def normalised_weights(weights: np.ndarray) -> tuple[np.ndarray, float]:
    """``(w / sum(w), sum(w))`` for ``(n,)`` non-negative weights [-] (docs/model.md, item 6)."""
    raw = np.asarray(weights, dtype=float)
    total = float(raw.sum())
    return raw / total, total


def weight_sum_warning(weight_sum: float) -> str | None:
    """A warning naming the sum when it is further than ``WEIGHT_SUM_TOL`` from 1, else None.

    The paper's Khepera III weights sum to 0.996 (docs/model.md E10).
    """
    if abs(weight_sum - 1.0) <= WEIGHT_SUM_TOL:
        return None
    return (
        f"sensor weights sum to {weight_sum:.6g}, not 1: the corrected variant divides them "
        f"by {weight_sum:.6g}, the paper variant uses them as written"
    )


# ----------------------------------------------------------------------------- statistics
def _check_injection(injection: str) -> None:
    if injection not in INJECTIONS:
        raise ValueError(f"unknown injection {injection!r}; use one of {INJECTIONS}")


def error_covariance(sigma: np.ndarray, rho: np.ndarray, injection: str) -> np.ndarray:
    """Covariance ``(..., n, n)`` [m^2] of the sensor errors (docs/model.md E11).

    ``sigma`` is ``(..., n)`` [m], ``rho`` ``(n, n)`` [-]; ``injection`` ``cholesky`` gives
    ``D rho D``, ``scaling`` gives ``rho D^2 rho``, ``D = diag(sigma)``.
    """
    _check_injection(injection)
    s = np.asarray(sigma, dtype=float)
    if injection == "cholesky":
        return s[..., :, None] * rho * s[..., None, :]
    return np.einsum("ik,...k,kj->...ij", rho, s**2, rho)


def fused_bias(weights: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """Fused error mean ``mu_f = w . mu`` [m], ``bias`` ``(..., n)`` -> ``(...)`` (docs/model.md,
    "Sensor fusion")."""
    return np.asarray(bias, dtype=float) @ np.asarray(weights, dtype=float)


def fused_variance(
    weights: np.ndarray, sigma: np.ndarray, rho: np.ndarray, injection: str
) -> np.ndarray:
    """Fused error variance ``w^T Cov w`` [m^2], ``sigma`` of shape ``(..., n)`` -> ``(...)``.

    ``cholesky``: ``(w*s)^T rho (w*s)``; ``scaling``: ``sum_i s_i^2 (rho w)_i^2``.
    Rounding-level negative values are set to 0.
    """
    _check_injection(injection)
    w = np.asarray(weights, dtype=float)
    s = np.asarray(sigma, dtype=float)
    if injection == "cholesky":
        u = s * w
        variance = np.sum((u @ rho) * u, axis=-1)
    else:
        variance = (s * s) @ (rho @ w) ** 2
    return np.maximum(variance, 0.0)


def fused_sigma(weights: np.ndarray, sigma: np.ndarray, rho: np.ndarray, injection: str):
    """Fused error standard deviation ``sigma_f = sqrt(w^T Cov w)`` [m] (docs/model.md, E9).

    ``weights`` ``(n,)`` [-] normalised or raw, as the model variant says; ``sigma``
    ``(..., n)`` [m]; ``rho`` ``(n, n)`` [-]; the result is ``(...)`` [m].
    """
    return np.sqrt(fused_variance(weights, sigma, rho, injection))


def fused_sigma_gradient(
    weights: np.ndarray, sigma: np.ndarray, rho: np.ndarray, injection: str
) -> np.ndarray:
    """Exact ``d sigma_f / d sigma_i`` [-], ``(..., n)`` (docs/model.md, corrected item 6).

    ``cholesky``: ``w_i (rho (w*s))_i / sigma_f``; ``scaling``: ``s_i (rho w)_i^2 / sigma_f``.
    At ``sigma_f = 0`` (not differentiable) the one-sided derivative towards increasing
    ``sigma_i`` is returned: ``|w_i|`` (cholesky), ``|(rho w)_i|`` (scaling). It exists for
    every PSD ``rho``: ``sigma_f = 0`` implies ``rho (w*s) = 0`` (resp. ``s_i (rho w)_i = 0``),
    so ``sigma_f(s + t e_i) = t |w_i| sqrt(rho_ii)`` (resp. ``t |(rho w)_i|``).
    """
    _check_injection(injection)
    w = np.asarray(weights, dtype=float)
    s = np.asarray(sigma, dtype=float)
    sigma_f = fused_sigma(w, s, rho, injection)[..., None]
    if injection == "cholesky":
        numerator = w * ((s * w) @ rho)
        at_zero = np.broadcast_to(np.abs(w), numerator.shape)
    else:
        spread = (rho @ w) ** 2
        numerator = s * spread
        at_zero = np.broadcast_to(np.sqrt(spread), numerator.shape)
    positive = sigma_f > 0
    return np.where(positive, numerator / np.where(positive, sigma_f, 1.0), at_zero)


# ----------------------------------------------------------------------------- sampling
def sample_errors(
    rng: np.random.Generator,
    bias: np.ndarray,
    sigma: np.ndarray,
    rho: np.ndarray,
    injection: str,
    size: int,
) -> np.ndarray:
    """``size`` draws ``(size, n)`` [m] of correlated Gaussian sensor errors (docs/model.md E11).

    ``bias`` ``(n,)`` [m]; ``sigma`` ``(n,)`` or ``(size, n)``, one row per draw [m]; ``rho``
    ``(n, n)`` PSD [-]. ``cholesky``: ``e = bias + sigma * (L z)``, ``L L^T = rho``, covariance
    ``D rho D``; ``scaling``: ``e_j = bias_j + sum_i rho[i, j] sigma_i z_i``, covariance
    ``rho D^2 rho``. One ``rng.standard_normal((size, n))`` call is made.
    """
    _check_injection(injection)
    b = np.asarray(bias, dtype=float)
    s = np.asarray(sigma, dtype=float)
    z = rng.standard_normal((size, b.shape[-1]))
    if injection == "cholesky":
        # Factor rho, not D rho D: zero sigmas then cost nothing and the covariance is the same.
        return b + s * (z @ correlation_factor(rho).T)
    return b + (s * z) @ rho


# ----------------------------------------------------------------------------- spec level
def resolve(spec: RobotSpec) -> FusedErrors:
    """A spec's sensors and ``fusion`` section as :class:`FusedErrors`; a correlation that is
    malformed, or not PSD without ``repair: nearest``, is a :class:`SpecError` at
    ``fusion.correlation``."""
    n = len(spec.sensors)
    try:
        matrix = correlation_matrix(spec.fusion.correlation_kind, spec.fusion.correlation_values, n)
        correlation = check_correlation(matrix, spec.fusion.repair)
    except CorrelationError as exc:
        key = "fusion.correlation"
        raise SpecError(str(exc), file=spec.source_file, key=key, line=spec.locate(key)) from exc
    raw = np.asarray(spec.weights, dtype=float)  # the spec guarantees a positive sum
    normalised, total = normalised_weights(raw)
    warnings = [note] if (note := weight_sum_warning(total)) is not None else []
    if correlation.repaired:
        warnings.append(
            "fusion.correlation was not positive semi-definite; replaced by the nearest correlation"
            f" matrix (Higham 2002), Frobenius distance {correlation.repair_distance:.4g}"
        )
    rho, injection = correlation.matrix, spec.fusion.injection
    sigmas, biases = np.asarray(spec.sigmas, float), np.asarray(spec.biases, float)
    return FusedErrors(
        correlation=correlation,
        weights_raw=raw,
        weights_normalised=normalised,
        weight_sum=total,
        fused_bias_m=float(fused_bias(normalised, biases)),
        fused_sigma_m=float(fused_sigma(normalised, sigmas, rho, injection)),
        raw_fused_bias_m=float(fused_bias(raw, biases)),
        raw_fused_sigma_m=float(fused_sigma(raw, sigmas, rho, injection)),
        warnings=tuple(warnings),
    )
