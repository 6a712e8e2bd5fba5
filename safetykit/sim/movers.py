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
  site (the simulator's site frame is shifted by the map's origin, :mod:`safetykit.sim.site`).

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
from dataclasses import dataclass

import numpy as np

from safetykit.sim.latent import spill_seed
from safetykit.sim.params import SimParams
from safetykit.sim.world import FAR, WorldBatch

#: Spawn key of the movers' stream under an episode's ``SeedSequence`` (after the ``world``,
#: ``noise``, ``control``, ``response`` and ``fault`` streams, 0 to 4).
MOVER_STREAM = 5
#: Draws of a random-walk start before one closer to the robot's start is accepted.
PLACEMENT_TRIES = 100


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


@dataclass(eq=False)
class _Walker:
    """One random walker's state at its last turn: time, position, heading, next turn."""

    rng: np.random.Generator
    radius: float
    speed: float
    rate: float
    t_last: float
    xy: np.ndarray
    heading: float
    t_next: float

    def _next_turn(self) -> float:
        if self.rate <= 0.0:
            return math.inf
        return self.t_last + float(self.rng.exponential(1.0 / self.rate))

    def _at(self, times: np.ndarray, w: float, h: float) -> np.ndarray:
        d = self.speed * (times - self.t_last)
        r = self.radius
        x = fold(self.xy[0] + d * math.cos(self.heading), r, w - r)
        y = fold(self.xy[1] + d * math.sin(self.heading), r, h - r)
        return np.stack([x, y], axis=-1)

    def positions(self, times: np.ndarray, w: float, h: float) -> np.ndarray:
        """Positions at the non-decreasing ``times`` (none before the last turn) [m]."""
        out = np.empty((times.shape[0], 2))
        i = 0
        while True:
            j = int(np.searchsorted(times, self.t_next, side="left"))
            out[i:j] = self._at(times[i:j], w, h)
            if j >= times.shape[0]:
                return out
            self.xy = self._at(np.array([self.t_next]), w, h)[0]
            self.t_last, self.heading = self.t_next, float(self.rng.uniform(-math.pi, math.pi))
            self.t_next = self._next_turn()
            i = j


@dataclass(frozen=True, eq=False)
class _Crosser:
    """A straight walk through ``point`` at ``time``: ``p(t) = point + speed (t - time) u``."""

    point: np.ndarray
    velocity: np.ndarray
    time: float

    def positions(self, times: np.ndarray, w: float, h: float) -> np.ndarray:
        return self.point + (times - self.time)[:, None] * self.velocity


def mover_radii(params: SimParams) -> np.ndarray:
    """``(movers,)`` the radius of every mover slot, entries in order, ``count`` each [m]."""
    return np.array([m.radius for m in params.movers for _ in range(m.count)], dtype=float)


def _episode_movers(params: SimParams, seq: np.random.SeedSequence, waypoints: np.ndarray):
    n = sum(m.count for m in params.movers)
    rngs = iter([np.random.Generator(np.random.PCG64(c)) for c in seq.spawn(n)])
    w, h = params.arena_w, params.arena_h
    start = waypoints[0]
    movers: list[_Walker | _Crosser] = []
    for entry in params.movers:
        motion = entry.motion
        for _ in range(entry.count):
            rng = next(rngs)
            if motion.kind == "crossing":
                at = motion.at
                if not isinstance(at, int | float) and params.site is not None:
                    at = params.site.from_map(at)  # the map frame to the site frame
                point, route_heading = route_point(waypoints, at)
                heading = route_heading + math.radians(motion.angle_deg)
                velocity = entry.speed * np.array([math.cos(heading), math.sin(heading)])
                movers.append(_Crosser(point, velocity, float(motion.time)))
                continue
            r = min(entry.radius, 0.5 * min(w, h))
            clear = params.wall_margin + r
            for _ in range(PLACEMENT_TRIES):
                xy = np.array([r + (w - 2 * r) * rng.random(), r + (h - 2 * r) * rng.random()])
                if math.hypot(*(xy - start)) >= clear:
                    break
            heading = float(rng.uniform(-math.pi, math.pi))
            walker = _Walker(rng, r, entry.speed, float(motion.turn_rate), 0.0, xy, heading, 0.0)
            walker.t_next = walker._next_turn()
            movers.append(walker)
    return movers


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
        self.episodes = [
            _episode_movers(params, sq, np.asarray(wp, float))
            for sq, wp in zip(seeds, waypoints, strict=True)
        ]

    def block(self, rows, t0: int, steps: int) -> np.ndarray:
        """``(len(rows), steps, movers, 2)`` positions at cycles ``t0 .. t0 + steps - 1``."""
        times = (t0 + np.arange(steps)) * self.params.tau
        w, h = self.params.arena_w, self.params.arena_h
        out = np.empty((len(rows), steps, self.n, 2))
        for k, row in enumerate(rows):
            for j, mover in enumerate(self.episodes[row]):
                out[k, :, j] = mover.positions(times, w, h)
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
    first = crowd.block(range(len(worlds)), 0, 1)[:, 0]
    return crowd, add_slots(batch, crowd.radii, first), batch.n_circles.copy()
