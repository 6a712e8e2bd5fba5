"""Importance sampling of the persistent sensor errors on the simulator
(docs/rare-events.md, "Calibration errors"; safetykit.rare.simulator).

Source of truth: crude Monte Carlo on the production path of the same spec variant (a
Khepera III whose every sensor carries an error that outlasts the mission, correlation time
10^4 s, and no IR table noise), compared at a rate crude Monte Carlo resolves in seconds;
bounds are four combined standard errors wide.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from safetykit.errors import OptionError
from safetykit.rare.simulator import (
    EpisodePerformance,
    collision_rate,
    lasting_errors,
    latent_blocks,
    persistent_starts,
)
from safetykit.sim import simulate
from safetykit.sim.params import params_from_spec
from safetykit.spec import builtin_robots, load_spec
from safetykit.spec.yamlsafe import parse_yaml

SIGMA = 0.05


def calibrated_khepera(sigma: float = SIGMA, correlation_time: float = 1e4) -> dict:
    """Khepera III, 5 boxes, every sensor with an error N(0, sigma^2) that lasts the whole
    mission (a calibration error), the IR table's own noise off."""
    data = parse_yaml(builtin_robots()["khepera3"].read_text()).data
    for sensor in data["sensors"]:
        sensor["error"] = {"sigma": sigma, "bias": 0.0, "correlation_time": correlation_time}
        sensor["response"]["table"] = [[d, v, 0.0] for d, v, _ in sensor["response"]["table"]]
    data["environment"]["obstacles"]["count"] = 5
    return data


@pytest.fixture(scope="module")
def calibrated():
    spec = load_spec(calibrated_khepera())
    return spec, EpisodePerformance(params_from_spec(spec), 0, "numba")


def test_the_starts_are_row_0_of_the_noise_and_a_block_of_their_own(calibrated):
    _, g = calibrated
    layout = g.layout
    # Every sensor's error outlasts the mission (10^4 s against a 71 s timeout); 1 s does not.
    np.testing.assert_array_equal(lasting_errors(g.params, 0), np.arange(9))
    short = params_from_spec(load_spec(calibrated_khepera(correlation_time=1.0)))
    assert lasting_errors(short, 0).size == 0
    lo, _ = layout.span("noise")
    starts = persistent_starts(layout, np.arange(9))
    np.testing.assert_array_equal(starts, lo + np.arange(9))
    world, own, rest = latent_blocks(layout, np.arange(9))
    np.testing.assert_array_equal(own, starts)
    assert np.intersect1d(rest, starts).size == 0
    np.testing.assert_array_equal(np.sort(np.concatenate([world, own, rest])),
                                  np.arange(layout.dim))  # fmt: skip


def test_the_starts_carry_the_error_through_the_episode(calibrated):
    """Shifting only the 9 starts by +3 (every sensor reading 15 cm long for the whole
    mission, beyond the 8.6 cm yellow zone) makes collisions common; the same episodes
    unshifted collide far less: the mechanism the importance sampler relies on."""
    _, g = calibrated
    u = np.random.default_rng(4).standard_normal((64, g.layout.dim))
    shifted = u.copy()
    shifted[:, persistent_starts(g.layout, np.arange(9))] += 3.0
    base, long = np.mean(g(u) <= 0), np.mean(g(shifted) <= 0)
    assert long > base + 0.3, (base, long)


def test_importance_sampling_agrees_with_crude_monte_carlo(calibrated):
    spec, _ = calibrated
    run = collision_rate(spec, seed=0, n_per_level=200, method="importance_sampling", workers=1)
    r = run.result
    assert r.method == "importance_sampling" and r.converged, r.reason
    crude = simulate(spec, seed=1, episodes=3000, missions=(0,), workers=1, keep_trajectories=0)
    k = int(np.sum(crude.missions[0].collisions > 0))
    p = k / 3000
    se_crude, se_is = math.sqrt(p * (1 - p) / 3000), r.cov * r.probability
    assert abs(r.probability - p) < 4 * math.hypot(se_crude, se_is), (r.probability, p)
    # The weighted failures give collisions per collision (at least one) and per km.
    assert run.collisions_given_collision >= 1.0 and 0 < run.rerun_evaluations <= 200
    assert run.collisions_per_km == pytest.approx(
        r.probability * run.collisions_given_collision / (run.length_m / 1000)
    )
    again = collision_rate(spec, seed=0, n_per_level=200, method="importance_sampling", workers=2)
    assert again.result == r


def test_importance_sampling_needs_a_persistent_error():
    data = calibrated_khepera(correlation_time=0.0)
    with pytest.raises(OptionError, match="outlast the mission"):
        collision_rate(load_spec(data), seed=0, method="importance_sampling", workers=1)
    with pytest.raises(OptionError, match="method"):
        collision_rate(load_spec(data), seed=0, method="cross_entropy", workers=1)


def test_auto_falls_back_to_subset_simulation_and_says_why(calibrated):
    """``auto`` picks importance sampling for lasting errors; one that cannot converge
    (a single level here) gives way to subset simulation, whose entry says why and counts
    both runs' episodes."""
    from types import SimpleNamespace

    from safetykit.report.rare_section import rare_event

    spec, _ = calibrated
    run = collision_rate(spec, seed=3, n_per_level=40, max_levels=1, workers=1)
    assert run.result.method == "subset_simulation"
    assert run.fallback.startswith("importance sampling not converged (max_levels=1")
    # 40 draws of the one cross-entropy level, 80 of its final stage, 40 of subset level 0.
    assert run.result.evaluations == 40 + 80 + 40
    entry = run.to_dict()
    assert entry["fallback"] == run.fallback and entry["method"] == "subset_simulation"
    block = rare_event(SimpleNamespace(rare_event=(run,), simulation=None))
    assert block["rows"][0]["method"] == "subset simulation"
    assert block["fallbacks"] == [f"mission 1: {run.fallback}"]
    # An importance-sampling entry names its method; an unconverged one gets its own note.
    direct = collision_rate(spec, seed=3, n_per_level=40, max_levels=1, workers=1,
                            method="importance_sampling")  # fmt: skip
    assert direct.result.method == "importance_sampling" and not direct.converged
    assert direct.to_dict()["note"].startswith("not converged: importance sampling")
    assert (
        rare_event(SimpleNamespace(rare_event=(direct,), simulation=None))["rows"][0]["method"]
        == "importance sampling"
    )
