"""Results of the margin search (:mod:`safetykit.sensitivity.margins`, docs/margins.md).

A margin is the largest severity of one fault at which every model-source acceptance
criterion still passes; ``None`` (JSON ``null``) with a note when no such number exists in
the searched range (beyond it, or failing at zero severity, or no criterion to hold).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Annotated, Any

from pydantic import Field, JsonValue

from safetykit.results.record import Record, Resolve


@dataclass(frozen=True)
class SensorMargin(Record):
    """One sensor's model margins, the other sensors at their nominal errors.

    Attributes
    ----------
    sensor : the sensor's name.
    sigma_nominal_m, bias_nominal_m : the spec's error of this sensor [m].
    sigma_max_m : largest sigma of this sensor [m] at which every model criterion passes,
        or ``None`` (see ``notes``).
    bias_max_m : largest positive bias (readings too long) [m], or ``None``.
    limiting_criterion, bias_limiting_criterion : the metric that fails first as sigma
        (resp. bias) grows past the margin, ``None`` without a margin.
    limiting_mission, bias_limiting_mission : index of the mission it fails on.
    searched_to_m : upper end of both searches (the sensor's range) [m].
    notes : why a margin is ``None``, monotonicity findings, fault modes the model lacks.
    """

    sensor: Annotated[str, Field(exclude=True)]
    sigma_nominal_m: float
    bias_nominal_m: float
    sigma_max_m: float | None
    bias_max_m: float | None
    limiting_criterion: str | None
    bias_limiting_criterion: str | None
    limiting_mission: int | None
    bias_limiting_mission: int | None
    searched_to_m: float
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class FusedMargin(Record):
    """The all-sensor margin: every sensor's sigma scaled together, as the fused sigma.

    Attributes
    ----------
    sigma_max_m : fused sigma [m] at which the first model criterion fails, or ``None``.
    sigma_nominal_m : the spec's fused sigma [m].
    scale : ``sigma_max_m / sigma_nominal_m``, the factor on every sensor's sigma
        (``None`` without a margin or at a zero nominal fused sigma).
    limiting_criterion, limiting_mission : what fails first, and on which mission.
    searched_to_m : upper end of the search (10 b_Y) [m].
    notes : why ``sigma_max_m`` is ``None``, monotonicity findings.
    """

    sigma_max_m: float | None
    sigma_nominal_m: float
    scale: float | None
    limiting_criterion: str | None
    limiting_mission: int | None
    searched_to_m: float
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class MarginsResult(Record):
    """Model margins of every sensor and the fused margin (docs/margins.md).

    ``simulation`` maps each sensor to its simulator brackets, ``{"sigma_max_m": [lo, hi],
    "bias_max_m": [lo, hi], ...}`` from the dose-response curves
    (:meth:`safetykit.results.paired.DoseResponse.simulation_margins`), empty when the
    simulator's sensitivity stage did not run; ``notes`` says what the search relies on.
    """

    variant: str
    criteria: tuple[str, ...]
    model: tuple[SensorMargin, ...]
    fused: FusedMargin
    notes: tuple[str, ...] = ()
    simulation: Mapping[str, Mapping[str, JsonValue]] = field(default_factory=dict)

    def json_out(self, data: dict[str, Any]) -> dict[str, Any]:
        return {
            **data,
            "model": dict(zip((m.sensor for m in self.model), data["model"], strict=True)),
        }

    @classmethod
    def json_schema(cls, fields: dict[str, Any], resolve: Resolve) -> dict[str, Any]:
        model = {"type": "object", "additionalProperties": fields["properties"]["model"]["items"]}
        return fields | {"properties": fields["properties"] | {"model": model}}

    @classmethod
    def json_in(cls, data: Any) -> Any:
        if isinstance(data, dict) and isinstance(data.get("model"), dict):
            model = [{**m, "sensor": name} for name, m in data["model"].items()]
            return {**data, "model": model}
        return data

    def sensor(self, name: str) -> SensorMargin:
        """The margin of the sensor called ``name`` (``KeyError`` if absent)."""
        for margin in self.model:
            if margin.sensor == name:
                return margin
        raise KeyError(name)
