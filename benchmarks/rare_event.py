"""Rare-event estimators against crude Monte Carlo and closed forms (docs/rare-events.md).

Run on demand (not part of the test suite)::

    python benchmarks/rare_event.py               # beta 2, 4, 4.265; about 15 s
    python benchmarks/rare_event.py --repeats 50  # adds the empirical CoV over 50 seeds
    python benchmarks/rare_event.py --simulator   # the simulator checks (minutes, see below)
    python benchmarks/rare_event.py --simulator --crude 0  # without the 100,000 crude episodes
    python benchmarks/rare_event.py --importance  # importance sampling, split limit state

``--simulator --case calibration --method importance_sampling``: the fixed site with a
calibration error (:data:`CALIBRATION`, about 1.5e-5 collisions per episode), by importance
sampling of the errors' starts; ``--crude 2000000`` adds the crude reference (about an
hour on two cores).

``--simulator --case site``: the same robot on a fixed site (:func:`khepera_site`: racks and
route fixed, no random obstacles), so only the sensing is random. ``--sensitivity`` prints,
instead of a run, how far one sampler step moves ``g`` in each section of the latent point.

``--simulator``: a Khepera III (robots/khepera3.yaml, mission 0, 3 m) with a persistent
sensor error on every sensor: (a) :data:`MODERATE` (about 1e-2 collisions per episode),
subset simulation against ``--crude`` production-path episodes; (b) :data:`SMALL` (fewer
obstacles, less error: about 1e-5), subset simulation only, with the crude episodes the same
CoV would need, ``(1 - p) / (p cov^2)``, computed, not run.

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
    return (
        f"{name:<8} {beta:6.3f} {norm.cdf(-beta):10.3e} {result.probability:10.3e} "
        f"{result.cov:6.3f} [{low:9.3e}, {high:9.3e}] {result.evaluations:>10,d} "
        f"{wall:8.2f}"
    )


def split_limit_state(beta: float, c: float):
    """``beta - (c z + sqrt(1 - c^2) w)``: ``z`` a unit combination of the first 5
    coordinates (the shifted ones), ``w`` of the other 95; ``P(g <= 0) = Phi(-beta)``."""
    zd = np.linspace(1.0, 3.0, 5) / np.linalg.norm(np.linspace(1.0, 3.0, 5))
    wd = np.ones(DIM - 5) / math.sqrt(DIM - 5)
    return lambda u: beta - (c * (u[:, :5] @ zd) + math.sqrt(1 - c * c) * (u[:, 5:] @ wd))


def importance_table(repeats: int) -> None:
    """Importance sampling of the 5 coordinates of :func:`split_limit_state` at p = 1e-5."""
    from safetykit.rare import importance_sampling

    beta = BETAS[2]
    p = float(norm.cdf(-beta))
    print(
        f"{'c':>5} {'converged':>9} {'mean/exact':>10} {'emp CoV':>8} {'rep CoV':>8} "
        f"{'covers':>6} {'evals':>7} {'crude fraction':>14}"
    )
    for c in (1.0, 0.95, 0.9, 0.8):
        runs = [
            importance_sampling(
                split_limit_state(beta, c), DIM, np.random.default_rng(s), shift=np.arange(5)
            )
            for s in range(repeats)
        ]
        ok = [r for r in runs if r.converged]
        if len(ok) < 2:
            print(f"{c:5.2f} {len(ok):>9}   (too few converged runs to summarise)")
            continue
        est = np.array([r.probability for r in ok]) / p
        cov = float(np.mean([r.cov for r in ok]))
        evals = float(np.mean([r.evaluations for r in ok]))
        print(
            f"{c:5.2f} {len(ok):>9} {est.mean():10.3f} {est.std(ddof=1) / est.mean():8.3f} "
            f"{cov:8.3f} {sum(r.ci95[0] <= p <= r.ci95[1] for r in ok):>6} {evals:7.0f} "
            f"{evals * p * cov**2 / (1 - p):14.3%}"
        )


def empirical(beta: float, repeats: int) -> str:
    """Mean reported CoV against the spread of ``repeats`` independent estimates."""
    runs = [subset_simulation(linear(beta), DIM, np.random.default_rng(s)) for s in range(repeats)]
    estimates = np.array([r.probability for r in runs])
    cov = float(np.mean([r.cov for r in runs]))
    spread = float(estimates.std(ddof=1) / estimates.mean())
    p = float(norm.cdf(-beta))
    fraction = np.mean([r.evaluations for r in runs]) * p * spread**2 / (1 - p)
    return (
        f"beta {beta:.3f}: mean estimate / exact {estimates.mean() / p:.3f}, reported CoV "
        f"{cov:.3f}, empirical CoV {spread:.3f}, crude fraction at the empirical CoV "
        f"{fraction:.2%}"
    )


#: The simulator checks' spec variants: (error sigma [m], correlation time [s], obstacles).
MODERATE = (0.03, 1.0, 15)
SMALL = (0.01, 1.0, 5)
#: The fixed-site variant's error sigma [m]: no random obstacles, racks and route fixed.
SITE_SIGMA = 0.01
#: The calibration case: the fixed site, a persistent error that outlasts the mission on
#: every sensor (a calibration error, correlation time 10^4 s), no IR table noise; sigma [m]
#: for about 1.5e-5 collisions per episode.
CALIBRATION = (0.021, 1e4, 0.0)


def rack(name: str, x0: float, y0: float, x1: float, y1: float) -> dict:
    return {"name": name, "kind": "rack", "points": [[x0, y0], [x1, y0], [x1, y1], [x0, y1]]}


def khepera_site(sigma: float, correlation_time: float = 1.0, table_noise: float = 1.0):
    """robots/khepera3.yaml on a fixed site: no random obstacles, four racks (a doorway on the
    first leg, one inside the corner, one beside the second leg) and one fixed route, so an
    episode's only randomness is its sensing (the nominal error on every sensor, the IR
    table's own noise)."""
    from safetykit import load_spec

    data = khepera_data(sigma, correlation_time, 0)
    for sensor in data["sensors"]:  # the IR table's own relative noise, scaled
        table = sensor["response"]["table"]
        sensor["response"]["table"] = [[d, v, n * table_noise] for d, v, n in table]
    data["environment"]["polygons"] = [
        rack("door_s", 1.3, 0.4, 1.7, 0.84),
        rack("door_n", 1.3, 1.16, 1.7, 1.6),
        rack("corner", 2.05, 1.2, 2.45, 1.6),
        rack("side", 2.78, 1.9, 3.18, 2.3),
    ]
    data["missions"] = [{"waypoints": [[0.6, 1.0], [2.6, 1.0], [2.6, 2.6]]}]
    return load_spec(data)


