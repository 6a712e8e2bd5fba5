"""Moving obstacles: people and vehicles as discs that move independently of the robot.

What the spec declares (``environment.moving_obstacles``, docs/simulator.md, "Moving
obstacles"): each entry is ``count`` discs of ``radius`` moving at ``speed`` with a motion
model:

- ``random_walk``: straight at constant velocity, turning to a uniformly random heading at the
  events of a Poisson process of rate ``turn_rate`` [1/s], reflecting off the arena's walls
  (exactly: on each axis the straight motion is folded into ``[r, W - r]``, the billiard of a
  disc in a rectangle). The start is uniform in the arena, kept clear of the robot's start by
  the wall margin plus the mover's radius (up to :data:`PLACEMENT_TRIES` draws), the heading
  uniform. Movers pass through static obstacles (they are not planned around them);
- ``crossing``: a straight line at ``speed`` through a point of the route, reached at
  ``time`` [s], heading the route's heading there plus ``angle_deg``; no walls (the mover
  walks in from anywhere, through a door say). A point ``[x, y]`` is in the map frame on a
  site (the simulator's site frame is shifted by the map's origin, :mod:`safetykit.sim.site`);
- ``step_out``: the same line, but the mover waits ``depth`` back from the route, steps out
  to reach the route point at ``time`` and stands there (``stop``) or walks on;
- ``aisle_walk`` (sites only): from a random landmark of the map's free space to the next
  along the shortest free-space path (:class:`FreeSpace`), pausing ``pause`` at each;
- ``parked``: a pallet put down at a point of the route (``at``, moved ``offset`` across the
  route's heading to its left), standing from ``time`` until ``time + duration`` and absent
  (at :data:`~safetykit.sim.world.FAR`, where the padding obstacles are) before and after.
  It draws nothing.

On a site every motion keeps the mover's disc in free space (docs/simulator.md, "Moving
obstacles"): its centre stays where the site grid's lower bound of the distance to the nearest
solid cell is at least the radius (:meth:`FreeSpace.free_run`). A random walker turns to a
new random heading where its straight line would leave free space (as well as at its Poisson
turns; no billiard folding then); a crossing and a step-out move only along the free stretch
of their line around the route point (before it the mover waits at its start, after it stands
at its end: out of a rack gap, through a doorway); an aisle walker follows the roadmap; a
parked mover's offset is cut to the free stretch of its line across the route (and a point
``at`` in a solid cell is moved to the nearest free cell first).

Positions depend only on time, never on the robot, so they are computed per block of duty
cycles (the position of cycle ``t`` is the one at time ``t tau``) and written into extra
circle slots of the world before each cycle: the sensors see the movers and the clearance
counts them exactly as static cylinders (:func:`add_slots`).

Random streams: the movers of episode ``i`` of mission ``m`` under seed ``s`` draw from a sixth
child of the episode's ``SeedSequence([s, m, i])`` (:func:`mover_seed`), spawned once more per
mover, so the five streams of :mod:`safetykit.sim.batch` keep every draw (a spec without
movers is bit for bit what it was) and a mover's draws happen in its own time order, whatever
the block or chunk sizes. An episode given as a latent point (a rare-event run) seeds its
movers from a hash of the point instead (:func:`latent_mover_seed`), so that they depend on
the point alone, not on the episode's place in its chunk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components, dijkstra

from safetykit.sim.latent import spill_seed
from safetykit.sim.params import SimParams
from safetykit.sim.site import SimSite
from safetykit.sim.world import FAR, WorldBatch

#: Spawn key of the movers' stream under an episode's ``SeedSequence`` (after the ``world``,
#: ``noise``, ``control``, ``response`` and ``fault`` streams, 0 to 4).
MOVER_STREAM = 5
#: Draws of a random-walk start before one closer to the robot's start is accepted.
PLACEMENT_TRIES = 100
#: Spacing of the aisle walkers' roadmap lattice on a site, in map cells, and the most lattice
#: points (a larger map gets a coarser lattice). A gap narrower than ``2 r`` plus the grid's
#: conservatism (``2 sqrt(2)`` cells) plus one spacing may be missed.
ROADMAP_CELLS = 2
ROADMAP_NODES = 80_000
#: Landmarks of the roadmap an aisle walker walks between (drawn once per site and radius from
#: the site's digest, so every chunk and episode shares them).
LANDMARKS = 48
#: Longest straight stretch a walker's line is checked for [m] (beyond any site map).
FREE_RUN_LIMIT = 1000.0
#: Headings drawn at a free-space boundary before a random walker stands until its next turn.
TURN_TRIES = 16


def mover_seed(seed: int, mission: int, episode: int) -> np.random.SeedSequence:
    """The movers' seed sequence of one episode: child 5 of ``SeedSequence([s, m, i])``."""
    return np.random.SeedSequence([seed, mission, episode], spawn_key=(MOVER_STREAM,))


