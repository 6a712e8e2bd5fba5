"""The robot's parts in the spec: body, zones, sensors and their errors, fusion."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator
from shapely.geometry import Point, Polygon

from safetykit.spec import geometry
from safetykit.spec import sensors as instruments
from safetykit.spec.fields import (
    MIN_WEIGHT,
    Angle,
    Bounded,
    Coordinate,
    CorrelationTime,
    ErrorSize,
    FieldOfView,
    Frozen,
    Length,
    Name,
    Speed,
    Weight,
)

Vertex = tuple[Coordinate, Coordinate]
Deceleration = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=1e-3, le=100)]
ReactionTime = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=10)]


class DiscFootprint(Frozen):
    """The disc of ``body.radius`` (the default)."""

    kind: Literal["disc"] = Field(
        default="disc", description="[-] Footprint shape: the disc of body.radius."
    )

    def polygon(self) -> Polygon | None:
        """None: a disc's distances are computed exactly from its centre, not from a polygon."""
        return None


class RectangleFootprint(Frozen):
    """A rectangle centred on the body centre, length along x (forward), width along y [m]."""

    kind: Literal["rectangle"] = Field(
        description="[-] Footprint shape: a rectangle centred on the body centre."
    )
    length: Length = Field(description="[m] Extent along the robot's x axis.", examples=[0.89])
    width: Length = Field(description="[m] Extent along the robot's y axis.", examples=[0.58])

    def polygon(self) -> Polygon:
        """The rectangle in the robot frame [m]."""
        return geometry.rectangle_polygon(self.length, self.width)


class PolygonFootprint(Frozen):
    """A simple polygon in the robot frame that contains the body centre [m]."""

    kind: Literal["polygon"] = Field(description="[-] Footprint shape: a polygon.")
    points: Annotated[tuple[Vertex, ...], Field(min_length=3, max_length=256)] = Field(
        description="[m] Vertices [[x, y], ...] in the robot frame (x forward, y left), in "
        "order around the outline; a valid polygon containing the body centre (0, 0).",
        examples=[[[0.4, 0.3], [-0.4, 0.3], [-0.4, -0.3], [0.4, -0.3]]],
    )

    def polygon(self) -> Polygon:
        """The polygon in the robot frame [m]."""
        return geometry.vertex_polygon(self.points)

    @model_validator(mode="after")
    def _shape(self) -> PolygonFootprint:
        polygon = geometry.checked_polygon(self.points, "the footprint")
        if not polygon.covers(Point(0.0, 0.0)):
            raise ValueError("the footprint must contain the body centre (0, 0)")
        return self


Footprint = Annotated[
    DiscFootprint | RectangleFootprint | PolygonFootprint, Field(discriminator="kind")
]


