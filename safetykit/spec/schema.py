"""The whole robot spec (:class:`RobotSpec`), its cross-field checks and its JSON Schema.

Unknown keys are rejected with a "did you mean" hint and every error is one
:class:`~safetykit.errors.SpecError` naming the file, the key path and the YAML line. The parts
are in :mod:`~safetykit.spec.fields` (number types, ranges), :mod:`~safetykit.spec.robot`,
:mod:`~safetykit.spec.environment` and :mod:`~safetykit.spec.config`; the derived quantities of
the model (mu_O, mu_R, R, b_Y) are properties of :class:`RobotSpec`.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import ConfigDict, Field, PrivateAttr, ValidationError

from safetykit.errors import SpecError
from safetykit.spec import footprint, geometry, keypaths, site
from safetykit.spec import sensors as instruments
from safetykit.spec.config import Criterion, ModelConfig, SensitivityConfig, SimulationConfig
from safetykit.spec.environment import Arena, Environment, Mission
from safetykit.spec.fields import SPEC_SCHEMA, DutyCycle, Frozen, Name
from safetykit.spec.robot import Body, Fusion, Sensor, Zones


class RobotSpec(Frozen):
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
    body: Body = Field(description="[m] Footprint, drive, speeds and braking.")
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
    environment: Environment = Field(
        description="[m] Arena or site map, polygons, stations and obstacles."
    )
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
    _site: site.Site | None = PrivateAttr(default=None)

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

    @property
    def site(self) -> site.Site | None:
        """The site map and polygons (docs/sites.md); None for a plain walled arena."""
        return self._site

    @property
    def warnings(self) -> tuple[str, ...]:
        """What validates but deserves a look: the braking distance beyond the yellow band."""
        return footprint.braking_warnings(self)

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
        ``environment.obstacles.count`` to new values. The copy keeps this spec's file name
        (its errors name that file); its text, and so ``source_text`` and ``sha256``, is the
        canonical JSON of the changed spec (sorted keys, as for a spec given as a mapping),
        so that a results file never shows one spec's text beside another's values. No
        updates: the same text.
        """
        if not updates:
            return self
        data = self.model_dump(mode="json", by_alias=True, exclude_none=True)
        for mission in data["missions"]:
            if "route" in mission:  # the waypoints are the route's, resolved again
                mission.pop("waypoints", None)
        if footprint.radius_is_derived(self.body):  # derived again from the footprint
            data["body"].pop("radius")
        for path, value in updates.items():
            keypaths.set_path(data, path, value)
        cached = self._site.map if self._site is not None else None
        spec = validate_data(data, self._source_file, self._lines, cached)
        spec._text = json.dumps(data, indent=2, sort_keys=True, ensure_ascii=False) + "\n"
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


def validate_data(
    data: Any, file: str, lines: dict[str, int], cached: site.SiteMap | None = None
) -> RobotSpec:
    """The :class:`RobotSpec` of parsed YAML ``data`` from ``file`` (``lines``: the YAML line of
    each key path), its site resolved; a :class:`~safetykit.errors.SpecError` names the first
    problem's key path and line."""
    if not isinstance(data, Mapping):
        raise SpecError("the spec must be a mapping of keys to values", file=file, line=1)
    data = site.resolve_routes(data, file, lines)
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
    spec = _with_site(spec, cached)
    _check_consistency(spec)
    return spec


def _with_site(spec: RobotSpec, cached: site.SiteMap | None) -> RobotSpec:
    """The spec with its site read (docs/sites.md) and, on a map without an arena, the map's
    extent as the arena."""
    env = spec.environment
    if env.map is not None:
        path = site.resolve_map_path(env.map, spec.source_file)
        if cached is not None and cached.source != str(path):
            cached = None
        if cached is None and not path.exists():
            raise spec.error("environment.map", f"no such map file: {path}")
    built = site.build_site(env, spec.source_file, cached)
    if built is not None and env.map is not None:
        width, height = built.map.width_m, built.map.height_m
        if env.arena is None:
            arena = Arena(width=width, height=height)
            copy = spec.model_copy(update={"environment": env.model_copy(update={"arena": arena})})
            copy._source_file, copy._lines, copy._text = spec._source_file, spec._lines, spec._text
            spec = copy
        elif max(abs(env.arena.width - width), abs(env.arena.height - height)) > 1e-9:
            raise spec.error(
                "environment.arena",
                f"with a map the arena is the map's extent, {width:g} x {height:g} m: omit it",
            )
    spec._site = built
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
    problem = (
        next(geometry.problems(spec), None)
        or next(footprint.problems(spec), None)
        or next(instruments.problems(spec), None)
    )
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
    _radius_from_footprint(schema["$defs"]["Body"])
    return schema


def _radius_from_footprint(body: dict[str, Any]) -> None:
    """``body.radius`` is required only for a disc: a rectangle or polygon footprint derives
    it (its circumscribed radius, ``Body``'s validator), which pydantic's schema cannot say."""
    body["required"] = [key for key in body.get("required", ()) if key != "radius"]
    derived = {"required": ["kind"], "properties": {"kind": {"enum": ["rectangle", "polygon"]}}}
    body["anyOf"] = [
        {"required": ["radius"]},
        {"required": ["footprint"], "properties": {"footprint": derived}},
    ]
