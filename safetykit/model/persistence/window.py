"""AR(1) window probabilities of the persistent variant (docs/model.md).

``P(e_k > a_k, k = 1..m)`` for stationary AR(1) errors: scipy's
``multivariate_normal.cdf`` (Genz's quasi-Monte Carlo with a fixed seed, so deterministic) on
the Toeplitz / space-time correlation, closed forms in one dimension and in the white
(product) and fully persistent (one tail) limits, and a grid recursion of the Markov chain for
long windows and for dropouts (:func:`channel_recursion`, tested against scipy and Monte
Carlo in tests/model/test_persistence.py). :func:`channel_miss` is the array form ``model.evaluate``
uses: one fused channel meeting an obstacle head-on.
"""

from __future__ import annotations

import math

import numpy as np
from scipy import linalg, special, stats

CHANNEL_EXACT_CYCLES = 30
"""A single error channel of up to this many cycles goes to scipy; longer: grid recursion."""
GRID_POINTS, GRID_HALF_WIDTH = 480, 8.5
"""Cells and half-width [standard deviations] of :func:`channel_recursion`'s grid."""
CERTAIN_Z = 6.0
"""A coordinate whose standardized threshold is below -CERTAIN_Z is dropped (P > 1 - 1e-9)."""
MVN_SEED = 13
"""Seed of scipy's quasi-Monte Carlo rule: the same answer for the same question."""


def ar1_coefficient(tau: float, correlation_time) -> np.ndarray:
    """``phi = exp(-tau / T)`` per sensor [-]; 0 (white) where ``T = 0``, 1 where T is inf."""
    t = np.asarray(correlation_time, dtype=float)
    with np.errstate(divide="ignore"):
        return np.where(t > 0, np.exp(-tau / np.where(t > 0, t, 1.0)), 0.0)


def ar1_correlation(m: int, phi: float) -> np.ndarray:
    """Toeplitz ``phi^|k - l|`` correlation of m cycles of one stationary AR(1) error."""
    return linalg.toeplitz(float(phi) ** np.arange(m))


