"""Simulator throughput: episodes per second of this tree and of a baseline tree, side by side.

Run on demand (not part of the test suite)::

    mkdir -p /tmp/sim_base && git archive 498d916 | tar -x -C /tmp/sim_base
    python benchmarks/sim_throughput.py --baseline /tmp/sim_base            # a few minutes
    python benchmarks/sim_throughput.py --baseline /tmp/sim_base --quick    # smaller batches
    python benchmarks/sim_throughput.py                                     # this tree only

Each row runs in a fresh subprocess with ``PYTHONPATH`` set to the tree it measures (this
checkout, then ``--baseline``, alternating row by row so that both see the same machine
load), through the public ``simulate`` only, so any version of the package can be measured.
A row is the *marginal* rate of one robot's first mission: the episodes of a large batch minus
a small one over the difference in wall time, the fastest of ``--repeats`` pairs, so fixed
costs (loading the compiled kernel, starting the worker pool, spec resolution) cancel. Rows:
each built-in robot in one process (``workers=1``, the least noisy on a shared machine) and on
every core. The table gives episodes/s and robot-steps/s (duty cycles simulated per second)
of both trees and the ratio new / old of episodes/s (the same seed gives the same episodes in
both, so the two rates count the same work). Without ``--baseline``, also the numba compile
time (empty cache) and the cached load time. On a shared machine only the ratios compare.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROBOTS = ("khepera3", "pioneer3dx", "pioneer3at", "double3", "warehouse_amr")
REPEATS = 3
HERE = Path(__file__).resolve().parent.parent


def batch_rate(spec, episodes: int, workers: int | None) -> tuple[int, int, float]:
    """(episodes, robot steps, wall seconds) of one ``simulate`` call on the first mission."""
    from safetykit.sim import simulate

    start = time.perf_counter()
    result = simulate(
        spec, seed=0, episodes=episodes, workers=workers, missions=(0,), keep_trajectories=0
    )
    return episodes, result.robot_steps, time.perf_counter() - start


def measure(robot: str, workers: int | None, quick: bool, repeats: int) -> dict[str, float]:
    """One row's marginal episodes/s and robot-steps/s (in this process)."""
    from safetykit.spec import load_spec

    spec = load_spec(robot)
    small, large = (16, 96) if quick else (64, 448)
    batch_rate(spec, 4, workers)  # load the compiled kernel and start the pool once
    best: tuple[int, int, float] | None = None
    for _ in range(repeats):
        e1, s1, w1 = batch_rate(spec, small, workers)
        e2, s2, w2 = batch_rate(spec, large, workers)
        pair = (e2 - e1, s2 - s1, max(w2 - w1, 1e-9))
        if best is None or pair[2] < best[2]:
            best = pair
    assert best is not None
    episodes, steps, wall = best
    return {"episodes_per_s": episodes / wall, "steps_per_s": steps / wall}


def in_subprocess(
    robot: str, workers: int | None, quick: bool, repeats: int, tree: str
) -> dict[str, float]:
    """:func:`measure` in a fresh process that imports the package from ``tree``."""
    env = dict(os.environ, PYTHONPATH=tree)
    args = [sys.executable, __file__, "--row", robot, "--workers", str(workers or 0)]
    args += ["--repeats", str(repeats)] + (["--quick"] if quick else [])
    out = subprocess.run(args, env=env, capture_output=True, text=True, check=True, cwd="/")
    return json.loads(out.stdout.strip().splitlines()[-1])


COMPILE = """
from safetykit.sim.kernels import compile_seconds
print(compile_seconds())
"""


def compile_times(tree: str) -> tuple[float, float]:
    """Compile time with an empty numba cache and the cached load time [s] of ``tree``."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache, PYTHONPATH=tree)
        run = [sys.executable, "-c", COMPILE]
        cold, warm = (
            float(subprocess.run(run, env=env, capture_output=True, text=True, check=True).stdout)
            for _ in range(2)
        )
    return cold, warm


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", metavar="PATH", help="a copy of an earlier tree")
    parser.add_argument("--quick", action="store_true", help="smaller batches")
    parser.add_argument("--repeats", type=int, default=REPEATS, help="pairs per row (fastest)")
    parser.add_argument("--only", default="", help="only the robots whose name starts so")
    parser.add_argument("--row", help=argparse.SUPPRESS)  # one row, in a fresh process
    parser.add_argument("--workers", type=int, default=1, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.row:
        workers = args.workers or None
        print(json.dumps(measure(args.row, workers, args.quick, args.repeats)))
        return
    here = str(HERE)
    head = f"{'robot':14s} {'workers':>7s} {'episodes/s':>11s} {'steps/s':>11s}"
    if args.baseline:
        head += f" {'old ep/s':>11s} {'old steps/s':>11s} {'new/old':>7s}"
    print(head)
    print("-" * len(head))
    for workers in (1, None):
        for robot in ROBOTS:
            if not robot.startswith(args.only):
                continue
            new = in_subprocess(robot, workers, args.quick, args.repeats, here)
            line = (
                f"{robot:14s} {workers or os.cpu_count():7d} {new['episodes_per_s']:11.1f} "
                f"{new['steps_per_s']:11,.0f}"
            )
            if args.baseline:
                old = in_subprocess(robot, workers, args.quick, args.repeats, args.baseline)
                ratio = new["episodes_per_s"] / old["episodes_per_s"]
                line += f" {old['episodes_per_s']:11.1f} {old['steps_per_s']:11,.0f} {ratio:7.2f}"
            print(line, flush=True)
    if not args.baseline:
        cold, warm = compile_times(here)
        print(f"numba compile, empty cache: {cold:.2f} s; cached load: {warm:.2f} s")
    print(f"cores: {os.cpu_count()}; load average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
