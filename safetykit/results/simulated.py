"""Results of the geometric Monte Carlo simulator (:mod:`safetykit.sim`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Annotated, Any

import numpy as np
from pydantic import Field

from safetykit.results.record import Array, Record

#: A per-episode array ``(episodes,)``: kept in memory for the report, not in the file.
Episodes = Annotated[Array, Field(exclude=True)]


def _none() -> np.ndarray:
    return np.zeros(0)


@dataclass(frozen=True)
class Trajectory(Record):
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
    xy: Array = field(compare=False)
    collision_points: Array = field(compare=False)
    circles: Array = field(compare=False)
    boxes: Array = field(compare=False)
    waypoints: Array = field(compare=False)
    success: bool

    @property
    def start(self) -> np.ndarray:
        return self.waypoints[0]

    @property
    def goal(self) -> np.ndarray:
        return self.waypoints[-1]


@dataclass(frozen=True)
class ImpactSpeed(Record):
    """The robot's speed at its red-zone entries in one mission's episodes [m/s].

    Each entry counts the speed of the move that entered the red zone, ``|v|`` of that duty
    cycle (also when contact cancelled the move: the robot was driving at ``v`` into it);
    a mover that walks into a standing robot counts 0.

    Attributes
    ----------
    mean : the mean over every red-zone entry of the mission [m/s].
    max : the largest [m/s].
    """

    mean: float
    max: float


@dataclass(frozen=True)
class MissionSimulation(Record):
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
    without movers). The file holds their summaries: ``blocked_episodes`` (episodes with any
    blocked time), the mean and largest blocked time [s], the total and mean per episode of
    ``collisions_moving``, and ``collision_episodes``, the episodes with at least one red-zone
    entry (the crude estimate of the per-episode collision probability is its share).
    ``impact_speed_mps`` is the robot's speed at those entries (:class:`ImpactSpeed`), ``None``
    without any; the per-episode ``impact_speed_max`` (each episode's largest, 0 without an
    entry; ``None`` from chunks that did not record it) is what an ``impact_speed_mps``
    criterion counts its exceedances in. ``person_in_occupied_cells`` counts the duty cycles
    x movers with a mover's centre in an occupied cell of the site map (0 when the motions
    keep to free space, and always 0 in an arena).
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
    blocked_episodes: int = 0
    blocked_time_mean_s: float = 0.0
    blocked_time_max_s: float = 0.0
    collisions_moving_total: int = 0
    collisions_moving_mean: float = 0.0
    collision_episodes: int = 0
    impact_speed_mps: ImpactSpeed | None = None
    person_in_occupied_cells: int = 0
    times_s: Episodes = field(default_factory=_none, compare=False)
    collisions: Episodes = field(default_factory=_none, compare=False)
    success: Episodes = field(default_factory=_none, compare=False)
    travelled_m: Episodes = field(default_factory=_none, compare=False)
    blocked_s: Annotated[Array | None, Field(exclude=True)] = field(default=None, compare=False)
    collisions_moving: Annotated[Array | None, Field(exclude=True)] = field(
        default=None, compare=False
    )
    impact_speed_max: Annotated[Array | None, Field(exclude=True)] = field(
        default=None, compare=False
    )


@dataclass(frozen=True)
class SimulationResult(Record):
    """The batched Monte Carlo simulation of every mission of a spec (docs/simulator.md).

    ``robot_steps`` counts duty cycles simulated over all episodes; ``engine`` names the engine
    (``numba``; older files may say ``numpy``); ``ci_method`` says how the 95 %
    intervals were made. ``trajectories`` are left out of :meth:`to_dict` unless asked for.
    """

    episodes: int
    robot_steps: int
    wall_s: float
    seed: int
    workers: int
    engine: str
    ci_method: str
    missions: tuple[MissionSimulation, ...]
    trajectories: Annotated[tuple[Trajectory, ...], Field(exclude=True)] = field(
        default=(), compare=False
    )
    compile_s: Annotated[float, Field(exclude=True)] = field(default=0.0, compare=False)

    def to_dict(self, include_trajectories: bool = False) -> Any:
        """The file's entry; ``trajectories`` (not in the file) too when asked for."""
        data = super().to_dict()
        if include_trajectories:
            data["trajectories"] = [t.to_dict() for t in self.trajectories]
        return data