def latent_mover_seed(row: np.ndarray) -> np.random.SeedSequence:
    """The movers' seed sequence of an episode given as a latent point ``row``: the point's
    spill seed under the key ``movers`` (:func:`safetykit.sim.latent.spill_seed`), so the
    movers are a function of the point wherever it sits in a chunk (docs/rare-events.md, "The
    latent episode")."""
    return spill_seed(row, "movers")


def fold(u: np.ndarray, low: float, high: float) -> np.ndarray:
    """Unfolded straight-line coordinates reflected into ``[low, high]`` (a triangle wave)."""
    span = high - low
    if span <= 0.0:
        return np.full_like(u, 0.5 * (low + high))
    w = np.mod(u - low, 2.0 * span)
    return low + np.where(w > span, 2.0 * span - w, w)


def route_point(waypoints: np.ndarray, at) -> tuple[np.ndarray, float]:
    """The crossing point and the route's heading there [m, rad].

    ``at`` a fraction of the polyline's length from the start, or a point ``[x, y]`` (then
    the point itself and the heading of the nearest leg).
    """
    legs = np.diff(waypoints, axis=0)
    lengths = np.hypot(legs[:, 0], legs[:, 1])
    keep = lengths > 0.0
    starts, legs, lengths = waypoints[:-1][keep], legs[keep], lengths[keep]
    if isinstance(at, int | float):
        target = float(at) * float(lengths.sum())
        ends = np.cumsum(lengths)
        k = min(int(np.searchsorted(ends, target)), len(lengths) - 1)
        into = target - (ends[k] - lengths[k])
        point = starts[k] + legs[k] * (into / lengths[k])
        return point, math.atan2(legs[k, 1], legs[k, 0])
    point = np.asarray(at, dtype=float)
    share = np.clip(np.einsum("ij,ij->i", point - starts, legs) / lengths**2, 0.0, 1.0)
    nearest = starts + legs * share[:, None]
    k = int(np.argmin(np.hypot(*(nearest - point).T)))
    return point, math.atan2(legs[k, 1], legs[k, 0])


# ----------------------------------------------------------------------------- free space
def cell_values(grid: np.ndarray, resolution: float, xy: np.ndarray, outside: float):
    """The site grid's values (:attr:`SimSite.grid`: 1.0 solid, else minus the clearance's
    lower bound) at the cells of points ``(..., 2)`` [m]; ``outside`` off the map."""
    rows, cols = grid.shape
    c = np.floor(xy[..., 0] / resolution).astype(np.int64)
    r = np.floor(xy[..., 1] / resolution).astype(np.int64)
    inside = (c >= 0) & (c < cols) & (r >= 0) & (r < rows)
    out = np.full(c.shape, outside)
    out[inside] = grid[r[inside], c[inside]]
    return out


