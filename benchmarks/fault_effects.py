"""What a scanner fault does to warehouse_amr's safety: paired episodes of mission 0 with
the nominal robot, a front-left scanner losing 90 % and all of its readings, both scanners
losing all, and a 2 mm rear-scanner noise (the case issue 23 asks to rank).

Run on demand (not part of the test suite; about a minute on 2 cores)::

    python benchmarks/fault_effects.py [--episodes 48] [--seed 3]

Prints, per variant, the mean red-zone entries per episode, the mean least clearance [m], the
success rate and the mean episode time [s], every variant in the same worlds
(:func:`safetykit.sensitivity.dose.run_variants`). Measured 2026-12-25 (48 episodes, seed 3),
warehouse_amr as a path-following AMR with scanner field sets and a picker who steps out of
the free space beside the route into its path at half of mission 0 (docs/simulator.md,
"Path following"):

    variant                       collisions/ep  min clear [m]  success  time [s]
    nominal                               0.000          0.488    1.000      35.7
    scanner_fl dropout 0.9                1.000          0.009    1.000      35.1
    scanner_fl dropout 1.0                1.000          0.001    1.000      35.0
    both scanners dropout 1.0             1.000          0.019    1.000      35.0
    scanner_rr noise 2 mm                 0.000          0.488    1.000      35.7

The picker comes from the robot's left, which the front-left scanner covers: with 90 % of
its readings lost the protective field fires too late and the robot hits the picker in every
episode, while 2 mm of noise on the rear-right scanner changes nothing. (Before, with the
reactive controller and nothing on the route, no variant collided and losing every scanner
reading raised the least clearance.)
"""

from __future__ import annotations

import argparse

from safetykit import load_spec
from safetykit.sensitivity.dose import run_variants
from safetykit.sim.params import params_from_spec
from safetykit.spec.sensors import DropoutFault, NoiseFault


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=48)
    parser.add_argument("--seed", type=int, default=3)
    args = parser.parse_args()
    nominal = params_from_spec(load_spec("warehouse_amr"))
    lost = DropoutFault(mode="dropout", p=1.0)
    variants = {
        "nominal": nominal,
        "scanner_fl dropout 0.9": nominal.with_faults([(0, DropoutFault(mode="dropout", p=0.9))]),
        "scanner_fl dropout 1.0": nominal.with_faults([(0, lost)]),
        "both scanners dropout 1.0": nominal.with_faults([(0, lost), (1, lost)]),
        "scanner_rr noise 2 mm": nominal.with_faults([(1, NoiseFault(mode="noise", sigma=0.002))]),
    }
    runs, _ = run_variants(list(variants.values()), seed=args.seed, episodes=args.episodes)
    header = ("collisions/ep", "min clear [m]", "success", "time [s]")
    print(f"{'variant':28s} {header[0]:>14s} {header[1]:>14s} {header[2]:>8s} {header[3]:>9s}")
    for name, run in zip(variants, runs, strict=True):
        print(
            f"{name:28s} {run.collisions.mean():14.3f} {run.min_clearance.mean():14.3f} "
            f"{run.success.mean():8.3f} {run.time_s.mean():9.1f}"
        )


if __name__ == "__main__":
    main()
