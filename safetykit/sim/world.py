"""Episode worlds: a walled arena, static obstacles and the mission's waypoints.

Every episode draws its own world from its own random stream (docs/simulator.md, "World").
Placement, in this order from the episode's ``rng``:

1. Random missions (given as a length): a start uniform in the arena shrunk by the wall margin
   (body radius + r_Y + 0.3 m, :func:`safetykit.spec.geometry.wall_margin`), 64 uniform
   directions, the goal ``d`` away along the first that keeps it inside the same margin;
   redrawn until one does. A mission close to the usable diagonal (the spec allows up to
   :data:`~safetykit.spec.geometry.ENDPOINT_FIT` of it) would need millions of redraws, so
   after :data:`ENDPOINT_TRIES` of them the start and direction are drawn directly, uniform over
   every placement that fits (which is what the redraws converge to when few placements fit).
2. Obstacle count: the spec's ``count`` exactly (the paper's experiments place a fixed number);
   with ``density`` a Poisson count of mean ``density * area``, or with ``clustering_k = k`` a
   negative binomial count (Poisson with a Gamma(k, 1/k)-distributed mean factor), the count
   model of docs/model.md's corrected variant.
3. Sizes: radius ``mu_R * (1 + size_spread * U(-1, 1))``, so the mean stays ``mu_R``; a box
   of "radius" rho has side ``2 rho``, a cylinder radius ``rho``.
4. Positions: uniform (Poisson / binomial process), or clustered by gamma-weighted cells: the
   arena is cut into square cells about ``4 (mu_R + r_Y)`` wide, each cell gets a weight
   ``Gamma(k, 1)``, and each obstacle picks a cell with probability proportional to its weight
   and a uniform point in it. Cell counts are then negative binomial with shape ``k`` (the
   gamma-mixed intensity of docs/model.md). Obstacles lie wholly inside the arena.
5. Start, goal and every waypoint are kept clear: an obstacle whose outline comes within the
   wall margin (body radius + r_Y + 0.3 m) of one is moved (up to 50 tries, then dropped), so
   every episode starts in the green zone and the robot can reach every waypoint without
   entering the yellow zone at it.
6. On a site (a map or polygons, :mod:`safetykit.sim.site`), in the site frame: an obstacle
   must also lie on known free space off keep-out areas (its circumscribed disc clear of
   every solid, unknown and keep-out cell: ``SiteMap.is_free``), and keep its outline at
   least the footprint's half-width plus r_R from every route leg, so that the robot
   following its route never has a pallet in its red zone (it sees them, slows and turns;
   a pallet across an aisle would test path planning, which the reactive controller does
   not have). Moved or dropped by the same rule as step 5.

Boxes are axis-aligned. Batches pad obstacles to a fixed count with far-away, zero-size
dummies (a branch-free mask: no ray can hit them and their clearance is huge).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from safetykit.errors import DomainError
from safetykit.sim.params import SimParams
from safetykit.spec import geometry

#: Coordinate of the padding obstacles [m]; far beyond any sensor range.
FAR = 1.0e9
_PLACEMENT_TRIES = 50
#: Redraws of a random start before :func:`random_endpoints` samples the fitting placements
#: directly. The built-in robots' missions need at most about a dozen, so their episodes never
#: get there (and keep their random streams).
ENDPOINT_TRIES = 1000


@dataclass(frozen=True, eq=False)
class EpisodeWorld:
    """One episode's world.

    Attributes
    ----------
    circles
        ``(c, 3)`` cylinders: centre x, centre y, radius [m].
    boxes
        ``(b, 4)`` axis-aligned boxes: x_min, y_min, x_max, y_max [m].
    waypoints
        ``(points, 2)`` start first, goal last [m].
    """

    circles: np.ndarray
    boxes: np.ndarray
    waypoints: np.ndarray

    @property
    def start(self) -> np.ndarray:
        return self.waypoints[0]

    @property
    def goal(self) -> np.ndarray:
        return self.waypoints[-1]


@dataclass(frozen=True, eq=False)
class WorldBatch:
    """Worlds of a chunk of episodes, padded to common sizes.

    Attributes
    ----------
    circles
        ``(episodes, c_max, 3)``, padded with zero-radius circles at ``FAR``.
    boxes
        ``(episodes, b_max, 4)``, padded with zero-size boxes at ``FAR``.
    n_circles, n_boxes
        ``(episodes,)`` real obstacle counts (the numba kernel loops only over these).
    waypoints
        ``(episodes, w_max, 2)``, padded by repeating the goal.
    n_waypoints
        ``(episodes,)``.
    """

    circles: np.ndarray
    boxes: np.ndarray
    n_circles: np.ndarray
    n_boxes: np.ndarray
    waypoints: np.ndarray
    n_waypoints: np.ndarray


def random_endpoints(
    params: SimParams, length: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal ``length`` apart, both inside the arena shrunk by the wall margin [m].

    Raises
    ------
    DomainError
        The length does not fit inside the shrunk arena.
    """
    m = params.wall_margin
    w, h = geometry.usable_rectangle(params.arena_w, params.arena_h, m)
    longest = geometry.max_straight_length(params.arena_w, params.arena_h, m)
    if length > longest:
        raise DomainError(
            f"a mission of {length} m does not fit in the {params.arena_w} x {params.arena_h} m "
            f"arena kept {m:.3g} m clear of the walls (at most {longest:.3g} m)"
        )
    for _ in range(ENDPOINT_TRIES):
        start = np.array([m + w * rng.random(), m + h * rng.random()])
        angles = rng.uniform(-math.pi, math.pi, 64)
        gx = start[0] + length * np.cos(angles)
        gy = start[1] + length * np.sin(angles)
        ok = (gx >= m) & (gx <= m + w) & (gy >= m) & (gy <= m + h)
        if ok.any():
            j = int(np.argmax(ok))
            return start, np.array([gx[j], gy[j]])
    return _fitting_endpoints(m, w, h, length, rng)


