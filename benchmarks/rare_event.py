"""Subset simulation against crude Monte Carlo on the linear limit state (docs/rare-events.md).

Run on demand (not part of the test suite)::

    python benchmarks/rare_event.py               # beta 2, 4, 4.265; about 15 s
    python benchmarks/rare_event.py --repeats 50  # adds the empirical CoV over 50 seeds

``g(u) = beta - a.u / |a|`` in 100 standard-normal dimensions, ``P(g <= 0) = Phi(-beta)``.
For each beta: one subset simulation (``N = 2000`` per level, ``p0 = 0.1``), then crude Monte
Carlo with the number of draws that gives the same CoV, ``n = (1 - p) / (p cov^2)``. The
performance function here costs next to nothing, so wall time is the estimators' own
overhead; with the simulator as ``g`` it scales with the evaluations column.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from scipy.stats import norm

from safetykit.rare import crude_monte_carlo, subset_simulation

DIM = 100
BETAS = (2.0, 4.0, -float(norm.ppf(1e-5)))


def linear(beta: float):
    direction = np.full(DIM, 1.0 / math.sqrt(DIM))
    return lambda u: beta - u @ direction


def timed(run):
    start = time.perf_counter()
    result = run()
    return result, time.perf_counter() - start


def row(name: str, beta: float, result, wall: float) -> str:
    low, high = result.ci95
    return (f"{name:<8} {beta:6.3f} {norm.cdf(-beta):10.3e} {result.probability:10.3e} "
            f"{result.cov:6.3f} [{low:9.3e}, {high:9.3e}] {result.evaluations:>10,d} "
            f"{wall:8.2f}")  # fmt: skip


def empirical(beta: float, repeats: int) -> str:
    """Mean reported CoV against the spread of ``repeats`` independent estimates."""
    runs = [subset_simulation(linear(beta), DIM, np.random.default_rng(s)) for s in range(repeats)]
    estimates = np.array([r.probability for r in runs])
    cov = float(np.mean([r.cov for r in runs]))
    spread = float(estimates.std(ddof=1) / estimates.mean())
    p = float(norm.cdf(-beta))
    fraction = np.mean([r.evaluations for r in runs]) * p * spread**2 / (1 - p)
    return (f"beta {beta:.3f}: mean estimate / exact {estimates.mean() / p:.3f}, reported CoV "
            f"{cov:.3f}, empirical CoV {spread:.3f}, crude fraction at the empirical CoV "
            f"{fraction:.2%}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=0, help="seeds for the empirical CoV")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(f"{'method':<8} {'beta':>6} {'exact p':>10} {'estimate':>10} {'CoV':>6} "
          f"{'95 % CI':^24} {'evals':>10} {'wall s':>8}")  # fmt: skip
    for beta in BETAS:
        rng = np.random.default_rng(args.seed)
        subset, wall = timed(lambda: subset_simulation(linear(beta), DIM, rng))  # noqa: B023
        p = float(norm.cdf(-beta))
        n_crude = math.ceil((1 - p) / (p * subset.cov**2))
        crude, crude_wall = timed(
            lambda: crude_monte_carlo(linear(beta), DIM, n_crude, np.random.default_rng(1))  # noqa: B023
        )
        print(row("subset", beta, subset, wall))
        print(row("crude", beta, crude, crude_wall))
        print(f"{'':<8} subset evaluations / crude for the same CoV: "
              f"{subset.evaluations / n_crude:.2%}")  # fmt: skip
    for beta in BETAS if args.repeats > 1 else ():
        print(empirical(beta, args.repeats))


if __name__ == "__main__":
    main()
