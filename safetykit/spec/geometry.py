"""Geometry of a robot spec: the margins, sizes and outlines validation and the simulator share.

``safetykit validate`` (the cross-field checks of :mod:`safetykit.spec.schema`) and the
simulator's world generator (:mod:`safetykit.sim.world`, :mod:`safetykit.sim.params`) use
these same functions and constants, so a spec that validates is a spec the simulator can run
(docs/spec-reference.md, docs/simulator.md "World"); the spec's models use the outline
helpers in their own validators.

The margins, from the inside out:

- the *waypoint margin* ``body radius + r_Y``: a robot standing on a waypoint has the walls
  outside its yellow zone (it is in the green zone);
- the *wall margin* ``body radius + r_Y + 0.3 m``: random starts and goals (missions given as a
  length) stay this far from the walls, and the world generator keeps every obstacle's outline
  this far from the start, the goal and every waypoint, so every episode starts in the green
  zone with some room to turn.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from typing import TYPE_CHECKING

import numpy as np
import shapely
from shapely.geometry import Polygon

if TYPE_CHECKING:
    from safetykit.spec.schema import RobotSpec

WALL_MARGIN_EXTRA = 0.3
"""Clearance of random starts and goals from the walls, and of obstacles from the start, the
goal and the waypoints, on top of body radius + r_Y [m] (the margin the built-in specs'
comments rely on; changing it changes every simulated episode)."""

ENDPOINT_FIT = 0.999
"""A straight mission may take at most this fraction of the usable diagonal [-]: at the
diagonal itself only the two corner-to-corner placements remain."""

MOUNT_TOLERANCE = 0.1
"""A sensor may sit this fraction of the body radius outside the disc footprint [-]: sensors
are mounted on the outline and protrude a little (the Khepera III's infrared sensors, placed
as in the Webots model, reach 5 % beyond its 0.064 m body radius); a mount farther out is not
on the robot."""

OBSTACLE_FIT = 0.49
"""The largest obstacle's radius (half side of a box) is at most this fraction of the arena's
shorter side [-], so that every obstacle lies wholly inside the walls with room to place it."""

MAX_OBSTACLES = 100_000
"""Largest obstacle count, given or expected (density x arena area) [-]: every episode draws
and stores its own obstacles, and the world generator is not built for more."""


# ----------------------------------------------------------------------------- margins
def waypoint_margin(radius: float, r_yellow: float) -> float:
    """Least distance of a waypoint from the walls [m]: body radius + r_Y."""
    return radius + r_yellow


def wall_margin(radius: float, r_yellow: float) -> float:
    """Clearance of random starts and goals from the walls, and of obstacles from every
    mission point [m]: body radius + r_Y + :data:`WALL_MARGIN_EXTRA`."""
    return radius + r_yellow + WALL_MARGIN_EXTRA


def usable_rectangle(arena_w: float, arena_h: float, margin: float) -> tuple[float, float]:
    """Width and height of the arena shrunk by ``margin`` on every side [m] (may be <= 0)."""
    return arena_w - 2.0 * margin, arena_h - 2.0 * margin


def max_straight_length(arena_w: float, arena_h: float, margin: float) -> float:
    """Longest straight mission whose start and goal both keep ``margin`` from the walls [m].

    :data:`ENDPOINT_FIT` times the diagonal of the usable rectangle, 0 if there is none.
    """
    w, h = usable_rectangle(arena_w, arena_h, margin)
    if w <= 0.0 or h <= 0.0:
        return 0.0
    return ENDPOINT_FIT * math.hypot(w, h)


# ----------------------------------------------------------------------------- obstacles
def obstacle_footprint(mean_radius: float, cylinders: bool) -> float:
    """Floor area of one obstacle of the mean size [m^2]: pi rho^2, or (2 rho)^2 for a box."""
    return math.pi * mean_radius**2 if cylinders else 4.0 * mean_radius**2


def max_obstacle_radius(arena_w: float, arena_h: float) -> float:
    """Largest obstacle radius (half side) that fits the arena [m]; see :data:`OBSTACLE_FIT`."""
    return OBSTACLE_FIT * min(arena_w, arena_h)


# ----------------------------------------------------------------------------- outlines
def vertex_polygon(points: Iterable[tuple[float, float]]) -> Polygon:
    """The polygon of the vertices ``[(x, y), ...]`` [m], in their order around the outline."""
    return Polygon([(float(x), float(y)) for x, y in points])


def rectangle_polygon(length: float, width: float) -> Polygon:
    """The rectangle centred on the origin, ``length`` along x and ``width`` along y [m]."""
    return shapely.box(-length / 2, -width / 2, length / 2, width / 2)


def checked_polygon(points: Iterable[tuple[float, float]], what: str) -> Polygon:
    """The polygon of ``points``, or a ValueError saying why ``what`` is not a usable outline
    (invalid, degenerate)."""
    polygon = vertex_polygon(points)
    if not polygon.is_valid:
        raise ValueError(f"{what} is not a valid polygon: {shapely.is_valid_reason(polygon)}")
    if polygon.area < 1e-6:
        raise ValueError(f"{what} is degenerate (area {polygon.area:.3g} m^2, below 1e-6 m^2)")
    return polygon


def circumscribed_radius(polygon: Polygon) -> float:
    """Largest distance of a vertex from the body centre (0, 0) [m]."""
    xy = np.asarray(polygon.exterior.coords, dtype=float)
    return float(np.max(np.hypot(xy[:, 0], xy[:, 1])))


# ----------------------------------------------------------------------------- the checks
def problems(spec: RobotSpec) -> Iterator[tuple[str, str]]:
    """Every geometric violation of a spec, as ``(key path, message)``, in key order.

    Validation raises the first one as a :class:`~safetykit.errors.SpecError`. The checks:
    the body and its yellow zone fit between the walls; every sensor mount is on the body
    (within :data:`MOUNT_TOLERANCE`) and its range reaches past the yellow zone; the wheels are
    within the footprint; the obstacles fit the arena (size, count, coverage); every waypoint
    keeps the waypoint margin, and every straight mission fits inside the wall margin.
    """
    yield from _robot_problems(spec)
    yield from _obstacle_problems(spec)
    yield from _mission_problems(spec)


def _robot_problems(spec: RobotSpec) -> Iterator[tuple[str, str]]:
    body, r_yellow = spec.body, spec.zones.yellow
    arena = spec.environment.arena
    side = min(arena.width, arena.height)
    where = f"the {arena.width:g} x {arena.height:g} m arena"
    if 2.0 * body.radius >= side:
        yield "body.radius", f"a body of radius {body.radius:g} m does not fit in {where}"
    elif 2.0 * waypoint_margin(body.radius, r_yellow) > side:
        yield (
            "zones.yellow",
            f"the body (radius {body.radius:g} m) and its {r_yellow:g} m yellow zone need "
            f"{2 * waypoint_margin(body.radius, r_yellow):.4g} m between opposite walls, more "
            f"than {where} has: the robot would be in the yellow zone everywhere",
        )
    if body.axle_track is not None and body.axle_track > 2.0 * body.radius:
        yield (
            "body.axle_track",
            f"an axle track of {body.axle_track:g} m puts the wheels outside the disc footprint "
            f"(diameter {2 * body.radius:g} m)",
        )
    limit = body.radius * (1.0 + MOUNT_TOLERANCE)
    for i, sensor in enumerate(spec.sensors):
        distance = math.hypot(sensor.x, sensor.y)
        if distance > limit:
            axis = "x" if abs(sensor.x) >= abs(sensor.y) else "y"
            yield (
                f"sensors[{i}].{axis}",
                f"the mount ({sensor.x:g}, {sensor.y:g}) is {distance:.4g} m from the body "
                f"centre, outside the body (at most {limit:.4g} m: the radius "
                f"{body.radius:g} m + {MOUNT_TOLERANCE:.0%})",
            )
        if sensor.range <= r_yellow:
            yield (
                f"sensors[{i}].range",
                f"range {sensor.range:g} m does not reach the yellow zone ({r_yellow:g} m)",
            )


def _obstacle_problems(spec: RobotSpec) -> Iterator[tuple[str, str]]:
    arena, obstacles = spec.environment.arena, spec.environment.obstacles
    key = "environment.obstacles"
    sizes = ("side", "diameter", "mean_radius")
    size_key = next(k for k in sizes if getattr(obstacles, k) is not None)
    rho = obstacles.mean_radius_m * (1.0 + obstacles.size_spread)  # the largest one drawn
    fit = max_obstacle_radius(arena.width, arena.height)
    if rho > fit:
        yield (
            f"{key}.{size_key}",
            f"the largest obstacle (radius {rho:.4g} m with size_spread) does not fit in the "
            f"{arena.width:g} x {arena.height:g} m arena (at most {fit:.4g} m, "
            f"{OBSTACLE_FIT:g} of the shorter side)",
        )
        return
    count_key = f"{key}.count" if obstacles.count is not None else f"{key}.density"
    expected = spec.obstacle_count
    if expected > MAX_OBSTACLES:
        yield (
            count_key,
            f"{expected:.4g} obstacles expected in the arena, more than the {MAX_OBSTACLES:,} "
            "the world generator places",
        )
        return
    cylinders = obstacles.shape == "cylinder"
    footprint = obstacle_footprint(obstacles.mean_radius_m, cylinders)
    coverage = expected * footprint / spec.arena_area  # of the floor, side by side
    if coverage > 1.0 + 1e-9:  # a density given as exactly 1 / footprint is not refused
        yield (
            count_key,
            f"{expected:.4g} obstacles of radius {obstacles.mean_radius_m:.4g} m would cover "
            f"{coverage:.3g} times the {spec.arena_area:.4g} m^2 floor: they do not fit side "
            "by side",
        )


def _mission_problems(spec: RobotSpec) -> Iterator[tuple[str, str]]:
    if spec.environment.map is not None:
        return  # missions on a map, in its frame: safetykit.spec.footprint's site checks
    arena, radius, r_yellow = spec.environment.arena, spec.body.radius, spec.zones.yellow
    inner = waypoint_margin(radius, r_yellow)
    outer = wall_margin(radius, r_yellow)
    for i, mission in enumerate(spec.missions):
        if mission.waypoints is not None:
            for j, (x, y) in enumerate(mission.waypoints):
                if not (inner <= x <= arena.width - inner and inner <= y <= arena.height - inner):
                    yield (
                        f"missions[{i}].waypoints[{j}]",
                        f"waypoint ({x:g}, {y:g}) is not inside the {arena.width:g} x "
                        f"{arena.height:g} m arena with a margin of {inner:.4g} m from the "
                        "walls (body radius + yellow zone)",
                    )
            continue
        longest = max_straight_length(arena.width, arena.height, outer)
        if mission.length_m > longest:
            yield (
                f"missions[{i}].length",
                f"a straight path of {mission.length_m:g} m does not fit in the "
                f"{arena.width:g} x {arena.height:g} m arena: start and goal keep {outer:.4g} m "
                f"from the walls (body radius + yellow zone + {WALL_MARGIN_EXTRA:g} m), which "
                f"leaves at most {longest:.4g} m",
            )
