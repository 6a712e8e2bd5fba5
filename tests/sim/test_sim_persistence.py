"""Persistent sensor errors: ``correlation_time`` > 0 gives an AR(1) error (sim/sensing.py).

Per sensor ``e_t = bias + x_t``, ``x_t = a x_{t-1} + sqrt(1 - a^2) w_t``, ``a = exp(-tau / T)``,
``w_t`` the spec's cross-correlated N(0, Sigma) draws and ``x_0 = w_0``: every cycle is still
N(bias, Sigma) marginally, only the persistence changes. ``correlation_time`` 0 (white noise)
is today's behaviour bit for bit; the engine tests and tests/sim/test_sim_safety.py guard that.

The statistical bounds use Bartlett's large-sample variances for an AR(1) series, at 6
standard errors, so they hold (failure probability below 1e-7 per check) for any seed; the
generators are unseeded on purpose.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from safetykit.sim import reference, sensing
from safetykit.sim.batch import ChunkTask
from safetykit.sim.engine import simulate
from safetykit.sim.params import BLOCK_STEPS, params_from_spec
from safetykit.spec import load_spec

#: Khepera III per-sensor correlation times [s] for the statistics tests: one white sensor,
#: a spread from 1.5 to 30 duty cycles (so the Monte Carlo bounds stay tight).
MIXED_TIMES = (0.05, 0.1, 0.2, 0.5, 0.0, 0.96, 0.1, 0.3, 0.048)

#: The persistent fault of the collision test [s]: see test_persistent_khepera_errors_...
FAULT_TIME = 2.0


def _khepera(sigma: float, times, bias: float = 0.0):
    spec = load_spec("khepera3")
    updates = {}
    for i, t in enumerate(times):
        updates[f"sensors[{i}].error.sigma"] = sigma
        updates[f"sensors[{i}].error.bias"] = bias
        updates[f"sensors[{i}].error.correlation_time"] = float(t)
    return spec.with_values(updates)


def _blocks(params, sigma: float, episodes: int, blocks: int) -> np.ndarray:
    """``(episodes, blocks * BLOCK_STEPS, sensors)`` errors drawn block by block (AR state kept)."""
    streams = [sensing.ErrorStream(np.random.default_rng()) for _ in range(episodes)]
    sig = np.full((episodes, params.n_sensors), sigma)
    return np.concatenate(
        [sensing.error_block(streams, sig, params, BLOCK_STEPS) for _ in range(blocks)], axis=1
    )


def _bartlett_var(a: float, k: int) -> float:
    """Bartlett's ``n Var(r_k)`` for an AR(1) series with coefficient ``a``."""
    a2 = a * a
    if a2 == 0.0:
        return 1.0
    return (1.0 + a2) * (1.0 - a2**k) / (1.0 - a2) - 2.0 * k * a2**k


def test_params_carry_the_ar_coefficient():
    params = params_from_spec(_khepera(0.05, MIXED_TIMES))
    tau = params.tau
    expected = [math.exp(-tau / t) if t > 0 else 0.0 for t in MIXED_TIMES]
    np.testing.assert_allclose(params.ar_coefficient, expected, rtol=1e-15)
    assert np.all(params_from_spec(load_spec("khepera3")).ar_coefficient == 0.0)


@pytest.mark.parametrize("lag", [1, 4, 16])
def test_lag_k_autocorrelation_is_a_to_the_k(lag):
    """Pooled lag-k autocorrelation (known mean) of each sensor matches ``a_i^k``.

    64 episodes x 8 blocks of 256 cycles; bound 6 sqrt(Bartlett variance / n) + 1e-3 (the
    sample-variance denominator's own error, a few 1e-4 here, is inside the margin).
    """
    bias = 0.01
    params = params_from_spec(_khepera(0.05, MIXED_TIMES, bias=bias))
    x = _blocks(params, 0.05, episodes=64, blocks=8) - bias
    num = (x[:, :-lag] * x[:, lag:]).sum(axis=(0, 1))
    den = (x * x).sum(axis=(0, 1))
    r = num / den
    n = x.shape[0] * (x.shape[1] - lag)
    for i, a in enumerate(params.ar_coefficient):
        bound = 6.0 * math.sqrt(_bartlett_var(a, lag) / n) + 1e-3
        assert abs(r[i] - a**lag) <= bound, (i, a, lag, r[i], a**lag, bound)


@pytest.mark.slow
def test_marginal_distribution_stays_n_bias_sigma():
    """Mean bias and variance sigma^2 at every cycle: pooled, at t = 0 and at a block seam.

    Pooled: Var(s^2) / sigma^4 = 2 (1 + a^2) / ((1 - a^2) n) for AR(1). Per cycle over 4000
    independent episodes: Var(s^2) / sigma^4 = 2 / n.
    """
    bias, sigma = -0.02, 0.05
    params = params_from_spec(_khepera(sigma, MIXED_TIMES, bias=bias))
    x = _blocks(params, sigma, episodes=64, blocks=8)
    n = x.shape[0] * x.shape[1]
    a = params.ar_coefficient
    var = ((x - bias) ** 2).mean(axis=(0, 1))
    rel = 6.0 * np.sqrt(2.0 * (1.0 + a * a) / ((1.0 - a * a) * n))
    assert np.all(np.abs(var / sigma**2 - 1.0) <= rel), (var / sigma**2, rel)
    mean_bound = 6.0 * sigma * np.sqrt((1.0 + a) / ((1.0 - a) * n))
    assert np.all(np.abs(x.mean(axis=(0, 1)) - bias) <= mean_bound)
    # Cycle by cycle across episodes: stationary from the first draw and across the seam.
    y = _blocks(params, sigma, episodes=4000, blocks=2)
    for t in (0, BLOCK_STEPS - 1, BLOCK_STEPS, 2 * BLOCK_STEPS - 1):
        v = ((y[:, t] - bias) ** 2).mean(axis=0)
        assert np.all(np.abs(v / sigma**2 - 1.0) <= 6.0 * math.sqrt(2.0 / 4000)), (t, v)


