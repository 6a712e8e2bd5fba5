"""What the simulator's work costs, stated by the simulator: robot-steps, ray-obstacle tests,
memory and wall time of a batch of episodes, counted in closed form before it runs.

Every stage that simulates states its work with :func:`simulator_stage` (the sensitivity
analysis and the rare-event estimators add theirs in their own packages);
:mod:`safetykit.budget` sums the stages of a run (:func:`combine`) and checks the sum
against the limits. The records are :class:`StageWork` (one stage) and
:class:`WorkEstimate` (a run).

Counting: an episode of a mission of length ``d`` runs at most
``ceil(max_time_factor d / v / tau)`` duty cycles (the timeout), an unobstructed traversal
``ceil(d / v / tau)``; one duty cycle costs ``obstacles`` clearance tests plus
``rays x (1 + near)`` ray tests, ``near`` the obstacles within sensor reach (the kernel
culls the rest), and each episode's world ``obstacles x waypoints`` placement tests. A step
costing more than :data:`REFERENCE_TESTS_PER_STEP` tests counts as that many reference steps
(``weighted_steps``), so 4,096-ray sensors or 100,000 obstacles are refused like a
billion-step run.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from safetykit.sim.engine import CHUNK_EPISODES
from safetykit.sim.params import BLOCK_STEPS
from safetykit.spec import RobotSpec

LONG_RUN_S = 60.0
"""Estimated wall time [s] above which a run counts as long (the command line prints it)."""
REFERENCE_TESTS_PER_STEP = 256
"""Ray-obstacle tests [-] a duty cycle may cost and still count as one robot-step (Khepera
III needs 34, Pioneer 3-DX 99, Double 3 466, Pioneer 3-AT 1,931: it counts 7.5 times)."""
STEP_S = 1.6e-6
"""Fixed cost of one robot-step in the compiled engine, one core [s] (measured by
``benchmarks/budget_throughput.py``; the fit of the three constants is within a factor of 2
of every case of the benchmark)."""
RAY_S = 8.0e-8
"""Cost of one ray per robot-step (casting, the wall test, errors, the controller) [s]."""
TEST_S = 1.5e-9
"""Cost of one ray-obstacle or clearance test in the compiled engine, one core [s]."""
PROCESS_BYTES = 150 * 2**20
"""Resident size of a worker or of the main process before any work [B] (measured: 130 MB)."""
KEPT_TRAJECTORIES = 4
"""Trajectories an assessment keeps per mission (the report's arena figure)."""
WALLS = 1
"""The walls cost one test per ray (a closed-form exit from the rectangle)."""
FLOAT_BYTES = 8
"""Bytes per float64."""


@dataclass(frozen=True)
class StageWork:
    """The work of one stage: episodes, robot-steps (at most / typical), tests, memory, time.

    ``robot_steps`` is the upper bound (every episode to its timeout), ``typical_steps`` the
    unobstructed traversals; ``weighted_steps`` is what the limit compares (see the module
    docstring); ``memory_bytes`` [B] is the stage's peak, ``wall_s`` [s] its upper bound.
    """

    name: str
    episodes: int
    robot_steps: int
    typical_steps: int
    ray_tests: int
    weighted_steps: int
    memory_bytes: int
    wall_s: float
    wall_s_typical: float


@dataclass(frozen=True)
class WorkEstimate:
    """The estimated work of one run (:func:`estimate_work`), summed over its stages.

    Attributes
    ----------
    robot_steps
        Duty cycles simulated if every episode ran to its timeout [-] (an upper bound of the
        results file's ``simulation.robot_steps`` plus the other stages' steps).
    typical_steps
        Duty cycles of unobstructed traversals at the cruise speed [-].
    ray_tests
        Ray-obstacle, clearance and placement tests at ``robot_steps`` [-].
    weighted_steps
        Robot-steps with steps above :data:`REFERENCE_TESTS_PER_STEP` tests counted as
        several: the number :func:`check_budget` compares with ``max_robot_steps``.
    memory_bytes
        Peak memory of the largest stage, worker processes included [B].
    wall_s, wall_s_typical
        Wall time at ``robot_steps`` and at ``typical_steps`` [s].
    workers
        Processes the estimate assumes.
    stages
        The per-stage breakdown, in the order the pipeline runs them.
    """

    robot_steps: int
    typical_steps: int
    ray_tests: int
    weighted_steps: int
    memory_bytes: int
    wall_s: float
    wall_s_typical: float
    workers: int
    stages: tuple[StageWork, ...]

    @property
    def long(self) -> bool:
        """True when the typical wall time exceeds :data:`LONG_RUN_S` (worth printing)."""
        return self.wall_s_typical > LONG_RUN_S

    def forecast(self) -> str:
        """One line before the work: the time at both ends and the stages that take most of
        it (``about 46 s to 3.5 min on 2 workers: sensitivity 30 s-2.6 min, ...``)."""
        ranked = sorted(self.stages, key=lambda st: st.wall_s, reverse=True)[:3]
        parts = ", ".join(
            f"{st.name} {duration_text(st.wall_s_typical)}-{duration_text(st.wall_s)}"
            for st in ranked
            if st.wall_s > 0
        )
        return (
            f"about {duration_text(self.wall_s_typical)} to {duration_text(self.wall_s)} on "
            f"{self.workers} worker{'s' if self.workers != 1 else ''}"
            + (f" ({parts})" if parts else "")
        )

    def summary(self) -> str:
        """One line for the console: steps, tests, memory and time, each at both ends."""
        return (
            f"estimated work: {self.typical_steps:.3g} to {self.robot_steps:.3g} robot-steps, "
            f"{self.ray_tests:.3g} ray-obstacle tests, {size_text(self.memory_bytes)} memory, "
            f"{duration_text(self.wall_s_typical)} to {duration_text(self.wall_s)} on "
            f"{self.workers} worker{'s' if self.workers != 1 else ''}"
        )


# ----------------------------------------------------------------------------- per step
def ray_count(spec: RobotSpec) -> int:
    """Rays cast per duty cycle: ``rays`` per sensor, one for a zero field of view."""
    return sum(1 if s.fov_deg == 0 or s.rays == 1 else s.rays for s in spec.sensors)


def obstacles_near(spec: RobotSpec) -> float:
    """Expected obstacles within sensor reach of the robot [-] (the kernel's candidates).

    Reach is the farthest mount offset plus its range (as the kernel culls); an obstacle is
    a candidate when its centre lies within reach plus its mean radius.
    """
    reach = max(math.hypot(s.x, s.y) + s.range for s in spec.sensors)
    disc = math.pi * (reach + spec.obstacle_mean_radius) ** 2
    count = spec.obstacle_count
    return min(count, count * disc / max(spec.arena_area, 1e-300))


def obstacle_tests(spec: RobotSpec) -> float:
    """Obstacle tests of one duty cycle: clearance to every obstacle, every ray against the
    obstacles within reach [-]."""
    return spec.obstacle_count + ray_count(spec) * obstacles_near(spec)


def tests_per_step(spec: RobotSpec) -> float:
    """Ray-obstacle tests of one duty cycle: :func:`obstacle_tests` and every ray against the
    walls [-]."""
    return obstacle_tests(spec) + WALLS * ray_count(spec)


def step_seconds(spec: RobotSpec) -> float:
    """Wall time of one duty cycle on one core, compiled engine [s]."""
    return STEP_S + RAY_S * ray_count(spec) + TEST_S * obstacle_tests(spec)


def mission_steps(spec: RobotSpec, mission: int) -> tuple[int, int]:
    """Duty cycles of one episode: (timeout, unobstructed traversal) [-]."""
    d, v, tau = spec.missions[mission].length_m, spec.body.cruise_speed, spec.duty_cycle
    return _ceil(spec.simulation.max_time_factor * d / v / tau), _ceil(d / v / tau)


def _ceil(x: float) -> int:
    """``ceil(x)``, with an overflowing quotient counted as 1e30 (refused all the same)."""
    return math.ceil(x) if math.isfinite(x) else 10**30


def _max_obstacles(spec: RobotSpec) -> float:
    """A generous upper quantile of one world's obstacle count [-] (Poisson or clustered)."""
    mean, k = spec.obstacle_count, spec.environment.obstacles.clustering_k
    if spec.environment.obstacles.count is not None:
        return mean
    variance = mean * (1.0 + (mean / k if k else 0.0))
    return mean + 5.0 * math.sqrt(variance) + 1.0


# ----------------------------------------------------------------------------- stages
def simulator_stage(
    spec: RobotSpec,
    name: str,
    episodes_per_mission: int,
    missions: tuple[int, ...],
    workers: int,
    sigma_rows: int = 0,
    kept: int = 0,
) -> StageWork:
    """The work of one or more ``simulate`` calls: ``episodes_per_mission`` on each mission.

    ``sigma_rows`` is the number of per-episode sigma rows the caller holds (sensitivity),
    ``kept`` the trajectories kept per mission (the report's arena figure: whole paths).
    """
    per_test = tests_per_step(spec)
    weight = max(1.0, per_test / REFERENCE_TESTS_PER_STEP)
    obstacles = spec.obstacle_count
    steps = typical = 0
    placement = 0.0
    longest = 0
    for m in missions:
        most, usual = mission_steps(spec, m)
        steps += episodes_per_mission * most
        typical += episodes_per_mission * usual
        longest = max(longest, most)
        points = len(spec.missions[m].waypoints or ((0.0, 0.0), (0.0, 0.0)))  # start, goal
        placement += episodes_per_mission * obstacles * points
    tests = steps * per_test + placement
    per_step = step_seconds(spec)
    parallel = max(1, min(workers, episodes_per_mission * len(missions)))
    wall = (steps * per_step + placement * TEST_S) / parallel
    wall_typical = (typical * per_step + placement * TEST_S) / parallel
    sensors = len(spec.sensors)
    waypoints = max(2, *(len(m.waypoints or ()) for m in spec.missions))
    chunk = min(CHUNK_EPISODES, max(1, episodes_per_mission))
    per_chunk = (
        FLOAT_BYTES
        * chunk
        * (2 * 4 * _max_obstacles(spec) + 2 * 2 * waypoints + 2 * BLOCK_STEPS * (sensors + 1))
    )
    paths = min(kept, episodes_per_mission) * len(missions) * longest * 3 * FLOAT_BYTES
    outcomes = (
        8 * FLOAT_BYTES * episodes_per_mission * len(missions) + FLOAT_BYTES * sigma_rows * sensors
    )
    memory = PROCESS_BYTES + paths + outcomes + parallel * (PROCESS_BYTES + per_chunk)
    return StageWork(
        name=name,
        episodes=episodes_per_mission * len(missions),
        robot_steps=steps,
        typical_steps=typical,
        ray_tests=int(tests),
        weighted_steps=math.ceil(steps * weight),
        memory_bytes=int(memory),
        wall_s=wall,
        wall_s_typical=wall_typical,
    )


def workers_of(workers: int | None) -> int:
    """Processes a run uses: the option, else every core (as the simulator resolves it)."""
    return max(1, int(workers)) if workers is not None else max(1, os.cpu_count() or 1)


def combine(stages: list[StageWork], workers: int) -> WorkEstimate:
    """Sum the stages (memory: the largest, as stages run one after the other)."""
    return WorkEstimate(
        robot_steps=sum(s.robot_steps for s in stages),
        typical_steps=sum(s.typical_steps for s in stages),
        ray_tests=sum(s.ray_tests for s in stages),
        weighted_steps=sum(s.weighted_steps for s in stages),
        memory_bytes=max((s.memory_bytes for s in stages), default=PROCESS_BYTES),
        wall_s=sum(s.wall_s for s in stages),
        wall_s_typical=sum(s.wall_s_typical for s in stages),
        workers=workers,
        stages=tuple(stages),
    )


# ----------------------------------------------------------------------------- formatting
def size_text(n: float) -> str:
    for unit, scale in (("TB", 2**40), ("GB", 2**30), ("MB", 2**20)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n / 2**10:.3g} kB"


def duration_text(seconds: float) -> str:
    for unit, scale in (("years", 365.25 * 86400), ("days", 86400), ("h", 3600), ("min", 60)):
        if seconds >= scale:
            return f"{seconds / scale:.3g} {unit}"
    return f"{seconds:.2g} s"
