"""What a rare-event estimate costs, stated by the estimators' simulator driver (summed and
checked by :mod:`safetykit.budget`)."""

from __future__ import annotations

import math

from safetykit.rare.simulator import MAX_LEVELS, N_PER_LEVEL, P0, RERUN_CAP, lasting_errors
from safetykit.sim.params import params_from_spec
from safetykit.sim.work import StageWork, simulator_stage
from safetykit.spec import RobotSpec


def rare_event_stage(spec: RobotSpec, missions: tuple[int, ...], workers: int) -> StageWork:
    """The most the rare-event estimate can run per mission (docs/rare-events.md). Subset
    simulation: N samples at level 0, N (1 - p0) new ones at each later level up to
    MAX_LEVELS, and the failure samples (at most p0 N) run again to count their collisions.
    Where a sensor's error outlasts a mission, importance sampling comes first (N per level
    up to MAX_LEVELS, 2 N in its final stage, RERUN_CAP failures run again), and subset
    simulation after it if it does not converge: then every mission is counted at both."""
    most = N_PER_LEVEL * (1 + (MAX_LEVELS - 1) * (1 - P0) + P0)
    params = params_from_spec(spec)
    if any(lasting_errors(params, m).size for m in missions):
        most += N_PER_LEVEL * (MAX_LEVELS + 2) + RERUN_CAP
    return simulator_stage(spec, "rare event", math.ceil(most), missions, workers)
