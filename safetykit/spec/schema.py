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
from safetykit.spec import geometry, keypaths
from safetykit.spec import sensors as instruments

SPEC_SCHEMA = "safetykit.robot/1"
METRICS = ("collisions_per_km", "time_overhead", "p_miss", "success_rate")


# Physical ranges (docs/spec-reference.md). Every number of a spec has one, so that no value
# that validates can overflow, underflow or exhaust the model or the simulator (1e300 obstacles
# per m^2, a speed of 1e-300 m/s, weights of 1e308 summing to inf).
MIN_LENGTH = 1e-3
"""Shortest length of a spec [m]: a millimetre, below what a proximity sensor resolves."""
MAX_LENGTH = 1e4
"""Longest length of a spec [m]: 10 km, far beyond any site, and far below the simulator's
padding coordinate (1e9 m), so that float arithmetic on positions keeps millimetres exact."""
MIN_SPEED, MAX_SPEED = 1e-3, 100.0
"""Speeds [m/s]: from 1 mm/s (slower than that, a mission's timeout is astronomically many
duty cycles) to 100 m/s (faster than any ground robot)."""
MAX_WEIGHT = 1e6
"""Largest raw fusion weight (before normalisation) [-]; the sum of 256 such weights, and its
square, stay far from overflow."""
MIN_WEIGHT = 1e-6
"""Smallest positive raw fusion weight [-]: with a few weights this small alone, squares in the
fused variance would underflow to 0 / 0. A weight may also be exactly 0 (sensor not fused)."""
MAX_STEERING = 1e9
"""Largest magnitude of a Braitenberg steering weight [-] (the Webots Khepera III controller
uses up to 7e4); differences of two stay finite."""
MIN_CLUSTERING_K, MAX_CLUSTERING_K = 0.05, 1e6
"""Gamma shape of obstacle clustering [-]. Below 0.05 the simulator's gamma cell weights
underflow to exactly 0 (half of all draws at k = 1e-3), so a one-cell arena has no cell to put
an obstacle in; above 1e6 the count variance factor 1 + 1/k differs from Poisson's 1 by less
than 1e-6 (use null), and the gamma draws lose precision."""
MAX_DENSITY = 1e4
"""Largest obstacle density [1/m^2]: one per square centimetre. The cross-field checks then
bound it by what fits side by side and by the count the world generator places
(safetykit.spec.geometry)."""
MAX_LIMIT = 1e6
"""Largest acceptance limit [metric unit]: a million collisions per km (one per mm) or a time
overhead of a million is no limit at all."""

# Finite floats (ints accepted, bools not) within their ranges. Steering weights and the bounds
# of a sensitivity factor (each bound is checked against its field when the factor is used):
Bounded = Annotated[
    float, Field(strict=True, allow_inf_nan=False, ge=-MAX_STEERING, le=MAX_STEERING)
]
Probability = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, lt=1)]
Length = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=MIN_LENGTH, le=MAX_LENGTH)]
Coordinate = Annotated[
    float, Field(strict=True, allow_inf_nan=False, ge=-MAX_LENGTH, le=MAX_LENGTH)
]
Speed = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=MIN_SPEED, le=MAX_SPEED)]
ErrorSize = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=MAX_LENGTH)]
# Up to about 11.6 days: longer than any mission, so effectively a constant error.
CorrelationTime = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=1e6)]
Angle = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-360, le=360)]
FieldOfView = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=360)]
Weight = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=MAX_WEIGHT)]
Density = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=MAX_DENSITY)]
Spread = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, lt=1)]
ClusteringK = Annotated[
    float,
    Field(strict=True, allow_inf_nan=False, ge=MIN_CLUSTERING_K, le=MAX_CLUSTERING_K),
]
# Above 1 so a robot on a free path can arrive; 1000 times the free-path time is no limit.
TimeFactor = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=1, le=1000)]
Limit = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=MAX_LIMIT)]
# From 0.1 ms (a 10 kHz loop, faster than any mobile robot's avoidance) to 10 s.
DutyCycle = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=1e-4, le=10)]
Name = Annotated[str, Field(strict=True, min_length=1, max_length=200)]