@dataclass(eq=False)
class FreeSpace:
    """Where a disc of radius ``radius`` may stand on a site: its centre where the site
    grid's lower bound of the distance to the nearest solid cell (:attr:`SimSite.grid`) is
    at least the radius; outside the map is solid. The aisle walkers' roadmap (a lattice of
    :data:`ROADMAP_CELLS` cells with edges whose samples are all free, and its :data:`LANDMARKS`)
    is built on first use."""

    site: SimSite
    radius: float
    _roadmap: tuple | None = field(default=None, repr=False)
    _paths: dict = field(default_factory=dict, repr=False)

    def clearance(self, xy: np.ndarray) -> np.ndarray:
        """Lower bound of the distance from points ``(..., 2)`` to the nearest solid [m]
        (negative on solid cells and outside the map)."""
        return -cell_values(self.site.grid, self.site.resolution, xy, outside=1.0)

    def free(self, xy: np.ndarray, radius: float | None = None) -> np.ndarray:
        """Whether a disc of ``radius`` (default the mover's) fits at the points."""
        return self.clearance(xy) >= (self.radius if radius is None else radius)

    def free_run(self, xy, heading: float, limit: float, radius: float | None = None) -> float:
        """How far [m] the centre can go from ``xy`` along ``heading`` (at most ``limit``)
        with the disc free at every point marched: steps of the clearance to spare less two
        cells (the grid's bound is that conservative), at least a quarter cell."""
        r = self.radius if radius is None else radius
        grid, res = self.site.grid, self.site.resolution
        rows, cols = grid.shape
        limit = min(limit, math.hypot(rows, cols) * res)
        ux, uy = math.cos(heading), math.sin(heading)
        x0, y0 = float(xy[0]), float(xy[1])
        quarter, done = 0.25 * res, 0.0
        while done < limit:
            step = done + quarter
            x, y = x0 + step * ux, y0 + step * uy
            c, k = math.floor(x / res), math.floor(y / res)
            spare = -grid[k, c] - r if 0 <= c < cols and 0 <= k < rows else -1.0
            if spare < 0.0:
                return done
            done = min(limit, step + max(spare - 2.0 * res, 0.0))
        return limit

    def roadmap(self) -> tuple[np.ndarray, object, np.ndarray]:
        """``(nodes (n, 2), graph, landmarks)``: the free lattice points, the sparse graph of
        their free 8-neighbour edges (weights: lengths [m]) and the landmark node indices
        (in the largest connected part)."""
        if self._roadmap is None:
            self._roadmap = self._build()
        return self._roadmap

    def _build(self):
        rows, cols = self.site.grid.shape
        res = self.site.resolution
        h = max(ROADMAP_CELLS * res, math.sqrt(rows * cols * res * res / ROADMAP_NODES))
        xs = np.arange(0.5 * h, cols * self.site.resolution, h)
        ys = np.arange(0.5 * h, rows * self.site.resolution, h)
        gx, gy = np.meshgrid(xs, ys)
        lattice = np.stack([gx, gy], axis=-1)
        ok = self.free(lattice)
        index = np.full(ok.shape, -1, np.int64)
        index[ok] = np.arange(int(ok.sum()))
        nodes = lattice[ok]
        r, c = np.nonzero(ok)  # row-major, as the numbering
        src, dst, weight = [], [], []
        for di, dj in ((0, 1), (1, 0), (1, 1), (1, -1)):
            r2, c2 = r + di, c + dj
            inside = (r2 < ok.shape[0]) & (c2 >= 0) & (c2 < ok.shape[1])
            i = index[r[inside], c[inside]]
            j = index[r2[inside], c2[inside]]
            i, j = i[j >= 0], j[j >= 0]
            mid = [nodes[i] + t * (nodes[j] - nodes[i]) for t in (0.25, 0.5, 0.75)]
            clear = np.logical_and.reduce([self.free(m) for m in mid])
            src.append(i[clear])
            dst.append(j[clear])
            weight.append(np.full(int(clear.sum()), h * math.hypot(di, dj)))
        i, j, w = np.concatenate(src), np.concatenate(dst), np.concatenate(weight)
        n = nodes.shape[0]
        graph = coo_matrix((np.r_[w, w], (np.r_[i, j], np.r_[j, i])), shape=(n, n)).tocsr()
        _, labels = connected_components(graph, directed=False)
        biggest = np.flatnonzero(labels == np.bincount(labels).argmax())
        digits = [int(c, 16) for c in self.site.placement.sha256[:16]]
        rng = np.random.default_rng(np.random.SeedSequence([*digits, int(self.radius * 1e6)]))
        landmarks = rng.choice(biggest, size=min(LANDMARKS, biggest.size), replace=False)
        return nodes, graph, np.sort(landmarks)

    def path(self, a: int, b: int) -> np.ndarray:
        """The shortest roadmap path between landmark nodes ``a`` and ``b``, ``(k, 2)``."""
        nodes, graph, _ = self.roadmap()
        if a not in self._paths:
            self._paths[a] = dijkstra(graph, indices=a, return_predecessors=True)[1]
        predecessors = self._paths[a]
        chain = [b]
        while chain[-1] != a and predecessors[chain[-1]] >= 0:
            chain.append(int(predecessors[chain[-1]]))
        return nodes[chain[::-1]]


