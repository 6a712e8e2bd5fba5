"""The Gaussian-process fallback of the surrogate Sobol estimator (docs/sensitivity-surrogate.md).

When the polynomial surrogate fails its lack-of-fit test, :func:`gp_indices` fits a GP
(scikit-learn: a Matern 5/2 kernel with one length scale per factor plus white noise, the
known per-point noise as ``alpha``), reads first and total indices off its posterior mean with
SALib's pick-freeze estimators on a scrambled Sobol sample, and bootstraps design points with
the hyperparameters fixed (a repeated point counts as one with noise / m).
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy import linalg, stats

GP_HYPER_POINTS = 256
"""The GP's hyperparameters are fitted on at most this many design points (a Sobol prefix)."""
GP_MAX_ITER = 50
"""Iterations of the marginal-likelihood optimiser."""
GP_MC_POINTS = 32768
"""Budget of GP predictions for the pick-freeze estimator: N (d + 2) <= this, N a power of 2."""


def stream(seed: np.random.SeedSequence | int, index: int) -> np.random.SeedSequence:
    """The ``index``-th independent stream of ``seed``, without mutating it."""
    seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, index))


def _lbfgs(objective, theta, bounds):
    """sklearn's L-BFGS-B, capped at GP_MAX_ITER iterations (the optimum is flat there)."""
    from scipy.optimize import minimize

    found = minimize(
        objective,
        theta,
        jac=True,
        method="L-BFGS-B",
        bounds=bounds,
        options={"maxiter": GP_MAX_ITER},
    )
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


def gp_indices(X, y, v, resamples, seed):
    """GP indices and bootstrap CIs (hyperparameters fixed): first, total, CIs, variance, r2."""
    from SALib.analyze.sobol import first_order, total_order

    n, d = X.shape
    mean, scale = float(y.mean()), float(y.std())
    ys, vs = (y - mean) / scale, v / scale**2
    signal, white = _gp_kernel(X, ys, vs, stream(seed, 1))
    K, noise = signal(X), vs + white
    rng = np.random.default_rng(stream(seed, 0))
    counts = [np.ones(n)] + [
        np.bincount(rng.integers(n, size=n), minlength=n).astype(float) for _ in range(resamples)
    ]
    beta = np.column_stack([_gp_weights(K, ys, noise, c) for c in counts])  # (n, 1 + R)
    base = 2 ** int(np.clip(np.log2(GP_MC_POINTS / (d + 2)), 8, 12))
    AB = stats.qmc.Sobol(2 * d, seed=np.random.default_rng(stream(seed, 2))).random(base)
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
