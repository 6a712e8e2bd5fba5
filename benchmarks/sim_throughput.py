"""Simulator throughput: robot-steps per second, engines, batch sizes, memory, compile time.

Run on demand (not part of the test suite)::

    python benchmarks/sim_throughput.py            # full table, a few minutes
    python benchmarks/sim_throughput.py --quick    # smaller batches

Rows:

- each built-in robot, first mission, numba engine on every core: the *marginal* rate
  (steps of a large batch minus a small one, over the difference in wall time), which leaves
  out fixed costs (process start, compile or cache load);
- Khepera III at batch sizes 1, 64, 1024, 4096 (whole-call rate, fixed costs included) with
  the numba engine on every core and the numpy reference engine in one process;
- a straightforward per-episode, per-step Python loop of the same simulation: the compiled
  kernel's own source run as plain Python (``NUMBA_DISABLE_JIT=1``), in a subprocess, so the
  comparison is step for step the same simulation;
- first-call compile time (empty numba cache) and the cached load time, and the peak
  resident memory of this process and of its worker processes.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time

from safetykit.sim import simulate
from safetykit.spec import load_spec

ROBOTS = ("khepera3", "pioneer3dx", "pioneer3at", "double3")


def rate(spec, episodes: int, engine: str, workers: int | None) -> tuple[int, float]:
    """(robot steps, wall seconds) of one simulate() call on the first mission."""
    start = time.perf_counter()
    result = simulate(spec, seed=0, episodes=episodes, engine=engine, workers=workers,
                      missions=(0,), keep_trajectories=0)  # fmt: skip
    return result.robot_steps, time.perf_counter() - start


def marginal(spec, small: int, large: int) -> float:
    s1, w1 = rate(spec, small, "numba", None)
    s2, w2 = rate(spec, large, "numba", None)
    return (s2 - s1) / max(w2 - w1, 1e-9)


PYTHON_LOOP = """
import time, numpy as np
from safetykit.spec import load_spec
from safetykit.sim.params import params_from_spec
from safetykit.sim.batch import ChunkTask
from safetykit.sim.compiled import run_numba
p = params_from_spec(load_spec("khepera3"))
start = time.perf_counter()
out = run_numba(ChunkTask(p, 0, 0, np.arange({n}), None, "numba"))
print(int(out.steps.sum()), time.perf_counter() - start)
"""

COMPILE = """
from safetykit.sim import kernels_numba
print(kernels_numba.compile_seconds())
"""


def python_loop(episodes: int) -> tuple[int, float]:
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    out = subprocess.run([sys.executable, "-c", PYTHON_LOOP.format(n=episodes)], env=env,
                         capture_output=True, text=True, check=True)  # fmt: skip
    steps, wall = out.stdout.split()
    return int(steps), float(wall)


def compile_times() -> tuple[float, float]:
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        run = [sys.executable, "-c", COMPILE]
        cold = float(
            subprocess.run(run, env=env, capture_output=True, text=True, check=True).stdout
        )
        warm = float(
            subprocess.run(run, env=env, capture_output=True, text=True, check=True).stdout
        )
    return cold, warm


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller batches")
    args = parser.parse_args()
    small, large = (64, 320) if args.quick else (512, 2560)
    batches = (1, 64, 1024) if args.quick else (1, 64, 1024, 4096)
    rows = []
    for robot in ROBOTS:
        spec = load_spec(robot)
        rays = sum(s.rays for s in spec.sensors)
        rows.append((f"{robot} ({rays} rays), marginal {small}->{large}", "numba, all cores",
                     marginal(spec, small, large)))  # fmt: skip
    khepera = load_spec("khepera3")
    for batch in batches:
        steps, wall = rate(khepera, batch, "numba", None)
        rows.append((f"khepera3 batch {batch}", "numba, all cores", steps / wall))
        if batch <= 1024:
            steps, wall = rate(khepera, batch, "numpy", 1)
            rows.append((f"khepera3 batch {batch}", "numpy, 1 process", steps / wall))
    steps, wall = python_loop(2)
    rows.append(("khepera3 2 episodes", "python loop (JIT off)", steps / wall))
    cold, warm = compile_times()
    self_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    child_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
    print(f"{'case':44s} {'engine':24s} {'robot-steps/s':>14s}")
    print("-" * 84)
    for case, engine, value in rows:
        print(f"{case:44s} {engine:24s} {value:14,.0f}")
    print("-" * 84)
    print(f"numba compile, empty cache: {cold:.2f} s; cached load: {warm:.2f} s")
    print(
        f"peak RSS: this process {self_kb / 1024:.0f} MiB, largest child {child_kb / 1024:.0f} MiB"
    )
    print(f"cores: {os.cpu_count()}")


if __name__ == "__main__":
    main()
