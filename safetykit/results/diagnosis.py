"""The diagnosis of the failing criterion rows: sensing, or the environment and controller.

Every assessment also judges its criteria on the spec with perfect sensing
(:func:`safetykit.spec.variants.perfect_sensing`) in the same worlds: the same seed and
episode keys in the simulator, the model at fused sigma 0 (Eq. 3, ``p_miss`` 0).
:func:`diagnose` pairs each criterion row with its perfect-sensing row (docs/results.md,
``diagnosis``):

- a row that passes has cause ``none``;
- a row that fails or is inconclusive and fails with perfect sensing too
  (``fails_with_perfect_sensing``) has cause ``environment_or_controller`` and no sensors:
  removing every sensor error does not fix it;
- a row that fails or is inconclusive only with the spec's sensing (its perfect-sensing row
  passes) has cause ``sensing`` and names the sensors by :data:`SENSOR_RULE`;
- a row that fails or is inconclusive while its perfect-sensing row is inconclusive is
  undiagnosed: cause ``none``, with a note (the evidence decides neither; more episodes);
- a row that was not evaluated (no value: the simulator switched off) has cause ``none``
  with a note: there is no evidence to diagnose.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from safetykit.results.criteria import CriterionResult

CAUSES = ("sensing", "environment_or_controller", "none")

#: How a ``sensing`` row names its sensors (also in the results file, ``diagnosis.rule``).
SENSOR_RULE = (
    "the sensors with nominal error (sigma, bias or response noise) whose single fault has a "
    "significant effect on the failing metric in the single-fault campaign (simulator rows: "
    "the 95 % interval of the paired difference above 0, at the row's mission, else the "
    "campaign's; model rows: the exact effect above 0), largest effect first; "
    "collisions_per_km is judged on extra collisions, time_overhead and success_rate on extra "
    "time (timeouts count at the timeout); p_miss names every sensor with nominal error and a "
    "nonzero fusion weight. Without a campaign, or when it singles out none of them, every "
    "sensor with nominal error is named"
)

#: The single-fault effect a metric is judged on.
EFFECT_OF = {
    "collisions_per_km": "extra_collisions",
    "time_overhead": "extra_time_s",
    "success_rate": "extra_time_s",
}

CI_OF = {"extra_collisions": "extra_collisions_ci95", "extra_time_s": "extra_time_ci95"}


@dataclass(frozen=True)
class DiagnosedRow:
    """One criterion row and its cause (docs/results.md, ``diagnosis.criteria``)."""

    metric: str
    source: str
    mission: int
    status: str
    fails_with_perfect_sensing: bool
    cause: str
    sensors: tuple[str, ...]
    perfect_status: str | None
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "metric": self.metric,
            "source": self.source,
            "mission": self.mission,
            "status": self.status,
            "fails_with_perfect_sensing": self.fails_with_perfect_sensing,
            "cause": self.cause,
            "sensors": list(self.sensors),
            "perfect_sensing_status": self.perfect_status,
            "note": self.note,
        }


@dataclass(frozen=True)
class Diagnosis:
    """The perfect-sensing rows and the diagnosis of every criterion row.

    ``perfect_sensing`` holds the criteria judged on the perfect-sensing variant (its
    simulator rows not evaluated when ``simulated`` is false: ``--no-sim``).
    """

    perfect_sensing: tuple[CriterionResult, ...]
    criteria: tuple[DiagnosedRow, ...]
    simulated: bool
    rule: str = SENSOR_RULE

    def to_dict(self) -> dict[str, Any]:
        return {
            "perfect_sensing": {
                "criteria": [c.to_dict() for c in self.perfect_sensing],
                "simulated": self.simulated,
            },
            "criteria": [r.to_dict() for r in self.criteria],
            "rule": self.rule,
        }

    def by_cause(self, cause: str) -> tuple[DiagnosedRow, ...]:
        """The rows with this cause, in the criteria's order."""
        return tuple(r for r in self.criteria if r.cause == cause)

    @property
    def blamed_sensors(self) -> tuple[str, ...]:
        """Every sensor a ``sensing`` row names, first appearance first."""
        return tuple(dict.fromkeys(s for r in self.by_cause("sensing") for s in r.sensors))
