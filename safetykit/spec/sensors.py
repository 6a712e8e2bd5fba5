"""Sensors as instruments (docs/sensors.md): the measurement models (:data:`Response`), the
fault modes a campaign injects (:data:`Fault`) and the declared :class:`Controller`.

Also the table arithmetic every layer shares (:func:`table_value`, :func:`table_slope`) and
the cross-field checks (:func:`problems`), so the spec and the simulator agree on them.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from typing import Annotated, Literal

from pydantic import Field, field_validator, model_validator

from safetykit.spec.fields import CorrelationTime, ErrorSize, Frozen

#: Largest magnitude of any raw sensor value or table entry [raw] (a 32-bit ADC is 4e9).
MAX_RAW = 1e9
Addon = Literal[
    "memory",
    "speed_cap",
    "turn_commit",
    "progress_escape",
    "protective_stop",
    "warning_slow",
    "field_switching",
    "replan",
]
#: The add-ons beyond Algorithm 1, in their canonical order (docs/sensors.md, "Controller").
ADDONS: tuple[Addon, ...] = ("memory", "speed_cap", "turn_commit", "progress_escape")
#: The path_follow controller's mechanisms, each of which an ablation can switch off
#: (docs/simulator.md, "Path following").
PATH_ADDONS: tuple[Addon, ...] = ("protective_stop", "warning_slow", "field_switching", "replan")
ControllerKind = Literal["reactive", "path_follow"]

# Finite floats (ints accepted, bools not) within bounds; a length or a time is at most 10 km
# or 1e4 s, as in the rest of the spec.
Size = ErrorSize
Signed = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-MAX_RAW, le=MAX_RAW)]
Fraction = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=10)]
RelativeNoise = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=100)]
Duration = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, le=1e6)]
Severity = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, le=MAX_RAW)]
Share = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, le=1)]
Position = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=1)]
Gain = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, le=1e6)]
RawRange = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, le=MAX_RAW)]
Units = Literal["m", "raw"]


# ----------------------------------------------------------------------------- responses
class _ResponseBase(Frozen):
    quantisation: Size = Field(
        default=0.0,
        description="[m or raw] Resolution: every delivered value is rounded to a multiple of "
        "this step (metres for range responses, raw units for a lookup table); 0 = none.",
        examples=[0.0, 0.01],
    )
    min_range: Size = Field(
        default=0.0,
        description="[m] Nearest measurable distance from the mount: a nearer surface gives no "
        "return, which reads as the maximum range (nothing seen); 0 = none.",
        examples=[0.0, 0.5],
    )


class RangeResponse(_ResponseBase):
    """Readings in metres: the true distance plus the sensor's error (the default)."""

    kind: Literal["range"] = Field(default="range", description="[-] Measurement model: metres.")


class RangeProportionalResponse(_ResponseBase):
    """Readings in metres with noise ``sigma(d) = a + b d + c d^2`` per ray (lidar, depth)."""

    kind: Literal["range_proportional"] = Field(
        description="[-] Measurement model: metres, noise growing with the range."
    )
    a: Size = Field(default=0.0, description="[m] Noise standard deviation at zero range.")
    b: Fraction = Field(
        default=0.0, description="[-] Noise standard deviation per metre of range (a fraction)."
    )
    c: Fraction = Field(
        default=0.0,
        description="[1/m] Noise standard deviation per square metre of range (the quadratic "
        "growth of triangulating depth cameras).",
    )


class LookupTableResponse(_ResponseBase):
    """Raw values from a distance -> value table with a relative-noise column (Webots form)."""

    kind: Literal["lookup_table"] = Field(
        description="[-] Measurement model: raw values through a lookup table."
    )
    table: Annotated[
        tuple[tuple[Size, Signed, RelativeNoise], ...], Field(min_length=2, max_length=1000)
    ] = Field(
        description="[m, raw, -] Rows (distance from the mount, raw value, noise standard "
        "deviation as a fraction of the value), distances increasing from 0, values strictly "
        "monotone; linear interpolation between rows, flat beyond the last.",
        examples=[[[0.0, 3983, 0.0015], [0.0045, 3967, 0.001]]],
    )

    @field_validator("table")
    @classmethod
    def _monotone(cls, table):
        xs, ys = [row[0] for row in table], [row[1] for row in table]
        if any(b <= a for a, b in zip(xs, xs[1:], strict=False)):
            raise ValueError("the table's distances must increase strictly from row to row")
        steps = [b - a for a, b in zip(ys, ys[1:], strict=False)]
        if not (all(s < 0 for s in steps) or all(s > 0 for s in steps)):
            raise ValueError(
                "the table's raw values must be strictly monotone (all decreasing or all "
                "increasing), so that the controller can map a value back to a distance"
            )
        return table


