"""Judging the evidence: the acceptance criteria on confidence bounds, the one home of the
interval formulas, the model's validation against the simulator and the diagnosis of the
failing rows.

Modules: :mod:`~safetykit.judge.intervals`, :mod:`~safetykit.judge.criteria`,
:mod:`~safetykit.judge.validation` and :mod:`~safetykit.judge.diagnosis`.
"""

from safetykit.judge.criteria import exit_code, fleet_exit_code, judge, judge_dose_level
from safetykit.judge.diagnosis import diagnose
from safetykit.judge.intervals import wilson_interval
from safetykit.judge.validation import validate

__all__ = [
    "diagnose",
    "exit_code",
    "fleet_exit_code",
    "judge",
    "judge_dose_level",
    "validate",
    "wilson_interval",
]
