"""The robot's outline and its stopping: footprints, zones as offsets, clearance, braking.

A footprint is a disc (the default, ``body.radius``), a rectangle or a polygon in the robot
frame (x forward, y left, the body centre at the origin; docs/sites.md). The zones are
offsets of the footprint (:func:`zone_outline`); :func:`footprint_clearance` is the one
reference distance of validation and of the simulator's polygon footprints. Shapely does the
polygon operations, never a hot loop. Braking: docs/sites.md.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import shapely
from shapely import affinity
from shapely.geometry import Point, Polygon
from shapely.geometry.base import BaseGeometry

from safetykit.spec.geometry import MOUNT_TOLERANCE, circumscribed_radius

if TYPE_CHECKING:
    from safetykit.spec.robot import Body
    from safetykit.spec.schema import RobotSpec
    from safetykit.spec.site import Site

Pose = tuple[float, float, float]
"""x [m], y [m], heading theta [rad] of the body centre in the world (map) frame."""

DISC_SEGMENTS = 64
"""Segments per quarter circle of a disc drawn as a polygon (for offsets and drawings only;
clearances of a disc are computed exactly from its centre)."""


@dataclass(frozen=True)
class Outline:
    """A footprint ready for geometry: the polygon in the robot frame, or a disc.

    ``polygon`` is None for a disc of ``radius`` (distances are then exact); ``radius`` is
    always the circumscribed radius about the body centre (the disc the robot sweeps when
    it turns in place).
    """

    radius: float
    polygon: Polygon | None = None

    @property
    def is_disc(self) -> bool:
        return self.polygon is None

    def shape(self) -> BaseGeometry:
        """The footprint in the robot frame (a disc as a fine polygon)."""
        if self.polygon is not None:
            return self.polygon
        return Point(0.0, 0.0).buffer(self.radius, quad_segs=DISC_SEGMENTS)


def outline_of(body: Body) -> Outline:
    """The :class:`Outline` of a validated spec's body."""
    return Outline(radius=body.radius, polygon=body.footprint.polygon())


def radius_is_derived(body: Body) -> bool:
    """Whether ``body.radius`` is the circumscribed radius of a rectangle or polygon footprint
    (the default it takes when omitted)."""
    outline = outline_of(body)
    if outline.polygon is None:
        return False
    return abs(body.radius - circumscribed_radius(outline.polygon)) <= 1e-12 * body.radius


def placed(outline: Outline, pose: Pose) -> BaseGeometry:
    """The footprint at ``pose`` in the world frame (a disc as a fine polygon)."""
    x, y, theta = pose
    if outline.polygon is None:
        return Point(x, y).buffer(outline.radius, quad_segs=DISC_SEGMENTS)
    turned = affinity.rotate(outline.polygon, theta, origin=(0.0, 0.0), use_radians=True)
    return affinity.translate(turned, x, y)


def swept(outline: Outline, a: tuple[float, float], b: tuple[float, float]) -> BaseGeometry:
    """The area the footprint covers driving straight from ``a`` to ``b``, heading along the leg.

    The convex hull of the footprint at both ends: exact for a convex footprint, a cover of a
    non-convex one. A disc gives the exact stadium (the segment buffered by the radius).
    """
    if outline.polygon is None:
        return shapely.LineString([a, b]).buffer(outline.radius, quad_segs=DISC_SEGMENTS)
    theta = math.atan2(b[1] - a[1], b[0] - a[0])
    ends = [placed(outline, (a[0], a[1], theta)), placed(outline, (b[0], b[1], theta))]
    return shapely.union_all(ends).convex_hull


def zone_outline(outline: Outline, offset: float, pose: Pose = (0.0, 0.0, 0.0)) -> BaseGeometry:
    """The footprint grown by ``offset`` [m] (a zone: every point within ``offset`` of it)."""
    x, y, _ = pose
    if outline.polygon is None:
        return Point(x, y).buffer(outline.radius + offset, quad_segs=DISC_SEGMENTS)
    return placed(outline, pose).buffer(offset, quad_segs=DISC_SEGMENTS)


def footprint_clearance(
    footprint: Outline, pose: Pose, obstacles: BaseGeometry | Iterable[BaseGeometry]
) -> float:
    """Distance [m] from the footprint at ``pose`` to the nearest obstacle; 0 when they overlap.

    ``obstacles`` is one shapely geometry or several; none gives ``inf``. A polygon footprint
    gives shapely's distance of the placed polygon; a disc, the distance of its centre less
    the radius (exact, not the polygon approximation). Zones are offsets of the footprint, so
    an obstacle is in the red (yellow) zone when this is below r_R (r_Y).
    """
    geoms = [obstacles] if isinstance(obstacles, BaseGeometry) else list(obstacles)
    geoms = [g for g in geoms if not g.is_empty]
    if not geoms:
        return math.inf
    if footprint.polygon is None:
        d = shapely.distance(Point(pose[0], pose[1]), np.asarray(geoms, dtype=object))
        return max(float(np.min(d)) - footprint.radius, 0.0)
    d = shapely.distance(placed(footprint, pose), np.asarray(geoms, dtype=object))
    return float(np.min(d))


