"""The work budget: robot-steps, memory and wall time of a run, estimated before it starts.

Each stage states its own work (:mod:`safetykit.sim.work`, :mod:`safetykit.sensitivity.work`,
:mod:`safetykit.rare.work`); :mod:`~safetykit.budget.estimate` sums the stages one run's
:class:`~safetykit.budget.options.Options` asks for and checks the sum against the limits.
"""

from safetykit.budget.estimate import (
    DEFAULT_MAX_ROBOT_STEPS,
    check_budget,
    estimate_sensitivity,
    estimate_work,
)
from safetykit.budget.options import Options

__all__ = [
    "DEFAULT_MAX_ROBOT_STEPS",
    "Options",
    "check_budget",
    "estimate_sensitivity",
    "estimate_work",
]