def test_a_shared_correlation_time_keeps_the_cross_correlation():
    """All sensors at one time constant: the sample correlation is the spec's matrix.

    Bound per entry: 6 (1 - rho^2) sqrt((1 + a^2) / ((1 - a^2) n)) + 1e-3.
    """
    params = params_from_spec(_khepera(0.03, [0.1] * 9))
    x = _blocks(params, 0.03, episodes=64, blocks=4)
    sample = np.corrcoef(x.reshape(-1, params.n_sensors), rowvar=False)
    rho, a = params.correlation, float(params.ar_coefficient[0])
    n = x.shape[0] * x.shape[1]
    bound = 6.0 * (1.0 - rho**2) * math.sqrt((1 + a * a) / ((1 - a * a) * n)) + 1e-3
    assert np.all(np.abs(sample - rho) <= bound)


def test_blocks_continue_one_process():
    """Four blocks with the AR state carried equal one long draw from the same stream."""
    params = params_from_spec(_khepera(0.05, MIXED_TIMES, bias=0.01))
    seed = np.random.SeedSequence().entropy
    sig = np.full((2, params.n_sensors), 0.05)
    streams = [sensing.ErrorStream(np.random.default_rng([seed, i])) for i in range(2)]
    pieces = [sensing.error_block(streams, sig, params, 64) for _ in range(4)]
    whole = sensing.error_block(
        [sensing.ErrorStream(np.random.default_rng([seed, i])) for i in range(2)], sig, params, 256
    )
    np.testing.assert_allclose(np.concatenate(pieces, axis=1), whole, rtol=0, atol=1e-15)


def test_white_noise_is_unchanged_by_the_stream_wrapper():
    """correlation_time 0: an ErrorStream draws exactly what fusion.sample_errors draws."""
    params = params_from_spec(load_spec("khepera3"))
    sig = np.full((1, params.n_sensors), 0.05)
    wrapped = sensing.error_block([sensing.ErrorStream(np.random.default_rng(4))], sig, params, 99)
    bare = sensing.error_block([np.random.default_rng(4)], sig, params, 99)
    np.testing.assert_array_equal(wrapped, bare)


@pytest.mark.slow
def test_persistent_results_match_the_reference_and_ignore_chunking_and_sigmas_override():
    """Same episodes whatever the chunk size, and the reference stepping's; ``sigmas=``
    overrides still apply."""
    spec = _khepera(0.05, MIXED_TIMES)
    kw = dict(seed=9, episodes=24, missions=(0,), keep_trajectories=0, workers=1)
    ref = simulate(spec, chunk_episodes=24, **kw).missions[0]
    for chunk in (5, 7):
        other = simulate(spec, chunk_episodes=chunk, **kw).missions[0]
        np.testing.assert_array_equal(other.collisions, ref.collisions)
        assert other.time_mean_s == ref.time_mean_s
    slow = reference.run_chunk(ChunkTask(params_from_spec(spec), 0, 9, np.arange(4), None))
    np.testing.assert_array_equal(slow.collisions, ref.collisions[:4])
    np.testing.assert_array_equal(slow.steps * spec.duty_cycle, ref.times_s[:4])
    # The override replaces the spec's sigmas (here with the same values) ...
    same = simulate(spec, sigmas=np.full((24, 9), 0.05), **kw).missions[0]
    np.testing.assert_array_equal(same.collisions, ref.collisions)
    assert same.time_mean_s == ref.time_mean_s
    # ... and zero sigmas are perfect sensing, whatever the correlation times.
    zero = simulate(spec, sigmas=np.zeros((24, 9)), **kw).missions[0]
    perfect = simulate(load_spec("khepera3"), **kw).missions[0]
    np.testing.assert_array_equal(zero.collisions, perfect.collisions)
    assert zero.time_mean_s == perfect.time_mean_s


@pytest.mark.slow
def test_persistent_khepera_errors_cause_collisions():
    """Khepera III, sigma = 0.05 m on all nine IR sensors, correlation time 2 s: collisions.

    White noise at this sigma (tests/sim/test_sim_safety.py) only costs time: a low reading
    lasts one cycle, puts the robot in the red zone, and it backs up. A persistent fault
    does what the closed-form model assumes, one error draw per obstacle encounter: the
    yellow band (0.06 m) is crossed in about 0.3 s at 0.21 m/s, over which a 2 s error keeps
    a correlation of exp(-0.3 / 2) = 0.86, while a 17 s traversal still sees nearly
    independent errors from one encounter to the next. A sensor reading long then lets the
    robot into the red zone: the mean collision count (about 0.12; the model predicts
    0.081) exceeds 0.05 and the perfect-sensing level by more than 3 standard errors of
    the difference (1000 episodes, about 6 standard errors of margin on either check).
    """
    n = 1000
    kw = dict(seed=2, episodes=n, missions=(0,), keep_trajectories=0)
    perfect = simulate(load_spec("khepera3"), **kw).missions[0]
    faulty = simulate(_khepera(0.05, [FAULT_TIME] * 9), **kw).missions[0]
    c0, c1 = perfect.collisions.astype(float), faulty.collisions.astype(float)
    m0, m1 = c0.mean(), c1.mean()
    se = math.hypot(c0.std(ddof=1), c1.std(ddof=1)) / math.sqrt(n)
    assert m1 > 0.05, (m0, m1)
    assert m1 - m0 > 3.0 * se, (m0, m1, se)
