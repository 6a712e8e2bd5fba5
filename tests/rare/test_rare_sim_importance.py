"""Importance sampling of the persistent sensor errors on the simulator
(docs/rare-events.md, "Calibration errors"; safetykit.rare.simulator).

Source of truth: crude Monte Carlo on the production path of the same spec variant (a
Khepera III on a fixed site whose every sensor carries an error that outlasts the mission,
correlation time 10^4 s, and no IR table noise), compared at a rate crude Monte Carlo
resolves in seconds; bounds are four combined standard errors wide.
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
from safetykit.sim.params import params_from_spec
from safetykit.spec import builtin_robots, load_spec
from safetykit.spec.yamlsafe import parse_yaml

SIGMA = 0.03
#: Crude Monte Carlo of that variant at SIGMA: 181 collisions in 100,000 production episodes
#: (`benchmarks/rare_event.py --simulator --case calibration --sigma 0.03 --crude-only
#: --crude 100000 --seed 0`), the exact binomial 95 % interval [1.56e-3, 2.09e-3].
CRUDE = (181, 100_000)


def calibrated_khepera(sigma: float = SIGMA, correlation_time: float = 1e4) -> dict:
    """Khepera III on a fixed site (no random obstacles; four racks, one route: the case of
    docs/rare-events.md, "Calibration errors"), every sensor with an error N(0, sigma^2)
    that lasts the whole mission, the IR table's own noise off."""
    data = parse_yaml(builtin_robots()["khepera3"].read_text()).data
    for sensor in data["sensors"]:
        sensor["error"] = {"sigma": sigma, "bias": 0.0, "correlation_time": correlation_time}
        sensor["response"]["table"] = [[d, v, 0.0] for d, v, _ in sensor["response"]["table"]]
    data["environment"]["obstacles"]["count"] = 0
    racks = {
        "door_s": (1.3, 0.4, 1.7, 0.84),
        "door_n": (1.3, 1.16, 1.7, 1.6),
        "corner": (2.05, 1.2, 2.45, 1.6),
        "side": (2.78, 1.9, 3.18, 2.3),
    }
    data["environment"]["polygons"] = [
        {"name": name, "kind": "rack", "points": [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]}
        for name, (x0, y0, x1, y1) in racks.items()
    ]
    data["missions"] = [{"waypoints": [[0.6, 1.0], [2.6, 1.0], [2.6, 2.6]]}]
    return data


@pytest.fixture(scope="module")
def calibrated():
    spec = load_spec(calibrated_khepera())
    return spec, EpisodePerformance(params_from_spec(spec), 0)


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
    # A fixed site has no world sections: the starts, then the per-step draws.
    own, rest = latent_blocks(layout, np.arange(9))
    np.testing.assert_array_equal(own, starts)
    assert np.intersect1d(rest, starts).size == 0
    np.testing.assert_array_equal(np.sort(np.concatenate([own, rest])), np.arange(layout.dim))


@pytest.mark.slow
def test_the_starts_carry_the_error_through_the_episode(calibrated):
    """Shifting only the 9 starts towards either failure region (docs/rare-events.md, "Why
    a mixture": the front and right sensors reading long, the left ones short, or the
    mirror image) turns 64 safe episodes into mostly collisions (44 and 43 of 64 measured):
    the mechanism the importance sampler relies on. A uniform shift (all reading 9 cm long)
    does not: what matters is the difference between the sides."""
    _, g = calibrated
    u = np.random.default_rng(4).standard_normal((64, g.layout.dim))
    starts = persistent_starts(g.layout, np.arange(9))
    assert np.mean(g(u) <= 0) < 0.05
    for side in ([-1, -2, 1, 1.5, 2, 1.5, 0, 0, 0], [1.5, 2.5, 0.5, -1, -1.5, -0.5, -1.5, 0, 0]):
        shifted = u.copy()
        shifted[:, starts] += np.array(side)
        assert np.mean(g(shifted) <= 0) > 0.4


