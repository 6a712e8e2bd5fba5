"""Surrogate-based Sobol indices of noisy per-point means (docs/sensitivity-surrogate.md).

Sources of truth: the Ishigami function's analytic indices (a = 7, b = 0.1; Ishigami and Homma
1990, as in SALib's tests), closed forms for additive and step functions, the chi-square
distribution of residuals of a correctly specified polynomial, and chaospy's own expansion.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from scipy.stats import binom, qmc

from safetykit.sensitivity import surrogate
from safetykit.sensitivity.surrogate import familywise_tolerance, fit_indices, halving_check

ISHIGAMI_S1 = np.array([0.3139, 0.4424, 0.0])
ISHIGAMI_ST = np.array([0.5576, 0.4424, 0.2437])
ISHIGAMI_VAR = 0.5 + 7**2 / 8 + 0.1 * np.pi**4 / 5 + 0.1**2 * np.pi**8 / 18  # 13.845
NAMES3 = ("x1", "x2", "x3")


def sobol_points(d: int, n: int, seed: int) -> np.ndarray:
    return qmc.Sobol(d, seed=seed).random(n)


def ishigami(U: np.ndarray) -> np.ndarray:
    x = -np.pi + 2 * np.pi * U
    return np.sin(x[:, 0]) + 7 * np.sin(x[:, 1]) ** 2 + 0.1 * x[:, 2] ** 4 * np.sin(x[:, 0])


def noisy(f: np.ndarray, noise_var: float, seed: int) -> np.ndarray:
    return f + np.random.default_rng(seed).normal(0.0, np.sqrt(noise_var), f.shape)


def inside(value: np.ndarray, ci: np.ndarray, slack: float) -> np.ndarray:
    return (ci[:, 0] - slack <= value) & (value <= ci[:, 1] + slack)


# ----------------------------------------------------------------------------- basis
def test_basis_is_chaospys_orthonormal_legendre_expansion():
    """The numeric design matrix equals chaospy's normed expansion on U(0, 1)^2, term by term."""
    import chaospy

    X = sobol_points(2, 64, seed=0)
    alpha = surrogate._multi_indices(2, 4, 1.0)
    joint = chaospy.J(chaospy.Uniform(0, 1), chaospy.Uniform(0, 1))
    expansion = chaospy.generate_expansion(4, joint, normed=True)
    np.testing.assert_allclose(surrogate._design(X, alpha), expansion(*X.T).T, atol=1e-9)
    # orthonormal: the QMC mean of phi_j phi_k over 4096 points is the identity, to QMC error
    A = surrogate._design(sobol_points(2, 4096, seed=1), alpha)
    np.testing.assert_allclose(A.T @ A / len(A), np.eye(len(alpha)), atol=0.02)


# ----------------------------------------------------------------------------- Ishigami
@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_noisy_ishigami_analytic_indices_inside_the_cis(seed):
    """Noise variance 10 against a signal variance of 13.8, n = 512 scrambled Sobol points.

    The CIs are nominal 95 % per index; widened by 0.04 (half a typical half-width) each of
    the six analytic values lies inside with probability above 99.5 % for any seed.
    """
    X = sobol_points(3, 512, seed=seed)
    y = noisy(ishigami(X), 10.0, seed=100 + seed)
    found = fit_indices(X, y, 10.0, NAMES3, seed=seed)
    assert inside(ISHIGAMI_S1, found.first_ci, 0.04).all(), found.first_ci
    assert inside(ISHIGAMI_ST, found.total_ci, 0.04).all(), found.total_ci
    assert np.all(found.first_ci[:, 0] >= 0) and np.all(found.total_ci[:, 1] <= 1)
    assert found.n_points == 512 and found.noise_variance == 10.0


@pytest.mark.slow
def test_noisy_ishigami_variance_is_the_noiseless_one():
    """The surrogate's variance estimates Var f = 13.845, not Var f + the noise's share.

    Each of the p fitted coefficients carries noise of variance about sigma^2 / n, so the plain
    sum of squares overstates Var f by about p sigma^2 / n; the estimator subtracts each
    coefficient's noise variance. Averaged over 4 seeds (sd of one estimate about 1).
    """
    found = []
    for seed in range(4):
        X = sobol_points(3, 512, seed=seed)
        y = noisy(ishigami(X), 10.0, seed=200 + seed)
        found.append(fit_indices(X, y, 10.0, NAMES3, seed=seed, resamples=20))
    mean_var = np.mean([f.explained_variance for f in found])
    assert abs(mean_var - ISHIGAMI_VAR) < 1.5
    assert all(f.method in ("pce", "additive") for f in found)


