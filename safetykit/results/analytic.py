"""Results of the closed-form model (:mod:`safetykit.model`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class SensorSensitivity:
    """Exact local sensitivity of one sensor (docs/model.md, Eq. 7 corrected).

    Attributes
    ----------
    time
        dE[T]/dsigma_i [s/m].
    collisions
        dE[CC]/dsigma_i [1/m].
    """

    time: float
    collisions: float


@dataclass(frozen=True)
class MissionModel:
    """The closed-form model for one mission.

    ``expected_time_s`` and ``expected_collisions`` are ``None`` where the model is outside its
    validity domain (``valid`` is then false and ``warnings`` says why).
    """

    length_m: float
    expected_time_perfect_s: float | None
    expected_time_s: float | None
    expected_collisions: float | None
    p_obstacle_yellow: float
    p_miss: float
    p_miss_raw: float
    valid: bool
    warnings: tuple[str, ...]
    sensitivity: Mapping[str, SensorSensitivity]
    domain: Mapping[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "length_m": self.length_m,
            "expected_time_perfect_s": self.expected_time_perfect_s,
            "expected_time_s": self.expected_time_s,
            "expected_collisions": self.expected_collisions,
            "p_obstacle_yellow": self.p_obstacle_yellow,
            "p_miss": self.p_miss,
            "p_miss_raw": self.p_miss_raw,
            "valid": self.valid,
            "warnings": list(self.warnings),
            "sensitivity": {
                name: {"time": s.time, "collisions": s.collisions}
                for name, s in self.sensitivity.items()
            },
            "domain": dict(self.domain),
        }


@dataclass(frozen=True)
class ModelResult:
    """The closed-form model for every mission of a spec, in one variant."""

    variant: str
    fused_sigma_m: float
    fused_bias_m: float
    weight_sum: float
    correlation_min_eigenvalue: float
    correlation_repair_distance: float | None
    missions: tuple[MissionModel, ...]
    warnings: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "variant": self.variant,
            "fused_sigma_m": self.fused_sigma_m,
            "fused_bias_m": self.fused_bias_m,
            "weight_sum": self.weight_sum,
            "correlation_min_eigenvalue": self.correlation_min_eigenvalue,
            "correlation_repair_distance": self.correlation_repair_distance,
            "warnings": list(self.warnings),
            "missions": [m.to_dict() for m in self.missions],
        }