# ----------------------------------------------------------------------------- braking
def braking_distance(
    v: float | np.ndarray, a: float | None, t_r: float | None
) -> float | np.ndarray:
    """Distance [m] to stop from speed ``v`` [m/s]: ``v t_r + v^2 / (2 a)``.

    ``a`` [m/s^2] None is an instant stop (no deceleration term); ``t_r`` [s] None is no
    reaction delay. Works on arrays of speeds.
    """
    v = np.asarray(v, dtype=float) if isinstance(v, np.ndarray) else float(v)
    reaction = v * (t_r or 0.0)
    stopping = v * v / (2.0 * a) if a is not None else 0.0 * v
    return reaction + stopping


def protective_band(
    v: float | np.ndarray, a: float | None, t_r: float | None, margin: float
) -> float | np.ndarray:
    """Yellow band b_Y(v) [m] of a speed-dependent field: braking distance + ``margin``."""
    return braking_distance(v, a, t_r) + margin


def reaction_cycles(t_r: float | None, duty_cycle: float) -> int:
    """Whole duty cycles of reaction delay: ``ceil(t_r / tau)`` (0 without a reaction time).

    The simulator acts on a reading this many cycles after it is taken (docs/sites.md).
    """
    if not t_r:
        return 0
    return max(math.ceil(t_r / duty_cycle - 1e-9), 0)


# ----------------------------------------------------------------------------- the checks
def problems(spec: RobotSpec) -> Iterator[tuple[str, str]]:
    """The footprint's, the braking's and the site's violations, as ``(key path, message)``.

    Sensor mounts and wheels on a polygon footprint; a speed-dependent field without a
    deceleration; polygons and stations inside the site; every mission point in free space
    with the footprint plus r_Y clear (at the headings of its legs; a point where the robot
    turns also clear of its circumscribed disc plus r_R), and every leg's swept footprint
    plus r_R clear of solid, unknown and keep-out cells and polygons (docs/sites.md).
    """
    yield from _body_problems(spec)
    site = spec.site
    if site is not None:
        yield from _site_problems(spec, site)


def _body_problems(spec: RobotSpec) -> Iterator[tuple[str, str]]:
    body = spec.body
    if spec.zones.protective_field.kind == "speed_dependent" and body.max_deceleration is None:
        yield (
            "zones.protective_field",
            "a speed-dependent protective field needs body.max_deceleration",
        )
    outline = outline_of(body)
    if outline.polygon is None:
        return
    tolerance = MOUNT_TOLERANCE * body.radius
    for i, sensor in enumerate(spec.sensors):
        off = outline.polygon.distance(Point(sensor.x, sensor.y))
        if off > tolerance:
            yield (
                f"sensors[{i}].x",
                f"the mount ({sensor.x:g}, {sensor.y:g}) is {off:.4g} m outside the "
                f"{body.footprint.kind} footprint (at most {tolerance:.4g} m: "
                f"{MOUNT_TOLERANCE:.0%} of the radius)",
            )
    if body.axle_track is not None:
        wheels = shapely.MultiPoint([(0.0, body.axle_track / 2), (0.0, -body.axle_track / 2)])
        if not outline.polygon.covers(wheels):
            yield (
                "body.axle_track",
                f"an axle track of {body.axle_track:g} m puts the wheels outside the footprint",
            )


def braking_warnings(spec: RobotSpec) -> tuple[str, ...]:
    """A warning when the yellow band does not cover the braking distance at cruise speed."""
    body, zones = spec.body, spec.zones
    if body.max_deceleration is None and body.reaction_time is None:
        return ()
    v = body.cruise_speed
    margin = getattr(zones.protective_field, "margin", 0.0)
    need = float(protective_band(v, body.max_deceleration, body.reaction_time, margin))
    band = zones.yellow - zones.red
    if need <= band + 1e-12:
        return ()
    what = "braking distance v t_r + v^2 / (2 a)" + (" + margin" if margin else "")
    return (
        f"the yellow band b_Y = {band:.4g} m does not cover the {what} at cruise speed "
        f"{v:g} m/s ({need:.4g} m): the robot cannot stop before an obstacle reaches its "
        "red zone (docs/sites.md)",
    )