@pytest.mark.slow
def test_noise_does_not_inflate_inert_factors():
    """Only x1 acts (Var f = 16/12, S1 = ST = 1); three inert factors; noise variance 4 per
    point; degree 5 (126 terms); n = 512; means over 4 seeds.

    Every coefficient carries noise of variance 4 / 512, 0.98 over the basis: the plain sum of
    squares (computed for contrast) gives Var f + 0.98 and each inert factor a total index of
    about 0.28; with each coefficient's noise variance removed the variance is unbiased and the
    inert totals stay near 0 (measured over 40 seeds: 0.027, sd of a 4-seed mean 0.016).
    """
    alpha = surrogate._multi_indices(4, 5, 1.0)
    found, naive = [], []
    for seed in range(4):
        X = sobol_points(4, 512, seed=seed)
        y = noisy(4 * (X[:, 0] - 0.5), 4.0, seed=seed)
        fit = fit_indices(X, y, 4.0, ("a", "b", "c", "d"), seed=seed, degree=5, resamples=2)
        found.append((fit.explained_variance, fit.total[1:].mean()))
        coef = surrogate._wls(surrogate._design(X, alpha), y, np.full(512, 1 / 4.0))[0]
        _, naive_total, naive_var = surrogate._pce_sobol(alpha, coef, np.zeros_like(coef))
        naive.append((naive_var, naive_total[1:].mean()))
    (variance, inert), (naive_variance, naive_inert) = np.mean(found, 0), np.mean(naive, 0)
    assert abs(variance - 16 / 12) < 0.5 and naive_variance - 16 / 12 > 0.8
    assert inert < 0.1 and naive_inert > 0.2


# ----------------------------------------------------------------------------- closed forms
def test_linear_additive_function_gives_the_squared_weights():
    """f = a . x with uniform x: S_i = ST_i = a_i^2 / sum a^2 (the 1/12 cancels)."""
    a = np.array([3.0, 2.0, 1.0, 0.5, 0.0])
    X = sobol_points(5, 256, seed=4)
    y = noisy(X @ a, 0.01, seed=4)
    found = fit_indices(X, y, 0.01, tuple("abcde"), seed=4)
    exact = a**2 / np.sum(a**2)
    np.testing.assert_allclose(found.first, exact, atol=0.01)
    np.testing.assert_allclose(found.total, exact, atol=0.01)
    assert inside(exact, found.total_ci, 0.005).all()
    assert not found.lack_of_fit.rejected and found.r2 > 0.99


@pytest.mark.slow
def test_step_is_rejected_by_the_polynomial_and_fitted_by_the_gp():
    """f = 1[x1 > 1/2] + x2 / 2: S1 = (0.25, 0.25/12) / (0.25 + 0.25/12), x3 inert.

    A polynomial cannot follow the jump within noise sd 0.1, so the chi-square test rejects;
    the GP's posterior mean smooths the jump a little (stated tolerance 0.03)."""
    X = sobol_points(3, 256, seed=5)
    y = noisy((X[:, 0] > 0.5) + 0.5 * X[:, 1], 0.01, seed=5)
    found = fit_indices(X, y, 0.01, NAMES3, seed=5, resamples=50)
    assert found.lack_of_fit.rejected and found.lack_of_fit.p_value < surrogate.ALPHA
    assert found.method == "gp" and found.degree is None
    exact = np.array([0.25, 0.25 / 12, 0.0]) / (0.25 + 0.25 / 12)
    np.testing.assert_allclose(found.first, exact, atol=0.03)
    np.testing.assert_allclose(found.total, exact, atol=0.03)
    assert found.total_ci[2, 1] < 0.02


@pytest.mark.slow
def test_lack_of_fit_keeps_its_level_on_a_polynomial_with_known_noise():
    """A degree-2 function fitted at degree 2: chi^2 ~ chi^2(n - p), so each of 30 seeds
    rejects with probability 0.01; 3 or more rejections have probability 0.003."""
    rejections, f_rejections = 0, 0
    for seed in range(30):
        X = sobol_points(3, 128, seed=seed)
        f = 1 + X[:, 0] + 2 * X[:, 1] ** 2 + X[:, 0] * X[:, 2]
        y = noisy(f, 0.05, seed=seed)
        found = fit_indices(X, y, 0.05, NAMES3, seed=seed, degree=2, resamples=2)
        rejections += found.lack_of_fit.rejected
        # the same with a pooled noise estimate from 4 replicates per point (F test)
        pooled = np.var(np.random.default_rng(seed).normal(0, np.sqrt(0.05), (128, 4)), ddof=1)
        found = fit_indices(X, y, pooled, NAMES3, seed=seed, degree=2, noise_dof=384, resamples=2)
        f_rejections += found.lack_of_fit.rejected
        assert found.lack_of_fit.dof == 128 - 10 and found.lack_of_fit.test.startswith("F ")
    assert binom.sf(2, 30, 0.01) < 0.005
    assert rejections <= 2 and f_rejections <= 2


