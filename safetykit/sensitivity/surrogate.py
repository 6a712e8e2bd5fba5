"""Sobol indices of a noisy simulator from a surrogate fitted to per-point means.

The simulator is run at N scrambled-Sobol points of the unit factor box, every point in the
same worlds (common random numbers); each point gives a mean ``y`` and the variance of that
mean ``noise_var``. :func:`fit_indices` fits a polynomial chaos expansion (orthonormal
Legendre basis, the index set from chaospy) by weighted least squares, removes the noise's
share from every squared coefficient (so the indices are those of the noiseless response),
tests the residuals against the known noise (chi-square, or F when the noise variance is an
estimate with known degrees of freedom) and, when that test rejects, falls back to a Gaussian
process whose posterior mean is read by a pick-freeze estimator. Confidence intervals come from
a bootstrap over design points or, given the per-episode outputs (``per_episode``), over design
points and worlds together: the same resample of episode columns at every point, so the
pairing stays and the spread from one set of worlds to the next is in the interval.
:func:`halving_check` refits on the first half of the design (and of the worlds).
The method, its rules and its limits are in docs/sensitivity-surrogate.md.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from scipy import linalg, special, stats
from threadpoolctl import threadpool_limits

from safetykit.results.paired import Convergence, LackOfFit, SurrogateIndices
from safetykit.sensitivity.factors import child_seed

ALPHA = 0.01
"""Significance level of the lack-of-fit test [-]."""
CONF_LEVEL, NUM_RESAMPLES = 0.95, 200
MAX_BASIS_FRACTION = 1 / 3
"""A candidate polynomial basis has at most this fraction of the design's points as terms."""
MAX_DEGREE = 12
TRUNCATIONS = (1.0, 0.75, 0.5)
"""Hyperbolic truncation exponents q tried: terms with (sum_i alpha_i^q)^(1/q) <= degree."""
NOISE_FLOOR = 1e-2
"""Per-point noise variances are floored at this fraction of their mean (zero estimates)."""
CONSTANT_SPREAD = 1e-12
"""An output whose range is at most this fraction of its largest magnitude is constant."""
CONVERGENCE_ABS = 0.01
"""Index moves between N/2 and N below this never count as unconverged [-]."""
GP_HYPER_POINTS = 256
"""The GP's hyperparameters are fitted on at most this many design points (a Sobol prefix)."""
GP_MAX_ITER = 50
"""Iterations of the marginal-likelihood optimiser."""
GP_MC_POINTS = 32768
"""Budget of GP predictions for the pick-freeze estimator: N (d + 2) <= this, N a power of 2."""


# ----------------------------------------------------------------------------- inputs
def _checked(X, y, noise_var, names) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``X`` (n, d) in [0, 1], ``y`` (n,), ``noise_var`` (n,) >= 0, or ValueError."""
    X, y = np.asarray(X, dtype=float), np.asarray(y, dtype=float)
    if X.ndim != 2 or y.shape != (X.shape[0],):
        raise ValueError(f"X must be (n, d) and y (n,); got {X.shape} and {y.shape}")
    n, d = X.shape
    if len(names) != d or len(set(names)) != d:
        raise ValueError(f"names must be {d} distinct factor names, got {list(names)}")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(y))):
        raise ValueError("X and y must be finite")
    if X.min(initial=0.0) < -1e-12 or X.max(initial=0.0) > 1 + 1e-12:
        raise ValueError("X must lie in the unit cube [0, 1]^d (scale the factors first)")
    v = np.asarray(noise_var, dtype=float)
    v = np.full(n, float(v)) if v.ndim == 0 else v
    if v.shape != (n,) or not np.all(np.isfinite(v)) or np.any(v < 0):
        raise ValueError(f"noise_var must be a scalar or ({n},) array of finite values >= 0")
    if n < d + 3:
        raise ValueError(f"{n} points cannot fit a linear surrogate of {d} factors (need d + 3)")
    return np.clip(X, 0.0, 1.0), y, v.copy()


def _floored(v: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Noise variances used as weights: zeros (deterministic or few-episode estimates) floored."""
    tiny = 1e-12 * max(float(np.var(y)), float(np.max(np.abs(y))) ** 2, 1e-300)
    return np.maximum(v, max(NOISE_FLOOR * float(v.mean()), tiny))