def sensitivity(spec, seeds: int = 20, pool: int = 2000, workers: int | None = None) -> None:
    """How far one sampler step moves ``g``: the ``seeds`` lowest of ``pool`` latent episodes
    (level 1's seeds), each section of ``u`` moved by an aCS step ``rho u + s xi``."""
    from safetykit.rare.simulator import EpisodePerformance, simulate_latent
    from safetykit.rare.simulator import performance as perf
    from safetykit.sim.parallel import resolve_workers
    from safetykit.sim.params import params_from_spec

    params = params_from_spec(spec)
    g = EpisodePerformance(params, 0, "numba")
    n_workers = resolve_workers(workers)

    def run(u):
        return np.concatenate([perf(o, params.r_red) for o in simulate_latent(g, u, n_workers)])

    rng = np.random.default_rng(0)
    u0 = rng.standard_normal((pool, g.layout.dim))
    g0 = run(u0)
    order = np.argsort(g0)[:seeds]
    base, seeds_u = g0[order], u0[order]
    print(f"{seeds} lowest of {pool}: g from {base[0]:.4f} to {base[-1]:.4f} m")
    print(f"{'section':<18} {'coords':>7} {'step':>5} {'median |dg| m':>14} {'|dg| > 5 mm':>12}")
    for name, a, n in g.layout.sections:
        for step in (0.1, 1.0):
            u = seeds_u.copy()
            u[:, a : a + n] = math.sqrt(1 - step**2) * u[:, a : a + n] + step * rng.standard_normal(
                (seeds, n)
            )
            d = np.abs(run(u) - base)
            print(f"{name:<18} {n:>7} {step:>5} {np.median(d):>14.4f} {np.mean(d > 0.005):>12.2f}")


