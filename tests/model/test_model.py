"""Tests of safetykit.model. Each test names its source of truth.

docs/model.md (variants, errata, validity domain, worked numbers); the
paper = Biswas, Paul, Bagchi, Sec. III and IV.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import special

from safetykit import model
from safetykit.model import ModelInputs, fusion
from safetykit.model.spec_level import simulator_only_warnings
from safetykit.spec import load_spec

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
KHEPERA_ROW = [1.0, 0.8, 0.6, 0.4, 0.2, 0.2, 0.4, 0.6, 0.8]
KHEPERA_WEIGHTS = np.array([0.016, 0.1, 0.133, 0.233, 0.216, 0.149, 0.1, 0.016, 0.033])

# docs/model.md worked numbers, inputs as docs/model.md states them: d = 10 m, mu_R = half the box
# side, sigma_f = 1 m. Khepera III: v 0.21, zones 0.026 / 0.086, 15 boxes of 0.4 m in
# 25 m^2, k = 1. Pioneer 3-DX: v 0.45, zones 0.5 / 1.0, 20 boxes of 0.6 m in 625 m^2, k = 2.
# tau (not in docs/model.md's numbers; it enters only the validity check p) = 32 ms.
KHEPERA_PAPER = ModelInputs(
    d=10.0,
    v=0.21,
    tau=0.032,
    mu_O=15 / 25,
    mu_R=0.2,
    r_R=0.026,
    r_Y=0.086,
    mu_f=0.0,
    sigma_f=1.0,
    k=1.0,
)
PIONEER_PAPER = ModelInputs(
    d=10.0,
    v=0.45,
    tau=0.032,
    mu_O=20 / 625,
    mu_R=0.3,
    r_R=0.5,
    r_Y=1.0,
    mu_f=0.0,
    sigma_f=1.0,
    k=2.0,
)
# A Khepera III point with small sensor errors, where Pr(miss) is neither 0 nor 1.
SIGMAS = np.array([0.03, 0.02, 0.05, 0.04, 0.06, 0.03, 0.02, 0.05, 0.04])
BIASES = np.array([0.0, 0.005, 0.0, 0.01, -0.004, 0.0, 0.0, 0.002, 0.0])


@pytest.fixture
def khepera_rho():
    return fusion.correlation_matrix("circulant", KHEPERA_ROW, 9)


# ----------------------------------------------------------------------------- worked numbers
def test_khepera_paper_worked_numbers():
    # docs/model.md, worked numbers (variant paper): Pr(O_Y) 0.4506, raw Pr(miss) 1.0565 clipped
    # to 1, T0 56.299 s, E[T] 50.625 s, E[CC] 3.6486.
    out = model.evaluate(KHEPERA_PAPER, "paper")
    assert out.p_obstacle_yellow == pytest.approx(0.4506, abs=5e-5)
    assert out.p_miss_raw == pytest.approx(1.0565, abs=5e-5)
    assert bool(out.clipped) and out.p_miss == 1.0
    assert out.expected_time_perfect == pytest.approx(56.299, abs=5e-4)
    assert out.expected_time == pytest.approx(50.625, abs=5e-4)
    assert out.expected_collisions == pytest.approx(3.6486, abs=5e-5)
    assert bool(out.valid)


def test_pioneer_paper_worked_numbers():
    # docs/model.md, worked numbers (variant paper): Pr(miss) 0.30854, T0 26.770 s,
    # E[T] 23.653 s, E[CC] 0.2732.
    out = model.evaluate(PIONEER_PAPER, "paper")
    assert out.p_miss == pytest.approx(0.30854, abs=5e-6)
    assert not bool(out.clipped)
    assert out.expected_time_perfect == pytest.approx(26.770, abs=5e-4)
    assert out.expected_time == pytest.approx(23.653, abs=5e-4)
    assert out.expected_collisions == pytest.approx(0.2732, abs=5e-5)


def test_e1_paper_time_with_errors_is_below_perfect_time():
    # docs/model.md E1: printed E[T] with imperfect sensing is *below* T0 (50.6 s vs 56.3 s);
    # the corrected variant keeps the pi and gives E[T] >= T0.
    paper = model.evaluate(KHEPERA_PAPER, "paper")
    assert paper.expected_time < paper.expected_time_perfect
    assert round(float(paper.expected_time), 1) == 50.6
    assert round(float(paper.expected_time_perfect), 1) == 56.3
    corrected = model.evaluate(KHEPERA_PAPER, "corrected")
    assert corrected.expected_time > corrected.expected_time_perfect


def test_e6_paper_miss_probability_is_raw_gamma_ratio():
    # docs/model.md, paper: Pr(miss)_raw = (1 - Phi(b_Y / sigma_f)) / Pr(O_Y) with Pr(O_Y) the
    # Gamma(k, mu_O / k) CDF at A_Y = 2 pi mu_R R.
    area = 2 * math.pi * 0.2 * 0.286
    p_oy = special.gammainc(1.0, area / 0.6)
    tail = 0.5 * math.erfc(0.06 / math.sqrt(2))
    out = model.evaluate(KHEPERA_PAPER, "paper")
    assert out.p_miss_raw == pytest.approx(tail / p_oy, rel=1e-12)


def test_corrected_occupancy_poisson_and_negative_binomial():
    # docs/model.md corrected item 2: Poisson 1 - exp(-mu_O A_Y); with k, 1 - (1 + mu_O A_Y / k)^-k.
    area = 2 * math.pi * 0.2 * 0.286
    poisson = model.evaluate(dataclasses.replace(KHEPERA_PAPER, k=None), "corrected")
    assert poisson.p_obstacle_yellow == pytest.approx(1 - math.exp(-0.6 * area), rel=1e-12)
    clustered = model.evaluate(dataclasses.replace(KHEPERA_PAPER, k=2.0), "corrected")
    assert clustered.p_obstacle_yellow == pytest.approx(1 - (1 + 0.6 * area / 2) ** -2, rel=1e-12)


# ----------------------------------------------------------------------------- Eq. 3 limit
def test_eq3_limit_zero_miss_gives_perfect_time_exactly():
    # docs/model.md corrected item 4: "At Pr(miss) = 0 this equals T0, as it must" (exactly).
    rng = np.random.default_rng(11)
    inputs = ModelInputs(
        d=rng.uniform(1, 100, 1000),
        v=rng.uniform(0.1, 2, 1000),
        tau=0.032,
        mu_O=rng.uniform(0, 0.5, 1000),
        mu_R=rng.uniform(0.05, 0.5, 1000),
        r_R=0.1,
        r_Y=rng.uniform(0.2, 0.5, 1000),
        mu_f=0.0,
        sigma_f=0.0,
    )
    out = model.evaluate(inputs, "corrected")
    assert np.all(out.p_miss == 0.0)
    np.testing.assert_array_equal(out.expected_time, out.expected_time_perfect)
    np.testing.assert_array_equal(out.expected_collisions, 0.0)


def test_sigma_zero_limit_of_miss_probability():
    # docs/model.md corrected item 3: for sigma_f = 0, Pr(miss) = 1 if mu_f > b_Y else 0.
    base = dataclasses.replace(KHEPERA_PAPER, sigma_f=0.0)
    assert model.evaluate(dataclasses.replace(base, mu_f=0.061), "corrected").p_miss == 1.0
    assert model.evaluate(dataclasses.replace(base, mu_f=0.059), "corrected").p_miss == 0.0


# ----------------------------------------------------------------------------- vectorisation
def _scalar_reference(p: dict, variant: str) -> tuple[float, float, float, float]:
    """docs/model.md written out with the math module, one point at a time: T0, Pm, E[T], E[CC]."""
    R, b = p["mu_R"] + p["r_Y"], p["r_Y"] - p["r_R"]
    t0 = (p["d"] / p["v"]) / (1 - math.pi * p["mu_O"] * R * R)
    if variant == "corrected":
        pm = 0.5 * math.erfc((b - p["mu_f"]) / (p["sigma_f"] * math.sqrt(2)))
        D = 1 - math.pi * p["mu_O"] * R * (R + b * pm)
    else:
        p_oy = special.gammainc(p["k"], 2 * math.pi * p["mu_R"] * R * p["k"] / p["mu_O"])
        pm = min(1.0, 0.5 * math.erfc(b / (p["sigma_f"] * math.sqrt(2))) / p_oy)
        D = 1 - p["mu_O"] * R * (R + b * pm)
    return t0, pm, (p["d"] / p["v"]) / D, 2 * p["d"] * p["mu_O"] * R * pm / D


@pytest.mark.parametrize("variant", model.VARIANTS)
def test_vectorised_evaluate_equals_scalar_loop(variant):
    # docs/model.md formulas, evaluated point by point with the math module.
    rng = np.random.default_rng(2)
    m = 300
    points = {
        "d": rng.uniform(1, 50, m),
        "v": rng.uniform(0.1, 1, m),
        "tau": np.full(m, 0.05),
        "mu_O": rng.uniform(0.01, 0.8, m),
        "mu_R": rng.uniform(0.05, 0.3, m),
        "r_R": rng.uniform(0.01, 0.05, m),
        "r_Y": rng.uniform(0.06, 0.2, m),
        "mu_f": rng.uniform(-0.02, 0.02, m),
        "sigma_f": rng.uniform(0.001, 0.2, m),
        "k": rng.uniform(1, 4, m),
    }
    out = model.evaluate(ModelInputs(**points), variant)
    assert out.expected_time.shape == (m,)
    for i in range(m):
        t0, pm, e_t, e_cc = _scalar_reference({n: float(a[i]) for n, a in points.items()}, variant)
        assert out.expected_time_perfect[i] == pytest.approx(t0, rel=1e-12)
        assert out.p_miss[i] == pytest.approx(pm, rel=1e-10, abs=1e-300)
        assert out.expected_time[i] == pytest.approx(e_t, rel=1e-10)
        assert out.expected_collisions[i] == pytest.approx(e_cc, rel=1e-10, abs=1e-300)


def test_evaluate_broadcasts_scalars_against_arrays():
    # ARCHITECTURE.md: array in, array out; every field broadcasts.
    sigma_f = np.linspace(0.01, 0.5, 7)[:, None]
    d = np.array([5.0, 10.0, 20.0])
    out = model.evaluate(dataclasses.replace(KHEPERA_PAPER, sigma_f=sigma_f, d=d), "corrected")
    assert out.expected_time.shape == (7, 3) and out.valid.shape == (7, 3)
    single = model.evaluate(dataclasses.replace(KHEPERA_PAPER, sigma_f=0.01, d=20.0))
    assert out.expected_time[0, 2] == single.expected_time


# ----------------------------------------------------------------------------- validity
def _edge(variant="corrected", **changes):
    return model.evaluate(dataclasses.replace(KHEPERA_PAPER, **changes), variant)


@pytest.mark.parametrize("side", [-1, 1])
def test_validity_edge_of_eq3_denominator(side):
    # docs/model.md validity domain: 1 - pi mu_O R^2 > 0.
    mu_O = (1 + side * 1e-9) / (math.pi * 0.286**2)
    out = _edge(mu_O=mu_O, sigma_f=0.0, tau=1e-4)
    inside = side < 0
    assert bool(out.valid) is inside and bool(out.valid_perfect) is inside
    reasons = model.validity_reasons(out).reasons
    assert (not reasons) if inside else "1 - pi mu_O R^2" in reasons[0]


@pytest.mark.parametrize("side", [-1, 1])
def test_validity_edge_of_eq5_denominator(side):
    # docs/model.md validity domain: D > 0 (here with 1 - pi mu_O R^2 > 0 and Pr(miss) = 1).
    R, b_Y = 0.286, 0.06
    mu_O = (1 + side * 1e-9) / (math.pi * R * (R + b_Y))
    out = _edge(mu_O=mu_O, sigma_f=0.0, mu_f=1.0, tau=1e-4)
    assert out.p_miss == 1.0 and out.one_minus_pi_mu_R2 > 0 and bool(out.valid_perfect)
    assert bool(out.valid) is (side < 0)
    reasons = model.validity_reasons(out).reasons
    assert (not reasons) if side < 0 else reasons[0].startswith("D = ")


@pytest.mark.parametrize("side", [-1, 1])
def test_validity_edge_of_encounter_count(side):
    # docs/model.md validity domain: p = pi v tau R mu_O <= 1.
    tau = (1 + side * 1e-9) / (math.pi * 0.21 * 0.286 * 0.6)
    out = _edge(tau=tau)
    assert bool(out.valid) is (side < 0)
    reasons = model.validity_reasons(out).reasons
    assert (not reasons) if side < 0 else "p = pi v tau R mu_O" in reasons[0]


def test_r_over_d_is_a_warning_not_invalidity():
    # docs/model.md validity domain: "R << d (warn at R / d > 0.1)".
    out = _edge(d=0.286 / 0.11)
    validity = model.validity_reasons(out)
    assert bool(out.valid) and not validity.reasons
    assert any("R / d" in w for w in validity.warnings)
    assert not model.validity_reasons(_edge(d=0.286 / 0.09)).warnings


def test_clipped_miss_probability_is_a_warning():
    # docs/model.md variant paper: raw Pr(miss) above 1 is reported, clipped and flagged.
    validity = model.validity_reasons(model.evaluate(KHEPERA_PAPER, "paper"))
    assert not validity.reasons and any("clipped" in w for w in validity.warnings)


def test_validity_reasons_needs_a_single_point():
    out = model.evaluate(dataclasses.replace(KHEPERA_PAPER, d=np.array([1.0, 2.0])))
    with pytest.raises(ValueError, match="single"):
        model.validity_reasons(out)


# ----------------------------------------------------------------------------- sensitivities
def _khepera_point(sigmas, biases=BIASES, d=10.0):
    w, _ = fusion.normalised_weights(KHEPERA_WEIGHTS)
    return dataclasses.replace(
        KHEPERA_PAPER, d=d, k=None, mu_f=float(fusion.fused_bias(w, biases)), sigma_f=np.nan
    )


def _metrics(inputs, variant, weights, sigmas, rho, injection):
    sigma_f = fusion.fused_sigma(weights, sigmas, rho, injection)
    out = model.evaluate(dataclasses.replace(inputs, sigma_f=sigma_f), variant)
    return float(out.expected_time), float(out.expected_collisions)


def _richardson_difference(function, x, i, h=1e-4):
    """Central difference in x[i], Richardson-extrapolated (error O(h^4)); a step of 1e-4 keeps
    the rounding error of E[T] ~ 50 s far below the 1e-6 relative tolerance."""

    def central(step):
        e = step * np.eye(len(x))[i]
        return (function(x + e) - function(x - e)) / (2 * step)

    return (4 * central(h / 2) - central(h)) / 3


@pytest.mark.parametrize("correlation", ["independent", "circulant"])
@pytest.mark.parametrize("injection", fusion.INJECTIONS)
def test_corrected_sensitivities_match_central_differences(correlation, injection):
    # docs/model.md corrected item 6 (exact local sensitivities) vs central finite differences of
    # E[T] and E[CC] in each sensor's sigma, relative tolerance 1e-6.
    rho = fusion.correlation_matrix(
        correlation, KHEPERA_ROW if correlation != "independent" else None, 9
    )
    w, _ = fusion.normalised_weights(KHEPERA_WEIGHTS)
    inputs = _khepera_point(SIGMAS)
    d_time, d_collisions = model.local_sensitivities(inputs, "corrected", w, SIGMAS, rho, injection)
    assert d_time.shape == d_collisions.shape == (9,)

    def metrics(sigmas):
        return np.array(_metrics(inputs, "corrected", w, sigmas, rho, injection))

    for i in range(9):
        time_fd, collisions_fd = _richardson_difference(metrics, SIGMAS, i)
        assert d_time[i] == pytest.approx(time_fd, rel=1e-6)
        assert d_collisions[i] == pytest.approx(collisions_fd, rel=1e-6)
        assert d_time[i] > 0 and d_collisions[i] > 0


def test_local_sensitivities_are_vectorised(khepera_rho):
    # Brief: (..., n) in, (..., n) out; each row equals its own evaluation.
    rng = np.random.default_rng(4)
    sigmas = rng.uniform(0.0, 0.08, (50, 9))
    w, _ = fusion.normalised_weights(KHEPERA_WEIGHTS)
    inputs = _khepera_point(SIGMAS)
    d_time, d_collisions = model.local_sensitivities(
        inputs, "corrected", w, sigmas, khepera_rho, "cholesky"
    )
    assert d_time.shape == d_collisions.shape == (50, 9)
    for row in (0, 17, 49):
        t, c = model.local_sensitivities(
            inputs, "corrected", w, sigmas[row], khepera_rho, "cholesky"
        )
        np.testing.assert_allclose(d_time[row], t, rtol=1e-12)
        np.testing.assert_allclose(d_collisions[row], c, rtol=1e-12)


def test_corrected_sensitivities_vanish_at_perfect_sensing(khepera_rho):
    # docs/model.md item 6: dPm/dsigma_f = phi(z) z / sigma_f -> 0 as sigma_f -> 0 (b_Y > mu_f).
    w, _ = fusion.normalised_weights(KHEPERA_WEIGHTS)
    inputs = _khepera_point(np.zeros(9), biases=np.zeros(9))
    d_time, d_collisions = model.local_sensitivities(
        inputs, "corrected", w, np.zeros(9), khepera_rho, "cholesky"
    )
    np.testing.assert_array_equal(d_time, 0.0)
    np.testing.assert_array_equal(d_collisions, 0.0)


def _pioneer_single_faulty_sensor():
    """Pioneer 3-DX worked case with one faulty sensor (index 3) carrying sigma_f = 1 m."""
    weights = KHEPERA_WEIGHTS  # raw weights, as the paper variant uses them
    sigmas = np.zeros(9)
    sigmas[3] = 1.0 / weights[3]
    return PIONEER_PAPER, weights, sigmas


def test_paper_eq7_is_its_printed_closed_form():
    # docs/model.md variant paper, Eq. 7 as printed: w_i E[T]^2 v mu_O R / d * dPm/dsigma_f with
    # dPm/dsigma_f = b_Y phi(b_Y / sigma_f) / (sigma_f^2 Pr(O_Y)).
    inputs, weights, sigmas = _pioneer_single_faulty_sensor()
    d_time, _ = model.local_sensitivities(inputs, "paper", weights, sigmas, np.eye(9), "cholesky")
    out = model.evaluate(inputs, "paper")
    R, b_Y, sigma_f = 1.3, 0.5, 1.0
    phi = math.exp(-0.5 * (b_Y / sigma_f) ** 2) / math.sqrt(2 * math.pi)
    dpm = b_Y * phi / (sigma_f**2 * float(out.p_obstacle_yellow))
    printed = weights * float(out.expected_time) ** 2 * 0.45 * (20 / 625) * R / 10.0 * dpm
    np.testing.assert_allclose(d_time, printed, rtol=1e-12)


def test_paper_eq7_is_not_the_derivative():
    # docs/model.md E7, E8: the printed Eq. 7 lacks the factor b_Y and uses w_i for
    # dsigma_f/dsigma_i. For the faulty sensor (independent errors, dsigma_f/dsigma_3 = w_3)
    # the true derivative is b_Y times the printed one; for the perfect sensors it is 0.
    inputs, weights, sigmas = _pioneer_single_faulty_sensor()
    rho = np.eye(9)
    d_time, _ = model.local_sensitivities(inputs, "paper", weights, sigmas, rho, "cholesky")
    h = 1e-6
    for i in (3, 0):
        step = h * np.eye(9)[i]
        up = _metrics(inputs, "paper", weights, sigmas + step, rho, "cholesky")[0]
        down = _metrics(inputs, "paper", weights, np.abs(sigmas - step), rho, "cholesky")[0]
        derivative = (up - down) / (2 * h)
        if i == 3:
            assert derivative == pytest.approx(0.5 * d_time[3], rel=1e-6)
        else:
            assert abs(derivative) < 1e-6 * d_time[0]


def test_paper_sensitivities_are_zero_where_clipped():
    # docs/model.md variant paper: "derivative 0 where clipped" (Khepera III: raw Pr(miss) 1.0565).
    weights, sigmas = KHEPERA_WEIGHTS, np.zeros(9)
    sigmas[3] = 1.0 / weights[3]
    d_time, d_collisions = model.local_sensitivities(
        KHEPERA_PAPER, "paper", weights, sigmas, np.eye(9), "cholesky"
    )
    np.testing.assert_array_equal(d_time, 0.0)
    np.testing.assert_array_equal(d_collisions, 0.0)


@settings(max_examples=200, deadline=None)
@given(
    mu_O=st.floats(0.0, 2.0),
    sigma_f=st.floats(0.0, 1.0),
    mu_f=st.floats(-0.1, 0.1),
    d=st.floats(0.5, 100.0),
)
def test_corrected_time_is_never_below_perfect_time(mu_O, sigma_f, mu_f, d):
    # docs/model.md corrected item 4: D <= 1 - pi mu_O R^2 since Pr(miss) >= 0, so E[T] >= T0
    # wherever the model is valid (the property E1 breaks in the paper variant).
    out = _edge(mu_O=mu_O, sigma_f=sigma_f, mu_f=mu_f, d=d, k=None)
    assert 0.0 <= out.p_miss <= 1.0
    if bool(out.valid):
        assert out.expected_time >= out.expected_time_perfect * (1 - 1e-14)
        assert out.expected_collisions >= 0.0


# ----------------------------------------------------------------------------- spec level
def _khepera_spec(sigma="0.0", count="15"):
    from safetykit.spec import parse_spec

    text = (ROBOTS / "khepera3.yaml").read_text()
    text = text.replace("error: {sigma: 0.0, bias: 0.0}", f"error: {{sigma: {sigma}}}")
    text = text.replace("    count: 15 ", f"    count: {count} ")
    return parse_spec(text, "k3.yaml")


def test_model_for_spec_khepera3():
    # robots/khepera3.yaml through docs/model.md: corrected by default, one mission model each,
    # sensitivities keyed by sensor name, weight-sum warning (E10) in the result.
    spec = _khepera_spec(sigma="0.03")
    result = model.model_for_spec(spec)
    assert result.variant == "corrected" and len(result.missions) == len(spec.missions)
    assert any("0.996" in w for w in result.warnings)
    fused = fusion.resolve(spec)
    assert result.fused_sigma_m == pytest.approx(fused.fused_sigma_m)
    for index, mission in enumerate(result.missions):
        inputs = model.model_inputs_for_spec(spec, "corrected", index, fused)
        out = model.evaluate(inputs, "corrected")
        assert mission.valid and mission.length_m == spec.missions[index].length_m
        assert mission.expected_time_s == pytest.approx(float(out.expected_time))
        assert mission.expected_time_perfect_s == pytest.approx(
            16.8898 * mission.length_m / 3, rel=1e-4
        )
        assert set(mission.sensitivity) == set(spec.sensor_names)
        assert mission.sensitivity["ds3"].time > mission.sensitivity["ds0"].time > 0
    paper = model.model_for_spec(spec, "paper")
    assert paper.variant == "paper"
    assert paper.fused_sigma_m == pytest.approx(fused.raw_fused_sigma_m)


def test_model_for_spec_outside_validity_domain_is_none_with_reasons():
    # docs/model.md validity domain: outside it "values are not silently returned as if usable".
    spec = _khepera_spec(count="100")  # mu_O = 4 / m^2: 1 - pi mu_O R^2 = -0.03
    result = model.model_for_spec(spec)
    for mission in result.missions:
        assert not mission.valid
        assert mission.expected_time_s is None and mission.expected_collisions is None
        assert mission.expected_time_perfect_s is None and mission.sensitivity == {}
        assert any("1 - pi mu_O R^2" in w for w in mission.warnings)
        assert mission.to_dict()["expected_time_s"] is None


def test_model_outputs_for_sigmas_equals_rowwise_model():
    # Brief: many sigma vectors in one call for the Sobol analysis; overrides replace inputs.
    spec = _khepera_spec(sigma="0.01")
    rng = np.random.default_rng(9)
    sigmas = rng.uniform(0.0, 0.05, (64, 9))
    counts = rng.uniform(5, 25, 64)
    out = model.model_outputs_for_sigmas(
        spec, sigmas, mission_index=1, overrides={"mu_O": counts / spec.arena_area}
    )
    assert out.expected_collisions.shape == (64,)
    fused = fusion.resolve(spec)
    rho = fused.correlation.matrix
    for row in (0, 31, 63):
        sigma_f = fusion.fused_sigma(fused.weights_normalised, sigmas[row], rho, "cholesky")
        inputs = dataclasses.replace(
            model.model_inputs_for_spec(spec, "corrected", 1, fused),
            sigma_f=sigma_f,
            mu_O=counts[row] / 25.0,
        )
        single = model.evaluate(inputs, "corrected")
        assert out.expected_collisions[row] == pytest.approx(float(single.expected_collisions))
    with pytest.raises(ValueError, match="cannot override"):
        model.model_outputs_for_sigmas(spec, sigmas, overrides={"sigma_f": 1.0})


def test_the_model_names_what_its_domain_leaves_to_the_simulator():
    """A path-following controller and range-proportional noise are outside the model: its
    warnings say so (the fused sigma holds error.sigma only), with the noise at r_Y,
    a + b r_Y + c r_Y^2, of the responses as declared."""
    assert not simulator_only_warnings(load_spec("khepera3"))
    warehouse = simulator_only_warnings(load_spec("warehouse_amr"))
    assert any(w.startswith("controller.kind: the model describes the reactive") for w in warehouse)
    double3 = load_spec("double3")
    found = [w for w in simulator_only_warnings(double3) if "range-proportional" in w]
    assert len(found) == 1
    r_y = double3.zones.yellow
    sizes = [s.response.a + s.response.b * r_y + s.response.c * r_y**2 for s in double3.sensors]
    assert f"{min(sizes):.3g} to {max(sizes):.3g} m at r_Y" in found[0]