class _Frozen(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Body(_Frozen):
    """Disc footprint and drive of the robot [m, m/s]."""

    radius: Length = Field(
        description="[m] Body radius of the disc footprint: the disc that encloses the robot; "
        "the zones are measured from its outline.",
        examples=[0.064, 0.308],
    )
    drive: Literal["differential", "holonomic"] = Field(
        default="differential",
        description="[-] Drive kind: `differential` (two driven wheels, turns by their speed "
        "difference) or `holonomic` (moves in any direction).",
    )
    wheel_radius: Length | None = Field(
        default=None,
        description="[m] Radius of the driven wheels; required for a differential drive.",
        examples=[0.0212],
    )
    axle_track: Length | None = Field(
        default=None,
        description="[m] Distance between the two driven wheels; required for a differential "
        "drive, at most the footprint's diameter. Sets the largest turn rate 2 v_max / track.",
        examples=[0.0916],
    )
    max_speed: Speed = Field(
        description="[m/s] Largest forward speed of the drive.", examples=[0.3]
    )
    cruise_speed: Speed = Field(
        description="[m/s] Forward speed on a free path, v in the model; at most max_speed.",
        examples=[0.21],
    )

    @model_validator(mode="after")
    def _speeds(self) -> Body:
        if self.cruise_speed > self.max_speed:
            raise ValueError(f"cruise_speed {self.cruise_speed} exceeds max_speed {self.max_speed}")
        if self.drive == "differential" and (self.wheel_radius is None or self.axle_track is None):
            raise ValueError("a differential drive needs wheel_radius and axle_track")
        return self


class Zones(_Frozen):
    """Red and yellow zone radii measured from the body outline [m]."""

    red: Length = Field(
        description="[m] Red zone r_R from the body outline: an obstacle this close counts as "
        "a collision.",
        examples=[0.026],
    )
    yellow: Length = Field(
        description="[m] Yellow zone r_Y from the body outline, larger than red: an obstacle "
        "this close makes the controller avoid it.",
        examples=[0.086],
    )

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

    sigma: ErrorSize = Field(
        default=0.0,
        description="[m] Standard deviation of the reading error; 0 = noise-free.",
        examples=[0.0, 0.02],
    )
    bias: Coordinate = Field(
        default=0.0,
        description="[m] Mean of the reading error (positive reads long).",
        examples=[0.0],
    )
    correlation_time: CorrelationTime = Field(
        default=0.0,
        description="[s] Time constant of the error's first-order autoregressive persistence; "
        "0 = white noise, drawn afresh every duty cycle.",
        examples=[0.0, 1.0],
    )
    units: Literal["m", "raw"] = Field(
        default="m",
        description="[-] Units of sigma and bias: m (range-equivalent, added to the distance) "
        "or raw (added to a lookup-table sensor's raw value; docs/sensors.md).",
    )


class Sensor(_Frozen):
    """One proximity sensor: mount pose, beam, fusion weight, steering and error."""

    name: Name = Field(
        description="[-] Unique name of the sensor; the sensor's order is its index in "
        "fusion.correlation.",
        examples=["ds0", "lidar"],
    )
    kind: Name = Field(
        default="infrared",
        description="[-] Kind of sensor, free text shown in the report.",
        examples=["infrared", "sonar", "lidar", "depth_camera"],
    )
    x: Coordinate = Field(
        default=0.0,
        description="[m] Mount point, forward of the body centre (robot frame); the mount must "
        "lie on the body, within 10 % of the radius outside the outline.",
        examples=[-0.0404],
    )
    y: Coordinate = Field(
        default=0.0,
        description="[m] Mount point, left of the body centre (robot frame).",
        examples=[0.0496],
    )
    heading_deg: Angle = Field(
        default=0.0,
        description="[deg] Beam axis: 0 = forward, counter-clockwise positive.",
        examples=[129.2],
    )
    range: Length = Field(
        description="[m] Largest distance the sensor reads, from its mount; must exceed the "
        "yellow zone.",
        examples=[0.5, 80.0],
    )
    fov_deg: FieldOfView = Field(
        default=0.0,
        description="[deg] Field of view; 0 = a single ray, else `rays` beams spread over it.",
        examples=[0.0, 180.0],
    )
    # At most 4096 rays per sensor: a 360-degree scan at 0.09 degrees, finer than any lidar.
    rays: Annotated[int, Field(strict=True, ge=1, le=4096)] = Field(
        default=1, description="[-] Number of beams over the field of view.", examples=[1, 91]
    )
    weight: Weight = Field(
        description="[-] Fusion weight w_i before normalisation: 0 (not fused) or from 1e-6 "
        "to 1e6; the weights must not all be 0.",
        examples=[0.016, 1.0],
    )
    steering: tuple[Bounded, Bounded] | None = Field(
        default=None,
        description="[-] Braitenberg (left, right) wheel weights of the reading; default: a "
        "Gaussian weighting over the beam angle.",
        examples=[[-5000, -5000]],
    )
    error: SensorError = Field(
        default=SensorError(), description="[m] Reading error N(bias, sigma^2) and its persistence."
    )
    response: instruments.Response = Field(
        default=instruments.RangeResponse(),
        description="[-] Measurement model: range (metres, default), range_proportional or "
        "lookup_table (docs/sensors.md).",
    )
    faults: tuple[instruments.Fault, ...] = Field(
        default=(),
        description="[-] Fault modes the fault campaigns inject into this sensor, one at a time "
        "(noise, bias, drift, stuck, dropout, blind); none = noise at sensitivity.sigma_bounds' "
        "top.",
    )

    @field_validator("weight")
    @classmethod
    def _weight(cls, value: float) -> float:
        if 0 < value < MIN_WEIGHT:
            raise ValueError(f"a fusion weight must be 0 or at least {MIN_WEIGHT:g}, got {value}")
        return value

    @model_validator(mode="after")
    def _beam(self) -> Sensor:
        if self.fov_deg == 0 and self.rays != 1:
            raise ValueError(f"fov_deg 0 is a single ray, but rays is {self.rays}")
        return self


class Fusion(_Frozen):
    """Correlation of sensor errors and how correlated errors are injected."""

    correlation: Any = Field(
        default="independent",
        description="[-] Correlation of the sensors' errors: `independent`, a full n x n "
        "matrix, {circulant: [row]} or {toeplitz: [row]}, one entry per sensor, each in "
        "[-1, 1].",
        examples=["independent", {"circulant": [1.0, 0.5, 0.5]}],
    )
    repair: Literal["none", "nearest"] = Field(
        default="none",
        description="[-] `nearest` replaces a matrix that is not positive semi-definite by the "
        "nearest correlation matrix; `none` refuses it.",
    )
    injection: Literal["cholesky", "scaling"] = Field(
        default="cholesky",
        description="[-] How correlated errors are drawn: `cholesky` (covariance D C D) or "
        "`scaling` (the paper's E_c = C E); docs/model.md.",
    )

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
        # A correlation lies in [-1, 1]; compare before float() so a huge int cannot overflow.
        if not (isinstance(value, int) or math.isfinite(value)) or not -1 <= value <= 1:
            shown = repr(value) if abs(value) < 1e12 else f"{float(value):.3g}"
            raise ValueError(f"{what} must hold correlations in [-1, 1], found {shown}")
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

    width: Length = Field(description="[m] Extent of the arena along x.", examples=[5.0])
    height: Length = Field(description="[m] Extent of the arena along y.", examples=[5.0])


class Obstacles(_Frozen):
    """Unknown static obstacles: how many, what shape, how big, how placed."""

    count: Annotated[int, Field(strict=True, ge=0, le=geometry.MAX_OBSTACLES)] | None = Field(
        default=None,
        description="[-] Number of obstacles in every episode (exactly one of count and "
        "density); they must fit side by side on the floor.",
        examples=[15],
    )
    density: Density | None = Field(
        default=None,
        description="[1/m^2] Mean number of obstacles per square metre, mu_O; the simulator "
        "draws a Poisson (or, with clustering_k, negative binomial) count. At most what fits "
        "side by side, and at most 100,000 expected in the arena.",
        examples=[0.6],
    )
    shape: Literal["box", "cylinder"] = Field(
        default="box", description="[-] Obstacle shape: axis-aligned `box` or `cylinder`."
    )
    side: Length | None = Field(
        default=None,
        description="[m] Side of a box obstacle (mu_R = side / 2); the largest obstacle must fit "
        "in the arena.",
        examples=[0.4],
    )
    diameter: Length | None = Field(
        default=None,
        description="[m] Diameter of a cylinder obstacle (mu_R = diameter / 2).",
        examples=[0.5],
    )
    mean_radius: Length | None = Field(
        default=None, description="[m] Obstacle mean radius mu_R, given directly.", examples=[0.2]
    )
    size_spread: Spread = Field(
        default=0.0,
        description="[-] Relative spread of sizes in the simulator: radius mu_R (1 + "
        "size_spread U(-1, 1)); below 1 so that no obstacle has size 0.",
        examples=[0.0, 0.3],
    )
    clustering_k: ClusteringK | None = Field(
        default=None,
        description="[-] Gamma shape k of obstacle clustering, in [0.05, 1e6] (count variance "
        "factor 1 + mean / k); null = Poisson placement.",
        examples=[None, 2.0],
    )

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
    """Where the robot drives: a walled arena with unknown static obstacles."""

    arena: Arena = Field(description="[m] The walled rectangle.")
    obstacles: Obstacles = Field(description="[-] The unknown static obstacles.")


Point = tuple[Coordinate, Coordinate]


class Mission(_Frozen):
    """A straight planned path of a given length, or a polyline of waypoints [m]."""

    length: Length | None = Field(
        default=None,
        description="[m] Length d of a straight planned path between a random start and goal "
        "(exactly one of length and waypoints); start and goal keep body radius + r_Y + 0.3 m "
        "from the walls.",
        examples=[3.0],
    )
    waypoints: Annotated[tuple[Point, ...], Field(min_length=2)] | None = Field(
        default=None,
        description="[m] Polyline [[x, y], ...] in the arena frame, start first, goal last; "
        "every point keeps body radius + r_Y from the walls.",
        examples=[[[0.6, 0.6], [4.4, 0.6], [4.4, 4.4]]],
    )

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
    """Which closed-form model variant the assessment reports."""

    variant: Literal["corrected", "paper", "calibrated"] = Field(
        default="corrected",
        description="[-] Model variant: `corrected` (errata fixed), `paper` (as published) or "
        "`calibrated` (docs/model.md).",
    )


class SimulationConfig(_Frozen):
    """How many Monte Carlo episodes, and when an episode times out."""

    episodes: Annotated[int, Field(strict=True, ge=1, le=10_000_000)] = Field(
        default=2000, description="[-] Simulated episodes per mission.", examples=[2000]
    )
    max_time_factor: TimeFactor = Field(
        default=5.0,
        description="[-] Episode timeout as a multiple of the free-path time d / v.",
        examples=[5.0],
    )


class ExtraFactor(_Frozen):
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


class SensitivityConfig(_Frozen):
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


class Criterion(_Frozen):
    """One acceptance criterion: a metric and its ``max`` or ``min`` limit."""

    metric: Literal["collisions_per_km", "time_overhead", "p_miss", "success_rate"] = Field(
        description="[-] The metric judged: collisions_per_km [1/km], time_overhead E[T] / "
        "(d / v) - 1 [-], p_miss [-] or success_rate [-].",
        examples=["p_miss"],
    )
    max: Limit | None = Field(
        default=None,
        description="[metric unit] Upper limit (exactly one of max and min); at most 1 for a "
        "probability.",
        examples=[0.01],
    )
    min: Limit | None = Field(
        default=None, description="[metric unit] Lower limit.", examples=[0.99]
    )
    confidence: Probability = Field(
        default=0.95,
        description="[-] Confidence of the one-sided bound the limit is judged on, in (0, 1).",
        examples=[0.95],
    )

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

    schema_: Literal["safetykit.robot/1"] | None = Field(
        default=None,
        alias="schema",
        description="[-] Spec format version; optional, and if present must match.",
        examples=["safetykit.robot/1"],
    )
    name: Name = Field(description="[-] Name of the robot configuration.", examples=["Khepera III"])
    description: Annotated[str, Field(strict=True, max_length=10_000)] = Field(
        default="", description="[-] Free text shown in the report."
    )
    body: Body = Field(description="[m] Disc footprint, drive and speeds.")
    duty_cycle: DutyCycle = Field(
        description="[s] Period tau of the sense-decide-act loop; one simulated step.",
        examples=[0.032],
    )
    zones: Zones = Field(description="[m] Red and yellow zone radii from the body outline.")
    sensors: Annotated[tuple[Sensor, ...], Field(min_length=1, max_length=256)] = Field(
        description="[-] The proximity sensors, 1 to 256; their order is the index in "
        "fusion.correlation."
    )
    fusion: Fusion = Field(
        default=Fusion(), description="[-] Correlation of the sensor errors and how it is injected."
    )
    environment: Environment = Field(description="[m] Arena and obstacles.")
    missions: Annotated[tuple[Mission, ...], Field(min_length=1, max_length=100)] = Field(
        description="[-] The missions, 1 to 100: each a straight length or a waypoint polyline."
    )
    model: ModelConfig = Field(
        default=ModelConfig(), description="[-] The closed-form model's variant."
    )
    simulation: SimulationConfig = Field(
        default=SimulationConfig(), description="[-] Monte Carlo episodes and timeout."
    )
    sensitivity: SensitivityConfig = Field(
        default=SensitivityConfig(),
        description="[-] The sensitivity analysis' factors and sample size.",
    )
    acceptance: tuple[Criterion, ...] = Field(
        default=(), description="[-] Pre-deployment acceptance criteria; any subset, or none."
    )
    controller: instruments.Controller = Field(
        default=instruments.Controller(),
        description="[-] Perception rule and add-ons beyond Algorithm 1; default: nearest "
        "reading, every add-on (docs/sensors.md).",
    )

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
        """Error standard deviations sigma_i [m], shape (sensors,); a raw-unit error is
        converted by the lookup table's slope at r_Y (docs/sensors.md)."""
        return np.array([s.error.sigma / self._raw_per_metre(s) for s in self.sensors])

    @property
    def biases(self) -> np.ndarray:
        """Error means mu_i [m], shape (sensors,) (raw units converted as for sigmas; a raw
        value reading high means a distance reading short on a decreasing table)."""
        return np.array([self._range_bias(s) for s in self.sensors], dtype=float)

    def _raw_per_metre(self, sensor: Sensor) -> float:
        if sensor.error.units != "raw":
            return 1.0
        return instruments.raw_per_metre(sensor, self.body.radius, self.zones.yellow)

    def _range_bias(self, sensor: Sensor) -> float:
        if sensor.error.units != "raw":
            return sensor.error.bias
        slope = instruments.table_slope(
            sensor.response.table,  # type: ignore[union-attr]
            instruments.yellow_distance(sensor, self.body.radius, self.zones.yellow),
        )
        return sensor.error.bias / slope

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
    # Body, sensor mounts, obstacles and missions against the arena: the simulator's own
    # margins (safetykit.spec.geometry), so that a spec that validates can be simulated.
    problem = next(geometry.problems(spec), None) or next(instruments.problems(spec), None)
    if problem is not None:
        raise spec.error(*problem)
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
