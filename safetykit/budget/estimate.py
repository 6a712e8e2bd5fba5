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
- wall time is ``STEP_S`` per robot-step, ``RAY_S`` per ray and ``TEST_S`` per
  obstacle test, over the worker processes, and :data:`MODEL_SOBOL_S` per (sample x factor)
  for the model's Sobol analysis; ``benchmarks/budget_throughput.py`` measures the constants
  (here: 2 shared cores);
- memory is the largest stage: the model Sobol analysis holds the bootstrap (SALib draws
  ``(N, resamples)`` indices and gathers about :data:`BOOTSTRAP_ARRAYS` float arrays of that
  shape) besides its design; the simulator one chunk of worlds and errors per worker.

The cost constants and the records (:class:`~safetykit.sim.work.StageWork`,
:class:`~safetykit.sim.work.WorkEstimate`) are in :mod:`safetykit.sim.work`.
"""

from __future__ import annotations

import logging
import os

from safetykit.budget.options import Options
from safetykit.errors import BudgetError
from safetykit.rare.work import rare_event_stage
from safetykit.sensitivity.criticality import stability_work
from safetykit.sensitivity.work import sensitivity_stages, sweep_stage
from safetykit.sim.work import (
    KEPT_TRAJECTORIES,
    REFERENCE_TESTS_PER_STEP,
    WorkEstimate,
    combine,
    duration_text,
    simulator_stage,
    size_text,
    workers_of,
)
from safetykit.spec import RobotSpec

log = logging.getLogger(__name__)

DEFAULT_MAX_ROBOT_STEPS = 2_000_000_000
"""Default limit of weighted robot-steps per run [-]: ten times the heaviest built-in
robot's default ``assess`` (Pioneer 3-AT, 2e8: its lidar sees about 20 obstacles, 1,900
tests a step), seven times below the lightest probe of issue 10 (1.4e10); about an hour or
two of simulation on two cores."""
MEMORY_FRACTION = 0.5
"""Largest share of the machine's physical memory a run may plan to use [-]."""


def estimate_work(spec: RobotSpec, options: Options | None = None) -> WorkEstimate:
    """The work of :func:`safetykit.pipeline` on ``spec`` with ``options`` (default:
    everything, the spec's episodes), before running it.

    Returns
    -------
    WorkEstimate
        Robot-steps, tests, memory and wall time, per stage and in total; closed form, so it
        takes milliseconds however large the run.
    """
    options = options or Options()
    workers = workers_of(options.workers)
    stages = []
    if options.simulate:
        episodes = options.episodes_for(spec)
        missions = tuple(range(len(spec.missions)))
        stages.append(
            simulator_stage(spec, "simulation", episodes, missions, workers, kept=KEPT_TRAJECTORIES)
        )
    if options.sensitivity:
        stages += sensitivity_stages(
            spec, quick=options.quick, with_simulation=options.simulate, workers=workers
        )
        if options.simulate:  # the safety ranking's critical set on fresh seeds
            stages.append(stability_work(spec, options.quick, workers))
    if options.simulate:
        stages.append(sweep_stage(spec, options.quick, workers))
        # The diagnosis: the same episodes again with perfect sensing (paired worlds).
        stages.append(simulator_stage(spec, "perfect sensing", episodes, missions, workers))
        if options.rare_event or any(c.method == "rare_event" for c in spec.acceptance):
            stages.append(rare_event_stage(spec, missions, workers))
    return combine(stages, workers)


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
    max_robot_steps
        Weighted robot-steps accepted (default :data:`DEFAULT_MAX_ROBOT_STEPS`); the command
        line's ``--max-robot-steps``.
    memory_limit_bytes
        Memory accepted [B] (default :data:`MEMORY_FRACTION` of :func:`physical_memory`).

    Raises
    ------
    BudgetError
        Either is exceeded; the message states the estimate and the option that accepts it
        (exit code 2 at the command line).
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
            f"estimated {duration_text(estimate.wall_s_typical)} to "
            f"{duration_text(estimate.wall_s)}; "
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
            f"this run needs about {size_text(estimate.memory_bytes)} of memory ({name}), "
            f"more than the {size_text(memory_limit_bytes)} accepted "
            f"({MEMORY_FRACTION:.0%} of this machine's memory): {hint}"
        )
    if estimate.long:
        log.info("%s", estimate.summary())
    return estimate
