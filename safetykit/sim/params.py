"""The simulator's view of a robot spec: plain arrays and numbers, resolved once.

:func:`params_from_spec` turns a :class:`~safetykit.spec.RobotSpec` into :class:`SimParams`,
the only input of the world generator, the sensing, the controller and the kernels. Everything
the inner loops need per ray (mount point, beam angle, range, steering weight) is precomputed
here, so the kernels never look at the spec (docs/simulator.md, "Speed: how it is built").

The types (:class:`ControllerGains`, :class:`MissionPlan`, :class:`SimParams`) are in
:mod:`safetykit.sim.params_types`, re-exported here; this module resolves a spec into them.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from safetykit.sim.instruments import pack_instruments
from safetykit.sim.params_types import ControllerGains as ControllerGains
from safetykit.sim.params_types import MissionPlan as MissionPlan
from safetykit.sim.params_types import SimParams as SimParams
from safetykit.spec.footprint import reaction_cycles
from safetykit.spec.sensors import exit_distance as sensor_exit_distance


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
    from safetykit.model.fusion import normalised_weights, resolve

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
    from safetykit.sim.site import footprint_vertices, polygon_exit, sim_site

    vertices, site = footprint_vertices(spec), sim_site(spec.site)
    ray_exit = np.array(
        [
            exit_distance(x, y, a, body.radius) if vertices is None
            else polygon_exit(vertices, x, y, a)
            for x, y, a in zip(ray_x, ray_y, ray_angle, strict=True)
        ]
    )  # fmt: skip
    axle = body.axle_track if body.axle_track is not None else 2.0 * body.radius
    controller = spec.controller
    webots = controller.braitenberg
    obstacles = spec.environment.obstacles
    missions = tuple(
        MissionPlan(length_m=m.length_m, waypoints=_waypoints(m.waypoints, site))
        for m in spec.missions
    )
    return SimParams(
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
    )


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