@pytest.mark.slow
def test_importance_sampling_agrees_with_crude_monte_carlo(calibrated):
    """At 1.8e-3 per episode: within four combined standard errors of 100,000 crude
    episodes (CRUDE), at a few thousand episodes (docs: five seeds 1.70e-3 to 1.96e-3)."""
    spec, _ = calibrated
    run = collision_rate(spec, seed=0, method="importance_sampling", workers=2)
    r = run.result
    assert r.method == "importance_sampling" and r.converged, r.reason
    k, n = CRUDE
    p = k / n
    se_crude, se_is = math.sqrt(p * (1 - p) / n), r.cov * r.probability
    assert abs(r.probability - p) < 4 * math.hypot(se_crude, se_is), (r.probability, p)
    # A moderate rate saves less than a small one: under 10 % of crude for the same CoV.
    assert r.cov < 0.2 and r.evaluations < 0.1 * (1 - p) / (p * r.cov**2)
    # The weighted failures give collisions per collision (at least one) and per km.
    assert run.collisions_given_collision >= 1.0 and 0 < run.rerun_evaluations <= 200
    assert run.collisions_per_km == pytest.approx(
        r.probability * run.collisions_given_collision / (run.length_m / 1000)
    )


@pytest.mark.slow
def test_importance_sampling_is_deterministic_whatever_the_executor(calibrated):
    spec, _ = calibrated
    kwargs = {"seed": 5, "n_per_level": 100, "max_levels": 2, "method": "importance_sampling"}
    one, two = collision_rate(spec, workers=1, **kwargs), collision_rate(spec, workers=2, **kwargs)
    # Two levels cannot reach 0 at 1.8e-3 with an elite share of 0.2 (0.2^2 = 0.04): the run
    # stops there, without the final stage.
    assert one.result == two.result and one.result.evaluations == 100 * 2
    assert not one.converged and one.result.reason.startswith("max_levels=2")


def test_importance_sampling_needs_a_persistent_error():
    data = calibrated_khepera(correlation_time=0.0)
    with pytest.raises(OptionError, match="outlast the mission"):
        collision_rate(load_spec(data), seed=0, method="importance_sampling", workers=1)
    with pytest.raises(OptionError, match="method"):
        collision_rate(load_spec(data), seed=0, method="cross_entropy", workers=1)


@pytest.mark.slow
def test_auto_falls_back_to_subset_simulation_and_says_why(calibrated):
    """``auto`` picks importance sampling for lasting errors; one that cannot converge
    (a single level here) gives way to subset simulation, whose entry says why and counts
    both runs' episodes."""
    from types import SimpleNamespace

    from safetykit.report.context import rare_event

    spec, _ = calibrated
    run = collision_rate(spec, seed=3, n_per_level=40, max_levels=1, workers=1)
    assert run.result.method == "subset_simulation"
    assert run.fallback.startswith("importance sampling not converged (max_levels=1")
    # 40 draws of the one cross-entropy level (no final stage after levels that stopped above
    # 0: its draws could not make the run converge), then 40 of subset level 0.
    assert run.result.evaluations == 40 + 40
    entry = run.to_dict()
    assert entry["fallback"] == run.fallback and entry["method"] == "subset_simulation"
    block = rare_event(SimpleNamespace(rare_event=(run,), simulation=None))
    assert block["rows"][0]["method"] == "subset simulation"
    assert block["fallbacks"] == [f"mission 1: {run.fallback}"]
    # An importance-sampling entry names its method; an unconverged one gets its own note.
    direct = collision_rate(
        spec, seed=3, n_per_level=40, max_levels=1, workers=1, method="importance_sampling"
    )
    assert direct.result.method == "importance_sampling" and not direct.converged
    assert direct.to_dict()["note"].startswith("not converged: importance sampling")
    assert (
        rare_event(SimpleNamespace(rare_event=(direct,), simulation=None))["rows"][0]["method"]
        == "importance sampling"
    )
