"""The work budget: robot-steps, memory and wall time of a run, estimated before it starts.

A run's cost is set by numbers a spec may make huge at no cost to write: the duty cycle and
the mission length (steps per episode), the episodes, the rays and the obstacles (work per
step), the Sobol base sample (memory). :func:`estimate_work` counts them in closed form,
without drawing a world or compiling anything, so a hopeless run is refused in milliseconds;
:func:`check_budget` refuses with :class:`~safetykit.errors.BudgetError` (exit 2) what is
above the limit and names the option that accepts it.

Counting (per stage, the stages as :func:`safetykit.pipeline` runs them):

- an episode of a mission of length ``d`` runs at most ``ceil(max_time_factor d / v / tau)``
  duty cycles (the simulator's timeout, :meth:`SimParams.max_steps`); an unobstructed
  traversal takes ``ceil(d / v / tau)`` (``typical``: real episodes lie between the two);
- simulation: ``episodes x missions`` episodes; sensitivity: the simulator Sobol design,
  ``sim_samples (sensors + 2)`` points x episodes per point, and the fault campaigns,
  ``fault_runs x fault_episodes`` (both on the first mission,
  :class:`~safetykit.sensitivity.factors.Budget`); sweep: ``SIM_POINTS x episodes``;
- one duty cycle costs ``obstacles`` clearance tests plus ``rays x (1 + near)`` ray tests,
  ``near`` the obstacles within sensor reach (the kernel culls the rest), and each episode's
  world ``obstacles x waypoints`` placement tests: together the *ray-obstacle tests*;
- the limit compares *weighted* robot-steps: a step costing more than
  :data:`REFERENCE_TESTS_PER_STEP` tests counts as that many reference steps, so 4,096-ray
  sensors or 100,000 obstacles are refused like a billion-step run;
- wall time is :data:`STEP_S` per robot-step, :data:`RAY_S` per ray and :data:`TEST_S` per
  obstacle test, over the worker processes, and :data:`MODEL_SOBOL_S` per (sample x factor)
  for the model's Sobol analysis; ``benchmarks/budget_throughput.py`` measures the constants
  (here: 2 shared cores, numba engine); the numpy engine is :data:`NUMPY_SLOWDOWN` slower;
- memory is the largest stage: the model Sobol analysis holds the bootstrap (SALib draws
  ``(N, resamples)`` indices and gathers about :data:`BOOTSTRAP_ARRAYS` float arrays of that
  shape) besides its design; the simulator one chunk of worlds and errors per worker.
"""

from __future__ import annotations

import importlib.util
import logging
import math
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from safetykit.errors import BudgetError
from safetykit.spec import RobotSpec

if TYPE_CHECKING:
    from safetykit.pipeline import Options

log = logging.getLogger(__name__)

DEFAULT_MAX_ROBOT_STEPS = 2_000_000_000
"""Default limit of weighted robot-steps per run [-]: ten times the heaviest built-in
robot's default ``assess`` (Pioneer 3-AT, 2e8: its lidar sees about 20 obstacles, 1,900
tests a step), seven times below the lightest probe of issue 10 (1.4e10); about an hour or
two of simulation on two cores."""
MEMORY_FRACTION = 0.5
"""Largest share of the machine's physical memory a run may plan to use [-]."""
LONG_RUN_S = 60.0
"""Estimated wall time [s] above which a run counts as long (the command line prints it)."""
REFERENCE_TESTS_PER_STEP = 256
"""Ray-obstacle tests [-] a duty cycle may cost and still count as one robot-step (Khepera
III needs 34, Pioneer 3-DX 99, Double 3 466, Pioneer 3-AT 1,931: it counts 7.5 times)."""

