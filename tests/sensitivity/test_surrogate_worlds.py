"""Intervals that cover a second design: the bootstrap over design points and worlds together
(docs/sensitivity-surrogate.md, "Bootstrap"; docs/sensitivity-paired.md, "Intervals").

The toy paired simulator: factors x uniform on [0, 1]^6, worlds w drawn at random per design,

    y(x, w) = sum_j beta_j phi(x_j) + a(w) + sum_j gamma_j u_j(w) phi(x_j) + eps(x, w),

phi(x) = sqrt(3) (2x - 1) (orthonormal on U(0, 1)), a, u_j, eps independent standard normals
(eps new at every point and episode). Every point of a design drives the same E worlds
(common random numbers). Each world tilts the whole response (a smooth world-by-factor
interaction, gamma_j u_j), so the indices of the response averaged over those E worlds differ
from one draw of worlds to the next; the target is the indices of the infinite-world response
f(x) = E_w[y(x, w)] = sum_j beta_j phi(x_j), known in closed form: additive, so first = total
= beta_j^2 / sum(beta^2), and a sensor's share (a group of factors) is the sum of its totals.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import qmc

from safetykit.sensitivity.paired import point_noise
from safetykit.sensitivity.surrogate import (
    fit_indices,
    group_intervals,
    halving_check,
    pooled_paired_noise,
)

BETA = np.array([1.0, 0.5, 0.8, 0.0, 0.3, 0.0])
GAMMA = np.array([0.8, 0.8, 0.5, 0.5, 0.5, 0.5])
TRUE = BETA**2 / np.sum(BETA**2)  # (0.505, 0.126, 0.323, 0, 0.045, 0)
GROUPS = {"a": (0, 1), "b": (2, 3), "c": (4, 5)}
TRUE_SHARE = {k: float(TRUE[list(v)].sum()) for k, v in GROUPS.items()}
NAMES = [f"x{j}" for j in range(6)]
POINTS, WORLDS, DESIGNS = 64, 16, 40


def toy_design(seed: int, points: int = POINTS, worlds: int = WORLDS):
    """``(X, Y)``: a scrambled Sobol design and its ``(points, worlds)`` per-episode outputs;
    the points and the worlds come from two children of ``SeedSequence(seed)``."""
    design_seed, world_seed = np.random.SeedSequence(seed).spawn(2)
    X = qmc.Sobol(6, scramble=True, seed=np.random.default_rng(design_seed)).random(points)
    rng = np.random.default_rng(world_seed)
    phi = np.sqrt(3) * (2 * X - 1)
    a, u = rng.normal(size=worlds), rng.normal(size=(worlds, 6))
    eps = rng.normal(size=(points, worlds))
    return X, phi @ BETA[:, None] + a[None, :] + phi @ (GAMMA[:, None] * u.T) + eps


def fitted(X, Y, seed: int, worlds: bool):
    """The paired stage's fit (safetykit.sensitivity.paired.fit_output): pooled paired noise
    with its dof, degree 1 (the toy is linear, so the basis is exact and the test is about
    the interval alone), with or without the per-episode outputs."""
    n, e = Y.shape
    _, paired = point_noise(Y)
    options = {"noise_dof": (n - 1) * (e - 1), "degree": 1, "per_episode": Y if worlds else None}
    return fit_indices(X, Y.mean(axis=1), np.full(n, paired.mean()), NAMES, seed=seed, **options)


def covered(lo, hi, truth) -> np.ndarray:
    return (np.asarray(lo) <= truth + 1e-12) & (truth <= np.asarray(hi) + 1e-12)


@pytest.fixture(scope="module")
def coverage():
    """Per method, the share of the DESIGNS independent designs whose 95 % interval covers
    each true total index and each group's true share."""
    found = {}
    for worlds in (True, False):
        index_hits, share_hits = np.zeros(6), dict.fromkeys(GROUPS, 0)
        for seed in range(DESIGNS):
            X, Y = toy_design(seed)
            ind = fitted(X, Y, seed, worlds)
            index_hits += covered(ind.total_ci[:, 0], ind.total_ci[:, 1], TRUE)
            shares = group_intervals(ind, GROUPS)
            for k, (lo, hi) in shares.items():
                share_hits[k] += bool(covered(lo, hi, TRUE_SHARE[k]))
        found[worlds] = (index_hits / DESIGNS, {k: v / DESIGNS for k, v in share_hits.items()})
    return found