def _site_problems(spec: RobotSpec, site: Site) -> Iterator[tuple[str, str]]:
    env = spec.environment
    x0, y0, x1, y1 = site.map.extent
    frame = shapely.box(x0, y0, x1, y1)
    where = "map" if env.map is not None else "arena"
    inside = f"the {where} ([{x0:g}, {x1:g}] x [{y0:g}, {y1:g}] m)"
    for i, (name, _, polygon) in enumerate(site.shapes):
        if not frame.covers(polygon):
            yield f"environment.polygons[{i}].points", f"polygon {name!r} reaches outside {inside}"
    for name, (x, y) in env.stations.items():
        if not frame.covers(Point(x, y)):
            yield (
                f"environment.stations.{name}",
                f"station {name!r} ({x:g}, {y:g}) is outside {inside}",
            )
    outline = outline_of(spec.body)
    for i, mission in enumerate(spec.missions):
        if mission.waypoints is None:
            yield (
                f"missions[{i}].length",
                f"on a site {where} with polygons or a map, a mission needs waypoints or a "
                "route, not a random straight length",
            )
            continue
        yield from _mission_on_site(spec, site, outline, i)


def _mission_on_site(
    spec: RobotSpec, site: Site, outline: Outline, i: int
) -> Iterator[tuple[str, str]]:
    mission = spec.missions[i]
    points = [(float(x), float(y)) for x, y in mission.waypoints]  # type: ignore[union-attr]
    r_red, r_yellow = spec.zones.red, spec.zones.yellow
    route = mission.route
    # path_follow drives a route planned on the map (the simulator checks one exists), not
    # the straight legs between the points: only the points themselves are checked then.
    planned = spec.controller.kind == "path_follow"

    def key(j: int) -> str:
        return f"missions[{i}].route[{j}]" if route else f"missions[{i}].waypoints[{j}]"

    def label(j: int) -> str:
        name = f"station {route[j]!r} " if route else f"waypoint {j} "
        return name + f"({points[j][0]:g}, {points[j][1]:g})"

    legs = [(k, points[k], points[k + 1]) for k in range(len(points) - 1)]
    legs = [(k, a, b) for k, a, b in legs if a != b]
    headings: dict[int, list[float]] = {j: [] for j in range(len(points))}
    for k, a, b in legs:
        theta = math.atan2(b[1] - a[1], b[0] - a[0])
        headings[k].append(theta)
        headings[k + 1].append(theta)
    for j, (x, y) in enumerate(points):
        for theta in headings[j][: 1 if outline.is_disc else 2]:
            d, what = site_clearance(site, outline, (x, y, theta), r_yellow)
            if d < r_yellow:
                yield (
                    key(j),
                    f"mission {i}: the robot at {label(j)} is {d:.3g} m from {what}, inside "
                    f"its yellow zone ({r_yellow:g} m): a mission point must be in known "
                    "free space with the footprint plus r_Y clear",
                )
                break
        if planned:  # path_follow plans its own route: no straight leg or turn is driven
            continue
        if 0 < j < len(points) - 1 and not outline.is_disc:
            d, what = site_clearance(site, Outline(outline.radius), (x, y, 0.0), r_red)
            if d < r_red:
                yield (
                    key(j),
                    f"mission {i}: turning at {label(j)} sweeps the {outline.radius:.3g} m "
                    f"disc of the footprint to {d:.3g} m from {what}, inside the red zone "
                    f"({r_red:g} m)",
                )
    for k, a, b in [] if planned else legs:
        d, what = _nearest(site, swept(outline, a, b), r_red)
        if d < r_red:
            how = "through" if d == 0 else f"within {d:.3g} m of"
            yield (
                key(k + 1),
                f"mission {i}, leg {k} ({label(k)} -> {label(k + 1)}) passes {how} {what}: "
                f"the footprint plus its red zone ({r_red:g} m) must stay clear along each leg",
            )


def site_clearance(site: Site, outline: Outline, pose: Pose, limit: float) -> tuple[float, str]:
    """Distance [m] from the footprint at ``pose`` to the nearest blocked cell, polygon or edge
    of the site, and what that is (``inf`` when nothing is within ``limit``)."""
    if outline.polygon is None:
        d, what = _nearest(site, Point(pose[0], pose[1]), limit + outline.radius)
        return max(d - outline.radius, 0.0), what
    return _nearest(site, placed(outline, pose), limit)


def _nearest(site: Site, geometry: BaseGeometry, limit: float) -> tuple[float, str]:
    d, at = site.map.nearest_blocked(geometry, limit)
    what = "nothing"
    if at is not None:
        x0, y0, x1, y1 = site.map.extent
        on_edge = not (x0 < at[0] < x1 and y0 < at[1] < y1)
        kind = "the edge of the site" if on_edge else "a solid or unknown map cell"
        what = f"{kind} at ({at[0]:.3g}, {at[1]:.3g})"
    for name, kind, polygon in site.shapes:
        gap = float(shapely.distance(polygon, geometry))
        if gap < d:
            area = "area" if kind == "keep_out" else ""
            d, what = gap, f"{kind.replace('_', '-')} {area} {name!r}"
    return d, " ".join(what.split())
