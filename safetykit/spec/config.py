"""The spec's run configuration: model variant, simulation, sensitivity, acceptance criteria."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field, ValidationInfo, field_validator, model_validator

from safetykit.spec.fields import Bounded, ErrorSize, Frozen, Limit, Name, Probability, TimeFactor

RelativeTolerance = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=10)]


class ValidationTolerance(Frozen):
    """How far the model may lie outside the simulator's CI and still agree with it."""

    time: RelativeTolerance = Field(
        default=0.1,
        description="[-] Relative tolerance of E[T] against the simulated mean time: the "
        "simulator's 95 % CI is widened on each side by this fraction of its mean.",
        examples=[0.1],
    )
    collisions: RelativeTolerance = Field(
        default=0.25,
        description="[-] Relative tolerance of E[CC] against the simulated red-zone entries per "
        "mission (floor 0.01 entries, docs/results.md).",
        examples=[0.25],
    )
    success: RelativeTolerance = Field(
        default=0.05,
        description="[-] Relative tolerance of the model's success (1: every mission arrives) "
        "against the simulated success rate.",
        examples=[0.05],
    )


class ModelConfig(Frozen):
    """Which closed-form model variant the assessment reports."""

    variant: Literal["corrected", "paper", "calibrated", "persistent"] = Field(
        default="corrected",
        description="[-] Model variant: `corrected` (errata fixed), `paper` (as published), "
        "`calibrated` or `persistent` (per sensor and duty cycle, persistent errors; "
        "docs/model.md).",
    )
    validation_tolerance: ValidationTolerance = Field(
        default=ValidationTolerance(),
        description="[-] Relative tolerances of the model-against-simulator validation "
        "(docs/results.md, `validation`).",
    )


class SimulationConfig(Frozen):
    """How many Monte Carlo episodes, and when an episode times out."""

    episodes: Annotated[int, Field(strict=True, ge=1, le=10_000_000)] = Field(
        default=2000, description="[-] Simulated episodes per mission.", examples=[2000]
    )
    max_time_factor: TimeFactor = Field(
        default=5.0,
        description="[-] Episode timeout as a multiple of the free-path time d / v.",
        examples=[5.0],
    )


class ExtraFactor(Frozen):
    """A further numeric spec field varied by the sensitivity analysis."""

    path: Name = Field(
        description="[-] Dotted key path of a numeric field of the robot or its environment.",
        examples=["environment.obstacles.count"],
    )
    # Each bound must itself be a valid value of the field (checked when the factor is used).
    bounds: tuple[Bounded, Bounded] = Field(
        description="[field unit] Range [low, high] of the factor, low < high.",
        examples=[[5, 25]],
    )


class SensitivityConfig(Frozen):
    """The sensitivity analysis: sigma range, extra factors, Sobol sample size."""

    sigma_bounds: tuple[ErrorSize, ErrorSize] = Field(
        default=(0.0, 0.05),
        description="[m] Range [low, high] of every sensor's sigma as a Sobol factor.",
        examples=[[0.0, 0.05]],
    )
    extra_factors: tuple[ExtraFactor, ...] = Field(
        default=(), description="[-] Further numeric spec fields to vary, each with its bounds."
    )
    samples: Annotated[int, Field(strict=True, ge=8, le=1 << 20)] = Field(
        default=1024, description="[-] Sobol base sample N, a power of 2.", examples=[1024]
    )

    @model_validator(mode="after")
    def _check(self) -> SensitivityConfig:
        low, high = self.sigma_bounds
        if not low < high:
            raise ValueError(f"sigma_bounds must be [low, high] with low < high, got {low}, {high}")
        if self.samples & (self.samples - 1):
            raise ValueError(
                f"samples must be a power of 2 (Sobol base sample), got {self.samples}"
            )
        for factor in self.extra_factors:
            if not factor.bounds[0] < factor.bounds[1]:
                raise ValueError(f"bounds of {factor.path} must be [low, high] with low < high")
        return self


#: The metric whose ``max`` is a speed and whose evidence is an exceedance count
#: (docs/results.md, "Impact speed").
IMPACT_METRIC = "impact_speed_mps"