def test_points_and_worlds_intervals_cover_the_infinite_world_indices(coverage):
    # Measured over 200 designs (not 40): 0.88 to 1.0 per index, 0.91 to 0.94 per share (the
    # percentile bootstrap over E = 16 worlds is a little short of 0.95: a t_15 quantile is
    # 2.13, not 1.96). With a true coverage p >= 0.88 the count over 40 independent designs
    # is Binomial(40, p): P(fewer than 32 of 40, below 0.8) <= 0.044 for p = 0.88 and 0.0037
    # for p = 0.92, so 0.8 holds for almost any choice of seeds.
    index_rate, share_rate = coverage[True]
    assert np.all(index_rate >= 0.8), index_rate
    assert all(rate >= 0.8 for rate in share_rate.values()), share_rate


def test_the_design_points_bootstrap_alone_under_covers(coverage):
    # The old interval resamples design points only: the worlds' tilt, the same at every
    # point, is not in it. Measured over 200 designs: 0.24, 0.27, 0.37 and 0.35 for the
    # indices that are not zero (a zero index is covered by the clip at 0). With p <= 0.4,
    # P(more than 24 of 40 covered) <= 0.0034, so the check separates the two methods.
    index_rate, _ = coverage[False]
    nonzero = TRUE > 0
    assert np.all(index_rate[nonzero] <= 0.6), index_rate
    assert np.mean(index_rate[nonzero]) < np.mean(coverage[True][0][nonzero]) - 0.3


def test_the_worlds_correction_keeps_the_point_estimates_unbiased():
    # Each squared coefficient is corrected by its variance over the worlds (the spread of
    # the per-episode fits). Without world tilts (gamma = 0) and with white noise only, that
    # correction estimates the same variance as the white-noise formula: the two point
    # estimates agree to the noise of a 15-dof variance estimate (each correction is about
    # 1/(E n) = 1e-3 of a unit coefficient, so the indices differ by far less than 0.01).
    X, _ = toy_design(7)
    rng = np.random.default_rng(3)
    phi = np.sqrt(3) * (2 * X - 1)
    Y = phi @ BETA[:, None] + rng.normal(size=(POINTS, WORLDS))
    with_worlds, points_only = fitted(X, Y, 0, True), fitted(X, Y, 0, False)
    assert with_worlds.interval == "points+worlds" and with_worlds.worlds == WORLDS
    assert points_only.interval == "points" and points_only.worlds == 0
    assert np.max(np.abs(with_worlds.total - points_only.total)) < 0.01


def test_the_worlds_half_contradicts_a_points_only_interval():
    # The halving check refits on the first half of the worlds too: in the toy the indices
    # move with the worlds by far more than a points-only interval allows (a tilt of sd
    # gamma / sqrt(8) = 0.28 on a unit slope), while the points+worlds intervals hold it.
    X, Y = toy_design(11)
    n, e = Y.shape
    variance, dof = pooled_paired_noise(Y)
    assert dof == (n - 1) * (e - 1)
    assert variance == pytest.approx(point_noise(Y)[1].mean())  # the paired stage's noise
    options = {"noise_dof": dof, "degree": 1}
    full_old = fitted(X, Y, 1, False)
    old = halving_check(X, Y.mean(axis=1), variance, NAMES, seed=2, full=full_old, **options)
    # A points-only check never sees the worlds: it cannot tell.
    assert old.half_worlds is None and old.world_moves.size == 0
    full_new = fitted(X, Y, 1, True)
    new = halving_check(
        X, Y.mean(axis=1), variance, NAMES, seed=2, full=full_new, per_episode=Y, **options
    )
    assert new.half_worlds is not None and new.half_worlds.worlds == WORLDS // 2
    moves, allowed_old = new.world_moves, np.diff(full_old.total_ci, axis=1)[:, 0] / 2
    assert np.any(moves > np.maximum(allowed_old, 0.01))  # the old interval is contradicted


def test_too_few_worlds_for_a_half_is_not_converged():
    # Three episodes per point leave one for a half: no half of the worlds, not converged.
    X, Y = toy_design(5, worlds=3)
    full, (variance, dof) = fitted(X, Y, 0, True), pooled_paired_noise(Y)
    options = {"noise_dof": dof, "degree": 1, "per_episode": Y}
    check = halving_check(X, Y.mean(axis=1), variance, NAMES, seed=1, full=full, **options)
    assert not check.converged and check.half_worlds is None
    assert "no half of the worlds" in check.note


def test_per_episode_must_match_the_means():
    X, Y = toy_design(2)
    with pytest.raises(ValueError, match="row means"):
        fit_indices(X, Y.mean(axis=1) + 1.0, 0.1, NAMES, seed=0, per_episode=Y)
    with pytest.raises(ValueError, match="E >= 2"):
        fit_indices(X, Y[:, 0], 0.1, NAMES, seed=0, per_episode=Y[:, :1])