class Body(Frozen):
    """Footprint and drive of the robot, and how it stops [m, m/s, s, m/s^2]."""

    radius: Length = Field(
        description="[m] Body radius: the disc about the body centre that encloses the robot "
        "(the footprint for `footprint: {kind: disc}`, the default; the zones are then "
        "measured from its outline). With a rectangle or polygon footprint it defaults to "
        "the circumscribed radius and must not be smaller.",
        examples=[0.064, 0.308],
    )
    footprint: Footprint = Field(
        default=DiscFootprint(),
        description="[m] Outline of the robot: `disc` (the default), `rectangle` (length, "
        "width) or `polygon` (points); the zones are offsets of it (docs/sites.md).",
    )
    reaction_time: ReactionTime | None = Field(
        default=None,
        description="[s] Sensing-to-actuation latency t_r (in seconds; the simulator rounds it "
        "up to whole duty cycles); null = the stop acts in the cycle it is decided.",
        examples=[0.12],
    )
    max_deceleration: Deceleration | None = Field(
        default=None,
        description="[m/s^2] Largest braking deceleration a; null = the robot stops at once.",
        examples=[1.0],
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

    @model_validator(mode="before")
    @classmethod
    def _circumscribed(cls, data: Any) -> Any:
        """A polygon or rectangle footprint without a radius: its circumscribed radius."""
        footprint = data.get("footprint") if isinstance(data, Mapping) else None
        if not isinstance(footprint, Mapping) or "radius" in data:
            return data
        try:
            kind = footprint.get("kind")
            if kind == "rectangle":
                radius = math.hypot(float(footprint["length"]), float(footprint["width"])) / 2
            elif kind == "polygon":
                polygon = geometry.vertex_polygon(footprint["points"])
                radius = geometry.circumscribed_radius(polygon)
            else:
                return data
        except (KeyError, TypeError, ValueError, AttributeError):
            return data  # the footprint's own validation names what is wrong
        return {**data, "radius": radius}

    @model_validator(mode="after")
    def _encloses(self) -> Body:
        polygon = self.footprint.polygon()
        if polygon is not None:
            needed = geometry.circumscribed_radius(polygon)
            if self.radius < needed - 1e-9:
                raise ValueError(
                    f"radius {self.radius:g} m does not enclose the {self.footprint.kind} "
                    f"footprint (its circumscribed radius is {needed:.4g} m; omit radius to "
                    "use it)"
                )
        return self

    @model_validator(mode="after")
    def _speeds(self) -> Body:
        if self.cruise_speed > self.max_speed:
            raise ValueError(f"cruise_speed {self.cruise_speed} exceeds max_speed {self.max_speed}")
        if self.drive == "differential" and (self.wheel_radius is None or self.axle_track is None):
            raise ValueError("a differential drive needs wheel_radius and axle_track")
        return self


class FixedField(Frozen):
    """The yellow zone r_Y at every speed (the default)."""

    kind: Literal["fixed"] = Field(
        default="fixed", description="[-] Protective field: r_Y at every speed."
    )


class SpeedDependentField(Frozen):
    """A yellow band growing with speed: b_Y(v) = v t_r + v^2 / (2 a) + margin, at most r_Y - r_R.

    As safety scanners switch their protective fields with the speed (docs/sites.md); needs
    body.max_deceleration (and body.reaction_time, 0 if not given).
    """

    kind: Literal["speed_dependent"] = Field(
        description="[-] Protective field: the yellow band grows with the speed."
    )
    margin: Length = Field(
        default=0.1,
        description="[m] Band beyond the braking distance (measurement error, tolerances).",
        examples=[0.1],
    )


ProtectiveField = Annotated[FixedField | SpeedDependentField, Field(discriminator="kind")]


class Zones(Frozen):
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
    protective_field: ProtectiveField = Field(
        default=FixedField(),
        description="[-] Protective field: `fixed` (the default, r_Y at every speed) or "
        "`speed_dependent` (the yellow band grows with the speed, docs/sites.md).",
    )

    @model_validator(mode="after")
    def _order(self) -> Zones:
        if not self.red < self.yellow:
            raise ValueError(f"red ({self.red}) must be smaller than yellow ({self.yellow})")
        return self


class SensorError(Frozen):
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


FieldPolygon = Annotated[tuple[Vertex, ...], Field(min_length=3, max_length=64)]


def _field_polygon(points, what: str):
    """``points`` as a checked polygon (ValueError naming ``what`` otherwise)."""
    return geometry.checked_polygon(points, what)


class FieldCase(Frozen):
    """The fields a scanner switches to below a speed (docs/sensors.md, "Safety fields")."""

    below_speed: Speed = Field(
        description="[m/s] The case holds while the robot's speed is below this.",
        examples=[0.3],
    )
    protective: FieldPolygon = Field(
        description="[m] Protective field in the sensor frame (x along the beam axis, y left): "
        "an object inside stops the robot.",
        examples=[[[0.0, -0.4], [0.3, -0.4], [0.3, 0.4], [0.0, 0.4]]],
    )
    warning: FieldPolygon | None = Field(
        default=None,
        description="[m] Warning field in the sensor frame: an object inside slows the robot.",
    )

    @model_validator(mode="after")
    def _shapes(self) -> FieldCase:
        protective = _field_polygon(self.protective, "the protective field")
        if self.warning is not None:
            warning = _field_polygon(self.warning, "the warning field")
            if not warning.buffer(1e-9).covers(protective):
                raise ValueError("the warning field must contain the protective field")
        return self


class FieldSet(Frozen):
    """A safety scanner's field set: the protective and warning fields it monitors.

    Read by the ``path_follow`` controller (docs/sensors.md, "Safety fields"): an object
    inside the protective field stops the robot, one inside the warning field slows it to
    ``controller.tracking.warning_speed``. ``cases`` switch to smaller fields at lower speeds
    (as scanners switch field sets with the speed); the top-level fields hold at any speed
    above the last case.
    """

    protective: FieldPolygon = Field(
        description="[m] Protective field (in `frame`) at speeds above every case: an object "
        "inside stops the robot.",
        examples=[[[0.0, -0.4], [1.2, -0.4], [1.2, 0.4], [0.0, 0.4]]],
    )
    warning: FieldPolygon | None = Field(
        default=None,
        description="[m] Warning field in the sensor frame: an object inside slows the robot.",
    )
    frame: Literal["sensor", "robot"] = Field(
        default="sensor",
        description="[-] Frame of the polygons: `sensor` (x along the beam axis, y left, origin "
        "at the mount; the default) or `robot` (x forward, y left, origin at the body centre).",
    )
    cases: tuple[FieldCase, ...] = Field(
        default=(),
        max_length=16,
        description="[-] Smaller fields at lower speeds, in increasing `below_speed`.",
    )

    @model_validator(mode="after")
    def _shapes(self) -> FieldSet:
        FieldCase(below_speed=1.0, protective=self.protective, warning=self.warning)
        speeds = [c.below_speed for c in self.cases]
        if any(b <= a for a, b in zip(speeds, speeds[1:], strict=False)):
            raise ValueError(f"field cases must have increasing below_speed, got {speeds}")
        return self

    def case_at(self, speed: float) -> tuple[tuple, tuple | None]:
        """The (protective, warning) polygons that hold at ``speed`` [m/s]."""
        for case in self.cases:
            if abs(speed) < case.below_speed:
                return case.protective, case.warning
        return self.protective, self.warning


class Sensor(Frozen):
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
        "(noise, bias, drift, stuck, dropout, blind), each with its source; none = the "
        'envelope of the sensor\'s kind (docs/sensors.md, "Fault envelopes").',
    )
    field_set: FieldSet | None = Field(
        default=None,
        description="[-] Safety fields of a scanner (protective, warning, speed cases), in the "
        'sensor frame; read by the path_follow controller (docs/sensors.md, "Safety fields").',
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


class Fusion(Frozen):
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
