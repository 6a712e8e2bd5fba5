"""Sensitivity of a robot's safety to its sensors: the pipeline stage (Sec. III-E).

:func:`analyse` is the pipeline stage: local derivatives, Morris and Sobol on the model, the
simulator's global analysis (the paired-world campaign, :mod:`safetykit.sensitivity.paired`),
the fault campaigns and the rankings. The generic Sobol and Morris analyses and their seeds
(:func:`sobol_analysis`, :func:`morris_analysis`, :func:`simulator_analysis`,
:func:`child_seed`, :func:`salib_seed`; SALib is imported there only) moved to
:mod:`safetykit.sensitivity.analysis_indices` and are re-exported here. The factors, the
design sizes and the evaluators that turn the model and the simulator into such functions
are in :mod:`safetykit.sensitivity.factors`.

The model's outputs are E[T], E[CC] and Pr(miss) of the *first* mission: d only scales E[T]
and E[CC] (Eq. 5/6) and Pr(miss) does not depend on it, so the indices are the same for every
mission unless a factor is a mission's length. Local derivatives and the rankings are in
:mod:`safetykit.sensitivity.ranking`, the fault campaigns in :mod:`safetykit.sensitivity.faults`.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from typing import TypedDict

import numpy as np

from safetykit.errors import OptionError
from safetykit.model import fusion
from safetykit.results import Agreement, OutputIndices, SensitivityResult
from safetykit.sensitivity import faults, ranking
from safetykit.sensitivity.analysis_indices import CONF_LEVEL as CONF_LEVEL
from safetykit.sensitivity.analysis_indices import CONSTANT_SPREAD as CONSTANT_SPREAD
from safetykit.sensitivity.analysis_indices import CONVERGENCE_ABS as CONVERGENCE_ABS
from safetykit.sensitivity.analysis_indices import CONVERGENCE_CI as CONVERGENCE_CI
from safetykit.sensitivity.analysis_indices import MIN_DIFFERING as MIN_DIFFERING
from safetykit.sensitivity.analysis_indices import MORRIS_LEVELS as MORRIS_LEVELS
from safetykit.sensitivity.analysis_indices import NUM_RESAMPLES as NUM_RESAMPLES
from safetykit.sensitivity.analysis_indices import child_seed as child_seed
from safetykit.sensitivity.analysis_indices import morris_analysis as morris_analysis
from safetykit.sensitivity.analysis_indices import salib_seed as salib_seed
from safetykit.sensitivity.analysis_indices import simulator_analysis as simulator_analysis
from safetykit.sensitivity.analysis_indices import sobol_analysis as sobol_analysis
from safetykit.sensitivity.analysis_indices import sobol_output as sobol_output
from safetykit.sensitivity.factors import Budget, factors_for_spec, model_evaluator
from safetykit.sensitivity.factors import check_samples as check_samples
from safetykit.spec import RobotSpec

log = logging.getLogger(__name__)

METHODS = ("sobol", "morris")


# ----------------------------------------------------------------------------- pipeline


def _warnings(*results) -> list[str]:
    found = []
    for result in results:
        for name, out in getattr(result, "outputs", {}).items():
            if isinstance(out, OutputIndices) and out.note:
                found.append(f"{result.target} Sobol, {name}: {out.note}")
        for name, ok in getattr(result, "informative", {}).items():
            if not ok:
                found.append(f"{result.target} Morris, {name}: not informative (zero variance)")
    return found


class _SimRun(TypedDict):
    """The simulator keywords shared by the global analysis and the fault campaigns."""

    workers: int | None
    advance: Callable[[int], None] | None
    scheduler: str | None


def _timed(stage_s: dict[str, float], name: str, fn, *args, **kwargs):
    start = time.perf_counter()
    value = fn(*args, **kwargs)
    stage_s[name] = round(time.perf_counter() - start, 3)
    return value


def _sensor_reference(spec, factors, budget, method, variant, fused, seed):
    """The model over the sensors' sigmas alone: the like-for-like reference of the
    simulator's paired design, which varies only the sensors' faults (an extra factor such as
    an obstacle count would take the variance the simulator never sees)."""
    sigma_factors = tuple(f for f in factors if f.kind == "sigma")
    like = model_evaluator(spec, sigma_factors, variant=variant, fused=fused)
    bounds = [f.bounds for f in sigma_factors]
    if method == "sobol":
        return sobol_analysis(spec.sensor_names, bounds, like, budget.samples,
                              child_seed(seed, 2), target="model")  # fmt: skip
    return morris_analysis(spec.sensor_names, bounds, like, budget.trajectories,
                           child_seed(seed, 2), target="model")  # fmt: skip


def _paired_episodes(spec, quick: bool, points: int | None) -> int:
    """Episodes of the paired campaign and its dose-response (the progress bar's share)."""
    from safetykit.sensitivity.paired import plan_paired

    return int(plan_paired(spec, quick=quick, points=points).total_episodes)


def _paired_stage(spec, quick, points, seed, run: _SimRun):
    """The simulator's global analysis: the paired-world campaign with its dose-response."""
    from safetykit.sensitivity.paired import paired_sensitivity

    return paired_sensitivity(spec, seed=child_seed(seed, 3), quick=quick, points=points,
                              workers=run["workers"], progress=run["advance"],
                              scheduler=run["scheduler"])  # fmt: skip


def _rank(spec, primary, paired):
    """The safety, availability and efficiency rankings (:mod:`.ranking`): the model's
    global analysis beside the simulator's paired campaign (``None`` without it)."""
    return ranking.build_rankings(spec.sensor_names, primary, paired)


def analyse(
    spec: RobotSpec,
    *,
    fused: fusion.FusedErrors | None = None,
    variant: str | None = None,
    seed: np.random.SeedSequence | int | None = None,
    with_simulation: bool = True,
    quick: bool = False,
    workers: int | None = None,
    progress: Callable[[str, int], Callable[[int], None]] | None = None,
    method: str = "sobol",
    samples: int | None = None,
    sim_samples: int | None = None,
    paired: ranking.SimulatedShares | None = None,
    scheduler: str | None = None,
) -> SensitivityResult:
    """The sensitivity stage: local, Morris, Sobol (model and simulator), faults, rankings.

    ``seed`` roots every stream here (SALib designs and bootstraps, simulator seeds);
    ``with_simulation`` adds the simulator's global analysis (sensor sigmas, first mission)
    and the simulator half of the fault campaigns; ``quick`` shrinks every design (N <= 256
    on the model, 16 on the simulator, fewer episodes); ``progress(stage, total)`` ->
    ``advance(n)`` is called once, for the simulator work; ``method`` is ``sobol`` (Morris
    as the screening pass) or ``morris`` alone; ``samples`` and ``sim_samples`` override
    the Sobol base N (or Morris trajectories) of the model and the simulator: powers of 2,
    else :class:`OptionError`. Defaults: ``sensitivity.samples`` and :data:`SIM_SAMPLES`.
    The caller checks the work first (:func:`safetykit.budget.estimate_sensitivity`,
    :func:`safetykit.budget.check_budget`: the pipeline and the command line do). The
    simulator's global analysis is the paired-world campaign
    (:func:`safetykit.sensitivity.paired.paired_sensitivity`,
    ``sim_samples`` its Sobol points, with its dose-response), which the three rankings read
    (:func:`safetykit.sensitivity.ranking.build_rankings`) beside the model over the sensors'
    sigmas alone (``model_like_sim``, like for like: the paired design varies only the
    sensors' faults); ``paired`` passes a campaign the caller ran already (not run again).
    Every simulator campaign here runs through one executor: ``workers`` local processes, or
    the Dask cluster at ``scheduler`` (the same results for the same seed).
    """
    if method not in METHODS:
        raise OptionError(f"unknown sensitivity method {method!r}; use one of {METHODS}")
    fused, variant = fused or fusion.resolve(spec), variant or spec.model.variant
    budget = Budget.of(spec, quick, method, samples, sim_samples)
    stage_s: dict[str, float] = {}
    factors, notes = factors_for_spec(spec, fused, variant=variant)
    names, bounds = [f.name for f in factors], [f.bounds for f in factors]
    evaluate = model_evaluator(spec, factors, variant=variant, fused=fused)
    local = _timed(stage_s, "local", ranking.local_tables, spec, fused, variant)
    screening = _timed(stage_s, "morris", morris_analysis, names, bounds, evaluate,
                       budget.trajectories, child_seed(seed, 0), target="model")  # fmt: skip
    primary = screening
    if method == "sobol":
        primary = _timed(stage_s, "sobol", sobol_analysis, names, bounds, evaluate,
                         budget.samples, child_seed(seed, 1), target="model")  # fmt: skip
    reference = simulated = None
    run: _SimRun = {"workers": workers, "advance": None, "scheduler": scheduler}
    if with_simulation:
        if progress is not None:
            total = budget.fault_episodes * faults.fault_runs(spec, fused)
            total += 0 if paired is not None else _paired_episodes(spec, quick, sim_samples)
            run["advance"] = progress("sensitivity", total)
        reference = _timed(stage_s, "sobol_sensors", _sensor_reference, spec, factors, budget,
                           method, variant, fused, seed)  # fmt: skip
        if paired is None:
            paired = _timed(stage_s, "simulator", _paired_stage, spec, quick, sim_samples, seed,
                            run)  # fmt: skip
    fault_seed = int(child_seed(seed, 4).generate_state(1)[0]) if with_simulation else None
    single, correlated = _timed(stage_s, "faults", faults.fault_campaigns, spec, fused, variant,
                                seed=fault_seed, episodes=budget.fault_episodes, **run)  # fmt: skip
    # The declared fault modes, with every add-on and each one off (docs/sensors.md).
    modes = _timed(stage_s, "fault_modes", faults.fault_mode_study, spec, seed=fault_seed,
                   episodes=budget.fault_episodes, **run)  # fmt: skip
    agreements: tuple[Agreement, ...] = ()
    if with_simulation:
        agreements = ranking.agreement(single, spec.sensor_names)
    # Beside the simulator the model side is the like-for-like reference (sensors only).
    model_side = primary if reference is None else reference
    rankings = _rank(spec, model_side, paired if with_simulation else None)
    found = tuple(dict.fromkeys([*notes, *_warnings(primary, screening, reference, simulated),
                                 *rankings.notes]))  # fmt: skip
    for message in found:
        log.warning("%s", message)
    return SensitivityResult(
        method=method, target="simulator" if with_simulation else "model",
        samples=budget.samples, mission=0, local=local, screening=screening,
        global_model=primary, model_like_sim=reference, simulation=simulated,
        single_fault=single, correlated_fault=correlated, agreement=agreements,
        ranking=rankings, stage_s=stage_s, warnings=found,
        fault_modes=modes, paired=paired if with_simulation else None,
    )  # fmt: skip
