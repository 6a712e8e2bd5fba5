"""Results of the geometric Monte Carlo simulator (:mod:`safetykit.sim`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np


@dataclass(frozen=True, eq=False)
class Trajectory:
    """One simulated episode kept for the report's pictures.

    Attributes
    ----------
    mission, episode
        Which episode (indices).
    xy
        ``(steps + 1, 2)`` centre positions, start first [m].
    collision_points
        ``(c, 2)`` positions where an obstacle entered the true red zone [m].
    circles
        ``(k, 3)`` cylinders of that world: centre x, y, radius [m].
    boxes
        ``(k, 4)`` axis-aligned boxes: x_min, y_min, x_max, y_max [m].
    waypoints
        ``(points, 2)`` planned waypoints, start first, goal last [m].
    success
        The goal was reached before the timeout.
    """

    mission: int
    episode: int
    xy: np.ndarray
    collision_points: np.ndarray
    circles: np.ndarray
    boxes: np.ndarray
    waypoints: np.ndarray
    success: bool

    @property
    def start(self) -> np.ndarray:
        return self.waypoints[0]

    @property
    def goal(self) -> np.ndarray:
        return self.waypoints[-1]

    def to_dict(self) -> dict[str, Any]:
        return {
            "mission": self.mission,
            "episode": self.episode,
            "xy": self.xy,
            "collision_points": self.collision_points,
            "circles": self.circles,
            "boxes": self.boxes,
            "waypoints": self.waypoints,
            "success": self.success,
        }


@dataclass(frozen=True, eq=False)
class MissionSimulation:
    """Monte Carlo outcomes of one mission.

    ``time_mean_s`` and its interval are over the successful episodes (a timeout is censored,
    not a traversal time); ``None`` if none succeeded. ``collisions_per_km`` divides by the
    *planned* distance ``d * episodes``. The per-episode arrays (``(episodes,)``, not in
    :meth:`to_dict`) feed the criteria's bootstrap and the report's histograms: ``times_s``
    holds every episode's duration, timeouts at the timeout. ``blocked_s`` is each episode's
    time spent pushing against an obstacle [s]: duty cycles whose move was cancelled by
    contact (the time counts in ``times_s``; contact never enters the safety accounting,
    which counts red-zone entries). ``collisions_moving`` is each episode's red-zone entries
    with a moving obstacle within r_R of the outline (a subset of ``collisions``; zeros
    without movers).
    """

    length_m: float
    episodes: int
    successes: int
    timeouts: int
    time_mean_s: float | None
    time_ci95: tuple[float, float] | None
    collisions_mean: float
    collisions_ci95: tuple[float, float]
    collisions_total: int
    collisions_per_km: float
    distance_total_m: float
    success_rate: float
    contacts_total: int
    min_clearance_m: float
    timeout_s: float
    times_s: np.ndarray
    collisions: np.ndarray
    success: np.ndarray
    travelled_m: np.ndarray
    blocked_s: np.ndarray | None = None
    collisions_moving: np.ndarray | None = None

    def to_dict(self) -> dict[str, Any]:
        blocked = np.zeros(0) if self.blocked_s is None else np.asarray(self.blocked_s, float)
        moving = np.zeros(0, int) if self.collisions_moving is None else self.collisions_moving
        return {
            "length_m": self.length_m,
            "time_mean_s": self.time_mean_s,
            "time_ci95": None if self.time_ci95 is None else list(self.time_ci95),
            "collisions_mean": self.collisions_mean,
            "collisions_ci95": list(self.collisions_ci95),
            "collisions_per_km": self.collisions_per_km,
            "success_rate": self.success_rate,
            "timeouts": self.timeouts,
            "episodes": self.episodes,
            "successes": self.successes,
            "collisions_total": self.collisions_total,
            "contacts_total": self.contacts_total,
            "distance_total_m": self.distance_total_m,
            "min_clearance_m": self.min_clearance_m,
            "timeout_s": self.timeout_s,
            "blocked_episodes": int(np.count_nonzero(blocked)),
            "blocked_time_mean_s": float(blocked.mean()) if blocked.size else 0.0,
            "blocked_time_max_s": float(blocked.max()) if blocked.size else 0.0,
            "collisions_moving_total": int(np.sum(moving)),
            "collisions_moving_mean": float(np.mean(moving)) if moving.size else 0.0,
        }


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """The batched Monte Carlo simulation of every mission of a spec (docs/simulator.md).

    ``robot_steps`` counts duty cycles simulated over all episodes; ``engine`` is ``numpy``
    or ``numba``; ``ci_method`` says how the 95 % intervals were made. ``trajectories`` are
    left out of :meth:`to_dict` unless asked for.
    """

    episodes: int
    robot_steps: int
    wall_s: float
    seed: int
    workers: int
    engine: str
    ci_method: str
    missions: tuple[MissionSimulation, ...]
    trajectories: tuple[Trajectory, ...] = ()
    compile_s: float = 0.0

    def to_dict(self, include_trajectories: bool = False) -> dict[str, Any]:
        data: dict[str, Any] = {
            "episodes": self.episodes,
            "robot_steps": self.robot_steps,
            "wall_s": self.wall_s,
            "missions": [m.to_dict() for m in self.missions],
            "seed": self.seed,
            "workers": self.workers,
            "engine": self.engine,
            "ci_method": self.ci_method,
        }
        if include_trajectories:
            data["trajectories"] = [t.to_dict() for t in self.trajectories]
        return data