@dataclass(eq=False)
class _Walker:
    """One random walker's state at its last event: time, position, heading, next turn.

    In an arena its straight motion folds off the walls (the billiard); on a site
    (``space``) it turns to a new random heading where its line would leave free space."""

    rng: np.random.Generator
    radius: float
    speed: float
    rate: float
    t_last: float
    xy: np.ndarray
    heading: float
    t_next: float
    space: FreeSpace | None = None
    t_block: float = math.inf
    standing: bool = False

    def _next_turn(self) -> float:
        if self.rate <= 0.0:
            return math.inf
        return self.t_last + float(self.rng.exponential(1.0 / self.rate))

    def _at(self, times: np.ndarray, w: float, h: float) -> np.ndarray:
        d = self.speed * (times - self.t_last)
        if self.space is not None:  # a free straight stretch: no folding
            step = 0.0 if self.standing else 1.0
            u = step * np.array([math.cos(self.heading), math.sin(self.heading)])
            return self.xy + d[:, None] * u
        r = self.radius
        x = fold(self.xy[0] + d * math.cos(self.heading), r, w - r)
        y = fold(self.xy[1] + d * math.sin(self.heading), r, h - r)
        return np.stack([x, y], axis=-1)

    def _blocked_at(self) -> float:
        """When the present straight line leaves free space (sites), else never."""
        if self.space is None or self.standing:
            return math.inf
        run = self.space.free_run(self.xy, self.heading, FREE_RUN_LIMIT)
        return self.t_last + run / self.speed

    def _free_heading(self) -> None:
        """A random heading with room to walk, or stand until the next turn."""
        assert self.space is not None  # only on a site
        step = self.space.site.resolution
        for _ in range(TURN_TRIES):
            self.heading = float(self.rng.uniform(-math.pi, math.pi))
            if self.space.free_run(self.xy, self.heading, step) >= step:
                self.standing = False
                return
        self.standing = True

    def positions(self, times: np.ndarray, w: float, h: float) -> np.ndarray:
        """Positions at the non-decreasing ``times`` (none before the last event) [m]."""
        out = np.empty((times.shape[0], 2))
        i = 0
        while True:
            event = min(self.t_next, self.t_block)
            j = int(np.searchsorted(times, event, side="left"))
            out[i:j] = self._at(times[i:j], w, h)
            if j >= times.shape[0]:
                return out
            self.xy = self._at(np.array([event]), w, h)[0]
            self.t_last = event
            if event == self.t_next:  # a Poisson turn
                if self.space is None:
                    self.heading = float(self.rng.uniform(-math.pi, math.pi))
                else:
                    self._free_heading()
                self.t_next = self._next_turn()
            else:  # the edge of free space
                self._free_heading()
            self.t_block = self._blocked_at()
            i = j


@dataclass(frozen=True, eq=False)
class _Crosser:
    """A straight walk through ``point`` at ``time``: ``p(t) = point + clip(speed (t -
    time), lo, hi) u`` (``lo``, ``hi`` the free stretch of the line on a site, or how far
    back a step-out waits and where it stops)."""

    point: np.ndarray
    velocity: np.ndarray
    time: float
    lo: float = -math.inf
    hi: float = math.inf

    def positions(self, times: np.ndarray, w: float, h: float) -> np.ndarray:
        if self.lo == -math.inf and self.hi == math.inf:
            return self.point + (times - self.time)[:, None] * self.velocity
        speed = float(np.hypot(*self.velocity))
        along = np.clip(speed * (times - self.time), self.lo, self.hi)
        return self.point + along[:, None] * (self.velocity / speed)


@dataclass(eq=False)
class _AisleWalker:
    """Walks from landmark to landmark of the site's roadmap (:meth:`FreeSpace.path`) at
    ``speed``, pausing ``pause`` at each; the path is planned ahead as far as asked."""

    rng: np.random.Generator
    space: FreeSpace
    speed: float
    pause: float
    node: int
    knots_t: list = field(default_factory=list)
    knots_xy: list = field(default_factory=list)

    def _extend(self, until: float) -> None:
        nodes, _, landmarks = self.space.roadmap()
        while self.knots_t[-1] < until:
            goal = int(self.rng.choice(landmarks))
            if goal == self.node:
                continue
            path = self.space.path(self.node, goal)
            steps = np.hypot(*np.diff(path, axis=0).T)
            times = self.knots_t[-1] + np.cumsum(steps) / self.speed
            self.knots_t.extend(times.tolist())
            self.knots_xy.extend(path[1:].tolist())
            self.knots_t.append(self.knots_t[-1] + self.pause)
            self.knots_xy.append(self.knots_xy[-1])
            self.node = goal

    def positions(self, times: np.ndarray, w: float, h: float) -> np.ndarray:
        self._extend(float(times[-1]) if times.size else 0.0)
        t = np.asarray(self.knots_t)
        xy = np.asarray(self.knots_xy)
        return np.stack([np.interp(times, t, xy[:, 0]), np.interp(times, t, xy[:, 1])], axis=-1)


