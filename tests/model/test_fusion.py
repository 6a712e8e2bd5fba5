"""Tests of safetykit.model.fusion. Each test names its source of truth.

docs/model.md ("Sensor fusion", E9-E11); the paper = Biswas, Paul,
Bagchi, Sec. IV-C.3 and IV-C.4; Higham 2002 = "Computing the nearest correlation matrix".
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from safetykit.errors import SpecError
from safetykit.model import fusion
from safetykit.model.fusion import CorrelationError

# The paper's Khepera III circulant row, diagonal first (docs/model.md, "Sensor fusion").
KHEPERA_ROW = [1.0, 0.8, 0.6, 0.4, 0.2, 0.2, 0.4, 0.6, 0.8]
# The paper's printed representative row rho_5 (Sec. IV-C.4).
RHO_5 = [0.2, 0.4, 0.6, 0.8, 1.0, 0.8, 0.6, 0.4, 0.2]
# The paper's Khepera III fusion weights (Sec. IV-C.3), summing to 0.996 (docs/model.md E10).
KHEPERA_WEIGHTS = np.array([0.016, 0.1, 0.133, 0.233, 0.216, 0.149, 0.1, 0.016, 0.033])
SIGMAS = np.array([0.01, 0.02, 0.03, 0.04, 0.05, 0.06, 0.07, 0.08, 0.09])
ROBOTS = Path(__file__).resolve().parents[2] / "robots"


@pytest.fixture
def khepera_rho() -> np.ndarray:
    return fusion.correlation_matrix("circulant", KHEPERA_ROW, 9)


# ----------------------------------------------------------------------------- forms
def test_khepera_circulant_is_pd_with_paper_eigenvalues(khepera_rho):
    # docs/model.md: "it is PD (eigenvalues 0.0566 ... 5.0)".
    eigenvalues = np.linalg.eigvalsh(khepera_rho)
    assert eigenvalues[0] == pytest.approx(0.0566, abs=1e-4)
    assert eigenvalues[-1] == pytest.approx(5.0, abs=1e-12)
    correlation = fusion.check_correlation(khepera_rho)
    assert not correlation.repaired and correlation.repair_distance is None
    assert correlation.min_eigenvalue == pytest.approx(0.0566, abs=1e-4)


def test_circulant_definition(khepera_rho):
    # docs/model.md: C[i, j] = row[(j - i) mod n].
    for i in range(9):
        for j in range(9):
            assert khepera_rho[i, j] == KHEPERA_ROW[(j - i) % 9]


def test_toeplitz_definition():
    # docs/model.md / brief: C[i, j] = row[|i - j|].
    row = [1.0, 0.5, 0.25, 0.125]
    matrix = fusion.correlation_matrix("toeplitz", row, 4)
    expected = [[row[abs(i - j)] for j in range(4)] for i in range(4)]
    np.testing.assert_array_equal(matrix, expected)


def test_independent_is_identity():
    np.testing.assert_array_equal(fusion.correlation_matrix("independent", None, 3), np.eye(3))


def test_roll_pitfall_matrix_is_rejected():
    # docs/model.md: roll(rho_5, i) "gives a 0.2 diagonal and a non-symmetric matrix".
    rolled = [np.roll(RHO_5, i).tolist() for i in range(9)]
    with pytest.raises(CorrelationError, match="diagonal") as info:
        fusion.correlation_matrix("matrix", rolled, 9)
    assert "not symmetric" in str(info.value)


def test_paper_rho5_as_circulant_row_is_rejected_with_hint():
    # docs/model.md: the circulant row starts with the diagonal; rho_5 peaks mid-way.
    with pytest.raises(CorrelationError, match="roll"):
        fusion.correlation_matrix("circulant", RHO_5, 9)


@pytest.mark.parametrize(
    ("kind", "values", "message"),
    [
        ("matrix", [[1.0, 0.5], [0.5, 1.0]], "must be 3 x 3"),
        ("circulant", [1.0, 0.5], "3 entries"),
        ("matrix", [[1.0, 0.2, 0.0], [0.2, 1.0, 0.0], [0.0, 0.0, np.nan]], "non-finite"),
        ("matrix", [[1.0, 1.5, 0.0], [1.5, 1.0, 0.0], [0.0, 0.0, 1.0]], r"outside \[-1, 1\]"),
        ("matrix", [[1.0, 0.2, 0.0], [0.3, 1.0, 0.0], [0.0, 0.0, 1.0]], "not symmetric"),
        ("matrix", [[1.0, 0.2, 0.0], [0.2, 0.9, 0.0], [0.0, 0.0, 1.0]], "diagonal"),
        ("toeplitz", [0.9, 0.2, 0.0], "diagonal"),
    ],
)
def test_malformed_correlations_are_rejected(kind, values, message):
    # Brief: wrong size, non-symmetric (tol 1e-9), non-unit diagonal, outside [-1, 1],
    # non-finite are CorrelationError (a ValueError).
    with pytest.raises(CorrelationError, match=message):
        fusion.correlation_matrix(kind, values, 3)
    assert issubclass(CorrelationError, ValueError)


def test_symmetry_tolerance_is_1e_9():
    # Brief: non-symmetric at tolerance 1e-9.
    ok = np.eye(2) + np.array([[0, 0.5], [0.5 + 5e-10, 0]])
    fusion.validate_correlation(ok)
    with pytest.raises(CorrelationError):
        fusion.validate_correlation(np.eye(2) + np.array([[0, 0.5], [0.5 + 5e-9, 0]]))


# ----------------------------------------------------------------------------- PSD, repair
NOT_PSD = np.array([[1.0, 1.0, 0.0], [1.0, 1.0, 1.0], [0.0, 1.0, 1.0]])
# Higham 2002, Sec. 4 (the 3 x 3 example): its nearest correlation matrix.
NOT_PSD_NEAREST = np.array([[1.0, 0.7607, 0.1573], [0.7607, 1.0, 0.7607], [0.1573, 0.7607, 1.0]])


def test_not_psd_is_an_error_without_repair():
    # docs/model.md: "a non-PSD matrix is an error unless the spec asks for repair: nearest".
    with pytest.raises(CorrelationError, match="not positive semi-definite"):
        fusion.check_correlation(NOT_PSD, "none")


def test_nearest_repair_matches_higham_example():
    # Higham 2002: the nearest correlation matrix of NOT_PSD, to the 4 digits printed.
    correlation = fusion.check_correlation(NOT_PSD, "nearest")
    assert correlation.repaired
    np.testing.assert_allclose(correlation.matrix, NOT_PSD_NEAREST, atol=1e-4)
    np.testing.assert_allclose(np.diag(correlation.matrix), 1.0, atol=1e-12)
    np.testing.assert_allclose(correlation.matrix, correlation.matrix.T, atol=0)
    assert correlation.min_eigenvalue >= -1e-12
    assert correlation.repair_distance > 0
    distance = np.linalg.norm(correlation.matrix - NOT_PSD)
    assert correlation.repair_distance == pytest.approx(distance)


def test_nearest_repair_of_a_random_indefinite_matrix_is_a_correlation_matrix():
    # Definition of a correlation matrix (docs/model.md): symmetric, unit diagonal, PSD.
    rng = np.random.default_rng(7)
    upper = np.triu(rng.uniform(-1, 1, (8, 8)), 1)
    matrix = upper + upper.T + np.eye(8)
    assert np.linalg.eigvalsh(matrix)[0] < -0.1
    correlation = fusion.check_correlation(matrix, "nearest")
    fusion.validate_correlation(correlation.matrix)
    assert np.linalg.eigvalsh(correlation.matrix)[0] >= -1e-10
    assert correlation.repair_distance > 0


def test_nearest_repair_is_identity_on_a_valid_matrix(khepera_rho):
    # Higham 2002: a correlation matrix is its own nearest correlation matrix.
    np.testing.assert_allclose(fusion.nearest_correlation(khepera_rho), khepera_rho, atol=1e-12)
    correlation = fusion.check_correlation(khepera_rho, "nearest")
    assert not correlation.repaired and correlation.repair_distance is None


# ----------------------------------------------------------------------------- weights
def test_weight_sum_warning_names_0_996():
    # docs/model.md E10: the paper's Khepera III weights sum to 0.996.
    normalised, total = fusion.normalised_weights(KHEPERA_WEIGHTS)
    assert total == pytest.approx(0.996)
    assert normalised.sum() == pytest.approx(1.0)
    assert "0.996" in fusion.weight_sum_warning(total)


def test_no_weight_sum_warning_within_1e_3():
    # docs/model.md item 6: warn only when the weights are off by more than 1e-3.
    assert fusion.weight_sum_warning(1.0009) is None
    assert fusion.weight_sum_warning(1.0011) is not None


# ----------------------------------------------------------------------------- statistics
def test_fused_sigma_special_cases():
    # docs/model.md "Sensor fusion": sigma_f = sqrt(w^T Sigma w); independent -> sqrt(sum w^2 s^2),
    # fully correlated -> sum w s.
    w = np.array([0.25, 0.75])
    s = np.array([0.2, 0.4])
    independent = fusion.fused_sigma(w, s, np.eye(2), "cholesky")
    assert independent == pytest.approx(np.hypot(0.25 * 0.2, 0.75 * 0.4))
    ones = np.ones((2, 2))
    assert fusion.fused_sigma(w, s, ones, "cholesky") == pytest.approx(w @ s)


def test_e9_perfect_sensors_have_zero_fused_sigma(khepera_rho):
    # docs/model.md E9: the printed IV-C.4 formula gives 0.47 m for perfect sensors; the correct
    # form gives 0.
    w, _ = fusion.normalised_weights(KHEPERA_WEIGHTS)
    for injection in fusion.INJECTIONS:
        assert fusion.fused_sigma(w, np.zeros(9), khepera_rho, injection) == 0.0


@pytest.mark.parametrize("injection", fusion.INJECTIONS)
def test_fused_sigma_equals_quadratic_form_of_covariance(khepera_rho, injection):
    # docs/model.md E11 / brief: cholesky Cov = D rho D, scaling Cov = rho D^2 rho.
    w, _ = fusion.normalised_weights(KHEPERA_WEIGHTS)
    cov = fusion.error_covariance(SIGMAS, khepera_rho, injection)
    d = np.diag(SIGMAS)
    expected_cov = (
        d @ khepera_rho @ d if injection == "cholesky" else khepera_rho @ d @ d @ khepera_rho
    )
    np.testing.assert_allclose(cov, expected_cov, rtol=1e-13)
    assert fusion.fused_sigma(w, SIGMAS, khepera_rho, injection) == pytest.approx(
        np.sqrt(w @ expected_cov @ w), rel=1e-13
    )


@pytest.mark.parametrize("injection", fusion.INJECTIONS)
def test_fused_sigma_vectorised_equals_loop(khepera_rho, injection):
    # Brief: vectorised over leading dims of sigma (..., n).
    rng = np.random.default_rng(3)
    sigmas = rng.uniform(0, 0.1, (4, 5, 9))
    w, _ = fusion.normalised_weights(KHEPERA_WEIGHTS)
    batch = fusion.fused_sigma(w, sigmas, khepera_rho, injection)
    covs = fusion.error_covariance(sigmas, khepera_rho, injection)
    assert batch.shape == (4, 5) and covs.shape == (4, 5, 9, 9)
    for index in np.ndindex(4, 5):
        single = fusion.fused_sigma(w, sigmas[index], khepera_rho, injection)
        assert batch[index] == pytest.approx(single, rel=1e-13)


@pytest.mark.parametrize("injection", fusion.INJECTIONS)
def test_fused_sigma_gradient_matches_central_differences(khepera_rho, injection):
    # Definition of the derivative: central differences, relative tolerance 1e-6.
    w, _ = fusion.normalised_weights(KHEPERA_WEIGHTS)
    gradient = fusion.fused_sigma_gradient(w, SIGMAS, khepera_rho, injection)
    h = 1e-6
    for i in range(9):
        step = np.zeros(9)
        step[i] = h
        up = fusion.fused_sigma(w, SIGMAS + step, khepera_rho, injection)
        down = fusion.fused_sigma(w, SIGMAS - step, khepera_rho, injection)
        assert gradient[i] == pytest.approx((up - down) / (2 * h), rel=1e-6)


@pytest.mark.parametrize("injection", fusion.INJECTIONS)
def test_fused_sigma_gradient_at_zero_is_one_sided_limit(khepera_rho, injection):
    # fusion.fused_sigma_gradient docstring: at sigma_f = 0, the one-sided derivative.
    w, _ = fusion.normalised_weights(KHEPERA_WEIGHTS)
    gradient = fusion.fused_sigma_gradient(w, np.zeros(9), khepera_rho, injection)
    h = 1e-7
    for i in range(9):
        forward = fusion.fused_sigma(w, h * np.eye(9)[i], khepera_rho, injection) / h
        assert gradient[i] == pytest.approx(forward, rel=1e-9)


@st.composite
def correlation_problems(draw):
    n = draw(st.integers(1, 6))
    factor = draw(arrays(float, (n, n), elements=st.floats(-1, 1)))
    gram = factor @ factor.T + 1e-9 * np.eye(n)
    root = np.sqrt(np.diag(gram))
    rho = gram / np.outer(root, root)
    np.fill_diagonal(rho, 1.0)
    weights = draw(arrays(float, n, elements=st.floats(0, 1)))
    sigmas = draw(arrays(float, n, elements=st.floats(0, 2)))
    return rho, weights, sigmas


@settings(max_examples=200, deadline=None)
@given(correlation_problems())
def test_fused_sigma_is_bounded_for_any_psd_correlation(problem):
    # Cauchy-Schwarz: |rho_ij| <= 1 gives 0 <= sigma_f <= sum_i w_i sigma_i (cholesky);
    # scaling equals sqrt(w^T rho D^2 rho w) (docs/model.md E11).
    rho, w, s = problem
    sigma_f = fusion.fused_sigma(w, s, rho, "cholesky")
    assert 0.0 <= sigma_f <= w @ s * (1 + 1e-9) + 1e-12
    scaled = fusion.fused_sigma(w, s, rho, "scaling")
    assert scaled >= 0.0
    assert scaled == pytest.approx(np.linalg.norm(s * (rho @ w)), rel=1e-9, abs=1e-12)


# ----------------------------------------------------------------------------- sampling
def _assert_moments(errors, mean, cov, n_se=6.0):
    """Sample mean and covariance within n_se standard errors (Gaussian: var of the product
    of two centred components is S_ii S_jj + S_ij^2), a bound that holds for any seed."""
    count = errors.shape[0]
    se_mean = np.sqrt(np.diag(cov) / count)
    assert np.all(np.abs(errors.mean(axis=0) - mean) <= n_se * se_mean + 1e-15)
    sample_cov = np.cov(errors, rowvar=False)
    se_cov = np.sqrt((np.outer(np.diag(cov), np.diag(cov)) + cov**2) / count)
    assert np.all(np.abs(sample_cov - cov) <= n_se * se_cov + 1e-15)


@pytest.mark.parametrize("seed", [0, 1, 2024])
@pytest.mark.parametrize("injection", fusion.INJECTIONS)
def test_sample_covariance_matches_model(khepera_rho, injection, seed):
    # docs/model.md E11: Cov = D rho D (cholesky), rho D^2 rho (scaling); 200k draws, 6 SE.
    bias = np.linspace(-0.01, 0.01, 9)
    errors = fusion.sample_errors(
        np.random.default_rng(seed), bias, SIGMAS, khepera_rho, injection, 200_000
    )
    assert errors.shape == (200_000, 9)
    _assert_moments(errors, bias, fusion.error_covariance(SIGMAS, khepera_rho, injection))


@pytest.mark.parametrize("injection", fusion.INJECTIONS)
def test_sample_errors_per_row_sigma(khepera_rho, injection):
    # Brief: sigma of shape (size, n): each row uses its own sigmas.
    size = 200_000
    sigma = np.where(np.arange(size)[:, None] % 2 == 0, SIGMAS, 3.0 * SIGMAS[::-1])
    sigma[:10] = 0.0
    errors = fusion.sample_errors(
        np.random.default_rng(5), np.zeros(9), sigma, khepera_rho, injection, size
    )
    np.testing.assert_array_equal(errors[:10], 0.0)
    for parity, s in ((0, SIGMAS), (1, 3.0 * SIGMAS[::-1])):
        rows = errors[10:][(np.arange(10, size) % 2) == parity]
        _assert_moments(rows, np.zeros(9), fusion.error_covariance(s, khepera_rho, injection))


def test_scaling_spreads_one_faulty_sensor_deterministically(khepera_rho):
    # The paper, Sec. IV-C.4: "inject eps into ds0, then ds1 gets 0.8 eps, ds2 0.6 eps ...".
    sigma = np.zeros(9)
    sigma[0] = 1.0
    errors = fusion.sample_errors(
        np.random.default_rng(0), np.zeros(9), sigma, khepera_rho, "scaling", 1000
    )
    np.testing.assert_allclose(errors, errors[:, :1] * np.array(KHEPERA_ROW), rtol=1e-12)


def test_cholesky_sampling_with_singular_correlation():
    # A PSD-but-singular rho and zero sigmas are handled; rho = all ones means the
    # standardised errors are identical. The eigen-factor's rows for rho = ones are one
    # eigenvector's entries, 1/sqrt(3) each to a few ulps, so the errors agree to ~1e-15
    # relative; rtol 1e-12 leaves three orders of magnitude for BLAS differences.
    rho = np.ones((3, 3))
    sigma = np.array([0.1, 0.0, 0.3])
    errors = fusion.sample_errors(
        np.random.default_rng(1), np.zeros(3), sigma, rho, "cholesky", 1000
    )
    assert np.all(np.isfinite(errors))
    np.testing.assert_array_equal(errors[:, 1], 0.0)
    np.testing.assert_allclose(errors[:, 2], 3.0 * errors[:, 0], rtol=1e-12, atol=1e-15)


# ----------------------------------------------------------------------------- spec level
def _khepera_spec(correlation_line=None, sigma=None, repair=None):
    from safetykit.spec import parse_spec

    text = (ROBOTS / "khepera3.yaml").read_text()
    if repair is not None:
        assert "  repair: none\n" in text
        text = text.replace("  repair: none\n", f"  repair: {repair}\n")
    if correlation_line is not None:
        old = "  correlation: {circulant: [1.0, 0.8, 0.6, 0.4, 0.2, 0.2, 0.4, 0.6, 0.8]}"
        assert old in text
        text = text.replace(old, correlation_line)
    if sigma is not None:
        text = text.replace("error: {sigma: 0.0, bias: 0.0}", f"error: {{sigma: {sigma}}}")
    return parse_spec(text, "k3.yaml"), text


def test_resolve_khepera3_spec():
    # robots/khepera3.yaml: circulant row (docs/model.md), paper weights summing to 0.996 (E10).
    spec, _ = _khepera_spec(sigma="0.02")
    fused = fusion.resolve(spec)
    assert fused.correlation.min_eigenvalue == pytest.approx(0.0566, abs=1e-4)
    assert fused.weight_sum == pytest.approx(0.996)
    assert any("0.996" in note for note in fused.warnings)
    rho = fusion.correlation_matrix("circulant", KHEPERA_ROW, 9)
    w = KHEPERA_WEIGHTS / 0.996
    assert fused.fused_sigma_m == pytest.approx(np.sqrt(0.02**2 * w @ rho @ w))
    assert fused.raw_fused_sigma_m == pytest.approx(
        np.sqrt(0.02**2 * KHEPERA_WEIGHTS @ rho @ KHEPERA_WEIGHTS)
    )
    assert fused.fused_bias_m == 0.0


def test_resolve_turns_correlation_error_into_located_spec_error():
    # docs/cli.md: errors name the file, the key path and the line.
    rolled = [np.roll(RHO_5, i).tolist() for i in range(9)]
    spec, text = _khepera_spec(correlation_line=f"  correlation: {rolled}")
    with pytest.raises(SpecError) as info:
        fusion.resolve(spec)
    error = info.value
    assert error.file == "k3.yaml" and error.key == "fusion.correlation"
    line = next(i for i, row in enumerate(text.splitlines(), 1) if "correlation: [[" in row)
    assert error.line == line
    assert "diagonal" in error.message


def test_resolve_reports_repair():
    # docs/model.md: with repair: nearest "the repair and its Frobenius distance are reported".
    row = "[1.0, 0.9, 0.9, -0.9, 0.9, 0.9, -0.9, 0.9, 0.9]"
    spec, _ = _khepera_spec(correlation_line=f"  correlation: {{circulant: {row}}}")
    with pytest.raises(SpecError, match="not positive semi-definite"):
        fusion.resolve(spec)
    repaired_spec, _ = _khepera_spec(
        correlation_line=f"  correlation: {{circulant: {row}}}", repair="nearest"
    )
    fused = fusion.resolve(repaired_spec)
    assert fused.correlation.repaired and fused.correlation.repair_distance > 0
    assert any("Frobenius distance" in note for note in fused.warnings)