Response = Annotated[
    RangeResponse | RangeProportionalResponse | LookupTableResponse, Field(discriminator="kind")
]


# ----------------------------------------------------------------------------- faults
SOURCE_KINDS = ("datasheet:", "measured:", "choice:")
"""How a fault's ``source`` must start: where its size comes from (docs/sensors.md)."""
UNSTATED_SOURCE = "choice: not stated in the spec"
"""The source reported for a declared fault that states none."""


class _FaultBase(Frozen):
    source: str | None = Field(
        default=None,
        max_length=500,
        description="[-] Where the fault's size comes from: `datasheet: ...` (a manufacturer's "
        "figure), `measured: ...` (a measurement on this robot or sensor) or `choice: ...` (an "
        "engineering choice); omitted = `choice: not stated in the spec`.",
        examples=["datasheet: 1-sigma statistical error", "measured: 2024 field log"],
    )
    onset: Size = Field(
        default=0.0,
        description="[s] Time from the start of the episode at which the fault appears.",
    )
    duration: Duration | None = Field(
        default=None, description="[s] How long the fault lasts once it appears; null = to the end."
    )

    @field_validator("source")
    @classmethod
    def _sourced(cls, source):
        if source is not None and not source.strip().startswith(SOURCE_KINDS):
            kinds = ", ".join(f"`{k} ...`" for k in SOURCE_KINDS)
            raise ValueError(f"a fault's source must start with one of {kinds}, got {source!r}")
        return source


class NoiseFault(_FaultBase):
    """Extra zero-mean Gaussian error, white or persistent (first-order autoregressive)."""

    mode: Literal["noise"] = Field(description="[-] Fault mode: extra noise.")
    sigma: Severity = Field(
        description="[m or raw] Standard deviation (severity).", examples=[0.05]
    )
    correlation_time: CorrelationTime = Field(
        default=0.0,
        description="[s] Persistence of the error; 0 = white, drawn afresh every cycle.",
    )
    units: Units = Field(
        default="m", description="[-] Units of sigma: m (range-equivalent) or raw."
    )


class BiasFault(_FaultBase):
    """A constant offset: positive reads long (metres) or high (raw)."""

    mode: Literal["bias"] = Field(description="[-] Fault mode: constant offset.")
    value: Signed = Field(description="[m or raw] The offset (severity).", examples=[0.06])
    units: Units = Field(
        default="m", description="[-] Units of value: m (range-equivalent) or raw."
    )


class DriftFault(_FaultBase):
    """An offset growing linearly from the onset (a drifting calibration)."""

    mode: Literal["drift"] = Field(description="[-] Fault mode: growing offset.")
    rate: Signed = Field(description="[m/s or raw/s] Growth per second (severity).")
    units: Units = Field(default="m", description="[-] Units of rate: m/s or raw/s.")


class StuckFault(_FaultBase):
    """The reading frozen at a value, whatever the sensor faces."""

    mode: Literal["stuck"] = Field(description="[-] Fault mode: reading frozen.")
    value: Signed = Field(
        description="[m or raw] The frozen reading: a distance from the mount (m) or a raw "
        "value; far (the range) hides every obstacle, near (0) sees one always.",
        examples=[0.5, 0.0],
    )
    units: Units = Field(default="m", description="[-] Units of value: m or raw.")


class DropoutFault(_FaultBase):
    """The reading lost (no return: the maximum range) with probability ``p`` per cycle."""

    mode: Literal["dropout"] = Field(description="[-] Fault mode: lost readings.")
    p: Share = Field(
        description="[-] Probability that a cycle's reading is lost (severity).", examples=[0.2]
    )
    correlation_time: CorrelationTime = Field(
        default=0.0,
        description="[s] Persistence of the loss: time constant of the latent Gaussian process "
        "thresholded at p; 0 = independent from cycle to cycle.",
    )


class BlindFault(_FaultBase):
    """A partial blind sector: a contiguous share of the sensor's rays gives no return."""

    mode: Literal["blind"] = Field(description="[-] Fault mode: blind sector.")
    fraction: Share = Field(
        description="[-] Share of the sensor's rays that are blind (severity), rounded to whole "
        "rays (at least one).",
        examples=[0.3],
    )
    position: Position = Field(
        default=0.5,
        description="[-] Where the blind sector sits across the field of view: 0 = at the "
        "right edge, 0.5 = centred, 1 = at the left edge.",
    )


