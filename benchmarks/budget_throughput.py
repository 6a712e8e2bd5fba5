"""The throughput constants of the work budget (safetykit/sim/work.py), measured.

Run on demand (not part of the test suite)::

    python benchmarks/budget_throughput.py            # about two minutes, one core
    python benchmarks/budget_throughput.py --quick    # smaller batches

For a few robots of very different cost per duty cycle (few rays and obstacles, many rays,
many obstacles, obstacles all within reach) it measures the *marginal* wall time per
robot-step of the compiled engine in one process (steps of a large batch minus a small one,
over the difference in wall time: compile, cache load and process start left out) and fits

    wall per robot-step = STEP_S + RAY_S x rays + TEST_S x obstacle_tests

by least squares on the relative errors, ``rays`` and ``obstacle_tests`` (clearance to every
obstacle, every ray against the obstacles within reach) as :func:`safetykit.sim.work.ray_count` and
:func:`safetykit.sim.work.obstacle_tests` count them.
It also measures the model's Sobol analysis per (base sample x factor), MODEL_SOBOL_S. Prints
the table and the fitted constants next to the ones in safetykit/sim/work.py.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from safetykit.model import fusion
from safetykit.sensitivity import work as sensitivity_work
from safetykit.sensitivity.analysis import sobol_analysis
from safetykit.sensitivity.factors import factors_for_spec, model_evaluator
from safetykit.sim import simulate, work
from safetykit.spec import load_spec


def cases():
    """(label, spec): from cheap to expensive duty cycles."""
    khepera = load_spec("khepera3")
    sensors = [s.model_dump(mode="json", exclude_none=True) for s in khepera.sensors]
    lidar = {
        "name": "lidar",
        "kind": "lidar",
        "x": 0.0,
        "y": 0.0,
        "range": 1.0,
        "fov_deg": 360.0,
        "rays": 256,
        "weight": 1.0,
    }
    return [
        ("khepera3", khepera),
        ("khepera3, 60 obstacles", khepera.with_values({"environment.obstacles.count": 60})),
        (
            "khepera3 + 256-ray lidar",
            khepera.with_values(
                {"sensors": [*sensors, lidar], "fusion.correlation": "independent"}
            ),
        ),
        ("pioneer3dx", load_spec("pioneer3dx")),
        ("pioneer3at", load_spec("pioneer3at")),
        ("double3", load_spec("double3")),
    ]


def marginal(spec, small: int, large: int) -> tuple[float, float]:
    """(wall seconds per robot-step, robot-steps per episode) between two batch sizes."""
    runs = []
    for episodes in (small, large):
        start = time.perf_counter()
        result = simulate(
            spec, seed=0, episodes=episodes, workers=1, missions=(0,), keep_trajectories=0
        )
        runs.append((result.robot_steps, time.perf_counter() - start))
    (s1, w1), (s2, w2) = runs
    return (w2 - w1) / max(s2 - s1, 1), s2 / large


def model_sobol(samples: int) -> float:
    """Wall seconds per (base sample x factor) of the model Sobol analysis, Khepera III."""
    spec = load_spec("khepera3")
    fused = fusion.resolve(spec)
    factors, _ = factors_for_spec(spec, fused)
    evaluate = model_evaluator(spec, factors, variant="corrected", fused=fused)
    names, bounds = [f.name for f in factors], [f.bounds for f in factors]
    start = time.perf_counter()
    sobol_analysis(names, bounds, evaluate, samples, 0)
    return (time.perf_counter() - start) / (samples * len(factors))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="smaller batches")
    args = parser.parse_args()
    small, large = (8, 40) if args.quick else (16, 112)
    simulate(load_spec("khepera3"), seed=0, episodes=2, workers=1)  # warm up
    rows = []
    for label, spec in cases():
        per_step, steps = marginal(spec, small, large)
        rows.append((label, work.ray_count(spec), work.obstacle_tests(spec), per_step, steps))
    design = np.array([[1.0, r[1], r[2]] for r in rows])
    wall = np.array([r[3] for r in rows])
    # relative errors: the cheap steps matter as much as the dear ones
    (step_s, ray_s, test_s), *_ = np.linalg.lstsq(design / wall[:, None], np.ones_like(wall))
    fitted = design @ np.array([step_s, ray_s, test_s])
    print(f"{'case':28s} {'rays':>5s} {'tests':>7s} {'s/step':>9s} {'fit':>9s} {'steps/ep':>9s}")
    print("-" * 72)
    for (label, rays, tests, w, steps), fit in zip(rows, fitted, strict=True):
        print(f"{label:28s} {rays:5d} {tests:7.1f} {w:9.3g} {fit:9.3g} {steps:9.0f}")
    print("-" * 72)
    sobol_s = model_sobol(2048 if args.quick else 8192)
    print(f"fitted STEP_S = {step_s:.3g} s (safetykit.sim.work: {work.STEP_S:.3g})")
    print(f"fitted RAY_S = {ray_s:.3g} s (safetykit.sim.work: {work.RAY_S:.3g})")
    print(f"fitted TEST_S = {test_s:.3g} s (safetykit.sim.work: {work.TEST_S:.3g})")
    recorded = sensitivity_work.MODEL_SOBOL_S
    print(f"MODEL_SOBOL_S = {sobol_s:.3g} s (safetykit.sensitivity.work: {recorded:.3g})")


if __name__ == "__main__":
    main()
