"""What the work budget counts in: the cost constants, a stage's and a run's work, formatting.

The throughput constants are measured by ``benchmarks/budget_throughput.py``, the memory ones
as their docstrings say; :class:`StageWork` and :class:`WorkEstimate` are the frozen results
:mod:`safetykit.budget` and :mod:`safetykit.budget.stages` return, and re-exported there.
"""

from __future__ import annotations

from dataclasses import dataclass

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

FLOAT_BYTES = 8  # bytes per float64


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
            f"{self.ray_tests:.3g} ray-obstacle tests, {size_text(self.memory_bytes)} memory, "
            f"{duration_text(self.wall_s_typical)} to {duration_text(self.wall_s)} on "
            f"{self.workers} worker{'s' if self.workers != 1 else ''}"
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