Fault = Annotated[
    NoiseFault | BiasFault | DriftFault | StuckFault | DropoutFault | BlindFault,
    Field(discriminator="mode"),
]


# ----------------------------------------------------------------------------- envelopes
def _noise(sigma: float, source: str) -> NoiseFault:
    return NoiseFault(mode="noise", sigma=sigma, source=source)


def _dropout(p: float, source: str) -> DropoutFault:
    return DropoutFault(mode="dropout", p=p, source=source)


_NO_LOSS_FIGURE = (
    "choice: no datasheet states a probability of losing a reading; {why}, a "
    "placeholder to replace by a measured figure"
)
KIND_ENVELOPES: dict[str, tuple[Fault, ...]] = {
    "lidar": (
        _noise(
            0.02,
            "datasheet: 1-sigma statistical error of an indoor 2D laser scanner, 20 mm (SICK "
            "TiM5xx; the SICK LMS 291 states 10 mm, Hokuyo UST-10LX an accuracy of 40 mm)",
        ),
        _dropout(0.02, _NO_LOSS_FIGURE.format(why="2 % of scans lost on dark or glossy surfaces")),
    ),
    "sonar": (
        _noise(
            0.02,
            "datasheet: ranging accuracy of ultrasonic rangers, 1 % of the reading (Polaroid "
            "6500 / SensComp 600-series; MaxBotix MB1xxx: 1 inch resolution): 20 mm at 2 m",
        ),
        _dropout(0.1, _NO_LOSS_FIGURE.format(why="10 % of echoes lost to specular reflection")),
    ),
    "infrared": (
        _noise(
            0.01,
            "datasheet: Sharp GP2Y0A21YK0F output spread, about 10 % of the distance: 10 mm "
            "at 0.1 m",
        ),
        _dropout(0.05, _NO_LOSS_FIGURE.format(why="5 % of readings lost on dark surfaces")),
    ),
    "tof": (
        _noise(
            0.02,
            "datasheet: ST VL53L1X ranging accuracy, 20 mm (short distance mode, indoor), "
            "taken as 1 sigma",
        ),
        _dropout(0.05, _NO_LOSS_FIGURE.format(why="5 % of readings flagged invalid")),
    ),
    "depth_camera": (
        _noise(
            0.04,
            "datasheet: Intel RealSense D4xx depth RMS error, 2 % of the distance at 2 m: 40 mm",
        ),
        _dropout(0.05, _NO_LOSS_FIGURE.format(why="5 % of depth frames with holes")),
    ),
}
"""The fault envelope a sensor that lists no ``faults`` gets from its ``kind``: extra noise
(white, or as persistent as the sensor's own ``error``) and lost readings, each with its
source (docs/sensors.md, "Fault envelopes")."""


def envelope_faults(sensor) -> tuple[Fault, ...]:
    """The sensor's fault envelope: its declared ``faults``, else its kind's
    (:data:`KIND_ENVELOPES`; the noise with the persistence of the sensor's ``error``);
    ``KeyError`` for another kind without faults (a spec error, :func:`problems`)."""
    if sensor.faults:
        return tuple(sensor.faults)
    tau = float(sensor.error.correlation_time)
    return tuple(
        f.model_copy(update={"correlation_time": tau}) if f.mode == "noise" else f
        for f in KIND_ENVELOPES[sensor.kind]
    )


def fault_source(fault) -> str:
    """Where the fault's size comes from: its ``source``, or :data:`UNSTATED_SOURCE`."""
    return fault.source or UNSTATED_SOURCE


# ----------------------------------------------------------------------------- controller
class Braitenberg(Frozen):
    """Webots' Braitenberg wheel speeds for raw-valued sensors (braitenberg.c)."""

    speed_unit: Gain = Field(
        description="[rad/s] Wheel speed per unit steering weight and unit of (1 - value / "
        "value_range) (Webots' speed_unit: 0.00053429 for the Khepera III).",
        examples=[0.00053429],
    )
    value_range: RawRange = Field(
        description="[raw] The raw value at which a sensor's term changes sign (Webots' range: "
        "2000 for the Khepera III).",
        examples=[2000],
    )