@dataclass(frozen=True, eq=False)
class _Parked:
    """Stands at ``point`` for ``start <= t < end``, absent (at ``FAR``) otherwise."""

    point: np.ndarray
    start: float
    end: float

    def positions(self, times: np.ndarray, w: float, h: float) -> np.ndarray:
        here = (times >= self.start) & (times < self.end)
        return np.where(here[:, None], self.point, FAR)


def absent(xy: np.ndarray) -> np.ndarray:
    """Whether movers at positions ``(..., 2)`` are out of the world (a parked mover before
    it is put down or after it is taken away: at ``FAR``)."""
    return xy[..., 0] >= 0.5 * FAR


def _nearest_free_cell(space: FreeSpace, point: np.ndarray) -> np.ndarray:
    """``point`` if its cell is not solid, else the centre of the nearest cell where the disc
    fits (of the nearest cell that is not solid, where it fits nowhere)."""
    if float(space.clearance(point)) >= 0.0:
        return point
    res, room = space.site.resolution, -space.site.grid
    fits = room >= space.radius
    rows, cols = np.nonzero(fits if fits.any() else room >= 0.0)
    centres = np.stack([(cols + 0.5) * res, (rows + 0.5) * res], axis=1)
    return centres[int(np.argmin(np.hypot(*(centres - point).T)))]


def _parked_point(params: SimParams, space: FreeSpace | None, waypoints, motion, r: float):
    """Where a parked mover stands: the route point ``at`` (a map point in the site frame; on
    a site moved out of a solid cell), then ``offset`` to the left of the route's heading,
    cut to the free stretch of that line (on a site, :func:`_line_stretch`) or to the arena
    shrunk by the radius."""
    at = motion.at
    if not isinstance(at, int | float) and params.site is not None:
        at = params.site.from_map(at)
    point, heading = route_point(waypoints, at)
    if space is not None:
        point = _nearest_free_cell(space, point)
    across = heading + 0.5 * math.pi
    unit = np.array([math.cos(across), math.sin(across)])
    if space is not None:
        lo, hi = _line_stretch(space, point, across)
    else:
        lo, hi = _box_stretch(point, unit, r, params.arena_w - r, r, params.arena_h - r)
    return point + float(np.clip(float(motion.offset), lo, hi)) * unit


def _box_stretch(point, unit, x0: float, x1: float, y0: float, y1: float):
    """``(lo, hi)``: the stretch of ``point + s unit`` inside ``[x0, x1] x [y0, y1]`` (both 0
    when the point is outside it)."""
    lo, hi = -math.inf, math.inf
    for p, u, a, b in ((point[0], unit[0], x0, x1), (point[1], unit[1], y0, y1)):
        if not a <= p <= b:
            return 0.0, 0.0
        if abs(u) > 1e-12:
            s0, s1 = (a - p) / u, (b - p) / u
            lo, hi = max(lo, min(s0, s1)), min(hi, max(s0, s1))
    return lo, hi


def mover_radii(params: SimParams) -> np.ndarray:
    """``(movers,)`` the radius of every mover slot, entries in order, ``count`` each [m]."""
    return np.array([m.radius for m in params.movers for _ in range(m.count)], dtype=float)


def _line_stretch(space: FreeSpace | None, point, heading: float) -> tuple[float, float]:
    """The free stretch ``(lo, hi)`` [m] of the line through ``point`` along ``heading`` (a
    crossing's or step-out's line) on a site, the whole line in an arena. The route point
    itself counts as free (a disc narrower than the route's room there is kept on it)."""
    if space is None:
        return -math.inf, math.inf
    here = float(space.clearance(np.asarray(point, float)))
    radius = min(space.radius, max(here, 0.0))
    back = space.free_run(point, heading + math.pi, FREE_RUN_LIMIT, radius)
    ahead = space.free_run(point, heading, FREE_RUN_LIMIT, radius)
    return -back, ahead


