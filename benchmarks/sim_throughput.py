"""Simulator throughput: robot-steps per second, engines, batch sizes, memory, compile time.

Run on demand (not part of the test suite)::

    python benchmarks/sim_throughput.py                      # full table, a few minutes
    python benchmarks/sim_throughput.py --quick              # smaller batches
    python benchmarks/sim_throughput.py --baseline DIR       # and an earlier checkout, as ratios

Rows:

- each built-in robot's *marginal* rate of a whole ``assess`` (``--quick`` sensitivity, 200
  and 2,000 episodes per mission, 100 and 500 with ``--quick``, the fastest of three runs
  each; robot-steps of every simulator call of the run, counted where the chunks are
  gathered, over the difference in wall time): fixed costs (model, Sobol design, compile,
  process start) cancel, and the chunks are the sizes a whole assess uses;
- each built-in robot, first mission, numba engine on every core: the marginal rate of
  ``simulate`` (steps of a large batch minus a small one, over the difference in wall time);
- Khepera III at batch sizes 1, 64, 1024, 4096 (whole-call rate, fixed costs included) with
  the numba engine on every core and the numpy reference engine in one process;
- a straightforward per-episode, per-step Python loop of the same simulation: the compiled
  kernel's own source run as plain Python (``NUMBA_DISABLE_JIT=1``), in a subprocess;
- first-call compile time (empty numba cache) and the cached load time, and the peak
  resident memory of this process and of its worker processes.

``--baseline DIR`` runs the rows that both versions have once in a subprocess with
``PYTHONPATH=DIR`` (e.g. ``git archive HEAD safetykit robots templates | tar -x -C DIR``) and
once with this checkout, alternating row by row so that both see the same machine load, and
prints the ratio current / baseline. On a shared machine only the ratios are comparable.
``--only assess`` keeps the rows whose key starts with ``assess`` (likewise ``marginal``,
``batch``, or one robot: ``assess:pioneer3at``). The engine of 2026-12 before the angular
culling of the rays (docs/simulator.md, "Speed") is ``git show 12b5c2b:...`` of
``safetykit/sim/kernels_sensing.py``, ``kernels_numba.py`` and ``compiled.py``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROBOTS = ("khepera3", "pioneer3dx", "pioneer3at", "double3")
SITE_ROBOTS = ("warehouse_amr",)
"""Built-ins on a site map (docs/sites.md): only their ``marginal`` row, not compared with a
``--baseline`` (an earlier checkout may not have them: its column prints nan)."""
REPEATS = 3  # whole-assess runs per episode count (the fixed stages' wall time varies)
HERE = Path(__file__).resolve().parent.parent


def rate(spec, episodes: int, engine: str, workers: int | None) -> tuple[int, float]:
    """(robot steps, wall seconds) of one simulate() call on the first mission."""
    from safetykit.sim import simulate

    start = time.perf_counter()
    result = simulate(spec, seed=0, episodes=episodes, engine=engine, workers=workers,
                      missions=(0,), keep_trajectories=0)  # fmt: skip
    return result.robot_steps, time.perf_counter() - start


def marginal(spec, small: int, large: int) -> float:
    rate(spec, 8, "numba", None)  # load the compiled kernel and start the pool once
    s1, w1 = rate(spec, small, "numba", None)
    s2, w2 = rate(spec, large, "numba", None)
    return (s2 - s1) / max(w2 - w1, 1e-9)


def _counting_steps() -> list[int]:
    """Count the robot-steps of every chunk the simulator gathers (patched in place)."""
    import importlib

    counter = [0]
    for name in ("safetykit.sim.engine", "safetykit.sim.campaign"):
        try:
            module = importlib.import_module(name)
        except ImportError:  # an earlier version without that module
            continue
        original = module.run_tasks

        def counted(*args, _original=original, **kwargs):
            outputs = _original(*args, **kwargs)
            counter[0] += int(sum(int(o.steps.sum()) for o in outputs))
            return outputs

        module.run_tasks = counted
    return counter


def assess_marginal(robot: str, small: int, large: int, repeats: int = REPEATS) -> float:
    """Marginal robot-steps/s of a whole quick ``assess`` between two episode counts."""
    from safetykit import pipeline
    from safetykit.spec import load_spec

    entry = getattr(pipeline, "run", None) or pipeline.assess
    spec = load_spec(robot)
    counter = _counting_steps()
    steps, walls = {}, {small: [], large: []}
    for episodes in (small, large) * repeats:  # alternating; the fastest of each counts
        counter[0] = 0
        start = time.perf_counter()
        entry(spec, pipeline.Options(seed=0, episodes=episodes, quick=True))
        walls[episodes].append(time.perf_counter() - start)
        steps[episodes] = counter[0]
    return (steps[large] - steps[small]) / max(min(walls[large]) - min(walls[small]), 1e-9)


def measure(row: str, quick: bool, repeats: int = REPEATS) -> float:
    """One comparable row's robot-steps/s (run in a fresh process)."""
    from safetykit.spec import load_spec

    small, large = (64, 320) if quick else (512, 2560)
    kind, robot, *rest = row.split(":")
    if kind == "assess":
        return assess_marginal(robot, *((100, 500) if quick else (200, 2000)), repeats)
    if kind == "marginal":
        return marginal(load_spec(robot), small, large)
    engine, batch = rest[0], int(rest[1])
    rate(load_spec(robot), 2, engine, None if engine == "numba" else 1)  # warm up
    steps, wall = rate(load_spec(robot), batch, engine, None if engine == "numba" else 1)
    return steps / wall