class Tracking(Frozen):
    """The path_follow controller's tuning (docs/simulator.md, "Path following")."""

    lookahead: Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, le=100)] | None = (
        Field(
            default=None,
            description="[m] Pure-pursuit look-ahead distance; default: the larger of twice "
            "the body radius and one second of travel at cruise speed.",
            examples=[1.0],
        )
    )
    warning_speed: Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=100)] = Field(
        default=0.3,
        description="[m/s] Speed limit while an object is in a warning field.",
        examples=[0.3],
    )
    blocked_wait: Duration = Field(
        default=5.0,
        description="[s] Standing time on a protective stop after which the route is "
        "replanned around the obstacles the robot has seen (add-on `replan`).",
        examples=[5.0],
    )
    rotate_deg: Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, le=180)] = Field(
        default=60.0,
        description="[deg] A differential robot turns in place while the look-ahead point is "
        "more than this off its heading.",
        examples=[60.0],
    )


class Controller(Frozen):
    """Which controller drives, how it perceives and which add-ons it uses."""

    kind: ControllerKind = Field(
        default="reactive",
        description="[-] `reactive` (Algorithm 1 and its add-ons, the default) or "
        "`path_follow` (a route planned on the map, tracked by pure pursuit; stops on a "
        "protective field, slows on a warning field, waits when blocked and replans).",
    )
    perception: Literal["nearest", "fused"] = Field(
        default="nearest",
        description="[-] What decides the zone: `nearest` (Algorithm 1: any reading) or "
        "`fused` (every distance the controller uses carries the spec's weighted fused error, "
        "as the closed-form model assumes).",
    )
    addons: tuple[Addon, ...] = Field(
        default=ADDONS,
        description="[-] Mechanisms beyond the bare controller, any subset of its kind's: "
        "reactive memory, speed_cap, turn_commit, progress_escape (default all; [] = "
        "Algorithm 1 exactly); path_follow protective_stop, warning_slow, field_switching, "
        "replan (default all).",
        examples=[list(ADDONS), list(PATH_ADDONS), []],
    )
    tracking: Tracking = Field(
        default=Tracking(), description="[-] The path_follow controller's tuning."
    )
    braitenberg: Braitenberg | None = Field(
        default=None,
        description="[-] Webots' Braitenberg form for lookup-table sensors with steering "
        "weights; required when there are such sensors.",
    )

    @model_validator(mode="before")
    @classmethod
    def _kind_defaults(cls, data):
        if isinstance(data, dict) and data.get("kind") == "path_follow" and "addons" not in data:
            return {**data, "addons": list(PATH_ADDONS)}
        return data

    @field_validator("addons")
    @classmethod
    def _unique(cls, addons):
        seen = [a for i, a in enumerate(addons) if a in addons[:i]]
        if seen:
            raise ValueError(f"add-on {seen[0]!r} is listed twice")
        return tuple(a for a in ADDONS + PATH_ADDONS if a in addons)  # canonical order

    @model_validator(mode="after")
    def _addons_of_kind(self) -> Controller:
        own = PATH_ADDONS if self.kind == "path_follow" else ADDONS
        foreign = [a for a in self.addons if a not in own]
        if foreign:
            raise ValueError(
                f"add-on {foreign[0]!r} is not one of the {self.kind} controller's "
                f"({', '.join(own)})"
            )
        return self

    def has(self, addon: str) -> bool:
        return addon in self.addons


# ----------------------------------------------------------------------------- table maths
def table_segment(xs, value: float) -> int:
    """Index k of the segment ``[xs[k], xs[k + 1])`` holding ``value`` (clamped to the ends)."""
    k = 0
    while k < len(xs) - 2 and value >= xs[k + 1]:
        k += 1
    return k


def _segment(table, distance: float) -> tuple[float, float, float, float, float]:
    """``distance`` clamped to the table's ends, and the ends (x0, y0, x1, y1) of its segment."""
    xs = [row[0] for row in table]
    d = min(max(distance, xs[0]), xs[-1])
    k = table_segment(xs, d)
    (x0, y0, _), (x1, y1, _) = table[k], table[k + 1]
    return d, x0, y0, x1, y1


def table_value(table, distance: float) -> float:
    """The table's raw value at ``distance`` [m] (linear, flat beyond the ends) [raw]."""
    d, x0, y0, x1, y1 = _segment(table, distance)
    return y0 + (d - x0) * ((y1 - y0) / (x1 - x0))


