"""The simulator's version digest, from its behaviour (docs/simulator.md).

:func:`behaviour_digest` hashes the outcomes of a fixed reference batch, not the source, so
moving or rewording code keeps it and a change of what the simulator computes moves it: the
provenance of everything calibrated on simulated outcomes (the model's calibration, the
persistent variant's approach fit).

The reference batch (:data:`REFERENCE_BATCH`): the first mission of each built-in robot spec,
:data:`EPISODES` episodes each under seed :data:`SEED`, with the spec's own sensing (so the
error streams, :func:`safetykit.model.fusion.sample_errors`, the measurement models, the
controller with its add-ons and, for the warehouse AMR, the site, its polygon footprint and
braking are covered), plus the Khepera III with its ds3 sensor's faults injected one at a
time, with persistent (AR(1)) errors and with moving obstacles. Per episode the duty cycles,
red-zone entries (also those with a mover), contacts and outcome enter as integers, the
distance travelled and least clearance as floats rounded to :data:`SIGNIFICANT` significant
digits, so a last-bit difference between CPUs or compilers does not move the digest (a
genuine change of the dynamics moves an episode by far more). Not covered: the rare-event
latent path (:mod:`safetykit.sim.latent`), which maps the same code onto other draws.
"""

from __future__ import annotations

import hashlib
from functools import lru_cache

import numpy as np

from safetykit.sim.batch import ChunkOutput, ChunkTask
from safetykit.sim.compiled import run_chunk
from safetykit.sim.params import SimParams, params_from_spec
from safetykit.spec import load_spec

#: The reference batch's robots (built-in specs) and its seed and episodes per run.
REFERENCE_BATCH = ("khepera3", "pioneer3dx", "pioneer3at", "double3", "warehouse_amr")
SEED = 20261225
EPISODES = 4
#: Significant digits of the floats hashed (double precision holds ~16).
SIGNIFICANT = 10
#: The moving obstacles of the reference batch's Khepera III run.
WALKERS = (
    {
        "kind": "person",
        "count": 2,
        "radius": 0.05,
        "speed": 0.1,
        "motion": {"kind": "random_walk", "turn_rate": 0.5},
    },
)


def reference_runs() -> list[tuple[str, SimParams]]:
    """The reference batch as ``(name, parameters)``, in hashing order (module docstring)."""
    runs = [(name, params_from_spec(load_spec(name))) for name in REFERENCE_BATCH]
    khepera = load_spec("khepera3")
    nominal = params_from_spec(khepera)
    for fault in khepera.sensors[3].faults:
        runs.append((f"khepera3 ds3 {fault.mode}", nominal.with_faults([(3, fault)])))
    persistent = {f"sensors[{i}].error.correlation_time": 0.5 for i in range(len(khepera.sensors))}
    runs.append(("khepera3 persistent", params_from_spec(khepera.with_values(persistent))))
    walkers = khepera.with_values({"environment.moving_obstacles": list(WALKERS)})
    runs.append(("khepera3 walkers", params_from_spec(walkers)))
    return runs


def outcome_lines(name: str, out: ChunkOutput) -> list[str]:
    """One text line per episode of a run: its integers as they are, its floats rounded."""
    moving = out.collisions_moving if out.collisions_moving is not None else out.steps * 0
    return [
        f"{name}|{e}|{s}|{c}|{m}|{k}|{int(ok)}|{d:.{SIGNIFICANT - 1}e}|{r:.{SIGNIFICANT - 1}e}"
        for e, s, c, m, k, ok, d, r in zip(
            out.episodes,
            out.steps,
            out.collisions,
            moving,
            out.contacts,
            out.success,
            out.travelled,
            out.min_clearance,
            strict=True,
        )
    ]


@lru_cache(maxsize=1)
def behaviour_digest() -> str:
    """First 12 hex digits of the sha256 of the reference batch's outcomes (module docstring).

    Runs in this process (about 1-2 s once the kernel is compiled); computed once per process.
    """
    digest = hashlib.sha256()
    for name, params in reference_runs():
        out = run_chunk(ChunkTask(params, 0, SEED, np.arange(EPISODES), None))
        for line in outcome_lines(name, out):
            digest.update(line.encode() + b"\n")
    return digest.hexdigest()[:12]