def space_time_correlation(corr: np.ndarray, phis: np.ndarray, m: int) -> np.ndarray:
    """Correlation of n sensors x m cycles (sensor-major, index ``i m + k``) [-].

    Stationary AR(1) per sensor driven by innovations of correlation ``corr`` (the simulator's
    construction, docs/simulator.md): ``Cov(x_i,t, x_j,t-h) = corr_ij s_ij a_i^h`` for h >= 0,
    ``s_ij = sqrt((1 - a_i^2)(1 - a_j^2)) / (1 - a_i a_j)`` (1 where ``a_i = a_j``).
    """
    a = np.asarray(phis, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.sqrt((1 - a[:, None] ** 2) * (1 - a[None, :] ** 2)) / (1 - a[:, None] * a[None, :])
    s = np.where(a[:, None] == a[None, :], 1.0, s)
    lag = np.arange(m)[:, None] - np.arange(m)[None, :]
    power = np.where(lag >= 0, a[:, None, None, None] ** np.abs(lag), 0.0)
    power = power + np.where(lag < 0, a[None, :, None, None] ** np.abs(lag), 0.0)
    block = (corr * s)[:, :, None, None] * power
    return block.transpose(0, 2, 1, 3).reshape(len(a) * m, len(a) * m)


def orthant_probability(lower, corr: np.ndarray, mean=None, points: int = 1000) -> float:
    """``P(Z > lower)`` for ``Z ~ N(mean, corr)`` [-]; -inf coordinates are dropped.

    One coordinate: ``ndtr``; more: ``scipy.stats.multivariate_normal.cdf`` of ``-Z`` with a
    fixed seed (deterministic; at most ``points`` per dimension, absolute error about 1e-6).
    """
    lower = np.asarray(lower, dtype=float).ravel()
    mean = np.zeros_like(lower) if mean is None else np.asarray(mean, dtype=float).ravel()
    if np.any(lower == np.inf):
        return 0.0
    keep = np.isfinite(lower)
    lower, mean, corr = lower[keep], mean[keep], corr[np.ix_(keep, keep)]
    if lower.size == 0:
        return 1.0
    if lower.size == 1:
        return float(special.ndtr((mean[0] - lower[0]) / math.sqrt(corr[0, 0])))
    rule = dict(maxpts=points * lower.size, abseps=1e-6, releps=1e-3)
    rng = np.random.default_rng(MVN_SEED)
    p = stats.multivariate_normal.cdf(
        -lower, mean=-mean, cov=corr, allow_singular=True, rng=rng, **rule
    )
    return float(np.clip(p, 0.0, 1.0))


def channel_recursion(b, phi: float, loss=0.0, db=None):
    """``P(Z_k > b_k or lost, k = 1..m)`` of one standard AR(1) channel, for many rows [-].

    A grid approximation of the Markov chain (:data:`GRID_POINTS` cells over
    +-:data:`GRID_HALF_WIDTH`): cell masses of N(0, 1), the cell-integrated transition
    ``N(phi z, 1 - phi^2)`` and, per cycle, the share of each cell above ``b_k`` (mass taken
    uniform in a cell), kept with probability ``loss + (1 - loss) share`` (a lost reading
    misses). ``b`` is ``(N, m)`` (or ``(m,)``), -inf for a cycle that cannot detect; returns
    ``(N,)``. Absolute error about 1e-4 (tests/model/test_persistence.py). With ``db`` (the
    derivative of ``b`` along a parameter, shaped like ``b``) it returns ``(p, dp)``, ``dp``
    the exact derivative of the grid value (forward mode through the same recursion).
    """
    b = np.atleast_2d(np.asarray(b, dtype=float))
    loss = np.broadcast_to(np.asarray(loss, dtype=float), b.shape[:1])[:, None]
    edges = np.linspace(-GRID_HALF_WIDTH, GRID_HALF_WIDTH, GRID_POINTS + 1)
    centres, h = 0.5 * (edges[1:] + edges[:-1]), edges[1] - edges[0]
    cdf = special.ndtr(edges)
    cdf[0], cdf[-1] = 0.0, 1.0
    mass = np.diff(cdf)
    s = math.sqrt(max(1.0 - phi * phi, 0.0))
    if s > 0:
        cut = special.ndtr((edges[None, :] - phi * centres[:, None]) / s)
        cut[:, 0], cut[:, -1] = 0.0, 1.0
        kernel = np.diff(cut, axis=1)
    else:
        kernel = np.eye(GRID_POINTS)

    slope = None if db is None else np.atleast_2d(np.asarray(db, dtype=float))

    def keep(k: int) -> tuple[np.ndarray, np.ndarray]:
        raw = (edges[None, 1:] - b[:, k : k + 1]) / h
        inside = (raw > 0) & (raw < 1)
        if slope is None:
            dkeep = np.zeros_like(raw)
        else:
            dkeep = -(1.0 - loss) * inside * slope[:, k : k + 1] / h
        return loss + (1.0 - loss) * np.clip(raw, 0.0, 1.0), dkeep

    k0, dk0 = keep(0)
    f, df = mass[None, :] * k0, mass[None, :] * dk0
    for k in range(1, b.shape[1]):
        moved, dmoved = f @ kernel, df @ kernel
        kk, dkk = keep(k)
        f, df = moved * kk, dmoved * kk + moved * dkk
    return f.sum(axis=1) if db is None else (f.sum(axis=1), np.sum(df, axis=1))


def window_miss_probability(b, phi: float, loss: float = 0.0) -> float:
    """``P(Z_k > b_k, k = 1..m)`` of one standard AR(1) channel with coefficient phi [-].

    Closed forms: white (phi = 0) the product of tails; fully persistent (phi = 1) the tail
    at the largest threshold; else scipy (``m <=`` :data:`CHANNEL_EXACT_CYCLES`) or the grid
    recursion. ``loss``: probability that a cycle's reading is lost (a dropout).
    """
    b = np.asarray(b, dtype=float).ravel()
    if phi == 0.0:
        return float(np.prod(loss + (1.0 - loss) * special.ndtr(-b)))
    if phi >= 1.0 and loss == 0.0:
        return float(special.ndtr(-np.max(b)))
    if loss == 0.0 and b.size <= CHANNEL_EXACT_CYCLES:
        return orthant_probability(b, ar1_correlation(b.size, phi))
    return float(channel_recursion(b, phi, loss)[0])


def orthant_gradient(b: np.ndarray, corr: np.ndarray) -> np.ndarray:
    """``dP(Z > b)/db_j = -phi(b_j) P(Z_-j > b_-j | Z_j = b_j)`` per coordinate (finite b).

    The conditional orthants use a quarter of :func:`orthant_probability`'s points (they are
    multiplied by a density below 0.4); a coordinate with ``phi(b_j) < 1e-12`` gives 0.
    """
    grad = np.zeros(b.size)
    for j in range(b.size):
        if abs(b[j]) > 7.4:
            continue
        rest = np.arange(b.size) != j
        c = corr[rest, j]
        cond = corr[np.ix_(rest, rest)] - np.outer(c, c)
        p = orthant_probability(b[rest], cond, c * b[j], points=250)
        grad[j] = -math.exp(-0.5 * b[j] ** 2) / math.sqrt(2 * math.pi) * p
    return grad


def _flat(*arrays) -> tuple[tuple[int, ...], list[np.ndarray]]:
    """The broadcast shape of ``arrays`` and each of them broadcast to it, flat, as floats."""
    shape = np.broadcast_shapes(*(np.shape(x) for x in arrays))
    return shape, [np.broadcast_to(np.asarray(x, dtype=float), shape).ravel() for x in arrays]


def _channel_thresholds(b_Y, v, tau, mu_f, sigma_f) -> tuple[np.ndarray, np.ndarray]:
    """Standardized head-on thresholds ``(N, max m)`` (-inf padding first) and ``a`` [m]."""
    m = np.floor(b_Y / (v * tau) + 1e-12).astype(int) + 1
    j = np.arange(m.max() - 1, -1, -1)[None, :]
    a = np.where(j < m[:, None], b_Y[:, None] - j * (v * tau)[:, None], -np.inf)
    b = (a - mu_f[:, None]) / np.where(sigma_f > 0, sigma_f, 1.0)[:, None]
    return b, a


def channel_miss(b_Y, v, tau, mu_f, sigma_f, phi) -> np.ndarray:
    """Array form (model.evaluate): one fused AR(1) channel meeting an obstacle head-on.

    ``m = floor(b_Y / (v tau)) + 1`` cycles, thresholds ``b_Y - j v tau`` (j = m-1 .. 0, the
    last at the red edge); m = 1 is ``corrected``'s ``P(e > b_Y)``. Closed forms white and
    fully persistent, else the grid recursion (vectorised). Inputs broadcast."""
    shape, (b_Y, v, tau, mu_f, sigma_f, phi) = _flat(b_Y, v, tau, mu_f, sigma_f, phi)
    b, a = _channel_thresholds(b_Y, v, tau, mu_f, sigma_f)
    out = np.all((mu_f[:, None] > a) | ~np.isfinite(a), axis=1) * 1.0
    pos = sigma_f > 0
    single = pos & (np.isfinite(b).sum(axis=1) == 1)  # one cycle: corrected's P(e > b_Y)
    out[single] = special.ndtr(-b[single].max(axis=1))
    for value in np.unique(phi[pos & ~single]):
        rows = pos & ~single & (phi == value)
        if value == 0.0:
            out[rows] = np.prod(special.ndtr(-b[rows]), axis=1)
        elif value >= 1.0:
            out[rows] = special.ndtr(-b[rows].max(axis=1))
        else:
            out[rows] = channel_recursion(b[rows], float(value))
    return out.reshape(shape)


def channel_miss_dsigma(b_Y, v, tau, mu_f, sigma_f, phi) -> np.ndarray:
    """``d channel_miss / d sigma_f`` [1/m], exact for the value :func:`channel_miss` returns:
    closed forms white and fully persistent, forward mode through the grid recursion
    otherwise; 0 at ``sigma_f = 0`` (the limit from above)."""
    shape, (b_Y, v, tau, mu_f, sigma_f, phi) = _flat(b_Y, v, tau, mu_f, sigma_f, phi)
    b, _ = _channel_thresholds(b_Y, v, tau, mu_f, sigma_f)
    out = np.zeros(b.shape[0])
    pos = sigma_f > 0
    db = np.where(np.isfinite(b), -b, 0.0) / np.where(pos, sigma_f, 1.0)[:, None]
    pdf = np.exp(-0.5 * np.where(np.isfinite(b), b, 0.0) ** 2) / math.sqrt(2 * math.pi)
    for value in np.unique(phi[pos]):
        rows = pos & (phi == value)
        tails = special.ndtr(-b[rows])
        if value == 0.0:  # d prod_k Phi(-b_k) = sum_k -pdf_k db_k prod_{l != k}
            safe = np.where(tails > 0, tails, 1.0)
            out[rows] = np.prod(tails, axis=1) * np.sum(-pdf[rows] * db[rows] / safe, axis=1)
        elif value >= 1.0:
            top = np.argmax(b[rows], axis=1)
            pick = np.arange(top.size)
            out[rows] = -pdf[rows][pick, top] * db[rows][pick, top]
        else:
            out[rows] = channel_recursion(b[rows], float(value), db=db[rows])[1]
    return out.reshape(shape)