def _fitting_endpoints(
    m: float, w: float, h: float, length: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal ``length`` apart, uniform over every (start, direction) that fits [m].

    The usable rectangle is ``[m, m + w] x [m, m + h]``, and ``0 < length < hypot(w, h)``. A
    direction at angle ``a`` from the x axis leaves ``(w - length |cos a|) (h - length |sin a|)``
    of room for the start; ``a`` is drawn with that density (rejection from the range of
    angles with room, about 1 in 6 accepted at worst), then the start uniformly in that room.
    """
    low = math.acos(w / length) if length > w else 0.0
    high = math.asin(h / length) if length > h else 0.5 * math.pi
    ceiling = (w - length * math.cos(high)) * (h - length * math.sin(low))
    while True:
        a = rng.uniform(low, high)
        room_x, room_y = w - length * math.cos(a), h - length * math.sin(a)
        if room_x > 0.0 and room_y > 0.0 and rng.random() * ceiling <= room_x * room_y:
            break
    dx = length * math.cos(a) * (1.0 if rng.random() < 0.5 else -1.0)
    dy = length * math.sin(a) * (1.0 if rng.random() < 0.5 else -1.0)
    start = np.array(
        [m + max(0.0, -dx) + room_x * rng.random(), m + max(0.0, -dy) + room_y * rng.random()]
    )
    goal = np.clip(start + np.array([dx, dy]), [m, m], [m + w, m + h])  # rounding only
    return start, goal


def obstacle_count(params: SimParams, rng: np.random.Generator) -> int:
    """Number of obstacles of one world (module docstring, step 2)."""
    mean = params.obstacle_count
    if params.count_fixed:
        return int(round(mean))
    if params.clustering_k is None:
        return int(rng.poisson(mean))
    k = params.clustering_k
    return int(rng.poisson(mean * rng.gamma(k, 1.0 / k)))


def _positions(
    params: SimParams, sizes: np.ndarray, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Centres for obstacles of the given radii, uniform or gamma-cell clustered [m]."""
    n = sizes.shape[0]
    lo_x, lo_y = sizes, sizes
    span_x, span_y = params.arena_w - 2 * sizes, params.arena_h - 2 * sizes
    if params.clustering_k is None:
        return lo_x + span_x * rng.random(n), lo_y + span_y * rng.random(n)
    cell = 4.0 * (params.mean_radius + params.r_yellow)
    nx = min(max(int(round(params.arena_w / cell)), 1), 50)
    ny = min(max(int(round(params.arena_h / cell)), 1), 50)
    weights = rng.gamma(params.clustering_k, 1.0, nx * ny)
    cells = rng.choice(nx * ny, size=n, p=weights / weights.sum())
    cx, cy = cells % nx, cells // nx
    x = (cx + rng.random(n)) * (params.arena_w / nx)
    y = (cy + rng.random(n)) * (params.arena_h / ny)
    return np.clip(x, lo_x, lo_x + span_x), np.clip(y, lo_y, lo_y + span_y)


def _outline_distance(cylinders: bool, x, y, rho, px: float, py: float):
    """Distance from the point (px, py) to obstacle outlines [m] (0 inside)."""
    if cylinders:
        return np.maximum(np.hypot(x - px, y - py) - rho, 0.0)
    dx = np.maximum(np.abs(px - x) - rho, 0.0)
    dy = np.maximum(np.abs(py - y) - rho, 0.0)
    return np.hypot(dx, dy)


def generate_world(params: SimParams, mission: int, rng: np.random.Generator) -> EpisodeWorld:
    """Draw one episode's world and waypoints (module docstring, steps 1-5).

    Parameters
    ----------
    params
        The resolved spec.
    mission
        Index into ``params.missions``.
    rng
        The episode's world stream.
    """
    plan = params.missions[mission]
    if plan.waypoints is None:
        start, goal = random_endpoints(params, plan.length_m, _part(rng, "endpoints"))
        waypoints = np.stack([start, goal])
    else:
        waypoints = plan.waypoints
    n = obstacle_count(params, _part(rng, "count"))
    spread = _part(rng, "sizes").uniform(-1.0, 1.0, n)
    sizes = params.mean_radius * (1.0 + params.size_spread * spread)
    # A valid spec's obstacles already fit (safetykit.spec.geometry); this bounds direct params.
    sizes = np.minimum(sizes, geometry.max_obstacle_radius(params.arena_w, params.arena_h))
    x, y = _positions(params, sizes, _part(rng, "positions"))
    keep = _clear_of_waypoints(params, waypoints, sizes, x, y, _part(rng, "relocation"))
    x, y, sizes = x[keep], y[keep], sizes[keep]
    if params.cylinders:
        circles, boxes = np.stack([x, y, sizes], axis=1), np.zeros((0, 4))
    else:
        circles = np.zeros((0, 3))
        boxes = np.stack([x - sizes, y - sizes, x + sizes, y + sizes], axis=1)
    return EpisodeWorld(circles=circles, boxes=boxes, waypoints=waypoints)


def _part(rng, name: str):
    """The source of one placement step: ``rng`` itself, or ``rng.part(name)`` for a latent
    world source (:class:`safetykit.sim.latent.WorldSource`, one section per step)."""
    part = getattr(rng, "part", None)
    return rng if part is None else part(name)


def _clear_of_waypoints(params, waypoints, sizes, x, y, rng) -> np.ndarray:
    """Move obstacles too close to a waypoint, or on a site off its free space or on a route
    leg (step 6), in place; return the mask of those kept."""
    clear = params.wall_margin
    keep = np.ones(sizes.shape[0], dtype=bool)

    def blocked(idx: np.ndarray) -> np.ndarray:
        hit = np.zeros(idx.shape[0], dtype=bool)
        for px, py in waypoints:
            hit |= _outline_distance(params.cylinders, x[idx], y[idx], sizes[idx], px, py) < clear
        if params.site is not None:
            hit |= _off_site(params, waypoints, sizes[idx], x[idx], y[idx])
        return hit

    bad = np.flatnonzero(blocked(np.arange(sizes.shape[0])))
    for _ in range(_PLACEMENT_TRIES):
        if bad.size == 0:
            return keep
        nx, ny = _positions(params, sizes[bad], rng)
        x[bad], y[bad] = nx, ny
        bad = bad[blocked(bad)]
    keep[bad] = False
    return keep


def _off_site(params, waypoints, sizes, x, y) -> np.ndarray:
    """Obstacles (centres x, y, radii ``sizes``) that overlap a solid, unknown or keep-out
    cell of the site, or come within the footprint's half-width plus r_R of a route leg
    (step 6; the obstacle's circumscribed disc, conservative for a box)."""
    outer = sizes * (1.0 if params.cylinders else math.sqrt(2.0))
    hit = ~params.site.is_free(x, y, outer)
    foot = params.footprint
    half = params.radius if foot is None else float(np.max(np.abs(foot[:, 1])))
    lane = half + params.r_red
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        d = b - a
        span = float(d @ d)
        t = np.clip(((x - a[0]) * d[0] + (y - a[1]) * d[1]) / span, 0.0, 1.0) if span else 0.0
        hit |= np.hypot(x - a[0] - t * d[0], y - a[1] - t * d[1]) - outer < lane
    return hit


def stack_worlds(worlds: list[EpisodeWorld]) -> WorldBatch:
    """Pad a list of worlds into one :class:`WorldBatch`."""
    e = len(worlds)
    c_max = max(1, max(w.circles.shape[0] for w in worlds))
    b_max = max(1, max(w.boxes.shape[0] for w in worlds))
    w_max = max(w.waypoints.shape[0] for w in worlds)
    circles = np.zeros((e, c_max, 3))
    circles[:, :, :2] = FAR
    boxes = np.full((e, b_max, 4), FAR)
    waypoints = np.zeros((e, w_max, 2))
    n_circles = np.zeros(e, dtype=np.int64)
    n_boxes = np.zeros(e, dtype=np.int64)
    n_waypoints = np.zeros(e, dtype=np.int64)
    for i, w in enumerate(worlds):
        n_circles[i], n_boxes[i] = w.circles.shape[0], w.boxes.shape[0]
        circles[i, : n_circles[i]] = w.circles
        boxes[i, : n_boxes[i]] = w.boxes
        n_waypoints[i] = w.waypoints.shape[0]
        waypoints[i, : n_waypoints[i]] = w.waypoints
        waypoints[i, n_waypoints[i] :] = w.waypoints[-1]
    return WorldBatch(circles, boxes, n_circles, n_boxes, waypoints, n_waypoints)