class Criterion(Frozen):
    """One acceptance criterion: a metric and its ``max`` or ``min`` limit."""

    metric: Literal[
        "collisions_per_km", "time_overhead", "p_miss", "success_rate", "impact_speed_mps"
    ] = Field(
        description="[-] The metric judged: collisions_per_km [1/km], time_overhead E[T] / "
        "(d / v) - 1 [-], p_miss [-], success_rate [-] or impact_speed_mps [m/s] (the robot's "
        "speed when it enters the red zone: `max` bounds the per-episode probability of an "
        'entry faster than `max`, see `p_max`; docs/results.md, "Impact speed").',
        examples=["p_miss"],
    )
    max: Limit | None = Field(
        default=None,
        description="[metric unit] Upper limit (exactly one of max and min); at most 1 for a "
        "probability; positive for impact_speed_mps [m/s].",
        examples=[0.01],
    )
    min: Limit | None = Field(
        default=None,
        description="[metric unit] Lower limit; not for impact_speed_mps.",
        examples=[0.99],
    )
    confidence: Probability = Field(
        default=0.95,
        description="[-] Confidence of the one-sided bound the limit is judged on, in (0, 1).",
        examples=[0.95],
    )
    method: Literal["crude", "rare_event"] = Field(
        default="crude",
        description="[-] How the simulator evidence is gathered: crude (the campaign's "
        "episodes) or rare_event (also a rare-event estimate per mission: importance sampling "
        "of sensor errors that outlast the mission, else subset simulation; "
        "docs/rare-events.md; the row is judged on that estimate when it ran and passed its "
        "own checks, else on the crude bound, which is otherwise only a check). "
        "rare_event: collisions_per_km only.",
        examples=["rare_event"],
    )
    p_max: Probability | None = Field(
        default=None,
        description="[-] For impact_speed_mps only: the tolerated per-episode probability "
        "of a red-zone entry faster than `max`, in (0, 1); the row passes when no episode exceeds "
        "`max` and the Clopper-Pearson upper bound of that probability at `confidence` is at "
        "most `p_max`. Default 1 - confidence (the 95/95 convention of a one-sided tolerance "
        "bound: 59 episodes without an exceedance at 0.95).",
        examples=[0.01],
    )

    @field_validator("max")
    @classmethod
    def _positive_speed(cls, value: float | None, info: ValidationInfo) -> float | None:
        if info.data.get("metric") == IMPACT_METRIC and value is not None and value <= 0:
            raise ValueError(
                f"{IMPACT_METRIC} max is a speed [m/s]: it must be positive, got {value}"
            )
        return value

    @field_validator("min")
    @classmethod
    def _no_impact_minimum(cls, value: float | None, info: ValidationInfo) -> float | None:
        if info.data.get("metric") == IMPACT_METRIC and value is not None:
            raise ValueError(
                f"{IMPACT_METRIC} takes max only (the speed [m/s] an entry into the red zone "
                "may not exceed); a lower limit on impact speeds bounds no hazard: use max"
            )
        return value

    @field_validator("method")
    @classmethod
    def _rare_event_on_rates(cls, value: str, info: ValidationInfo) -> str:
        metric = info.data.get("metric")
        if value == "rare_event" and metric is not None and metric != "collisions_per_km":
            raise ValueError(
                f"method rare_event estimates collision rates only: use it on "
                f"collisions_per_km, not {metric}"
            )
        return value

    @field_validator("p_max")
    @classmethod
    def _p_max_on_impact(cls, value: float | None, info: ValidationInfo) -> float | None:
        metric = info.data.get("metric")
        if value is not None and metric is not None and metric != IMPACT_METRIC:
            raise ValueError(
                f"p_max is the tolerated probability of an impact above max: use it on "
                f"{IMPACT_METRIC}, not {metric}"
            )
        return value

    @model_validator(mode="after")
    def _one_of(self) -> Criterion:
        if self.metric == IMPACT_METRIC and self.max is None:
            raise ValueError(f"{IMPACT_METRIC} needs max, the speed [m/s] an impact may not exceed")
        if (self.max is None) == (self.min is None):
            raise ValueError("give exactly one of max and min")
        if self.metric in ("p_miss", "success_rate") and (self.max or self.min or 0) > 1:
            raise ValueError(f"{self.metric} is a probability: its limit must be within [0, 1]")
        return self

    @property
    def kind(self) -> str:
        return "max" if self.max is not None else "min"

    @property
    def limit(self) -> float:
        return float(self.max if self.max is not None else self.min)  # type: ignore[arg-type]

    @property
    def tolerated(self) -> float:
        """The tolerated per-episode probability of an impact above ``max``
        (:data:`IMPACT_METRIC`): ``p_max``, default ``1 - confidence``."""
        if self.p_max is not None:
            return float(self.p_max)
        return round(1.0 - float(self.confidence), 12)  # 0.05, not 0.050000000000000044