STEP_S = 1.6e-6
"""Fixed cost of one robot-step in the compiled engine, one core [s] (measured; the fit
of the three constants is within a factor of 2 of every case of the benchmark)."""
RAY_S = 8.0e-8
"""Cost of one ray per robot-step (casting, the wall test, errors, the controller) [s]."""
TEST_S = 1.5e-9
"""Cost of one ray-obstacle or clearance test in the compiled engine, one core [s]."""
NUMPY_SLOWDOWN = 30.0
"""How much slower the numpy reference engine is than the compiled one [-] (issue 9:
51k against 1.6M robot-steps/s)."""
MODEL_SOBOL_S = 6.0e-5
"""Model Sobol analysis (design, three outputs, bootstrap, convergence check) per base sample
and factor [s] (measured: 5e-5 to 9e-5 s for N = 8,192 and 11 factors)."""
PROCESS_BYTES = 150 * 2**20
"""Resident size of a worker or of the main process before any work [B] (issue 10: 130 MB)."""
BOOTSTRAP_RESAMPLES = 200
BOOTSTRAP_ARRAYS = 9
"""Float arrays of shape ``(N, resamples)`` alive at once in SALib's Sobol bootstrap [-]
(measured: peak about 14.5 kB per base sample at 200 resamples)."""
MODEL_ROW_ARRAYS = 16
"""Float temporaries per design row besides ``6 x sensors`` of the vectorised model [-]."""
CHUNK_EPISODES = 256
BLOCK_STEPS = 256
KEPT_TRAJECTORIES = 4
WALLS = 1
"""The walls cost one test per ray (a closed-form exit from the rectangle)."""

_F8 = 8  # bytes per float64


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

    def summary(self) -> str:
        """One line for the console: steps, tests, memory and time, each at both ends."""
        return (
            f"estimated work: {self.typical_steps:.3g} to {self.robot_steps:.3g} robot-steps, "
            f"{self.ray_tests:.3g} ray-obstacle tests, {_size(self.memory_bytes)} memory, "
            f"{_duration(self.wall_s_typical)} to {_duration(self.wall_s)} on "
            f"{self.workers} worker{'s' if self.workers != 1 else ''}"
        )


# ----------------------------------------------------------------------------- formatting
def _size(n: float) -> str:
    for unit, scale in (("TB", 2**40), ("GB", 2**30), ("MB", 2**20)):
        if n >= scale:
            return f"{n / scale:.3g} {unit}"
    return f"{n / 2**10:.3g} kB"


def _duration(seconds: float) -> str:
    for unit, scale in (("years", 365.25 * 86400), ("days", 86400), ("h", 3600), ("min", 60)):
        if seconds >= scale:
            return f"{seconds / scale:.3g} {unit}"
    return f"{seconds:.2g} s"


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
def _slowdown() -> float:
    return 1.0 if importlib.util.find_spec("numba") is not None else NUMPY_SLOWDOWN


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
    slow, per_step = _slowdown(), step_seconds(spec)
    parallel = max(1, min(workers, episodes_per_mission * len(missions)))
    wall = slow * (steps * per_step + placement * TEST_S) / parallel
    wall_typical = slow * (typical * per_step + placement * TEST_S) / parallel
    sensors = len(spec.sensors)
    waypoints = max(2, *(len(m.waypoints or ()) for m in spec.missions))
    chunk = min(CHUNK_EPISODES, max(1, episodes_per_mission))
    per_chunk = (
        _F8
        * chunk
        * (2 * 4 * _max_obstacles(spec) + 2 * 2 * waypoints + 2 * BLOCK_STEPS * (sensors + 1))
    )
    paths = min(kept, episodes_per_mission) * len(missions) * longest * 3 * _F8
    outcomes = 8 * _F8 * episodes_per_mission * len(missions) + _F8 * sigma_rows * sensors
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


def model_sobol_stage(spec: RobotSpec, samples: int, factors: int, name: str) -> StageWork:
    """The model's Sobol analysis: ``samples (factors + 2)`` design rows and the bootstrap."""
    rows = samples * (factors + 2)
    design = _F8 * rows * factors
    model = _F8 * rows * (6 * len(spec.sensors) + MODEL_ROW_ARRAYS)
    bootstrap = _F8 * BOOTSTRAP_ARRAYS * samples * BOOTSTRAP_RESAMPLES
    wall = MODEL_SOBOL_S * samples * factors
    return StageWork(name, 0, 0, 0, 0, 0, PROCESS_BYTES + design + max(model, bootstrap),
                     wall, wall)  # fmt: skip


