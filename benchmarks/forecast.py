"""How good is the time forecast ``assess`` prints before the work? (docs/cli.md, "Progress")

Run on demand (not part of the test suite)::

    python benchmarks/forecast.py --quick-only     # every shipped robot with --quick
    python benchmarks/forecast.py                  # also the default runs (an hour or more)
    python benchmarks/forecast.py khepera3 double3 # some robots only

For each shipped robot (``robots/*.yaml``) and mode it runs ``safetykit assess NAME
--no-pdf`` as a user would (a fresh process: start-up and kernel-cache load included) and
prints the forecast's two ends (typical, worst), the wall time measured and their ratio.
The forecast is within a factor F of the actual time when ``1/F <= actual / typical <= F``.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from safetykit.budget import Options, estimate_work
from safetykit.spec import builtin_robots, load_spec

EXE = Path(sys.executable).with_name("safetykit")


def measure(name: str, quick: bool) -> tuple[float, float, float]:
    """(typical forecast, worst forecast, measured wall) in seconds."""
    estimate = estimate_work(load_spec(name), Options(quick=quick))
    with tempfile.TemporaryDirectory() as out:
        args = [str(EXE), "assess", name, "--no-pdf", "--out", out] + (["--quick"] if quick else [])
        start = time.perf_counter()
        done = subprocess.run(args, capture_output=True, text=True)
        wall = time.perf_counter() - start
    if done.returncode not in (0, 1, 4):
        raise SystemExit(f"{name}: exit {done.returncode}: {done.stderr.strip()[-300:]}")
    return estimate.wall_s_typical, estimate.wall_s, wall


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("robots", nargs="*", help="built-in robot names (default: all)")
    parser.add_argument("--quick-only", action="store_true")
    args = parser.parse_args()
    names = args.robots or sorted(builtin_robots())
    modes = [True] if args.quick_only else [True, False]
    print(f"{'robot':<16} {'mode':<8} {'typical s':>9} {'worst s':>8} {'actual s':>9} {'ratio':>6}")
    for quick in modes:
        for name in names:
            typical, worst, wall = measure(name, quick)
            mode = "quick" if quick else "default"
            ratio = wall / typical if typical > 0 else float("inf")
            print(f"{name:<16} {mode:<8} {typical:>9.1f} {worst:>8.1f} {wall:>9.1f} {ratio:>6.2f}")
            sys.stdout.flush()


if __name__ == "__main__":
    main()
