"""What the sensitivity analysis costs, stated by the analysis itself: the model's Sobol
designs, the simulator's paired-world design with its dose-response curves, the fault
campaigns and the fused-sigma sweep (summed and checked by :mod:`safetykit.budget`).
"""

from __future__ import annotations

from typing import Any

from safetykit.model import fusion
from safetykit.sensitivity import faults, sweep
from safetykit.sensitivity.factors import Budget, is_independent
from safetykit.sensitivity.paired import plan_paired
from safetykit.sim.work import FLOAT_BYTES, PROCESS_BYTES, StageWork, simulator_stage
from safetykit.spec import RobotSpec

MODEL_SOBOL_S = 6.0e-5
"""Model Sobol analysis (design, three outputs, bootstrap, convergence check) per base sample
and factor [s] (measured: 5e-5 to 9e-5 s for N = 8,192 and 11 factors)."""
SALIB_RESAMPLES = 200
"""Bootstrap resamples of SALib's Sobol confidence intervals the memory count assumes."""
BOOTSTRAP_ARRAYS = 9
"""Float arrays of shape ``(N, resamples)`` alive at once in SALib's Sobol bootstrap [-]
(measured: peak about 14.5 kB per base sample at 200 resamples)."""
MODEL_ROW_ARRAYS = 16
"""Float temporaries per design row besides ``6 x sensors`` of the vectorised model [-]."""


def model_sobol_stage(spec: RobotSpec, samples: int, factors: int, name: str) -> StageWork:
    """The model's Sobol analysis: ``samples (factors + 2)`` design rows and the bootstrap."""
    rows = samples * (factors + 2)
    design = FLOAT_BYTES * rows * factors
    model = FLOAT_BYTES * rows * (6 * len(spec.sensors) + MODEL_ROW_ARRAYS)
    bootstrap = FLOAT_BYTES * BOOTSTRAP_ARRAYS * samples * SALIB_RESAMPLES
    wall = MODEL_SOBOL_S * samples * factors
    return StageWork(
        name, 0, 0, 0, 0, 0, PROCESS_BYTES + design + max(model, bootstrap), wall, wall
    )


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
        stages += plan_paired(spec, quick=quick, points=sim_samples).stages(spec, workers)
        fault_episodes = faults.fault_runs(spec, fused) * budget.fault_episodes
        stages.append(simulator_stage(spec, "sensitivity: faults", fault_episodes, (0,), workers))
    return stages


def sweep_stage(spec: RobotSpec, quick: bool, workers: int) -> StageWork:
    """The simulated half of the fused-sigma sweep (:mod:`safetykit.sensitivity.sweep`)."""
    episodes = sweep.QUICK_SIM_EPISODES if quick else sweep.SIM_EPISODES
    episodes = max(2, min(episodes, spec.simulation.episodes))
    total = sweep.SIM_POINTS * episodes
    return simulator_stage(spec, "sweep", total, (0,), workers, sigma_rows=total)
