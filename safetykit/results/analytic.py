"""Results of the closed-form model (:mod:`safetykit.model`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from safetykit.results.record import Record


@dataclass(frozen=True)
class SensorSensitivity(Record):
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
class MissionModel(Record):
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


@dataclass(frozen=True)
class ModelResult(Record):
    """The closed-form model for every mission of a spec, in one variant."""

    variant: str
    fused_sigma_m: float
    fused_bias_m: float
    weight_sum: float
    correlation_min_eigenvalue: float
    correlation_repair_distance: float | None
    missions: tuple[MissionModel, ...]
    warnings: tuple[str, ...] = ()