def _start(params: SimParams, rng, r: float, space: FreeSpace | None, start) -> np.ndarray:
    """A random walker's start: uniform in the arena (on a site: in free space), away from
    the robot's start (up to :data:`PLACEMENT_TRIES` draws)."""
    w, h = params.arena_w, params.arena_h
    clear = params.wall_margin + r
    xy = np.array([0.5 * w, 0.5 * h])
    for _ in range(PLACEMENT_TRIES):
        xy = np.array([r + (w - 2 * r) * rng.random(), r + (h - 2 * r) * rng.random()])
        if math.hypot(*(xy - start)) >= clear and (space is None or bool(space.free(xy))):
            break
    return xy


def _episode_movers(params: SimParams, seq, waypoints: np.ndarray, spaces: dict):
    n = sum(m.count for m in params.movers)
    rngs = iter([np.random.Generator(np.random.PCG64(c)) for c in seq.spawn(n)])
    w, h = params.arena_w, params.arena_h
    start = waypoints[0]
    movers: list[_Walker | _Crosser | _AisleWalker | _Parked] = []
    for entry in params.movers:
        motion = entry.motion
        space = spaces.get(entry.radius)
        for _ in range(entry.count):
            rng = next(rngs)
            if motion.kind == "parked":
                point = _parked_point(params, space, waypoints, motion, float(entry.radius))
                start = float(motion.time)
                end = math.inf if motion.duration is None else start + float(motion.duration)
                movers.append(_Parked(point, start, end))
                continue
            if motion.kind in ("crossing", "step_out"):
                at = motion.at
                if not isinstance(at, int | float) and params.site is not None:
                    at = params.site.from_map(at)  # the map frame to the site frame
                point, route_heading = route_point(waypoints, at)
                heading = route_heading + math.radians(motion.angle_deg)
                velocity = entry.speed * np.array([math.cos(heading), math.sin(heading)])
                lo, hi = _line_stretch(space, point, heading)
                if motion.kind == "step_out":
                    lo, hi = max(lo, -float(motion.depth)), 0.0 if motion.stop else hi
                movers.append(_Crosser(point, velocity, float(motion.time), lo, hi))
                continue
            if motion.kind == "aisle_walk":
                assert space is not None  # the spec checks that a map is given
                movers.append(_aisle_walker(rng, space, entry, params, start))
                continue
            r = min(entry.radius, 0.5 * min(w, h))
            xy = _start(params, rng, r, space, start)
            heading = float(rng.uniform(-math.pi, math.pi))
            walker = _Walker(
                rng, r, entry.speed, float(motion.turn_rate), 0.0, xy, heading, 0.0, space
            )
            walker.t_next = walker._next_turn()
            if space is not None:
                if space.free_run(xy, heading, space.site.resolution) < space.site.resolution:
                    walker._free_heading()  # no room ahead: turn before the first step
                walker.t_block = walker._blocked_at()
            movers.append(walker)
    return movers


def _aisle_walker(rng, space: FreeSpace, entry, params: SimParams, start) -> _AisleWalker:
    """An aisle walker at a random landmark away from the robot's start."""
    nodes, _, landmarks = space.roadmap()
    clear = params.wall_margin + entry.radius
    far = [k for k in landmarks if math.hypot(*(nodes[k] - start)) >= clear]
    node = int(rng.choice(far if far else landmarks))
    walker = _AisleWalker(rng, space, entry.speed, float(entry.motion.pause), node)
    walker.knots_t.append(0.0)
    walker.knots_xy.append(nodes[node].tolist())
    return walker