def sensitivity_stages(
    spec: RobotSpec,
    *,
    fused: Any = None,
    quick: bool = False,
    with_simulation: bool = True,
    method: str = "sobol",
    samples: int | None = None,
    sim_samples: int | None = None,
    workers: int = 1,
) -> list[StageWork]:
    """The stages of :func:`safetykit.sensitivity.analysis.analyse` with these arguments."""
    from safetykit import fusion
    from safetykit.sensitivity.factors import Budget, faults, is_independent

    fused = fused or fusion.resolve(spec)
    budget = Budget.of(spec, quick, method, samples, sim_samples)
    sensors = len(spec.sensors)
    # As factors_for_spec counts them: sigmas, extra factors, lambda for a correlated spec.
    factors = sensors + len(spec.sensitivity.extra_factors) + (not is_independent(fused))
    stages = []
    if method == "sobol":
        stages.append(model_sobol_stage(spec, budget.samples, factors, "sensitivity: model"))
    if with_simulation:
        if method == "sobol":
            stages.append(
                model_sobol_stage(
                    spec, budget.samples, sensors, "sensitivity: model, sensor sigmas"
                )
            )
        # The simulator's paired-world design and its dose-response curves (its own plan).
        from safetykit.sensitivity.paired import plan_paired

        stages += plan_paired(spec, quick=quick, points=sim_samples).stages(spec, workers)
        fault_episodes = faults.fault_runs(spec, fused) * budget.fault_episodes
        stages.append(simulator_stage(spec, "sensitivity: faults", fault_episodes, (0,), workers))
    return stages


def sweep_stage(spec: RobotSpec, quick: bool, workers: int) -> StageWork:
    """The simulated half of the fused-sigma sweep (:mod:`safetykit.sensitivity.sweep`)."""
    from safetykit.sensitivity import sweep

    episodes = sweep.QUICK_SIM_EPISODES if quick else sweep.SIM_EPISODES
    episodes = max(2, min(episodes, spec.simulation.episodes))
    total = sweep.SIM_POINTS * episodes
    return simulator_stage(spec, "sweep", total, (0,), workers, sigma_rows=total)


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


def estimate_work(spec: RobotSpec, options: Options | None = None) -> WorkEstimate:
    """The work of :func:`safetykit.pipeline` on ``spec`` with ``options``, before running it.

    Parameters
    ----------
    spec
        A validated robot spec.
    options
        A :class:`safetykit.pipeline.Options` (default: everything, the spec's episodes).

    Returns
    -------
    WorkEstimate
        Robot-steps, tests, memory and wall time, per stage and in total; closed form, so it
        takes milliseconds however large the run.
    """
    if options is None:
        from safetykit.pipeline import Options

        options = Options()
    workers = workers_of(options.workers)
    stages = []
    if options.simulate:
        episodes = options.episodes_for(spec)
        missions = tuple(range(len(spec.missions)))
        stages.append(simulator_stage(spec, "simulation", episodes, missions, workers,
                                      kept=KEPT_TRAJECTORIES))  # fmt: skip
    if options.sensitivity:
        stages += sensitivity_stages(spec, quick=options.quick,
                                     with_simulation=options.simulate, workers=workers)  # fmt: skip
    if options.simulate:
        stages.append(sweep_stage(spec, options.quick, workers))
        # The diagnosis: the same episodes again with perfect sensing (paired worlds).
        stages.append(simulator_stage(spec, "perfect sensing", episodes, missions, workers))
        if options.rare_event or any(c.method == "rare_event" for c in spec.acceptance):
            stages.append(rare_event_stage(spec, missions, workers))
    return combine(stages, workers)


