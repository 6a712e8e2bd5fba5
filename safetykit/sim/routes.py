"""The routes the path_follow controller tracks (docs/simulator.md, "Path following").

A route is a polyline in the site frame whose vertex 0 is the episode's start and which
passes every waypoint of the mission in order. The engine keeps it where the reactive
controller keeps its waypoints (``WorldBatch.waypoints``, padded to :data:`CAPACITY` more
vertices than the first route needs, so that a replanned route fits), and tracks it with
:func:`safetykit.sim.kernels.pursue`.

- :func:`initial`: the mission's planned route (:attr:`MissionPlan.route`, planned once on
  the site's static map by :func:`safetykit.sim.params.params_from_spec`), or the straight
  legs between the waypoints when there is nothing to plan around (no site map).
- :func:`replan`: an episode whose robot made no progress for ``controller.tracking.
  blocked_wait`` (the kernel's ``REPLAN`` request) gets a route from where it stands through
  the waypoints it has not reached, on the static map plus the obstacles within its sensors'
  reach where they stand now (pallets, boxes and people: a costmap holds what the scanners
  see).
  The robot first backs off straight (:func:`back_off_cycles`; the protective field still
  stops it), so that a rectangle stopped nose-on to an obstacle has room to turn. Requests
  are served between blocks of duty cycles (every ``BLOCK_STEPS`` cycles), the
  planner's cycle; a request with no route is dropped and comes again after the next wait.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from safetykit.sim import kernels as kn
from safetykit.sim import planner
from safetykit.sim.params import SimParams
from safetykit.sim.world import WorldBatch

#: Spare vertices of the route arrays beyond the longest first route (a replanned route
#: longer than the array grows it).
CAPACITY = 64


def station_vertices(route: np.ndarray, stations: np.ndarray) -> np.ndarray:
    """Index of each station's vertex in ``route`` (the stations are vertices, in order)."""
    found, k = [], 0
    for point in stations:
        while k < len(route) and not np.array_equal(route[k], point):
            k += 1
        if k == len(route):
            raise ValueError(f"station {point.tolist()} is not a vertex of the route")
        found.append(k)
    return np.asarray(found, dtype=np.int64)


def initial(params: SimParams, mission: int, wb: WorldBatch) -> WorldBatch:
    """``wb`` with each episode's waypoints replaced by the route it tracks."""
    plan = params.missions[mission]
    if plan.route is None:
        return replace(wb, waypoints=_padded([w[:n] for w, n in _rows(wb)]))
    n = len(wb.n_waypoints)
    return replace(
        wb,
        waypoints=_padded([plan.route] * n),
        n_waypoints=np.full(n, len(plan.route), dtype=np.int64),
    )


def _rows(wb: WorldBatch):
    return zip(wb.waypoints, wb.n_waypoints, strict=True)


def _padded(routes: list[np.ndarray], width: int | None = None) -> np.ndarray:
    """Routes as one ``(episodes, width, 2)`` array, each padded by repeating its goal."""
    width = width or max(len(r) for r in routes) + CAPACITY
    out = np.empty((len(routes), width, 2))
    for e, r in enumerate(routes):
        out[e, : len(r)] = r
        out[e, len(r) :] = r[-1]
    return out


def back_off_cycles(params: SimParams) -> int:
    """Duty cycles the robot backs off (at a quarter of the cruise speed) before it tracks a
    replanned route: the difference between its circumscribed radius and the inscribed
    half-width of its footprint, the room a rectangle stopped nose-on needs to turn in place
    (0 for a disc)."""
    room = params.radius - planner.inscribed_half_width(params)
    return int(math.ceil(room / (0.25 * params.cruise_speed * params.tau)))


def seen_obstacles(params: SimParams, wb: WorldBatch, e: int, x: float, y: float):
    """The boxes and circles (movers where they stand) of episode ``e`` within sensor reach
    of ``(x, y)``."""
    reach = float(np.max(np.hypot(params.ray_x, params.ray_y) + params.ray_range))
    boxes = wb.boxes[e, : wb.n_boxes[e]]
    circles = wb.circles[e, : wb.n_circles[e]]
    near_x = np.clip(x, boxes[:, 0], boxes[:, 2]) - x
    near_y = np.clip(y, boxes[:, 1], boxes[:, 3]) - y
    boxes = boxes[np.hypot(near_x, near_y) <= reach]
    gap = np.hypot(circles[:, 0] - x, circles[:, 1] - y) - circles[:, 2]
    return boxes, circles[gap <= reach]


def replan(
    params: SimParams,
    mission_waypoints: np.ndarray,
    n_mission: np.ndarray,
    wb: WorldBatch,
    fs: np.ndarray,
    ist: np.ndarray,
    grid,
    first: np.ndarray,
) -> WorldBatch:
    """Serve the replanning requests of ``ist`` (see the module docstring), in place for the
    kernel state; returns the batch with the new routes. ``first`` ``(episodes,)`` is the
    first station (index into the mission's waypoints after the start) each episode's current
    route still passes; it is updated."""
    waypoints, n_wp = wb.waypoints.copy(), wb.n_waypoints.copy()
    for e in np.flatnonzero((ist[:, kn.REPLAN] == 1) & (ist[:, kn.DONE] == 0)):
        ist[e, kn.REPLAN] = 0
        ist[e, kn.PMT] = ist[e, kn.STEPS]
        x, y = fs[e, kn.X], fs[e, kn.Y]
        stations = mission_waypoints[e, 1 + first[e] : n_mission[e]]
        at = station_vertices(waypoints[e, : n_wp[e]], stations)
        ahead = int(np.argmax(at >= ist[e, kn.WP]))  # the target is at or before the goal
        remaining = stations[ahead:]
        boxes, circles = seen_obstacles(params, wb, int(e), x, y)
        new = planner.plan_route(grid, (x, y), remaining, boxes=boxes, circles=circles)
        if new is None:
            continue
        if len(new) > waypoints.shape[1]:
            waypoints = np.concatenate(
                [waypoints, np.repeat(waypoints[:, -1:], len(new) - waypoints.shape[1], 1)], 1
            )
        waypoints[e, : len(new)] = new
        waypoints[e, len(new) :] = new[-1]
        n_wp[e] = len(new)
        ist[e, kn.WP] = 1
        ist[e, kn.BACK] = back_off_cycles(params)
        first[e] += ahead
    return replace(wb, waypoints=waypoints, n_waypoints=n_wp)