def khepera_data(sigma: float, correlation_time: float, obstacles: int) -> dict:
    """robots/khepera3.yaml as parsed, with ``error: {sigma, correlation_time}`` on every
    sensor and ``obstacles`` random boxes."""
    from pathlib import Path

    import yaml

    path = Path(__file__).resolve().parents[1] / "robots" / "khepera3.yaml"
    data = yaml.safe_load(path.read_text())
    for sensor in data["sensors"]:
        sensor["error"] = {"sigma": sigma, "bias": 0.0, "correlation_time": correlation_time}
    data["environment"]["obstacles"]["count"] = obstacles
    return data


def khepera_variant(sigma: float, correlation_time: float, obstacles: int):
    """The spec of :func:`khepera_data`."""
    from safetykit import load_spec

    return load_spec(khepera_data(sigma, correlation_time, obstacles))


def simulator_checks(args) -> None:
    """The Done-when checks of docs/rare-events.md on the simulator (mission 0)."""
    print(
        f"{'case':<9} {'method':<7} {'p / episode':>11} {'CoV':>6} {'95 % CI':^23} "
        f"{'episodes':>10} {'wall s':>8} {'per km':>8}"
    )
    cases = {"moderate": MODERATE, "small": SMALL, "site": None}
    for name in ("moderate", "small") if args.case == "both" else (args.case,):
        if name == "site":
            spec = khepera_site(args.sigma or SITE_SIGMA, args.tc or 1.0, args.table_noise)
        elif name == "calibration":
            sigma, tc, noise = CALIBRATION
            spec = khepera_site(args.sigma or sigma, args.tc or tc, noise)
        else:
            sigma, tc, count = cases[name]
            spec = khepera_variant(args.sigma or sigma, args.tc or tc, args.obstacles or count)
        if args.sensitivity:
            sensitivity(spec, workers=args.workers)
            continue
        if not args.crude_only:
            rare_run(name, spec, args)
        episodes = (100_000 if name == "moderate" else 0) if args.crude is None else args.crude
        if episodes:
            crude_run(name, spec, args, episodes)


def rare_run(name: str, spec, args) -> None:
    """One rare-event run of ``spec`` (mission 0) with its levels and the crude equivalent."""
    from safetykit.rare.simulator import collision_rate

    sub = collision_rate(
        spec,
        seed=args.seed,
        n_per_level=args.n,
        workers=args.workers,
        thin=args.thin,
        p0=args.p0,
        method=args.method,
    )
    r = sub.result
    evaluations = r.evaluations + sub.rerun_evaluations
    print(
        f"{name:<9} {r.method[:7]:<7} {r.probability:11.3e} {r.cov:6.3f} [{r.ci95[0]:9.3e}, "
        f"{r.ci95[1]:9.3e}] {evaluations:>10,d} {sub.wall_s:8.1f} "
        f"{sub.collisions_per_km:8.3g}"
    )
    for rec in r.levels:
        print(
            f"{'':<9} level {rec.level}: threshold {rec.threshold:.4f} m, P_j "
            f"{rec.conditional_probability:.3f}, P {rec.probability:.3e}, gamma "
            f"{rec.gamma:.2f}, acceptance {rec.acceptance_rate or 0:.2f}, moved "
            f"{rec.moved or 0:.2f}, distinct {rec.distinct}, ancestors "
            f"{rec.ancestors}, blocks {rec.block_acceptance}, shift {rec.shift}"
        )
    print(
        f"{'':<9} converged {r.converged} {r.reason}; CoV levels {r.cov_levels}, "
        f"ancestral {r.cov_ancestral}, tail {r.tail_index}"
    )
    p = r.probability
    need = (1 - p) / (p * r.cov**2) if p > 0 else math.inf
    print(
        f"{'':<9} crude episodes for CoV {r.cov:.3f}: {need:,.0f}; the estimator uses "
        f"{evaluations / need:.2%} of them"
    )


