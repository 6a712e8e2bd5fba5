"""The robot's parts in the spec: body, zones, sensors and their errors, fusion."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Annotated, Any, Literal

from pydantic import (
    Field,
    field_validator,
    model_validator,
)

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


class Body(Frozen):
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
