"""The work budget's closed-form counts: per duty cycle (rays, obstacle tests, steps of an
episode) and per pipeline stage (simulation, sensitivity, sweep, rare event), as the
counting list of :mod:`safetykit.budget` describes; re-exported there.
"""

from __future__ import annotations

import importlib.util
import math
import os
from typing import Any

from safetykit.budget.work import (
    BLOCK_STEPS,
    BOOTSTRAP_ARRAYS,
    BOOTSTRAP_RESAMPLES,
    CHUNK_EPISODES,
    FLOAT_BYTES,
    MODEL_ROW_ARRAYS,
    MODEL_SOBOL_S,
    NUMPY_SLOWDOWN,
    PROCESS_BYTES,
    RAY_S,
    REFERENCE_TESTS_PER_STEP,
    STEP_S,
    TEST_S,
    WALLS,
    StageWork,
    WorkEstimate,
)
from safetykit.spec import RobotSpec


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


def model_sobol_stage(spec: RobotSpec, samples: int, factors: int, name: str) -> StageWork:
    """The model's Sobol analysis: ``samples (factors + 2)`` design rows and the bootstrap."""
    rows = samples * (factors + 2)
    design = FLOAT_BYTES * rows * factors
    model = FLOAT_BYTES * rows * (6 * len(spec.sensors) + MODEL_ROW_ARRAYS)
    bootstrap = FLOAT_BYTES * BOOTSTRAP_ARRAYS * samples * BOOTSTRAP_RESAMPLES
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
    from safetykit.model import fusion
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


def rare_event_stage(spec: RobotSpec, missions: tuple[int, ...], workers: int) -> StageWork:
    """The most the rare-event estimate can run per mission (docs/rare-events.md). Subset
    simulation: N samples at level 0, N (1 - p0) new ones at each later level up to
    MAX_LEVELS, and the failure samples (at most p0 N) run again to count their collisions.
    Where a sensor's error outlasts a mission, importance sampling comes first (N per level
    up to MAX_LEVELS, 2 N in its final stage, RERUN_CAP failures run again), and subset
    simulation after it if it does not converge: then every mission is counted at both."""
    from safetykit.rare.simulator import (
        MAX_LEVELS,
        N_PER_LEVEL,
        P0,
        RERUN_CAP,
        lasting_errors,
    )
    from safetykit.sim.params import params_from_spec

    most = N_PER_LEVEL * (1 + (MAX_LEVELS - 1) * (1 - P0) + P0)
    params = params_from_spec(spec)
    if any(lasting_errors(params, m).size for m in missions):
        most += N_PER_LEVEL * (MAX_LEVELS + 2) + RERUN_CAP
    return simulator_stage(spec, "rare event", math.ceil(most), missions, workers)
