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
from typing import Annotated, Any, Literal, get_args

from pydantic import Field

from safetykit.results.criteria import CriterionResult, Status
from safetykit.results.record import Record, Resolve

Cause = Literal["sensing", "environment_or_controller", "none"]
CAUSES: tuple[Cause, ...] = get_args(Cause)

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
class DiagnosedRow(Record):
    """One criterion row and its cause (docs/results.md, ``diagnosis.criteria``)."""

    metric: str
    source: str
    mission: int
    status: Status
    fails_with_perfect_sensing: bool
    cause: Cause
    sensors: tuple[str, ...]
    perfect_status: Annotated[Status | None, Field(alias="perfect_sensing_status")]
    note: str = ""


@dataclass(frozen=True)
class Diagnosis(Record):
    """The perfect-sensing rows and the diagnosis of every criterion row.

    ``perfect_sensing`` holds the criteria judged on the perfect-sensing variant (its
    simulator rows not evaluated when ``simulated`` is false: ``--no-sim``).
    """

    perfect_sensing: tuple[CriterionResult, ...]
    criteria: tuple[DiagnosedRow, ...]
    simulated: bool
    rule: str = SENSOR_RULE

    def json_out(self, data: dict[str, Any]) -> dict[str, Any]:
        perfect = {"criteria": data.pop("perfect_sensing"), "simulated": data.pop("simulated")}
        return {"perfect_sensing": perfect, **data}

    @classmethod
    def json_schema(cls, fields: dict[str, Any], resolve: Resolve) -> dict[str, Any]:
        own = fields["properties"]
        perfect = {"criteria": own["perfect_sensing"], "simulated": own["simulated"]}
        perfect_schema = {"type": "object", "properties": perfect, "required": ["criteria"]}
        properties = {"perfect_sensing": perfect_schema, "criteria": own["criteria"]}
        required = ["perfect_sensing", "criteria"]
        return fields | {"properties": properties | {"rule": own["rule"]}, "required": required}

    @classmethod
    def json_in(cls, data: Any) -> Any:
        if isinstance(data, dict) and isinstance(data.get("perfect_sensing"), dict):
            perfect = data["perfect_sensing"]
            return {
                **data,
                "perfect_sensing": perfect.get("criteria"),
                "simulated": perfect.get("simulated"),
            }
        return data

    def by_cause(self, cause: str) -> tuple[DiagnosedRow, ...]:
        """The rows with this cause, in the criteria's order."""
        return tuple(r for r in self.criteria if r.cause == cause)

    @property
    def blamed_sensors(self) -> tuple[str, ...]:
        """Every sensor a ``sensing`` row names, first appearance first."""
        return tuple(dict.fromkeys(s for r in self.by_cause("sensing") for s in r.sensors))
