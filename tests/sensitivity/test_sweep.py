"""The fused-sigma sweep (safetykit.sensitivity.sweep): the pipeline's curves for the report.

Sources of truth: docs/model.md (Pr(miss) = 1 - Phi(b_Y / sigma_f) for unbiased errors, E[T] = T0
at Pr(miss) = 0, E[CC] growing with Pr(miss)) and the spec's own model result at its sigmas.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from safetykit.model import fusion, model_for_spec
from safetykit.sensitivity.sweep import (
    MODEL_POINTS,
    SIM_POINTS,
    TOP_OVER_BAND,
    sigma_profile,
    sigma_sweep,
)
from safetykit.spec import load_spec


@pytest.fixture(scope="module")
def khepera():
    return load_spec("khepera3")


def sweep_of(spec, variant="corrected", **kwargs):
    return sigma_sweep(
        spec,
        fused=fusion.resolve(spec),
        variant=variant,
        seed=0,
        with_simulation=kwargs.pop("with_simulation", False),
        quick=kwargs.pop("quick", True),
        **kwargs,
    )


def test_grid_runs_from_zero_to_one_and_a_half_yellow_bands(khepera):
    result = sweep_of(khepera)
    grid = np.asarray(result.fused_sigma_m)
    assert grid.shape == (MODEL_POINTS,)
    assert grid[0] == 0.0
    assert grid[-1] == pytest.approx(TOP_OVER_BAND * khepera.yellow_band)  # 0.09 m
    assert np.all(np.diff(grid) > 0)
    assert result.profile_source == "uniform"  # Khepera III's sigmas are all zero
    assert result.sim_fused_sigma_m is None and result.missions[0].sim_time_mean_s is None


def test_fused_sigma_is_the_scaled_profile_through_the_fusion(khepera):
    result = sweep_of(khepera)
    fused = fusion.resolve(khepera)
    profile = np.asarray(result.sigma_profile)
    for scale, sigma in zip(result.scale, result.fused_sigma_m, strict=True):
        direct = fusion.fused_sigma(
            fused.weights_normalised, scale * profile, fused.correlation.matrix, "cholesky"
        )
        assert sigma == pytest.approx(float(direct), abs=1e-15)


def test_miss_probability_follows_the_normal_tail(khepera):
    result = sweep_of(khepera)
    b_y = khepera.yellow_band
    for sigma, p in zip(result.fused_sigma_m[1:], result.missions[0].p_miss[1:], strict=True):
        assert p == pytest.approx(stats.norm.sf(b_y / sigma), rel=1e-9)
    assert result.missions[0].p_miss[0] == 0.0
    assert result.missions[0].p_miss[-1] == pytest.approx(stats.norm.sf(1 / 1.5))  # 0.2525


def test_curves_start_at_the_perfect_sensing_model_and_grow(khepera):
    result = sweep_of(khepera)
    model = model_for_spec(khepera, "corrected")
    for mission, reference in zip(result.missions, model.missions, strict=True):
        assert mission.length_m == reference.length_m
        assert mission.expected_time_s[0] == pytest.approx(reference.expected_time_s)
        assert mission.expected_collisions[0] == 0.0
        assert np.all(np.diff(mission.expected_time_s) >= 0)
        assert np.all(np.diff(mission.expected_collisions) >= 0)
        assert mission.expected_collisions[-1] > 0.1


def test_paper_variant_uses_raw_weights(khepera):
    result = sweep_of(khepera, "paper")
    fused = fusion.resolve(khepera)
    assert result.variant == "paper"
    assert result.spec_fused_sigma_m == fused.raw_fused_sigma_m
    model = model_for_spec(khepera, "paper")
    assert result.missions[0].expected_time_s[0] == pytest.approx(model.missions[0].expected_time_s)


def test_a_spec_with_sigmas_is_swept_along_its_own_profile(khepera):
    noisy = khepera.with_values({"sensors[3].error.sigma": 0.02, "sensors[4].error.sigma": 0.01})
    profile, source = sigma_profile(noisy)
    assert source == "spec" and profile[3] == 0.02 and profile[0] == 0.0
    result = sweep_of(noisy)
    assert result.profile_source == "spec"
    fused = fusion.resolve(noisy)
    assert result.spec_fused_sigma_m == fused.fused_sigma_m
    # The spec's own operating point lies on the line through the grid.
    ratio = np.asarray(result.fused_sigma_m[1:]) / np.asarray(result.scale[1:])
    assert ratio == pytest.approx(fused.fused_sigma_m)


def test_correlation_matrix_is_recorded_as_used(khepera):
    result = sweep_of(khepera)
    rho = fusion.resolve(khepera).correlation.matrix
    assert np.array_equal(np.asarray(result.correlation), rho)
    assert result.correlation[0][1] == 0.8  # the paper's circulant row
    assert result.correlation_min_eigenvalue == pytest.approx(0.0566, abs=1e-4)
    assert result.sensor_names == khepera.sensor_names


def test_sweep_outside_the_validity_domain_gives_none(khepera):
    crowded = khepera.with_values({"environment.obstacles.count": 120})  # 1 - pi mu_O R^2 < 0
    result = sweep_of(crowded)
    assert all(t is None for t in result.missions[0].expected_time_s)
    assert all(c is None for c in result.missions[0].expected_collisions)


def test_to_dict_is_json_ready(khepera):
    import json

    data = sweep_of(khepera).to_dict()
    assert len(data["fused_sigma_m"]) == MODEL_POINTS
    assert data["missions"][0]["sim_time_mean_s"] is None
    json.dumps(data)  # tuples are fine for json; no numpy scalars inside


@pytest.mark.slow
def test_simulated_points_when_the_simulator_is_available(khepera):
    sim = pytest.importorskip("safetykit.sim")
    if not hasattr(sim, "simulate"):
        pytest.skip("the simulator has not landed yet")
    result = sweep_of(khepera, with_simulation=True, quick=True)
    mission = result.missions[0]
    assert len(result.sim_fused_sigma_m) == SIM_POINTS
    assert result.sim_fused_sigma_m[0] == 0.0
    assert result.sim_fused_sigma_m[-1] == pytest.approx(result.fused_sigma_m[-1])
    for mean, (low, high) in zip(mission.sim_time_mean_s, mission.sim_time_ci95, strict=True):
        assert low <= mean <= high and math.isfinite(mean)
    for mean, (low, high) in zip(
        mission.sim_collisions_mean, mission.sim_collisions_ci95, strict=True
    ):
        assert low <= mean <= high
    assert all(0.0 <= s <= 1.0 for s in mission.sim_success_rate)
    # Noisier sensors see phantom and missed obstacles: fewer episodes reach the goal at the
    # top of the sweep than with perfect sensing (Khepera III: about 0.95 against 0.35).
    assert mission.sim_success_rate[-1] < mission.sim_success_rate[0] - 0.2
    assert result.missions[1].sim_time_mean_s is None  # only the first mission is simulated
