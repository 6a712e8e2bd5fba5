"""The robot spec's schema: frozen pydantic models and their cross-field checks.

Parse, then trust: every field is validated here once, unknown keys are rejected with a
"did you mean" hint, and every error is one :class:`~safetykit.errors.SpecError` naming the
file, the key path and the YAML line. Derived quantities of the model (mu_O, mu_R, R, b_Y)
are properties of :class:`RobotSpec`, computed from the validated fields.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)

from safetykit.errors import SpecError
from safetykit.spec import keypaths

SPEC_SCHEMA = "safetykit.robot/1"
METRICS = ("collisions_per_km", "time_overhead", "p_miss", "success_rate")

Finite = Annotated[float, Field(strict=True, allow_inf_nan=False)]
Positive = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0)]
NonNegative = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0)]
Probability = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, lt=1)]
Name = Annotated[str, Field(strict=True, min_length=1, max_length=200)]


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Body(_Frozen):
    """Disc footprint and drive of the robot [m, m/s]."""

    radius: Positive
    drive: Literal["differential", "holonomic"] = "differential"
    wheel_radius: Positive | None = None
    axle_track: Positive | None = None
    max_speed: Positive
    cruise_speed: Positive

    @model_validator(mode="after")
    def _speeds(self) -> Body:
        if self.cruise_speed > self.max_speed:
            raise ValueError(f"cruise_speed {self.cruise_speed} exceeds max_speed {self.max_speed}")
        if self.drive == "differential" and (self.wheel_radius is None or self.axle_track is None):
            raise ValueError("a differential drive needs wheel_radius and axle_track")
        return self


class Zones(_Frozen):
    """Red and yellow zone radii measured from the body outline [m]."""

    red: Positive
    yellow: Positive

    @model_validator(mode="after")
    def _order(self) -> Zones:
        if not self.red < self.yellow:
            raise ValueError(f"red ({self.red}) must be smaller than yellow ({self.yellow})")
        return self


class SensorError(_Frozen):
    """Range error N(bias, sigma^2) added to each reading [m].

    ``correlation_time`` [s] makes the error persist in time (a first-order autoregressive
    process with that time constant, the same N(bias, sigma^2) at every cycle); 0, the
    default, draws it afresh every duty cycle (white noise). A faulty sensor's error is
    usually persistent: a dirty or misaligned sensor reads long for seconds, not for 32 ms.
    """

    sigma: NonNegative = 0.0
    bias: Finite = 0.0
    correlation_time: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=1e6)] = 0.0


class Sensor(_Frozen):
    """One proximity sensor: mount pose, beam, fusion weight, steering and error."""

    name: Name
    kind: Name = "infrared"
    x: Finite = 0.0
    y: Finite = 0.0
    heading_deg: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-360, le=360)] = 0.0
    range: Positive
    fov_deg: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=360)] = 0.0
    rays: Annotated[int, Field(strict=True, ge=1, le=4096)] = 1
    weight: NonNegative
    steering: tuple[Finite, Finite] | None = None
    error: SensorError = SensorError()

    @model_validator(mode="after")
    def _beam(self) -> Sensor:
        if self.fov_deg == 0 and self.rays != 1:
            raise ValueError(f"fov_deg 0 is a single ray, but rays is {self.rays}")
        return self


class Fusion(_Frozen):
    """Correlation of sensor errors and how correlated errors are injected."""

    correlation: Any = "independent"
    repair: Literal["none", "nearest"] = "none"
    injection: Literal["cholesky", "scaling"] = "cholesky"

    @field_validator("correlation", mode="before")
    @classmethod
    def _parse_correlation(cls, value: Any) -> Any:
        return _parse_correlation(value)

    @property
    def correlation_kind(self) -> str:
        """``independent``, ``matrix``, ``circulant`` or ``toeplitz``."""
        if self.correlation == "independent":
            return "independent"
        if isinstance(self.correlation, Mapping):
            return next(iter(self.correlation))
        return "matrix"

    @property
    def correlation_values(self) -> tuple | None:
        """None, the first row (circulant, toeplitz) or the rows of a full matrix."""
        if self.correlation == "independent":
            return None
        if isinstance(self.correlation, Mapping):
            return next(iter(self.correlation.values()))
        return self.correlation


def _finite_row(row: Any, what: str) -> tuple[float, ...]:
    if not isinstance(row, (list, tuple)) or not row:
        raise ValueError(f"{what} must be a non-empty list of numbers")
    out = []
    for value in row:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{what} must hold numbers, found {value!r}")
        if not math.isfinite(value):
            raise ValueError(f"{what} must hold finite numbers, found {value!r}")
        out.append(float(value))
    return tuple(out)


def _parse_correlation(value: Any) -> Any:
    if value == "independent":
        return "independent"
    if isinstance(value, Mapping):
        if len(value) != 1 or next(iter(value)) not in ("circulant", "toeplitz"):
            keys = ", ".join(map(str, value)) or "nothing"
            raise ValueError(f"expected {{circulant: [row]}} or {{toeplitz: [row]}}, got {keys}")
        kind, row = next(iter(value.items()))
        return {kind: _finite_row(row, f"the {kind} row")}
    if isinstance(value, (list, tuple)) and value and isinstance(value[0], (list, tuple)):
        return tuple(_finite_row(row, "each matrix row") for row in value)
    raise ValueError(
        "must be 'independent', a full matrix, {circulant: [row]} or {toeplitz: [row]}"
    )


class Arena(_Frozen):
    """Walled rectangle [m]; the origin is its lower-left corner."""

    width: Positive
    height: Positive


class Obstacles(_Frozen):
    """Unknown static obstacles: how many, what shape, how big, how placed."""

    count: Annotated[int, Field(strict=True, ge=0, le=100_000)] | None = None
    density: NonNegative | None = None
    shape: Literal["box", "cylinder"] = "box"
    side: Positive | None = None
    diameter: Positive | None = None
    mean_radius: Positive | None = None
    size_spread: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, lt=1)] = 0.0
    clustering_k: Positive | None = None

    @model_validator(mode="after")
    def _one_of(self) -> Obstacles:
        if (self.count is None) == (self.density is None):
            raise ValueError("give exactly one of count and density")
        sizes = [k for k in ("side", "diameter", "mean_radius") if getattr(self, k) is not None]
        if len(sizes) != 1:
            raise ValueError("give exactly one of side, diameter and mean_radius")
        if self.side is not None and self.shape != "box":
            raise ValueError("side is for boxes; a cylinder takes diameter")
        if self.diameter is not None and self.shape != "cylinder":
            raise ValueError("diameter is for cylinders; a box takes side")
        return self

    @property
    def mean_radius_m(self) -> float:
        """mu_R [m]: half the box side, half the cylinder diameter, or as given."""
        if self.side is not None:
            return self.side / 2
        if self.diameter is not None:
            return self.diameter / 2
        return float(self.mean_radius)  # type: ignore[arg-type]


class Environment(_Frozen):
    arena: Arena
    obstacles: Obstacles


Point = tuple[Finite, Finite]


class Mission(_Frozen):
    """A straight planned path of a given length, or a polyline of waypoints [m]."""

    length: Positive | None = None
    waypoints: Annotated[tuple[Point, ...], Field(min_length=2)] | None = None

    @model_validator(mode="after")
    def _one_of(self) -> Mission:
        if (self.length is None) == (self.waypoints is None):
            raise ValueError("give exactly one of length and waypoints")
        if self.waypoints is not None and self.length_m <= 0:
            raise ValueError("the waypoints must not all coincide")
        return self

    @property
    def length_m(self) -> float:
        """d [m], the planned path length."""
        if self.waypoints is None:
            return float(self.length)  # type: ignore[arg-type]
        points = np.asarray(self.waypoints, dtype=float)
        return float(np.sum(np.hypot(*np.diff(points, axis=0).T)))


class ModelConfig(_Frozen):
    variant: Literal["corrected", "paper", "calibrated"] = "corrected"


class SimulationConfig(_Frozen):
    episodes: Annotated[int, Field(strict=True, ge=1, le=10_000_000)] = 2000
    max_time_factor: Annotated[float, Field(strict=True, allow_inf_nan=False, gt=1, le=1000)] = 5.0


class ExtraFactor(_Frozen):
    path: Name
    bounds: tuple[Finite, Finite]


class SensitivityConfig(_Frozen):
    sigma_bounds: tuple[NonNegative, NonNegative] = (0.0, 0.05)
    extra_factors: tuple[ExtraFactor, ...] = ()
    samples: Annotated[int, Field(strict=True, ge=8, le=1 << 20)] = 1024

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


class Criterion(_Frozen):
    """One acceptance criterion: a metric and its ``max`` or ``min`` limit."""

    metric: Literal["collisions_per_km", "time_overhead", "p_miss", "success_rate"]
    max: NonNegative | None = None
    min: NonNegative | None = None
    confidence: Probability = 0.95

    @model_validator(mode="after")
    def _one_of(self) -> Criterion:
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


class RobotSpec(_Frozen):
    """A validated robot spec: one robot configuration, its environment and its missions."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    schema_: Literal["safetykit.robot/1"] | None = Field(default=None, alias="schema")
    name: Name
    description: Annotated[str, Field(strict=True, max_length=10_000)] = ""
    body: Body
    duty_cycle: Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, le=10)]
    zones: Zones
    sensors: Annotated[tuple[Sensor, ...], Field(min_length=1, max_length=256)]
    fusion: Fusion = Fusion()
    environment: Environment
    missions: Annotated[tuple[Mission, ...], Field(min_length=1, max_length=100)]
    model: ModelConfig = ModelConfig()
    simulation: SimulationConfig = SimulationConfig()
    sensitivity: SensitivityConfig = SensitivityConfig()
    acceptance: tuple[Criterion, ...] = ()

    _source_file: str = PrivateAttr(default="<spec>")
    _lines: dict[str, int] = PrivateAttr(default_factory=dict)
    _text: str = PrivateAttr(default="")

    # ------------------------------------------------------------------ provenance
    @property
    def source_file(self) -> str:
        """The file (or built-in name) this spec was read from."""
        return self._source_file

    @property
    def source_text(self) -> str:
        """The exact text the spec was read from."""
        return self._text

    @property
    def sha256(self) -> str:
        """sha256 of the exact text read."""
        return hashlib.sha256(self._text.encode("utf-8")).hexdigest()

    def locate(self, key_path: str) -> int | None:
        """The 1-based YAML line of ``key_path`` (or of its nearest present parent)."""
        return keypaths.locate(self._lines, key_path)

    def error(self, key_path: str, message: str) -> SpecError:
        """A :class:`SpecError` located at ``key_path`` of this spec's file."""
        return SpecError(message, file=self._source_file, key=key_path, line=self.locate(key_path))

    # ------------------------------------------------------------------ derived values
    @property
    def arena_area(self) -> float:
        """Arena area [m^2]."""
        return self.environment.arena.width * self.environment.arena.height

    @property
    def obstacle_density(self) -> float:
        """mu_O [1/m^2]: the given density, or count / arena area."""
        obstacles = self.environment.obstacles
        if obstacles.density is not None:
            return obstacles.density
        return obstacles.count / self.arena_area  # type: ignore[operator]

    @property
    def obstacle_count(self) -> float:
        """Expected number of obstacles in the arena."""
        obstacles = self.environment.obstacles
        if obstacles.count is not None:
            return float(obstacles.count)
        return self.obstacle_density * self.arena_area

    @property
    def obstacle_mean_radius(self) -> float:
        """mu_R [m]."""
        return self.environment.obstacles.mean_radius_m

    @property
    def roi_radius(self) -> float:
        """R = mu_R + r_Y [m], the region-of-interest radius (docs/model.md)."""
        return self.obstacle_mean_radius + self.zones.yellow

    @property
    def yellow_band(self) -> float:
        """b_Y = r_Y - r_R [m]."""
        return self.zones.yellow - self.zones.red

    @property
    def sensor_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.sensors)

    @property
    def weights(self) -> np.ndarray:
        """Raw fusion weights w_i, shape (sensors,)."""
        return np.array([s.weight for s in self.sensors], dtype=float)

    @property
    def sigmas(self) -> np.ndarray:
        """Error standard deviations sigma_i [m], shape (sensors,)."""
        return np.array([s.error.sigma for s in self.sensors], dtype=float)

    @property
    def biases(self) -> np.ndarray:
        """Error means mu_i [m], shape (sensors,)."""
        return np.array([s.error.bias for s in self.sensors], dtype=float)

    # ------------------------------------------------------------------ variations
    def with_values(self, updates: Mapping[str, Any]) -> RobotSpec:
        """A validated copy with the fields at the dotted key paths replaced.

        ``updates`` maps paths such as ``sensors[3].error.sigma`` or
        ``environment.obstacles.count`` to new values. The copy keeps this spec's source.
        """
        data = self.model_dump(mode="json", by_alias=True, exclude_none=True)
        for path, value in updates.items():
            keypaths.set_path(data, path, value)
        spec = _validate(data, self._source_file, self._lines)
        spec._text = self._text
        return spec

    def numeric_value(self, path: str) -> float:
        """The number at a dotted key path (for ``sensitivity.extra_factors``)."""
        value: Any = self.model_dump(by_alias=True)
        for part in keypaths.split_path(path):
            try:
                value = value[part]
            except (KeyError, IndexError, TypeError):
                raise self.error(path, "no such field in the spec") from None
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(path, f"is not a number (found {value!r})")
        return float(value)


