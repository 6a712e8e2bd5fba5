"""The simulator's view of a robot spec: plain arrays and numbers, resolved once.

:func:`params_from_spec` turns a :class:`~safetykit.spec.RobotSpec` into :class:`SimParams`,
the only input of the world generator, the sensing, the controller and the kernels. Everything
the inner loops need per ray (mount point, beam angle, range, steering weight) is precomputed
here, so the kernels never look at the spec (docs/simulator.md, "Speed: how it is built").
The types are frozen dataclasses of plain arrays and numbers (:class:`ControllerGains`,
:class:`MissionPlan`, :class:`SimParams`), with the quantities derived from them (memory
stride, corridor, turn time, ...) and the copies a study makes (other gains, another
controller, injected faults).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import Any

import numpy as np

from safetykit.errors import DomainError
from safetykit.model.fusion import normalised_weights, resolve
from safetykit.sim import planner
from safetykit.sim.faultmodes import ActiveFault, blind_mask, check_faults
from safetykit.sim.instruments import Instruments, pack_instruments
from safetykit.sim.site import footprint_vertices, polygon_exit, sim_site
from safetykit.spec import geometry
from safetykit.spec.controller import ControllerGains, max_turn_rate, quarter_turn_time
from safetykit.spec.footprint import reaction_cycles
from safetykit.spec.sensors import ADDONS, PATH_ADDONS
from safetykit.spec.sensors import exit_distance as sensor_exit_distance

#: Duty cycles per block of pre-drawn errors, uniforms and mover positions (the streams of
#: :mod:`safetykit.sim.batch` are drawn block by block; results do not depend on it).
BLOCK_STEPS = 256


@dataclass(frozen=True, eq=False)
class MissionPlan:
    """One mission as the simulator drives it.

    Attributes
    ----------
    length_m
        Planned path length d [m].
    waypoints
        ``(points, 2)`` fixed polyline [m], or ``None``: a random start and goal ``length_m``
        apart are drawn in each episode's world.
    route
        For ``path_follow``: the route planned through the waypoints on the site's static
        map (:mod:`safetykit.sim.planner`), vertex 0 the start; ``None`` otherwise (the
        straight legs between the waypoints are the route).
    """

    length_m: float
    waypoints: np.ndarray | None
    route: np.ndarray | None = None  # path_follow on fixed waypoints: the planned polyline


@dataclass(frozen=True, eq=False)
class SimParams:
    """Everything the simulator needs, as arrays (SI units, robot frame x forward, y left).

    Per-ray arrays have shape ``(rays,)``, where ``rays`` is the total over all sensors;
    per-sensor arrays have shape ``(sensors,)``.
    """

    radius: float
    holonomic: bool
    axle_track: float
    max_speed: float
    cruise_speed: float
    tau: float
    r_red: float
    r_yellow: float
    ray_x: np.ndarray
    ray_y: np.ndarray
    ray_angle: np.ndarray
    ray_range: np.ndarray
    ray_sensor: np.ndarray
    ray_exit: np.ndarray
    ray_turn: np.ndarray
    ray_front: np.ndarray
    ray_rear: np.ndarray
    ray_side: np.ndarray
    ray_outer: np.ndarray
    bias: np.ndarray
    sigma: np.ndarray
    correlation: np.ndarray
    injection: str
    correlation_time: np.ndarray  # (sensors,) error time constants [s]; 0: white noise
    arena_w: float
    arena_h: float
    obstacle_count: float
    count_fixed: bool
    cylinders: bool
    mean_radius: float
    size_spread: float
    clustering_k: float | None
    missions: tuple[MissionPlan, ...]
    episodes: int
    max_time_factor: float
    instruments: Instruments  # per-ray measurement models (safetykit.sim.instruments)
    sensor_ray_start: np.ndarray  # (sensors,) first ray of each sensor
    sensor_ray_count: np.ndarray  # (sensors,) rays of each sensor
    fused_weights: np.ndarray  # (sensors,) normalised fusion weights [-]
    perception: str  # "nearest" or "fused" (controller.perception)
    addons: tuple[str, ...]  # controller.addons, canonical order
    speed_unit: float  # Webots Braitenberg speed unit [rad/s]; 0 when not used
    value_range: float  # Webots Braitenberg value range [raw]; 1 when not used
    wheel_radius: float  # [m]
    gains: ControllerGains = field(default_factory=ControllerGains)
    faults: tuple[ActiveFault, ...] = ()  # injected faults (safetykit.sim.faultmodes)
    # Braking (docs/sites.md, docs/simulator.md "Braking and reaction"): the command acts
    # reaction_cycles late; the speed changes by at most max_deceleration tau per cycle (0:
    # at once); speed_field: the yellow band is protective_band(|v|) (at most r_Y - r_R).
    reaction_cycles: int = 0
    reaction_time: float = 0.0  # [s] as declared (the field's braking distance)
    max_deceleration: float = 0.0  # [m/s^2]
    speed_field: bool = False
    field_margin: float = 0.0  # [m]
    movers: tuple[Any, ...] = ()  # environment.moving_obstacles (safetykit.sim.movers)
    # The site (safetykit.sim.site; docs/simulator.md "Sites and footprints"): its solid
    # grid in the site frame (the map frame less the map's origin; missions are shifted),
    # and a rectangle or polygon footprint's (n, 2) vertices (None: the disc of radius).
    site: Any = None
    footprint: np.ndarray | None = None
    # path_follow (docs/simulator.md, "Path following"): the controller kind, its tuning and
    # each sensor's safety fields as (below_speed, protective, warning) cases in the sensor
    # frame, the last one for every higher speed (() for a sensor without a field set).
    controller_kind: str = "reactive"
    lookahead: float = 0.0  # [m]
    warning_speed: float = 0.0  # [m/s]
    blocked_wait: float = 0.0  # [s]
    rotate_rad: float = math.pi  # [rad]
    field_sets: tuple[tuple[tuple[float, np.ndarray, np.ndarray | None], ...], ...] = ()
    sensor_heading: np.ndarray | None = None  # (sensors,) [rad]

    @property
    def n_sensors(self) -> int:
        return int(self.bias.shape[0])

    @property
    def n_rays(self) -> int:
        return int(self.ray_x.shape[0])

    @property
    def max_turn_rate(self) -> float:
        """Largest commanded turn rate [rad/s]: a fraction of 2 v_max / axle track."""
        return max_turn_rate(self.gains, self.max_speed, self.axle_track)

    @property
    def memory_stride(self) -> int:
        """Duty cycles per memory slot (0: no memory, also when the add-on is off)."""
        g = self.gains
        if "memory" not in self.addons or g.memory_horizon_frac <= 0 or g.memory_slots <= 0:
            return 0
        horizon = g.memory_horizon_frac * (self.radius + self.r_yellow) / self.cruise_speed
        return max(1, int(math.ceil(horizon / self.tau / g.memory_slots)))

    @property
    def corridor(self) -> float:
        """Half-width of the path corridor ahead [m]: body radius + r_R + a share of the band."""
        band = self.r_yellow - self.r_red
        return self.radius + self.r_red + self.gains.corridor_frac * band

    @property
    def turn_time(self) -> float:
        """Time to turn a quarter circle at the largest turn rate [s] (the yellow brake)."""
        return quarter_turn_time(self.gains, self.max_speed, self.axle_track)

    @property
    def goal_tolerance(self) -> float:
        """Distance from a waypoint at which it counts as reached [m]."""
        return self.gains.goal_tolerance_frac * self.radius

    @property
    def wall_margin(self) -> float:
        """Clearance of random starts and goals from the walls, and of obstacles from every
        mission point [m]: the spec's own check (:func:`safetykit.spec.geometry.wall_margin`)."""
        return geometry.wall_margin(self.radius, self.r_yellow)

    @property
    def ar_coefficient(self) -> np.ndarray:
        """Per-sensor AR(1) coefficient ``a = exp(-tau / correlation_time)``; 0 for white noise."""
        t = np.asarray(self.correlation_time, dtype=float)
        return np.where(t > 0.0, np.exp(-self.tau / np.where(t > 0.0, t, 1.0)), 0.0)

    @property
    def perfect_sensing(self) -> bool:
        """No nominal error, no response noise and no injected fault."""
        errors = np.any(self.sigma != 0.0) or np.any(self.bias != 0.0)
        return not (errors or self.instruments.response_noise or self.faults)

    @property
    def path_follow(self) -> bool:
        """The path_follow controller drives (``controller.kind``)."""
        return self.controller_kind == "path_follow"

    def has(self, addon: str) -> bool:
        """The controller uses this add-on (``controller.addons``)."""
        return addon in self.addons

    @property
    def sensor_far_value(self) -> np.ndarray:
        """``(sensors,)`` what a no return delivers (the value at the maximum range)."""
        return self.instruments.far_value[self.sensor_ray_start]

    @cached_property
    def blind(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-ray blind flag and window (steps) of the active blind faults."""
        return blind_mask(self)

    def with_gains(self, **changes: Any) -> SimParams:
        """A copy with some controller gains changed (for tuning studies)."""
        return replace(self, gains=replace(self.gains, **changes))

    def with_controller(
        self, *, perception: str | None = None, addons: tuple[str, ...] | None = None
    ) -> SimParams:
        """A copy with another perception rule or set of add-ons (an ablation)."""
        own = PATH_ADDONS if self.path_follow else ADDONS
        unknown = set(addons or ()) - set(own)
        if unknown:
            raise DomainError(f"unknown add-on(s) {sorted(unknown)}; known: {list(own)}")
        if perception not in (None, "nearest", "fused"):
            raise DomainError(f"unknown perception {perception!r}; use 'nearest' or 'fused'")
        return replace(
            self,
            perception=perception or self.perception,
            addons=self.addons if addons is None else tuple(a for a in own if a in addons),
        )

    def with_faults(self, faults) -> SimParams:
        """A copy with these faults injected: ``(sensor index, spec fault)`` pairs or
        :class:`~safetykit.sim.faultmodes.ActiveFault` (docs/sensors.md, "Fault modes")."""
        active = tuple(
            f if isinstance(f, ActiveFault) else ActiveFault(int(f[0]), f[1]) for f in faults
        )
        check_faults(active, self.n_sensors)
        return replace(self, faults=active)

    def max_steps(self, mission: int) -> int:
        """Timeout in duty cycles: ``max_time_factor * d / v / tau``, rounded up."""
        d = self.missions[mission].length_m
        return int(math.ceil(self.max_time_factor * d / self.cruise_speed / self.tau))


def noise_needed(params: SimParams, sigma: np.ndarray) -> bool:
    """False when every nominal error is exactly zero: no nominal errors are drawn then."""
    return bool(np.any(sigma != 0.0) or np.any(params.bias != 0.0))


def beam_angles(heading_deg: float, fov_deg: float, rays: int) -> np.ndarray:
    """Beam directions of one sensor in the robot frame [rad], shape ``(rays,)``.

    ``rays`` beams spread evenly over ``fov_deg`` centred on the heading, both edges included;
    a full circle (360 deg) does not repeat its first beam.
    """
    if rays == 1 or fov_deg == 0:
        return np.array([math.radians(heading_deg)])
    end = fov_deg < 360.0
    offsets = np.linspace(-fov_deg / 2, fov_deg / 2, rays, endpoint=end)
    return np.radians(heading_deg + offsets)


def exit_distance(mx: float, my: float, angle: float, radius: float) -> float:
    """Distance from a mount point along a beam to the body outline [m].

    Subtracting it from a reading gives the distance from the outline, which is what the zone
    radii are measured from. Zero for a mount on or outside the outline.
    """
    return sensor_exit_distance(mx, my, angle, radius)


def _turn_weights(spec, angles: np.ndarray, ray_sensor: np.ndarray, gains) -> np.ndarray:
    """Braitenberg turn weight per ray, positive = turn left (counter-clockwise) [-].

    From a sensor's steering (left, right) wheel weights M: the Webots controller adds
    ``-c M a`` to the wheel speeds (a = activation), so the turn rate is proportional to
    ``M_left - M_right``; normalised by the largest such difference over the robot.
    Without steering weights: a Gaussian over the beam angle, sign away from the beam side.
    """
    turn = np.zeros(angles.shape[0])
    webots = spec.controller.braitenberg is not None
    steered = [s for s in spec.sensors if s.steering is not None]
    if webots:  # lookup-table sensors then steer through Webots' wheel speeds instead
        steered = [s for s in steered if s.response.kind != "lookup_table"]
    diffs = [abs(s.steering[0] - s.steering[1]) for s in steered]
    scale = max(diffs) if diffs and max(diffs) > 0 else 1.0
    for j, sensor_index in enumerate(ray_sensor):
        sensor = spec.sensors[int(sensor_index)]
        if webots and sensor.steering is not None and sensor.response.kind == "lookup_table":
            turn[j] = 0.0
        elif sensor.steering is not None:
            turn[j] = (sensor.steering[0] - sensor.steering[1]) / scale
        else:
            phi = math.atan2(math.sin(angles[j]), math.cos(angles[j]))
            width = max(gains.gaussian_beam_frac * math.radians(max(sensor.fov_deg, 1.0)), 1e-3)
            turn[j] = -math.copysign(1.0, phi) * math.exp(-0.5 * (phi / width) ** 2)
            if phi == 0.0:
                turn[j] = 0.0
    return turn


def params_from_spec(spec, gains: ControllerGains | None = None) -> SimParams:
    """Resolve a :class:`~safetykit.spec.RobotSpec` into :class:`SimParams`.

    The correlation matrix comes from :func:`safetykit.model.fusion.resolve` (validated and, if the
    spec asks, repaired there).
    """
    gains = gains or ControllerGains()
    xs, ys, angles, ranges, owner = [], [], [], [], []
    for i, sensor in enumerate(spec.sensors):
        a = beam_angles(sensor.heading_deg, sensor.fov_deg, sensor.rays)
        angles.append(a)
        xs.append(np.full(a.shape, sensor.x))
        ys.append(np.full(a.shape, sensor.y))
        ranges.append(np.full(a.shape, sensor.range))
        owner.append(np.full(a.shape, i, dtype=np.int64))
    ray_angle = np.concatenate(angles)
    ray_x, ray_y = np.concatenate(xs), np.concatenate(ys)
    ray_sensor = np.concatenate(owner)
    body = spec.body
    vertices, site = footprint_vertices(spec), sim_site(spec.site)
    ray_exit = np.array(
        [
            exit_distance(x, y, a, body.radius)
            if vertices is None
            else polygon_exit(vertices, x, y, a)
            for x, y, a in zip(ray_x, ray_y, ray_angle, strict=True)
        ]
    )
    axle = body.axle_track if body.axle_track is not None else 2.0 * body.radius
    controller = spec.controller
    webots = controller.braitenberg
    obstacles = spec.environment.obstacles
    missions = tuple(
        MissionPlan(length_m=m.length_m, waypoints=_waypoints(m.waypoints, site))
        for m in spec.missions
    )
    params = SimParams(
        radius=body.radius,
        holonomic=body.drive == "holonomic",
        axle_track=axle,
        max_speed=body.max_speed,
        cruise_speed=body.cruise_speed,
        tau=spec.duty_cycle,
        r_red=spec.zones.red,
        r_yellow=spec.zones.yellow,
        ray_x=ray_x,
        ray_y=ray_y,
        ray_angle=ray_angle,
        ray_range=np.concatenate(ranges),
        ray_sensor=ray_sensor,
        ray_exit=ray_exit,
        ray_turn=_turn_weights(spec, ray_angle, ray_sensor, gains),
        ray_front=np.maximum(np.cos(ray_angle), 0.0),
        ray_rear=np.maximum(-np.cos(ray_angle), 0.0),
        ray_side=(np.arctan2(np.sin(ray_angle), np.cos(ray_angle)) < 0.0).astype(np.int64),
        ray_outer=np.abs(np.arctan2(np.sin(ray_angle), np.cos(ray_angle))),
        # In each sensor's own error units (metres, or raw for `units: raw`).
        bias=np.array([s.error.bias for s in spec.sensors], dtype=float),
        sigma=np.array([s.error.sigma for s in spec.sensors], dtype=float),
        correlation=np.asarray(resolve(spec).correlation.matrix, dtype=float),
        injection=spec.fusion.injection,
        correlation_time=np.array([s.error.correlation_time for s in spec.sensors], dtype=float),
        arena_w=spec.environment.arena.width,
        arena_h=spec.environment.arena.height,
        obstacle_count=spec.obstacle_count,
        count_fixed=obstacles.count is not None,
        cylinders=obstacles.shape == "cylinder",
        mean_radius=spec.obstacle_mean_radius,
        size_spread=obstacles.size_spread,
        clustering_k=obstacles.clustering_k,
        missions=missions,
        episodes=spec.simulation.episodes,
        max_time_factor=spec.simulation.max_time_factor,
        instruments=pack_instruments(spec, ray_sensor, body.radius),
        sensor_ray_start=np.cumsum([0] + [s.rays for s in spec.sensors])[:-1].astype(np.int64),
        sensor_ray_count=np.array([s.rays for s in spec.sensors], dtype=np.int64),
        fused_weights=normalised_weights(spec.weights)[0],
        perception=controller.perception,
        addons=controller.addons,
        speed_unit=0.0 if webots is None else webots.speed_unit,
        value_range=1.0 if webots is None else webots.value_range,
        wheel_radius=body.wheel_radius if body.wheel_radius is not None else body.radius,
        gains=gains,
        **_braking(spec),
        site=site,
        footprint=vertices,
        **_path_follow(spec),
    )
    return with_routes(params, spec)


def with_routes(params: SimParams, spec) -> SimParams:
    """``params`` with each fixed-waypoint mission's route planned on the site's static map
    for ``path_follow`` (:mod:`safetykit.sim.planner`); unchanged otherwise (without a site
    map, the straight legs between the waypoints are the route). A mission without a route is
    a :class:`~safetykit.errors.SpecError` at its key path in ``spec``'s file."""
    if not params.path_follow or params.site is None:
        return params
    grid = planner.grid_for(params)
    missions = []
    for m, plan in enumerate(params.missions):
        if plan.waypoints is None:
            missions.append(plan)
            continue
        route = planner.plan_route(grid, plan.waypoints[0], plan.waypoints[1:])
        if route is None:
            key = f"missions[{m}].route" if spec.missions[m].route else f"missions[{m}].waypoints"
            raise spec.error(
                key,
                f"mission {m}: path_follow finds no route on the map through its points for "
                f"this footprint (its centre keeps {grid.inflation_m:.2f} m, the inscribed "
                "half-width + r_R + one planning cell, from every blocked cell)",
            )
        missions.append(replace(plan, route=route))
    return replace(params, missions=tuple(missions))


def _waypoints(waypoints, site) -> np.ndarray | None:
    """A mission's waypoints as the simulator drives them: in the site frame on a site."""
    if waypoints is None:
        return None
    return np.asarray(waypoints, dtype=float) if site is None else site.from_map(waypoints)


def _braking(spec) -> dict[str, Any]:
    """The braking fields of :class:`SimParams` (docs/sites.md, "Braking")."""
    body, field_ = spec.body, spec.zones.protective_field
    return {
        "reaction_cycles": reaction_cycles(body.reaction_time, spec.duty_cycle),
        "reaction_time": float(body.reaction_time or 0.0),
        "max_deceleration": float(body.max_deceleration or 0.0),
        "speed_field": field_.kind == "speed_dependent",
        "field_margin": float(getattr(field_, "margin", 0.0)),
        "movers": tuple(getattr(spec.environment, "moving_obstacles", ())),
    }


def _path_follow(spec) -> dict[str, Any]:
    """The path_follow fields of :class:`SimParams` (docs/simulator.md, "Path following")."""
    controller, body = spec.controller, spec.body
    tracking = controller.tracking
    lookahead = tracking.lookahead
    if lookahead is None:  # twice the body radius, or one second at cruise speed
        lookahead = max(2.0 * body.radius, body.cruise_speed * 1.0)
    sets: list[tuple[tuple[float, np.ndarray, np.ndarray | None], ...]] = []
    for sensor in spec.sensors:
        fs = sensor.field_set
        if fs is None:
            sets.append(())
            continue
        cases = [(c.below_speed, c.protective, c.warning) for c in fs.cases]
        cases.append((math.inf, fs.protective, fs.warning))
        frame = (sensor.x, sensor.y, math.radians(sensor.heading_deg), fs.frame == "robot")
        sets.append(
            tuple(
                (float(b), _sensor_frame(pr, frame), None if w is None else _sensor_frame(w, frame))
                for b, pr, w in cases
            )
        )
    return {
        "controller_kind": controller.kind,
        "lookahead": float(lookahead),
        "warning_speed": float(tracking.warning_speed),
        "blocked_wait": float(tracking.blocked_wait),
        "rotate_rad": math.radians(tracking.rotate_deg),
        "field_sets": tuple(sets),
        "sensor_heading": np.radians([s.heading_deg for s in spec.sensors]),
    }


def _sensor_frame(points, frame) -> np.ndarray:
    """A field polygon ``(n, 2)`` in the sensor frame; ``frame`` is the mount ``(x, y,
    heading)`` and whether the points are in the robot frame (else already the sensor's)."""
    xy = np.asarray(points, dtype=float)
    mx, my, heading, robot = frame
    if not robot:
        return xy
    c, s = math.cos(heading), math.sin(heading)
    dx, dy = xy[:, 0] - mx, xy[:, 1] - my
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=1)