class ChunkMovers:
    """The movers of a chunk's episodes, advanced block by block in time order.

    ``waypoints`` is one ``(points, 2)`` array per episode (the episodes' worlds: a random
    mission's start and goal differ per episode).
    """

    def __init__(
        self,
        params: SimParams,
        seed: int,
        mission: int,
        episodes,
        waypoints,
        latent: np.ndarray | None = None,
    ) -> None:
        self.params = params
        self.n = int(sum(m.count for m in params.movers))
        self.radii = mover_radii(params)
        seeds = (
            [mover_seed(seed, mission, int(i)) for i in episodes]
            if latent is None
            else [latent_mover_seed(row) for row in latent]
        )
        site = params.site
        spaces = (
            {} if site is None else {m.radius: FreeSpace(site, m.radius) for m in params.movers}
        )
        self.episodes = [
            _episode_movers(params, sq, np.asarray(wp, float), spaces)
            for sq, wp in zip(seeds, waypoints, strict=True)
        ]
        self.grid = None if site is None else site.grid
        self.resolution = 1.0 if site is None else site.resolution
        self.occupied: list[list[tuple[int, np.ndarray]]] = [[] for _ in self.episodes]

    def block(self, rows, t0: int, steps: int, count: bool = True) -> np.ndarray:
        """``(len(rows), steps, movers, 2)`` positions at cycles ``t0 .. t0 + steps - 1``;
        with ``count``, the cycles with a mover inside a solid cell are kept for
        :meth:`occupied_cells`."""
        times = (t0 + np.arange(steps)) * self.params.tau
        w, h = self.params.arena_w, self.params.arena_h
        out = np.empty((len(rows), steps, self.n, 2))
        for k, row in enumerate(rows):
            for j, mover in enumerate(self.episodes[row]):
                out[k, :, j] = mover.positions(times, w, h)
            if count and self.grid is not None:
                self.occupied[row].append((t0, self._in_solid(out[k])))
        return out

    def _in_solid(self, xy: np.ndarray) -> np.ndarray:
        """``(steps,)`` how many movers stand with their centre in a solid cell (or off the
        map; an absent parked mover is in no cell), of positions ``(steps, movers, 2)``."""
        assert self.grid is not None  # only counted on a site
        solid = cell_values(self.grid, self.resolution, xy, outside=1.0) > 0.0
        return (solid & ~absent(xy)).sum(axis=1)

    def occupied_cells(self, steps: np.ndarray) -> np.ndarray:
        """``(episodes,)`` mover-cycles with a mover's centre in a solid cell over each
        episode's first ``steps[e]`` cycles (0 in an arena: no cells)."""
        out = np.zeros(len(self.episodes), np.int64)
        for e, blocks in enumerate(self.occupied):
            for t0, counts in blocks:
                out[e] += int(counts[: max(0, int(steps[e]) - t0)].sum())
        return out


def add_slots(batch: WorldBatch, radii: np.ndarray, first: np.ndarray) -> WorldBatch:
    """The batch with one circle slot per mover after each episode's static circles.

    ``first`` ``(episodes, movers, 2)`` are the positions at t = 0. The slots of episode ``e``
    are ``n_circles[e] .. n_circles[e] + movers - 1`` of the returned batch (the old counts are
    :func:`slot_base`); the padding stays at ``FAR``.
    """
    e, c_max, _ = batch.circles.shape
    n = radii.shape[0]
    circles = np.zeros((e, c_max + n, 3))
    circles[:, :, :2] = FAR
    for i in range(e):
        k = int(batch.n_circles[i])
        circles[i, :k] = batch.circles[i, :k]
        circles[i, k : k + n, :2] = first[i]
        circles[i, k : k + n, 2] = radii
    return WorldBatch(
        circles, batch.boxes, batch.n_circles + n, batch.n_boxes, batch.waypoints, batch.n_waypoints
    )


def place(circles: np.ndarray, base: np.ndarray, xy: np.ndarray) -> None:
    """Write the movers' positions ``xy`` ``(episodes, movers, 2)`` into their circle slots
    ``base[e] ..`` of ``circles`` ``(episodes, slots, 3)`` (in place)."""
    n = xy.shape[1]
    rows = np.arange(circles.shape[0])[:, None]
    circles[rows, base[:, None] + np.arange(n), :2] = xy


def for_chunk(task, worlds, batch: WorldBatch):
    """``(movers, batch with their slots, slot bases)`` of a chunk, or ``(None, batch,
    None)`` for a spec without movers (nothing changes then)."""
    params = task.params
    if not params.movers:
        return None, batch, None
    latent = getattr(task, "latent", None)
    crowd = ChunkMovers(
        params, task.seed, task.mission, task.episodes, [w.waypoints for w in worlds], latent
    )
    first = crowd.block(range(len(worlds)), 0, 1, count=False)[:, 0]
    return crowd, add_slots(batch, crowd.radii, first), batch.n_circles.copy()