# ----------------------------------------------------------------------------- basis
def _multi_indices(d: int, degree: int, q: float) -> np.ndarray:
    """(p, d) exponents of the hyperbolic-truncated total-degree basis, constant first."""
    import chaospy

    return np.asarray(
        chaospy.glexindex(
            start=0, stop=degree + 1, dimensions=d, cross_truncation=q, graded=True, reverse=True
        ),
        dtype=int,
    )


def _design(X: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """(n, p) orthonormal Legendre products on U(0, 1): phi_k(x) = sqrt(2k + 1) P_k(2x - 1)."""
    k = np.arange(int(alpha.max(initial=0)) + 1)
    table = np.sqrt(2 * k + 1) * special.eval_legendre(k, 2 * X[:, :, None] - 1)  # (n, d, K+1)
    A = np.ones((X.shape[0], alpha.shape[0]))
    for j in np.flatnonzero(alpha.max(axis=0)):
        A *= table[:, j, alpha[:, j]]
    return A


def _candidates(n: int, d: int) -> list[tuple[int, float, np.ndarray]]:
    """(degree, q, exponents) of every distinct basis with at most n / 3 terms (or linear)."""
    found: dict[bytes, tuple[int, float, np.ndarray]] = {}
    for q in TRUNCATIONS:
        for degree in range(1, MAX_DEGREE + 1):
            alpha = _multi_indices(d, degree, q)
            if len(alpha) > max(n * MAX_BASIS_FRACTION, d + 1):
                break
            found.setdefault(alpha.tobytes(), (degree, q, alpha))
    return list(found.values())


# ----------------------------------------------------------------------------- PCE
def _solver(A: np.ndarray, w: np.ndarray, counts: np.ndarray | None = None):
    """``(H, s, Q)`` of the weighted least squares ``coef = H @ (s * y)``, ``None`` if rank
    deficient. ``counts`` are bootstrap multiplicities of the rows (weights ``counts * w``)."""
    if A.shape[0] < A.shape[1]:
        return None
    m = np.ones(A.shape[0]) if counts is None else counts
    s = np.sqrt(m * w)
    Q, R = linalg.qr(A * s[:, None], mode="economic")
    diag = np.abs(np.diag(R))
    if diag.min() <= 1e-10 * diag.max():
        return None
    return linalg.solve_triangular(R, Q.T), s, Q  # H: (p, n)


def _wls(A: np.ndarray, y: np.ndarray, w: np.ndarray, counts: np.ndarray | None = None):
    """Weighted least squares: coefficients, their noise variances and weighted residuals.

    ``counts`` are bootstrap multiplicities of the rows; the variance is then the sandwich
    form, since a repeated point repeats its noise. Returns ``None`` if rank deficient.
    """
    solved = _solver(A, w, counts)
    if solved is None:
        return None
    H, s, Q = solved
    m = np.ones(len(y)) if counts is None else counts
    coef = H @ (s * y)
    coef_var = (H**2) @ m
    return coef, coef_var, Q, s * y - Q @ (Q.T @ (s * y))


def _episode_coefficients(H: np.ndarray, s: np.ndarray, Y: np.ndarray):
    """Coefficients of the per-point means and their variance over the worlds.

    ``Y`` is ``(n, E)``, one column per episode (world); the basis is fitted to every column
    with the same weights, so the mean of the ``E`` per-episode coefficients is the fit to the
    means, and their variance / E is the coefficient's noise whatever its structure over the
    points: white noise, or a world that tilts the whole response (a smooth world-by-factor
    interaction, which every point of that world shares).
    """
    C = H @ (s[:, None] * Y)  # (p, E)
    return C.mean(axis=1), C.var(axis=1, ddof=1) / Y.shape[1]


def _loo(A: np.ndarray, y: np.ndarray, w: np.ndarray) -> float:
    """Leave-one-out mean squared weighted residual (closed form r_i / (1 - h_ii))."""
    fit = _wls(A, y, w)
    if fit is None:
        return math.inf
    _, _, Q, resid = fit
    leverage = np.sum(Q**2, axis=1)
    if leverage.max() >= 1 - 1e-9:
        return math.inf
    return float(np.mean((resid / (1 - leverage)) ** 2))


def _pce_sobol(alpha: np.ndarray, coef: np.ndarray, coef_var: np.ndarray):
    """First, total indices and variance from coefficients, each c_k^2 less its noise share."""
    part = (coef**2 - coef_var)[1:]  # unbiased for the noiseless c_k^2; constant term dropped
    active = alpha[1:] > 0
    variance = float(part.sum())
    if variance <= 0:
        return np.zeros(alpha.shape[1]), np.zeros(alpha.shape[1]), variance
    alone = active & (active.sum(axis=1) == 1)[:, None]
    first = np.clip(part @ alone / variance, 0, 1)
    total = np.maximum(np.clip(part @ active / variance, 0, 1), first)
    return first, total, variance


def _lack_of_fit(chi2: float, dof: int, noise_dof: int | None, label: str) -> LackOfFit:
    if dof <= 0:
        return LackOfFit(math.nan, dof, math.nan, False, f"none: {label} leaves no dof")
    if noise_dof is None:
        p_value = float(stats.chi2.sf(chi2, dof))
        return LackOfFit(chi2, dof, p_value, p_value < ALPHA, f"chi2 of {label} residuals")
    ratio = chi2 / dof
    p_value = float(stats.f.sf(ratio, dof, noise_dof))
    test = f"F of {label} residuals vs noise estimate ({noise_dof} dof)"
    return LackOfFit(ratio, dof, p_value, p_value < ALPHA, test)


def _ranked(X, y, w, degree: int | None) -> list[tuple[int, float, np.ndarray, np.ndarray]]:
    """(degree, q, exponents, design) of :func:`_candidates`, least LOO error first."""
    n, d = X.shape
    if degree is not None:
        alpha = _multi_indices(d, degree, 1.0)
        if len(alpha) > n - 2:
            raise ValueError(f"degree {degree} has {len(alpha)} terms, too many for {n} points")
        return [(degree, 1.0, alpha, _design(X, alpha))]
    scored = [(deg, q, alpha, _design(X, alpha)) for deg, q, alpha in _candidates(n, d)]
    loo = [_loo(A, y, w) for *_, A in scored]
    return [scored[i] for i in np.argsort(loo, kind="stable")]


def _polynomial(X, y, w, degree: int | None, noise_dof: int | None):
    """The least-LOO basis that passes the lack-of-fit test, else the least-LOO one.

    Returns (degree, q, exponents, design, coefficients, their noise variances, LackOfFit).
    """
    chosen = None
    for deg, q, alpha, A in _ranked(X, y, w, degree):
        fit = _wls(A, y, w)
        if fit is None:
            continue
        coef, coef_var, _, resid = fit
        label = f"degree-{deg} PCE (q={q:g}, {len(alpha)} terms)"
        lof = _lack_of_fit(float(resid @ resid), len(y) - len(alpha), noise_dof, label)
        if not lof.rejected:
            return deg, q, alpha, A, coef, coef_var, lof
        chosen = chosen or (deg, q, alpha, A, coef, coef_var, lof)
    if chosen is None:
        raise ValueError("every polynomial design matrix is rank deficient (repeated points?)")
    return chosen


# ----------------------------------------------------------------------------- public
def _ci(replicates: np.ndarray, conf_level: float) -> np.ndarray:
    """(d, 2) percentile CIs from (R, d) replicates (rows with NaN dropped), within [0, 1]."""
    good = replicates[np.all(np.isfinite(replicates), axis=1)]
    if len(good) == 0:
        return np.tile([0.0, 1.0], (replicates.shape[1], 1))
    tails = 100 * np.array([(1 - conf_level) / 2, (1 + conf_level) / 2])
    return np.clip(np.percentile(good, tails, axis=0).T, 0, 1)


def _resampled_worlds(rng: np.random.Generator | None, Y: np.ndarray | None):
    """Episode columns of ``Y`` drawn with replacement (the same draw at every point), or
    ``None`` for a bootstrap over design points alone."""
    if rng is None or Y is None:
        return None
    return Y[:, rng.integers(Y.shape[1], size=Y.shape[1])]


def _pce_bootstrap(alpha, A, y, w, resamples, seed, Y=None) -> tuple[np.ndarray, np.ndarray]:
    """(R, d) first and total indices of refits on design points drawn with replacement and,
    given the per-episode outputs ``Y`` (n, E), on worlds drawn with replacement too: the same
    episode columns at every point (the pairing stays), the coefficients' noise then read
    from the resampled episodes' own fits (:func:`_episode_coefficients`)."""
    rng = np.random.default_rng(child_seed(seed, 0))
    worlds = None if Y is None else np.random.default_rng(child_seed(seed, 3))
    n, d = len(y), alpha.shape[1]
    first, total = np.full((resamples, d), np.nan), np.full((resamples, d), np.nan)
    for b in range(resamples):
        counts = np.bincount(rng.integers(n, size=n), minlength=n).astype(float)
        keep = np.flatnonzero(counts)
        Yb = _resampled_worlds(worlds, Y)
        if Yb is None:
            fit = _wls(A[keep], y[keep], w[keep], counts[keep])
            if fit is not None:
                first[b], total[b], _ = _pce_sobol(alpha, fit[0], fit[1])
            continue
        solved = _solver(A[keep], w[keep], counts[keep])
        if solved is not None:
            coef, coef_var = _episode_coefficients(solved[0], solved[1], Yb[keep])
            first[b], total[b], _ = _pce_sobol(alpha, coef, coef_var)
    return first, total


def group_intervals(
    indices: SurrogateIndices, groups: Mapping[str, Sequence[int]]
) -> dict[str, tuple[float, float]]:
    """Per group of factors (columns of the design), the percentile interval at the indices'
    ``conf_level`` of the *sum* of the group's total indices over the bootstrap replicates,
    each sum clipped to [0, 1]; ``{}`` without replicates (a record read back from a file).

    Summing the replicates keeps the factors' dependence (two factors that trade variance in
    one resample do not both sit at their upper ends), which the sum of the factors' own
    interval ends ignores.
    """
    replicates = indices.total_replicates
    if replicates is None or len(replicates) == 0:
        return {}
    good = replicates[np.all(np.isfinite(replicates), axis=1)]
    if len(good) == 0:
        return {name: (0.0, 1.0) for name in groups}
    tails = 100 * np.array([(1 - indices.conf_level) / 2, (1 + indices.conf_level) / 2])
    found = {}
    for name, columns in groups.items():
        sums = np.clip(good[:, list(columns)].sum(axis=1), 0.0, 1.0)
        lo, hi = np.percentile(sums, tails)
        found[name] = (float(lo), float(hi))
    return found


# ----------------------------------------------------------------------------- Gaussian process
def _lbfgs(objective, theta, bounds):
    """sklearn's L-BFGS-B, capped at GP_MAX_ITER iterations (the optimum is flat there)."""
    from scipy.optimize import minimize

    options = {"maxiter": GP_MAX_ITER}
    found = minimize(objective, theta, jac=True, method="L-BFGS-B", bounds=bounds, options=options)
    return found.x, found.fun


def _gp_kernel(X, y, v, seed: np.random.SeedSequence):
    """Signal kernel and extra white noise by maximum likelihood on a design prefix."""
    from sklearn.exceptions import ConvergenceWarning
    from sklearn.gaussian_process import GaussianProcessRegressor
    from sklearn.gaussian_process.kernels import ConstantKernel, Matern, WhiteKernel

    d, m = X.shape[1], min(len(y), GP_HYPER_POINTS)
    kernel = ConstantKernel(1.0, (1e-3, 1e3)) * Matern(
        np.full(d, 0.5), (1e-2, 1e3), nu=2.5
    ) + WhiteKernel(1e-3, (1e-10, 1e1))
    gp = GaussianProcessRegressor(
        kernel,
        alpha=v[:m] + 1e-10,
        optimizer=_lbfgs,
        random_state=int(seed.generate_state(1)[0] % 2**31),
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)  # a length scale at its bound
        gp.fit(X[:m], y[:m])
    return gp.kernel_.k1, float(gp.kernel_.k2.noise_level)


def _gp_weights(K, y, noise, counts) -> np.ndarray:
    """(n,) posterior-mean weights of the points with ``counts`` > 0 (a repeat: noise / m)."""
    keep = np.flatnonzero(counts)
    system = K[np.ix_(keep, keep)] + np.diag(noise[keep] / counts[keep] + 1e-10)
    beta = np.zeros(len(y))
    beta[keep] = linalg.cho_solve(linalg.cho_factor(system, lower=True), y[keep])
    return beta


def gp_indices(X, y, v, resamples, seed, Y=None):
    """GP indices and bootstrap CIs (hyperparameters fixed): first, total, CIs, variance, r2.

    Given the per-episode outputs ``Y`` (n, E), each resample also draws the worlds (the same
    episode columns at every point) and conditions the posterior mean on those means."""
    from SALib.analyze.sobol import first_order, total_order

    n, d = X.shape
    mean, scale = float(y.mean()), float(y.std())
    ys, vs = (y - mean) / scale, v / scale**2
    signal, white = _gp_kernel(X, ys, vs, child_seed(seed, 1))
    K, noise = signal(X), vs + white
    rng = np.random.default_rng(child_seed(seed, 0))
    counts = [np.ones(n)] + [
        np.bincount(rng.integers(n, size=n), minlength=n).astype(float) for _ in range(resamples)
    ]
    worlds = None if Y is None else np.random.default_rng(child_seed(seed, 3))
    targets = [ys]
    for _ in range(resamples):
        Yb = _resampled_worlds(worlds, Y)
        targets.append(ys if Yb is None else (Yb.mean(axis=1) - mean) / scale)
    beta = np.column_stack(
        [_gp_weights(K, t, noise, c) for t, c in zip(targets, counts, strict=True)]
    )  # (n, 1 + R)
    base = 2 ** int(np.clip(np.log2(GP_MC_POINTS / (d + 2)), 8, 12))
    AB = stats.qmc.Sobol(2 * d, seed=np.random.default_rng(child_seed(seed, 2))).random(base)
    A, B = AB[:, :d], AB[:, d:]
    mixed = np.vstack([A, B] + [np.where(np.arange(d) == i, B, A) for i in range(d)])
    F = np.vstack(
        [signal(chunk, X) @ beta for chunk in np.array_split(mixed, len(mixed) // 4096 + 1)]
    )
    F = F.reshape(d + 2, base, -1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # a constant resample gives zeros
        first = np.array([first_order(F[0], F[2 + i], F[1]) for i in range(d)])  # (d, 1 + R)
        total = np.array([total_order(F[0], F[2 + i], F[1]) for i in range(d)])
    first, total = np.clip(first, 0, 1), np.clip(total, 0, 1)
    fitted = K @ beta[:, 0]
    r2 = 1 - float(np.sum((ys - fitted) ** 2) / np.sum(ys**2))
    variance = float(np.var(F[:2, :, 0])) * scale**2
    return first[:, 0], total[:, 0], first[:, 1:].T, total[:, 1:].T, variance, r2


def _episodes(per_episode, y: np.ndarray) -> np.ndarray | None:
    """The ``(n, E)`` per-episode outputs whose row means are ``y``, or ValueError."""
    if per_episode is None:
        return None
    Y = np.asarray(per_episode, dtype=float)
    if Y.ndim != 2 or Y.shape[0] != len(y) or Y.shape[1] < 2:
        raise ValueError(f"per_episode must be ({len(y)}, E) with E >= 2, got {Y.shape}")
    if not np.all(np.isfinite(Y)):
        raise ValueError("per_episode must be finite")
    scale = max(float(np.max(np.abs(y))), 1e-300)
    if not np.allclose(Y.mean(axis=1), y, rtol=1e-9, atol=1e-9 * scale):
        raise ValueError("y must be the row means of per_episode")
    return Y


def fit_indices(
    X,
    y,
    noise_var,
    names,
    *,
    seed: np.random.SeedSequence | int,
    degree: int | None = None,
    resamples: int = NUM_RESAMPLES,
    conf_level: float = CONF_LEVEL,
    noise_dof: int | None = None,
    per_episode=None,
) -> SurrogateIndices:
    """Sobol indices of the noiseless response behind noisy per-point means.

    Parameters
    ----------
    X, y, names
        ``(n, d)`` design in the unit cube (uniform factors), ideally scrambled Sobol points;
        ``(n,)`` per-point means of the output; the ``d`` factor names.
    noise_var
        Scalar or ``(n,)`` variance of each mean [y units^2] (per-episode variance / episodes).
    seed
        All randomness (bootstrap, GP sample) comes from it.
    degree
        Total degree of the polynomial; ``None`` selects it by least leave-one-out error.
    noise_dof
        Degrees of freedom of ``noise_var`` when it is an estimate (pooled over replicates);
        the lack-of-fit test is then an F test instead of chi-square.
    per_episode
        ``(n, E)`` the outputs of the ``E`` episodes behind each mean, episode ``e`` in the
        same world at every point (common random numbers), ``y`` their row means. Given, the
        target is the indices of the response averaged over infinitely many worlds: each
        squared coefficient is corrected by its variance over the worlds (the spread of the
        per-episode fits) and the bootstrap draws design points and worlds together
        (``interval`` ``"points+worlds"``); without, the points' noises are taken as
        independent (``noise_var``) and the bootstrap draws design points only.

    Returns
    -------
    SurrogateIndices
        From the best-ranked polynomial that passes the lack-of-fit test at :data:`ALPHA`;
        from a Gaussian process when none does. ValueError on bad shapes, non-finite values,
        too few points (fewer than d + 3) or a bad ``conf_level`` / ``resamples``.
    """
    # Hundreds of small least-squares fits gain nothing from BLAS threads, and on a loaded
    # machine their spinning made them ten to twenty times slower (measured, docs).
    with threadpool_limits(limits=1):
        return _fitted(
            X, y, noise_var, names, seed, degree, resamples, conf_level, noise_dof, per_episode
        )


def _fitted(
    X, y, noise_var, names, seed, degree, resamples, conf_level, noise_dof, per_episode
) -> SurrogateIndices:
    """The body of :func:`fit_indices` (same arguments)."""
    if not (0 < conf_level < 1 and resamples >= 1):
        raise ValueError(f"need 0 < conf_level < 1 and resamples >= 1: {conf_level}, {resamples}")
    X, y, v = _checked(X, y, noise_var, names)
    Y = _episodes(per_episode, y)
    n, d = X.shape
    interval, worlds = ("points", 0) if Y is None else ("points+worlds", Y.shape[1])
    common: dict[str, Any] = dict(
        names=tuple(names),
        n_points=n,
        conf_level=conf_level,
        noise_variance=float(v.mean()),
        interval=interval,
        worlds=worlds,
    )
    if np.ptp(y) <= CONSTANT_SPREAD * float(np.max(np.abs(y))):
        zeros, box = np.zeros(d), np.zeros((d, 2))
        lof = LackOfFit(0.0, n - 1, 1.0, False, "none: constant output")
        note = "constant output over the factor box: zero variance, indices not informative"
        return SurrogateIndices(
            first=zeros,
            total=zeros,
            first_ci=box,
            total_ci=box,
            method="pce",
            degree=None,
            lack_of_fit=lof,
            r2=math.nan,
            explained_variance=0.0,
            note=note,
            **common,
        )
    w = 1 / _floored(v, y)
    deg, q, alpha, A, coef, coef_var, lof = _polynomial(X, y, w, degree, noise_dof)
    common.update(basis_size=len(alpha), truncation=q, lack_of_fit=lof)
    if lof.rejected:
        first, total, rep_first, rep_total, variance, r2 = gp_indices(
            X, y, 1 / w, resamples, seed, Y
        )
        method, used = "gp", None
    else:
        if Y is not None:
            solved = _solver(A, w)
            if solved is not None:  # _polynomial fitted this basis, so it is full rank
                coef, coef_var = _episode_coefficients(solved[0], solved[1], Y)
        first, total, variance = _pce_sobol(alpha, coef, coef_var)
        rep_first, rep_total = _pce_bootstrap(alpha, A, y, w, resamples, seed, Y)
        r2 = 1 - float(np.sum((y - A @ coef) ** 2) / np.sum((y - y.mean()) ** 2))
        crossed = bool(np.any(np.count_nonzero(alpha, axis=1) > 1))
        method, used = ("pce" if crossed or d == 1 else "additive"), deg
    note = "" if variance > 0 else "surrogate variance not above the noise: indices zero"
    return SurrogateIndices(
        first=first,
        total=total,
        first_ci=_ci(rep_first, conf_level),
        total_ci=_ci(rep_total, conf_level),
        method=method,
        degree=used,
        r2=r2,
        explained_variance=max(variance, 0.0),
        note=note,
        resamples_used=int(np.sum(np.all(np.isfinite(rep_total), axis=1))),
        total_replicates=rep_total,
        **common,
    )


def pooled_paired_noise(per_episode) -> tuple[float, int]:
    """The pooled noise variance of a per-point mean of ``per_episode`` (n, E) after removing
    each episode's mean over the points (a world's effect common to every point), scaled by
    ``n / (n - 1)`` for that mean, and its degrees of freedom ``(n - 1)(E - 1)``."""
    Y = np.asarray(per_episode, dtype=float)
    n, episodes = Y.shape
    centred = Y - Y.mean(axis=0, keepdims=True)
    scale = n / (n - 1) if n > 1 else 1.0
    variance = float(np.mean(centred.var(axis=1, ddof=1))) * scale / episodes
    return variance, (n - 1) * (episodes - 1)


def world_half(per_episode):
    """``(noise_var, per_episode, noise_dof)`` of the first half of the worlds (episode
    columns), the noise from those episodes alone (:func:`pooled_paired_noise`); ``None``
    when fewer than 2 episodes are left."""
    Y = np.asarray(per_episode, dtype=float)
    half = Y.shape[1] // 2
    if half < 2:
        return None
    variance, dof = pooled_paired_noise(Y[:, :half])
    return np.full(Y.shape[0], variance), Y[:, :half], dof


def _moves(full: SurrogateIndices, half: SurrogateIndices, tolerance: float):
    """``|total_half - total_full|`` and each move over its allowance (``tolerance`` times
    the full-budget CI half-width, at least :data:`CONVERGENCE_ABS`)."""
    moves = np.abs(half.total - full.total)
    allowed = tolerance * np.maximum(np.diff(full.total_ci, axis=1)[:, 0] / 2, CONVERGENCE_ABS)
    return moves, moves / allowed, allowed


def halving_check(
    X,
    y,
    noise_var,
    names,
    *,
    seed: np.random.SeedSequence | int,
    full: SurrogateIndices | None = None,
    tolerance: float = 1.0,
    per_episode=None,
    **kw,
) -> Convergence:
    """Refit on the first half of the (scrambled Sobol) design and compare the total indices;
    given ``per_episode`` (n, E), also on the first half of the worlds (episodes) at every point.

    Converged when no total index moves by more than ``tolerance`` times its full-budget CI
    half-width (or :data:`CONVERGENCE_ABS`), in either half. A move between N/2 and N has a
    standard deviation of about the full budget's own, so each factor exceeds its 95 %
    half-width with about 5 % probability: :func:`familywise_tolerance` gives a 5 % rate over
    all factors instead. The same holds for the worlds' half when the intervals include the
    worlds' spread (``per_episode`` given to :func:`fit_indices`); an interval that leaves it
    out is contradicted by the worlds' half. The worlds' half is fitted against the paired
    noise of its own episodes (:func:`pooled_paired_noise`). A half too small to fit (or
    fewer than 4 episodes per point: no worlds' half) is not converged (``half`` or
    ``half_worlds`` None).
    ``kw`` go to :func:`fit_indices`.
    """
    if full is None:
        full = fit_indices(X, y, noise_var, names, seed=seed, per_episode=per_episode, **kw)
    X, y = np.asarray(X, dtype=float), np.asarray(y, dtype=float)
    half_n = len(y) // 2
    v = noise_var if np.ndim(noise_var) == 0 else np.asarray(noise_var)[:half_n]
    Y = None if per_episode is None else np.asarray(per_episode, dtype=float)
    nan = np.full(len(full.names), np.nan)
    try:
        rows = None if Y is None else Y[:half_n]
        half = fit_indices(
            X[:half_n], y[:half_n], v, names, seed=child_seed(seed, 1), per_episode=rows, **kw
        )
    except ValueError as err:
        return Convergence(False, math.nan, math.inf, nan, None, f"half design: {err}")
    moves, ratios, allowed = _moves(full, half, tolerance)
    j = int(np.argmax(ratios))
    notes = []
    if ratios[j] > 1:
        notes.append(
            f"total index of {full.names[j]} moved {moves[j]:.3f} from N/2 = {half_n} to "
            f"N = {len(y)}, more than its CI half-width {allowed[j]:.3f}"
        )
    worst = float(ratios[j])
    half_worlds, world_moves = None, np.empty(0)
    if Y is not None:
        halved = world_half(Y)
        if halved is None:
            worst = math.inf
            notes.append(f"{Y.shape[1]} episodes per point: no half of the worlds to refit on")
        else:
            hv, hY, hdof = halved
            options = kw | {"noise_dof": hdof}
            half_worlds = fit_indices(
                X, hY.mean(axis=1), hv, names, seed=child_seed(seed, 2), per_episode=hY, **options
            )
            world_moves, w_ratios, w_allowed = _moves(full, half_worlds, tolerance)
            k = int(np.argmax(w_ratios))
            if w_ratios[k] > 1:
                notes.append(
                    f"total index of {full.names[k]} moved {world_moves[k]:.3f} from E/2 = "
                    f"{hY.shape[1]} to E = {Y.shape[1]} worlds, more than its CI half-width "
                    f"{w_allowed[k]:.3f}"
                )
            worst = max(worst, float(w_ratios[k]))
    return Convergence(
        bool(worst <= 1),
        float(max(moves.max(), world_moves.max(initial=0.0))),
        worst,
        moves,
        half,
        "; ".join(notes),
        half_worlds=half_worlds,
        world_moves=world_moves,
    )


def familywise_tolerance(factors: int, conf_level: float = CONF_LEVEL) -> float:
    """``tolerance`` of :func:`halving_check` for a Bonferroni family-wise false-alarm rate of
    ``1 - conf_level`` over ``factors`` total indices (1.0 for one factor)."""
    tail = (1 - conf_level) / 2
    return float(stats.norm.isf(tail / factors) / stats.norm.isf(tail))