def comparable_rows(quick: bool) -> list[tuple[str, str, str]]:
    """(row key, case, engine) of the rows both versions can run."""
    small, large = (64, 320) if quick else (512, 2560)
    rows = [(f"assess:{r}", f"{r} whole assess (quick), marginal", "numba, all cores")
            for r in ROBOTS]  # fmt: skip
    rows += [(f"marginal:{r}", f"{r}, marginal {small}->{large}", "numba, all cores")
             for r in ROBOTS + SITE_ROBOTS]  # fmt: skip
    for batch in (1, 64, 1024) if quick else (1, 64, 1024, 4096):
        case = f"khepera3 batch {batch}"
        rows.append((f"batch:khepera3:numba:{batch}", case, "numba, all cores"))
        if batch <= 256:
            rows.append((f"batch:khepera3:numpy:{batch}", case, "numpy, 1 process"))
    return rows


def in_subprocess(row: str, quick: bool, pythonpath: str | None, repeats: int) -> float:
    env = dict(os.environ)
    if pythonpath is not None:
        env["PYTHONPATH"] = pythonpath
    args = [sys.executable, __file__, "--row", row, "--repeats", str(repeats)]
    args += ["--quick"] if quick else []
    out = subprocess.run(args, env=env, capture_output=True, text=True, check=True, cwd="/")
    return float(json.loads(out.stdout.strip().splitlines()[-1])["rate"])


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
    parser.add_argument("--baseline", metavar="DIR", help="an earlier checkout to compare with")
    parser.add_argument(
        "--only",
        metavar="PREFIX",
        default="",
        help="only the rows whose key starts with PREFIX (assess, marginal, batch)",
    )
    parser.add_argument(
        "--repeats",
        type=int,
        default=REPEATS,
        help=f"whole-assess runs per episode count (default {REPEATS})",
    )
    parser.add_argument("--row", help=argparse.SUPPRESS)  # one row, in a fresh process
    args = parser.parse_args()
    if args.row:
        print(json.dumps({"rate": measure(args.row, args.quick, args.repeats)}))
        return
    here = str(HERE)
    print(f"{'case':44s} {'engine':20s} {'steps/s':>12s}" +
          (f" {'baseline':>12s} {'ratio':>7s}" if args.baseline else ""))  # fmt: skip
    print("-" * (78 + (21 if args.baseline else 0)))
    for row, case, engine in comparable_rows(args.quick):
        if not row.startswith(args.only):
            continue
        value = in_subprocess(row, args.quick, here, args.repeats)
        line = f"{case:44s} {engine:20s} {value:12,.0f}"
        if args.baseline:
            site = row.split(":")[1] in SITE_ROBOTS
            base = math.nan if site else in_subprocess(row, args.quick, args.baseline, args.repeats)
            line += f" {base:12,.0f} {value / base:7.2f}"
        print(line, flush=True)
    if not args.baseline and not args.only:
        steps, wall = python_loop(2)
        print(f"{'khepera3 2 episodes':44s} {'python (JIT off)':20s} {steps / wall:12,.0f}")
        cold, warm = compile_times()
        self_kb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        child_kb = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss
        print(f"numba compile, empty cache: {cold:.2f} s; cached load: {warm:.2f} s")
        print(f"peak RSS: this process {self_kb / 1024:.0f} MiB, largest child "
              f"{child_kb / 1024:.0f} MiB")  # fmt: skip
    print(f"cores: {os.cpu_count()}; load average at the end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