def rare_event_stage(spec: RobotSpec, missions: tuple[int, ...], workers: int) -> StageWork:
    """The most subset simulation can run per mission (docs/rare-events.md): N samples at
    level 0, N (1 - p0) new ones at each later level up to MAX_LEVELS, and the failure
    samples (at most p0 N) run again to count their collisions."""
    from safetykit.rare.simulator import MAX_LEVELS, N_PER_LEVEL, P0

    most = N_PER_LEVEL * (1 + (MAX_LEVELS - 1) * (1 - P0) + P0)
    return simulator_stage(spec, "rare event", math.ceil(most), missions, workers)


def estimate_sensitivity(spec: RobotSpec, *, workers: int | None = None, **kwargs) -> WorkEstimate:
    """The work of :func:`~safetykit.sensitivity.analysis.analyse` alone (same keywords)."""
    count = workers_of(workers)
    return combine(sensitivity_stages(spec, workers=count, **kwargs), count)


# ----------------------------------------------------------------------------- the check
def physical_memory() -> int | None:
    """The machine's physical memory [B], from ``os.sysconf``; ``None`` where unknown."""
    try:
        pages, size = os.sysconf("SC_PHYS_PAGES"), os.sysconf("SC_PAGE_SIZE")
    except (AttributeError, ValueError, OSError):
        return None
    return pages * size if pages > 0 and size > 0 else None


def check_budget(
    estimate: WorkEstimate,
    max_robot_steps: int | None = None,
    memory_limit_bytes: int | None = None,
) -> WorkEstimate:
    """Refuse a run above the limits; return the estimate otherwise.

    Parameters
    ----------
    estimate
        From :func:`estimate_work` or :func:`estimate_sensitivity`.
    max_robot_steps
        Weighted robot-steps accepted (default :data:`DEFAULT_MAX_ROBOT_STEPS`); the command
        line's ``--max-robot-steps``.
    memory_limit_bytes
        Memory accepted [B] (default :data:`MEMORY_FRACTION` of :func:`physical_memory`).

    Raises
    ------
    BudgetError
        The weighted robot-steps or the memory are above their limit; the message states the
        estimate and the option that accepts it (exit code 2 at the command line).
    """
    limit = DEFAULT_MAX_ROBOT_STEPS if max_robot_steps is None else int(max_robot_steps)
    if estimate.weighted_steps > limit:
        heavy = estimate.weighted_steps > estimate.robot_steps
        detail = (
            f" (weighted: {estimate.robot_steps:.3g} steps of "
            f"{estimate.ray_tests / max(estimate.robot_steps, 1):.3g} ray-obstacle tests each, "
            f"a step counting once up to {REFERENCE_TESTS_PER_STEP})"
            if heavy
            else ""
        )
        raise BudgetError(
            f"this run needs about {estimate.weighted_steps:.3g} robot-steps{detail}, "
            f"estimated {_duration(estimate.wall_s_typical)} to {_duration(estimate.wall_s)}; "
            f"the limit is {limit:.3g}: pass --max-robot-steps {estimate.weighted_steps} to "
            "run it anyway, or lower the episodes, the mission lengths, rays or obstacles"
        )
    if memory_limit_bytes is None:
        total = physical_memory()
        memory_limit_bytes = None if total is None else int(MEMORY_FRACTION * total)
    if memory_limit_bytes is not None and estimate.memory_bytes > memory_limit_bytes:
        stage = max(estimate.stages, key=lambda s: s.memory_bytes, default=None)
        name = stage.name if stage is not None else "the run"
        hint = (
            "lower --samples (sensitivity.samples in the spec)"
            if name.startswith("sensitivity: model")
            else "lower the mission lengths, the episodes, the obstacles or --workers"
        )
        raise BudgetError(
            f"this run needs about {_size(estimate.memory_bytes)} of memory ({name}), "
            f"more than the {_size(memory_limit_bytes)} accepted "
            f"({MEMORY_FRACTION:.0%} of this machine's memory): {hint}"
        )
    if estimate.long:
        log.info("%s", estimate.summary())
    return estimate