# ----------------------------------------------------------------------------- halving
@pytest.mark.slow
def test_halving_check_converges_on_a_smooth_function():
    """Nearly noiseless additive function: every move between N/2 and N is below 0.01."""
    X = sobol_points(3, 256, seed=6)
    y = noisy(np.exp(X[:, 0]) + np.sin(2 * X[:, 1]) + 0.3 * X[:, 2], 1e-4, seed=6)
    check = halving_check(X, y, 1e-4, NAMES3, seed=6, resamples=50)
    assert check.converged and check.max_move < 0.01 and check.max_ratio <= 1
    assert check.half is not None and check.half.n_points == 128


@pytest.mark.slow
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_halving_check_fails_when_the_design_is_too_small(seed):
    """Ishigami needs a degree-8 polynomial (165 terms); 32 or 64 points cannot resolve it."""
    X = sobol_points(3, 64, seed=seed)
    y = noisy(ishigami(X), 0.01, seed=seed)
    check = halving_check(X, y, 0.01, NAMES3, seed=seed, resamples=50)
    assert not check.converged and check.max_ratio > 1 and "moved" in check.note


def test_halving_check_with_a_half_too_small_to_fit():
    X = sobol_points(10, 16, seed=7)  # 16 points fit 10 factors linearly, 8 do not
    y = noisy(X.sum(axis=1), 0.01, seed=7)
    check = halving_check(X, y, 0.01, [f"f{i}" for i in range(10)], seed=7, resamples=10)
    assert not check.converged and check.half is None and "need d + 3" in check.note
    json.dumps(check.to_dict(), allow_nan=False)


def test_familywise_tolerance_is_bonferroni():
    assert familywise_tolerance(1) == pytest.approx(1.0)
    assert familywise_tolerance(27) == pytest.approx(3.111 / 1.960, rel=1e-3)


# ----------------------------------------------------------------------------- edge cases
def test_constant_output_gives_zero_indices_and_a_note():
    X = sobol_points(3, 64, seed=8)
    found = fit_indices(X, np.full(64, 0.25), 0.0, NAMES3, seed=8)
    assert "constant" in found.note and found.explained_variance == 0.0
    assert not found.first.any() and not found.total.any() and not found.total_ci.any()
    record = found.to_dict()
    json.dumps(record, allow_nan=False)  # r2 is NaN, written as null
    assert record["r2"] is None and record["first"] == [0.0, 0.0, 0.0]


def test_same_seed_same_result_and_json_ready():
    X = sobol_points(3, 128, seed=9)
    y = noisy(X @ [1.0, 2.0, 3.0], 1.0, seed=9)
    seq = np.random.SeedSequence(42)
    one = fit_indices(X, y, 1.0, NAMES3, seed=seq, resamples=30)
    two = fit_indices(
        X, y, np.full(128, 1.0), NAMES3, seed=np.random.SeedSequence(42), resamples=30
    )
    np.testing.assert_array_equal(one.total_ci, two.total_ci)
    record = json.loads(json.dumps(one.to_dict(), allow_nan=False))
    assert record["names"] == list(NAMES3) and len(record["total_ci"]) == 3
    assert set(record["lack_of_fit"]) == {"statistic", "dof", "p_value", "rejected", "test"}


@pytest.mark.parametrize(
    ("X", "y", "noise_var", "names"),
    [
        (np.zeros(20), np.zeros(20), 0.1, NAMES3),  # X not 2-D
        (np.full((20, 3), 0.5), np.zeros(19), 0.1, NAMES3),  # y of another length
        (np.full((20, 3), 0.5), np.zeros(20), np.ones(19), NAMES3),  # noise_var shape
        (np.full((20, 3), 0.5), np.zeros(20), -1.0, NAMES3),  # negative variance
        (np.full((20, 3), 0.5), np.zeros(20), 0.1, ("a", "b")),  # too few names
        (np.full((20, 3), 0.5), np.zeros(20), 0.1, ("a", "a", "b")),  # repeated name
        (np.full((20, 3), 1.5), np.zeros(20), 0.1, NAMES3),  # outside the unit cube
        (np.full((20, 3), 0.5), np.full(20, np.nan), 0.1, NAMES3),  # not finite
        (np.full((5, 3), 0.5), np.zeros(5), 0.1, NAMES3),  # fewer than d + 3 points
    ],
)
def test_bad_inputs_raise_value_error(X, y, noise_var, names):
    with pytest.raises(ValueError):
        fit_indices(X, y, noise_var, names, seed=0)


@pytest.mark.parametrize(("conf_level", "resamples"), [(0.0, 10), (1.0, 10), (0.95, 0)])
def test_bad_options_raise_value_error(conf_level, resamples):
    X = sobol_points(3, 32, seed=10)
    with pytest.raises(ValueError, match="conf_level"):
        fit_indices(
            X, X.sum(axis=1), 0.1, NAMES3, seed=0, conf_level=conf_level, resamples=resamples
        )
