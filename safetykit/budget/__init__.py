"""The work budget: robot-steps, memory and wall time of a run, estimated before it starts.

Modules: :mod:`~safetykit.budget.work` (the cost constants and the records
:class:`StageWork`, :class:`WorkEstimate`), :mod:`~safetykit.budget.stages` (what each stage
costs) and :mod:`~safetykit.budget.estimate` (the estimate of a run and the check against the
limits).
"""

from safetykit.budget.estimate import (
    DEFAULT_MAX_ROBOT_STEPS,
    check_budget,
    estimate_sensitivity,
    estimate_work,
)
from safetykit.budget.stages import combine, simulator_stage, workers_of
from safetykit.budget.work import StageWork, WorkEstimate

__all__ = [
    "DEFAULT_MAX_ROBOT_STEPS",
    "StageWork",
    "WorkEstimate",
    "check_budget",
    "combine",
    "estimate_sensitivity",
    "estimate_work",
    "simulator_stage",
    "workers_of",
]
