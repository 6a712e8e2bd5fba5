"""The power of ``episodes_needed``: the old rule against the new (docs/results.md, "Episodes
needed").

Run on demand (not part of the test suite; a few seconds)::

    python benchmarks/episodes_power.py

For the rows a quick Khepera III run leaves undecided (no collision in 200 episodes against
``collisions_per_km <= 2`` on the 3 m and 4 m missions; 195 of 200 successes against
``success_rate >= 0.95``) it prints the episodes per mission each rule asks for and the
probability that a fresh run of that many episodes passes the row if the true value were
the planning alternative (half the limit of a maximum; for a minimum the midpoint of the
limit and 1), computed exactly from the row's own bound (binomial sums over the counts), and
checked by a Monte Carlo of fresh runs judged by the row itself.

The old rule: the smallest n at which the bounds *at the observed estimate* would decide. For
zero collisions that is ``ceil(-ln(1 - c) / (L d))`` of the exact Poisson bound, and a fresh
run passes it only with no collision at all: ``exp(-n d L / 2)``, 0.22 at the alternative.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
from scipy import stats

from safetykit.judge.criteria import (
    POWER,
    alternative,
    collision_power_at,
    simulation_rows,
    smallest_powered_n,
    success_power_at,
)
from safetykit.judge.intervals import clopper_pearson_lower, poisson_upper
from safetykit.results import MissionSimulation
from safetykit.spec import load_spec

C = 0.95
RUNS = 400


def old_collisions_n(limit: float, length_m: float) -> int:
    """The old rule for zero observed collisions: Poisson bound at the observed zero rate."""
    return math.ceil(-math.log(1 - C) / (limit * length_m / 1000))


def old_collisions_power(n: int, limit: float, length_m: float) -> float:
    """P(old Poisson bound of N collisions in n d meets L | true rate L / 2), N Poisson."""
    km = n * length_m / 1000
    k = np.arange(0, 200)
    passing = np.array([poisson_upper(int(j), C) / km <= limit for j in k])
    return float(stats.poisson.pmf(k, km * limit / 2)[passing].sum())


def old_success_n(rate: float, limit: float) -> int:
    """The old rule: the smallest n whose Clopper-Pearson lower bound of ``rate n`` meets it."""
    n = 2
    while clopper_pearson_lower(rate * n, n, C) < limit:
        n += 1
    return n


def _mission(length_m: float, collisions: np.ndarray, successes: int) -> MissionSimulation:
    n = collisions.size
    return MissionSimulation(
        length_m=length_m,
        episodes=n,
        successes=successes,
        timeouts=n - successes,
        time_mean_s=1.0,
        time_ci95=None,
        collisions_mean=float(collisions.mean()),
        collisions_ci95=(0.0, 0.0),
        collisions_total=int(collisions.sum()),
        collisions_per_km=float(collisions.sum() / (n * length_m / 1000)),
        distance_total_m=n * length_m,
        success_rate=successes / n,
        contacts_total=0,
        min_clearance_m=0.0,
        timeout_s=1.0,
        times_s=np.ones(n),
        collisions=collisions,
        success=np.arange(n) < successes,
        travelled_m=np.full(n, length_m),
    )


def monte_carlo(spec, length_m: float, n: int, rng, *, p_collide=0.0, p_success=1.0) -> float:
    """Share of ``RUNS`` fresh runs of ``n`` episodes whose simulator row passes."""
    passed = 0
    for _ in range(RUNS):
        collisions = (rng.random(n) < p_collide).astype(np.int64)
        successes = int(rng.binomial(n, p_success))
        sim = SimpleNamespace(missions=[_mission(length_m, collisions, successes)], seed=0)
        (row,) = simulation_rows(spec, sim, rng)
        passed += row.status == "pass"
    return passed / RUNS


def main() -> None:
    rng = np.random.default_rng(1)
    base = load_spec("khepera3")
    print(f"power target {POWER:.0%}, confidence {C:.0%}, Monte Carlo {RUNS} fresh runs")
    print(f"{'row':44s} {'old n':>7s} {'old power':>9s} {'new n':>7s} {'new power':>9s} {'MC':>6s}")
    limit = 2.0
    for length in (3.0, 4.0):
        spec = base.with_values(
            {
                "missions": [{"length": length}],
                "acceptance": [{"metric": "collisions_per_km", "max": limit}],
            }
        )
        old = old_collisions_n(limit, length)
        truth = alternative("collisions_per_km", "max", limit)
        power = collision_power_at("max", limit, C, truth, length, 1.0, 0.0)
        new = smallest_powered_n(power)
        assert new is not None
        mc = monte_carlo(spec, length, new, rng, p_collide=truth * length / 1000)
        name = f"collisions_per_km <= 2, 0 in 200, {length:g} m"
        print(
            f"{name:44s} {old:7d} {old_collisions_power(old, limit, length):9.3f} "
            f"{new:7d} {power(new):9.3f} {mc:6.3f}"
        )
    spec = base.with_values(
        {"missions": [{"length": 4.0}], "acceptance": [{"metric": "success_rate", "min": 0.95}]}
    )
    truth = alternative("success_rate", "min", 0.95)
    power = success_power_at("min", 0.95, C, truth)
    old = old_success_n(195 / 200, 0.95)
    new = smallest_powered_n(power)
    assert new is not None
    mc = monte_carlo(spec, 4.0, new, rng, p_success=truth)
    name = "success_rate >= 0.95, 195/200"
    print(f"{name:44s} {old:7d} {power(old):9.3f} {new:7d} {power(new):9.3f} {mc:6.3f}")


if __name__ == "__main__":
    main()