def _validate(data: Any, file: str, lines: dict[str, int]) -> RobotSpec:
    if not isinstance(data, Mapping):
        raise SpecError("the spec must be a mapping of keys to values", file=file, line=1)
    try:
        spec = RobotSpec.model_validate(data)
    except ValidationError as exc:
        errors = exc.errors()
        # A misspelt key shows as "unknown" and "missing": the unknown one carries the hint.
        first = min(errors, key=lambda e: e["type"] != "extra_forbidden")
        path = keypaths.loc_to_path(tuple(first["loc"]))
        more = f" (and {len(errors) - 1} more problem(s))" if len(errors) > 1 else ""
        raise SpecError(
            keypaths.message(RobotSpec, first) + more,
            file=file,
            key=path or None,
            line=keypaths.locate(lines, path),
        ) from None
    spec._source_file = file
    spec._lines = lines
    _check_consistency(spec)
    return spec


def _check_consistency(spec: RobotSpec) -> None:
    """Checks that span several fields; each names the key it blames."""
    names = spec.sensor_names
    for i, name in enumerate(names):
        if name in names[:i]:
            raise spec.error(f"sensors[{i}].name", f"duplicate sensor name {name!r}")
    for i, sensor in enumerate(spec.sensors):
        if sensor.range <= spec.zones.yellow:
            raise spec.error(
                f"sensors[{i}].range",
                f"range {sensor.range} m does not reach the yellow zone ({spec.zones.yellow} m)",
            )
    if spec.weights.sum() <= 0:
        raise spec.error("sensors", "the fusion weights sum to 0: at least one must be positive")
    kind, values = spec.fusion.correlation_kind, spec.fusion.correlation_values
    n = len(spec.sensors)
    if kind in ("circulant", "toeplitz") and len(values) != n:  # type: ignore[arg-type]
        raise spec.error(
            f"fusion.correlation.{kind}",
            f"the row has {len(values)} entries but there are {n} sensors",  # type: ignore[arg-type]
        )
    if kind == "matrix" and (len(values) != n or any(len(r) != n for r in values)):  # type: ignore[arg-type,union-attr]
        raise spec.error("fusion.correlation", f"the matrix must be {n} x {n}, one row per sensor")
    arena = spec.environment.arena
    margin = spec.body.radius + spec.zones.yellow
    for i, mission in enumerate(spec.missions):
        if mission.waypoints is not None:
            for j, (x, y) in enumerate(mission.waypoints):
                if not (
                    margin <= x <= arena.width - margin and margin <= y <= arena.height - margin
                ):
                    raise spec.error(
                        f"missions[{i}].waypoints[{j}]",
                        f"waypoint ({x}, {y}) is not inside the arena with a margin of "
                        f"{margin:.3g} m (body radius + yellow zone)",
                    )
        else:
            usable = math.hypot(arena.width - 2 * margin, arena.height - 2 * margin)
            if mission.length_m > usable:
                raise spec.error(
                    f"missions[{i}].length",
                    f"a straight path of {mission.length_m} m does not fit in the arena "
                    f"(at most {usable:.3g} m with the margin of body radius + yellow zone)",
                )
    for i, factor in enumerate(spec.sensitivity.extra_factors):
        key = f"sensitivity.extra_factors[{i}].path"
        if factor.path.startswith("sensitivity") or factor.path.startswith("acceptance"):
            raise spec.error(key, "a factor must be a field of the robot or its environment")
        try:
            spec.numeric_value(factor.path)
        except SpecError as exc:
            raise spec.error(key, f"{factor.path!r} {exc.message}") from None


def spec_json_schema() -> dict[str, Any]:
    """The JSON Schema of the robot spec (``safetykit schema``)."""
    schema = RobotSpec.model_json_schema(by_alias=True)
    schema["$id"] = SPEC_SCHEMA
    return schema