def crude_run(name: str, spec, args, episodes: int) -> None:
    """``episodes`` production-path episodes of ``spec`` (mission 0), exact binomial CI."""
    from safetykit.judge.intervals import clopper_pearson_lower, clopper_pearson_upper
    from safetykit.sim import simulate

    crude, wall = timed(
        lambda: simulate(
            spec,
            seed=args.seed,
            episodes=episodes,  # noqa: B023
            missions=(0,),
            workers=args.workers,
            keep_trajectories=0,
        )
    )
    m = crude.missions[0]
    k, n = int(np.sum(m.collisions > 0)), int(m.episodes)
    p = k / n
    cov = math.sqrt((1 - p) / (n * p)) if k else math.inf
    low, high = clopper_pearson_lower(k, n, 0.975), clopper_pearson_upper(k, n, 0.975)
    print(
        f"{name:<9} {'crude':<7} {p:11.3e} {cov:6.3f} [{low:9.3e}, {high:9.3e}] "
        f"{n:>10,d} {wall:8.1f} {m.collisions_per_km:8.3g}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=0, help="seeds for the empirical CoV")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--simulator", action="store_true", help="the simulator checks")
    parser.add_argument(
        "--importance", action="store_true", help="importance sampling, split limit state"
    )
    parser.add_argument("--crude-only", action="store_true", help="only the crude episodes")
    parser.add_argument(
        "--crude",
        type=int,
        default=None,
        help="crude episodes (default 100,000 for moderate, else 0)",
    )
    parser.add_argument("--n", type=int, default=1000, help="subset samples per level")
    parser.add_argument("--workers", type=int, default=None, help="simulator processes")
    parser.add_argument(
        "--case", choices=("both", "moderate", "small", "site", "calibration"), default="both"
    )
    parser.add_argument(
        "--method",
        choices=("subset_simulation", "importance_sampling"),
        default="subset_simulation",
    )
    parser.add_argument("--sigma", type=float, default=None, help="override the error sigma")
    parser.add_argument(
        "--sensitivity",
        action="store_true",
        help="how far one sampler step moves g, per latent section",
    )
    parser.add_argument("--p0", type=float, default=0.1, help="level probability")
    parser.add_argument("--thin", type=int, default=1, help="chain moves per kept state")
    parser.add_argument("--table-noise", type=float, default=1.0, help="scale the IR noise")
    parser.add_argument("--tc", type=float, default=None, help="override the correlation time")
    parser.add_argument("--obstacles", type=int, default=None, help="override the count")
    args = parser.parse_args()
    if args.simulator:
        simulator_checks(args)
        return
    if args.importance:
        importance_table(args.repeats or 40)
        return
    print(
        f"{'method':<8} {'beta':>6} {'exact p':>10} {'estimate':>10} {'CoV':>6} "
        f"{'95 % CI':^24} {'evals':>10} {'wall s':>8}"
    )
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
        print(
            f"{'':<8} subset evaluations / crude for the same CoV: "
            f"{subset.evaluations / n_crude:.2%}"
        )
    for beta in BETAS if args.repeats > 1 else ():
        print(empirical(beta, args.repeats))


if __name__ == "__main__":
    main()