def table_slope(table, distance: float) -> float:
    """Local slope of the table at ``distance`` [raw/m]: that of the segment holding it."""
    _, x0, y0, x1, y1 = _segment(table, distance)
    return (y1 - y0) / (x1 - x0)


def exit_distance(mx: float, my: float, angle: float, radius: float) -> float:
    """Distance from a mount point along a beam to the body outline [m] (0 outside it)."""
    ux, uy = math.cos(angle), math.sin(angle)
    c = mx * mx + my * my - radius * radius
    if c >= 0.0:
        return 0.0
    b = mx * ux + my * uy
    return -b + math.sqrt(b * b - c)


def yellow_distance(sensor, body_radius: float, r_yellow: float) -> float:
    """Distance from the mount of the sensor's axis at which an obstacle is at r_Y [m]."""
    angle = math.radians(sensor.heading_deg)
    return r_yellow + exit_distance(sensor.x, sensor.y, angle, body_radius)


def raw_per_metre(sensor, body_radius: float, r_yellow: float) -> float:
    """|d raw / d distance| of a lookup-table sensor at the yellow threshold [raw/m]; 1 for a
    sensor that reads metres (its raw unit is the metre)."""
    response = sensor.response
    if response.kind != "lookup_table":
        return 1.0
    return abs(table_slope(response.table, yellow_distance(sensor, body_radius, r_yellow)))


def fault_label(fault) -> str:
    """A short human label of a fault, e.g. ``bias +0.06 m`` or ``dropout p = 0.2 (1 s)``."""
    unit = getattr(fault, "units", "m")
    when = f", from {fault.onset:g} s" if fault.onset else ""
    when += "" if fault.duration is None else f", for {fault.duration:g} s"
    if fault.mode == "noise":
        tail = f", T = {fault.correlation_time:g} s" if fault.correlation_time else ", white"
        return f"noise {fault.sigma:g} {unit}{tail}{when}"
    if fault.mode == "bias":
        return f"bias {fault.value:+g} {unit}{when}"
    if fault.mode == "drift":
        return f"drift {fault.rate:+g} {unit}/s{when}"
    if fault.mode == "stuck":
        return f"stuck at {fault.value:g} {unit}{when}"
    if fault.mode == "dropout":
        tail = f", T = {fault.correlation_time:g} s" if fault.correlation_time else ""
        return f"dropout p = {fault.p:g}{tail}{when}"
    return f"blind {100 * fault.fraction:.0f} % of rays at {fault.position:g}{when}"


# ----------------------------------------------------------------------------- checks
def problems(spec) -> Iterator[tuple[str, str]]:
    """Cross-field problems of the sensors and the controller: ``(key path, message)``."""
    controller = spec.controller
    for i, sensor in enumerate(spec.sensors):
        key = f"sensors[{i}]"
        lookup = sensor.response.kind == "lookup_table"
        if not sensor.faults and sensor.kind not in KIND_ENVELOPES:
            kinds = ", ".join(KIND_ENVELOPES)
            yield (
                f"{key}.faults",
                f"sensor {sensor.name!r} of kind {sensor.kind!r} lists no faults: declare its "
                f"fault envelope (each fault with a source), or use a kind with default "
                f"figures ({kinds}; docs/sensors.md)",
            )
        if sensor.error.units == "raw" and not lookup:
            yield f"{key}.error.units", "units raw needs a lookup_table response (raw values)"
        for j, fault in enumerate(sensor.faults):
            if getattr(fault, "units", "m") == "raw" and not lookup:
                yield f"{key}.faults[{j}].units", "units raw needs a lookup_table response"
            if fault.mode == "stuck" and fault.units == "m" and fault.value < 0:
                yield f"{key}.faults[{j}].value", "a distance cannot be negative"
        if sensor.response.min_range >= sensor.range:
            yield f"{key}.response.min_range", "min_range must be smaller than the range"
        if lookup and sensor.steering is not None and controller.braitenberg is None:
            yield (
                "controller.braitenberg",
                f"sensor {sensor.name!r} delivers raw values (lookup_table) and has steering "
                "weights: give controller.braitenberg (speed_unit, value_range) for the "
                "Webots Braitenberg form",
            )
    if controller.braitenberg is not None:
        if spec.body.drive != "differential":
            yield "controller.braitenberg", "the Webots Braitenberg form needs a differential drive"
        if not any(
            s.response.kind == "lookup_table" and s.steering is not None for s in spec.sensors
        ):
            yield (
                "controller.braitenberg",
                "no sensor uses it: it applies to lookup_table sensors with steering weights",
            )
