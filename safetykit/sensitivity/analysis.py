"""Sensitivity of a robot's safety to its sensors: the pipeline stage (Sec. III-E).

:func:`analyse` is the pipeline stage: local derivatives, Morris and Sobol on the model, the
simulator's global analysis (the paired-world campaign, :mod:`safetykit.sensitivity.paired`),
the fault campaigns and the rankings. :func:`sobol_analysis` and :func:`morris_analysis` are
generic (factor names, bounds, a vectorised function); the seed streams
(:func:`~safetykit.sensitivity.factors.child_seed`, :func:`salib_seed`) root every design and
bootstrap. SALib is imported inside the functions only, so ``safetykit --help`` stays fast.

The model's outputs are E[T], E[CC] and Pr(miss) of the *first* mission: d only scales E[T]
and E[CC] (Eq. 5/6) and Pr(miss) does not depend on it, so the indices are the same for every
mission unless a factor is a mission's length.
"""

from __future__ import annotations

import logging
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np

from safetykit.errors import OptionError
from safetykit.model import fusion
from safetykit.results import (
    Agreement,
    FactorIndices,
    MorrisIndices,
    MorrisResult,
    OutputIndices,
    SensitivityResult,
    SobolResult,
)
from safetykit.results.paired import PairedSensitivity
from safetykit.sensitivity import faults, ranking
from safetykit.sensitivity.dose import LevelJudge
from safetykit.sensitivity.factors import (
    Budget,
    Evaluator,
    check_samples,
    child_seed,
    factors_for_spec,
    model_evaluator,
    rare_events,
)
from safetykit.sensitivity.paired import paired_sensitivity, plan_paired
from safetykit.sim.checkpoint import ChunkStore
from safetykit.spec import RobotSpec

log = logging.getLogger(__name__)

METHODS = ("sobol", "morris")
CONF_LEVEL, NUM_RESAMPLES = 0.95, 200
CONVERGENCE_CI = 0.05
"""Largest acceptable bootstrap CI half-width of an index [-]."""
CONVERGENCE_ABS = 0.01
"""Index moves between N/2 and N below this never count as unconverged [-]."""
CONSTANT_SPREAD = 1e-9
"""An output whose range is at most this fraction of its largest magnitude is constant."""
MORRIS_LEVELS = 4


# ----------------------------------------------------------------------------- seeds
def salib_seed(seed: np.random.SeedSequence) -> int:
    """A positive int seed for SALib (its ``seed=0`` or ``None`` falls back to global state)."""
    return int(seed.generate_state(1)[0]) or 1


# ----------------------------------------------------------------------------- SALib wrappers
def _problem(names: Sequence[str], bounds: Sequence[tuple[float, float]]) -> dict:
    return {"num_vars": len(names), "names": list(names), "bounds": [list(b) for b in bounds]}


def _not_informative(y: np.ndarray) -> str:
    """Why ``y`` cannot give indices (non-finite, zero variance, rare events), or ``""``."""
    bad = int(np.count_nonzero(~np.isfinite(y)))
    if bad:
        return (
            f"{bad} of {y.size} design points are outside the model's validity domain "
            "or not finite (narrow the factor bounds); indices not informative"
        )
    if np.ptp(y) <= CONSTANT_SPREAD * np.max(np.abs(y)):
        return (
            f"constant ({y.flat[0]:.4g}) over the factor box: zero variance, "
            "indices not informative"
        )
    return rare_events(y, "design points", "indices not informative")


def _sobol(problem: dict, y: np.ndarray, seed: int, conf_level: float, resamples: int):
    from SALib.analyze import sobol

    scaled = (y - y.mean()) / np.ptp(y)  # indices are scale-free; avoids underflow of tiny y
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # a constant bootstrap resample gives 0
        return sobol.analyze(
            problem,
            scaled,
            calc_second_order=False,
            conf_level=conf_level,
            num_resamples=resamples,
            seed=seed,
        )


def _convergence(problem, y, samples, full, seed, conf_level, resamples) -> list[str]:
    """Problems of a Sobol estimate: CIs wider than 0.05, indices that moved from N/2 to N."""
    problems = []
    widest = float(max(np.max(full["S1_conf"]), np.max(full["ST_conf"])))
    if widest > CONVERGENCE_CI:
        problems.append(f"a CI half-width reaches {widest:.3f} (> {CONVERGENCE_CI})")
    half_n = samples // 2
    y_half = y[: half_n * (problem["num_vars"] + 2)]  # a scrambled Sobol prefix is balanced
    if half_n < 4 or _not_informative(y_half):
        return problems
    half = _sobol(problem, y_half, seed, conf_level, resamples)
    for key in ("S1", "ST"):
        moved = np.abs(full[key] - half[key])
        over = moved - np.maximum(full[f"{key}_conf"], CONVERGENCE_ABS)
        j = int(np.argmax(over))
        if over[j] > 0:
            problems.append(
                f"{key} of {problem['names'][j]} moved {moved[j]:.3f} from N/2 = {half_n} to "
                f"N = {samples}, more than its CI {full[f'{key}_conf'][j]:.3f}"
            )
    return problems


def sobol_output(
    problem: dict,
    name: str,
    y,
    samples: int,
    seed: int,
    conf_level: float = CONF_LEVEL,
    resamples: int = NUM_RESAMPLES,
) -> OutputIndices:
    """Sobol S1 and ST with bootstrap CIs and the convergence check, for one output.

    ``y`` is ``(samples (factors + 2),)`` in SALib's order. An output that is not finite or
    has zero variance is returned as not informative (``None`` indices), never as NaN.
    """
    y = np.asarray(y, dtype=float)
    if reason := _not_informative(y):
        blank = dict.fromkeys(problem["names"], FactorIndices(None, None, None, None))
        variance = float(np.var(y)) if np.all(np.isfinite(y)) else float("nan")
        return OutputIndices(name, False, variance, blank, False, reason)
    full = _sobol(problem, y, seed, conf_level, resamples)
    problems = _convergence(problem, y, samples, full, seed, conf_level, resamples)
    keys = ("S1", "S1_conf", "ST", "ST_conf")
    indices = {
        factor: FactorIndices(*(float(full[k][j]) for k in keys))
        for j, factor in enumerate(problem["names"])
    }
    note = "may not have converged: " + "; ".join(problems) if problems else ""
    return OutputIndices(name, True, float(np.var(y)), indices, not problems, note)


def sobol_analysis(
    names: Sequence[str],
    bounds: Sequence[tuple[float, float]],
    evaluate: Evaluator,
    samples: int,
    seed: np.random.SeedSequence | int | None,
    *,
    target: str = "function",
    conf_level: float = CONF_LEVEL,
    num_resamples: int = NUM_RESAMPLES,
) -> SobolResult:
    """Sobol first-order and total indices of every output of ``evaluate`` (SALib).

    Parameters
    ----------
    names, bounds
        Factor names and ``(low, high)`` bounds; each factor is uniform on its bounds.
    evaluate
        An :data:`Evaluator`, called once with the whole design.
    samples
        Base sample N, a power of 2 (:class:`OptionError` otherwise); N (factors + 2) points
        (Saltelli's design, first-order and total indices only).
    seed
        Seeds the Sobol scrambling and the bootstrap: the same seed, the same result.
    """
    from SALib.sample import sobol

    problem, seq = _problem(names, bounds), child_seed(seed, 0)
    value = salib_seed(seq)
    X = sobol.sample(
        problem, check_samples(samples), calc_second_order=False, scramble=True, seed=value
    )
    outputs = evaluate(X)
    found = {
        name: sobol_output(problem, name, y, samples, value, conf_level, num_resamples)
        for name, y in outputs.items()
    }
    shape = tuple(names), tuple((float(low), float(high)) for low, high in bounds)
    return SobolResult(target, samples, X.shape[0], *shape, found, value, conf_level, num_resamples)


def morris_analysis(
    names,
    bounds,
    evaluate: Evaluator,
    trajectories: int,
    seed,
    *,
    levels: int = MORRIS_LEVELS,
    target: str = "function",
) -> MorrisResult:
    """Morris screening (SALib): mu*, its bootstrap CI and sigma of every output, from
    ``trajectories`` x (factors + 1) points; not-informative outputs get ``None``."""
    from SALib.analyze import morris as analyze
    from SALib.sample import morris

    problem, value = _problem(names, bounds), salib_seed(child_seed(seed, 0))
    X = morris.sample(problem, trajectories, num_levels=levels, seed=value)
    outputs = evaluate(X)
    found, informative = {}, {}
    options = {"num_resamples": NUM_RESAMPLES, "conf_level": CONF_LEVEL}
    for name, y in outputs.items():
        y = np.asarray(y, dtype=float)
        informative[name] = not _not_informative(y)
        found[name] = dict.fromkeys(names, MorrisIndices(None, None, None))
        if informative[name]:
            result = analyze.analyze(problem, X, y, num_levels=levels, seed=value, **options)
            keys = ("mu_star", "mu_star_conf", "sigma")
            found[name] = {
                f: MorrisIndices(*(float(result[k][j]) for k in keys)) for j, f in enumerate(names)
            }
    shape = tuple(names), tuple(map(tuple, bounds))
    return MorrisResult(target, trajectories, levels, *shape, found, informative, value)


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


#: What a quick run's convergence warnings become: one line (the designs are small on purpose).
QUICK_RANKING = (
    "quick: the designs are too small for the indices to converge (model Sobol N = {n}): not "
    "enough evidence to rank; run without --quick"
)


def quick_warnings(warned: Sequence[str], samples: int) -> list[str]:
    """``warned`` with every convergence warning (a Sobol output that may not have converged,
    a provisional ranking) replaced by one :data:`QUICK_RANKING` line: under ``--quick`` they
    are artefacts of the small budget, not findings. Each output's own note stays in the
    results."""
    kept = [w for w in warned if "may not have converged" not in w and "provisional" not in w]
    if len(kept) < len(warned):
        kept.append(QUICK_RANKING.format(n=samples))
    return kept


@contextmanager
def _timed(stage_s: dict[str, float], name: str) -> Iterator[None]:
    """Time the block into ``stage_s[name]`` [s]."""
    start = time.perf_counter()
    yield
    stage_s[name] = round(time.perf_counter() - start, 3)


def _sensor_reference(spec, factors, budget, method, variant, fused, seed):
    """The model over the sensors' sigmas alone: the like-for-like reference of the
    simulator's paired design, which varies only the sensors' faults (an extra factor such as
    an obstacle count would take the variance the simulator never sees)."""
    sigma_factors = tuple(f for f in factors if f.kind == "sigma")
    like = model_evaluator(spec, sigma_factors, variant=variant, fused=fused)
    bounds = [f.bounds for f in sigma_factors]
    analysis, size = (
        (sobol_analysis, budget.samples)
        if method == "sobol"
        else (morris_analysis, budget.trajectories)
    )
    return analysis(spec.sensor_names, bounds, like, size, child_seed(seed, 2), target="model")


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
    paired: PairedSensitivity | None = None,
    scheduler: str | None = None,
    checkpoints: ChunkStore | None = None,
    judge: LevelJudge | None = None,
) -> SensitivityResult:
    """The sensitivity stage: local, Morris, Sobol (model and simulator), faults, rankings.

    ``seed`` roots every stream here (SALib designs and bootstraps, simulator seeds);
    ``method`` is ``sobol`` (Morris as the screening pass) or ``morris`` alone; ``samples``
    and ``sim_samples`` override the Sobol base N (or Morris trajectories) of the model and
    the simulator's Sobol points (powers of 2, else :class:`OptionError`; defaults
    ``sensitivity.samples`` and :data:`SIM_SAMPLES`); ``quick`` shrinks every design (N <= 256
    on the model, 16 on the simulator, fewer episodes). ``with_simulation`` adds the
    paired-world campaign (:func:`safetykit.sensitivity.paired.paired_sensitivity`, its
    dose-response levels judged by ``judge``, e.g. the project's
    :func:`safetykit.judge.criteria.judge_dose_level`; ``paired``: one the caller ran
    already), which the rankings read beside the model over the sensors' sigmas alone
    (``model_like_sim``, like for like: the paired design varies only the sensors' faults),
    and the simulator half of the fault campaigns. ``progress(stage, total)`` ->
    ``advance(n)`` is called once, for the simulator work, which runs through one executor:
    ``workers`` local processes or the Dask cluster at ``scheduler`` (the same results for the
    same seed); ``checkpoints`` keeps its finished chunks so an interrupted run resumes
    (``None``: none). The caller checks the work first (:func:`safetykit.budget.check_budget`).
    """
    if method not in METHODS:
        raise OptionError(f"unknown sensitivity method {method!r}; use one of {METHODS}")
    fused, variant = fused or fusion.resolve(spec), variant or spec.model.variant
    budget = Budget.of(spec, quick, method, samples, sim_samples)
    stage_s: dict[str, float] = {}
    factors, notes = factors_for_spec(spec, fused, variant=variant)
    names, bounds = [f.name for f in factors], [f.bounds for f in factors]
    evaluate = model_evaluator(spec, factors, variant=variant, fused=fused)
    with _timed(stage_s, "local"):
        local = ranking.local_tables(spec, fused, variant)
    with _timed(stage_s, "morris"):
        screening = morris_analysis(
            names, bounds, evaluate, budget.trajectories, child_seed(seed, 0), target="model"
        )
    primary: SobolResult | MorrisResult = screening
    if method == "sobol":
        with _timed(stage_s, "sobol"):
            primary = sobol_analysis(
                names, bounds, evaluate, budget.samples, child_seed(seed, 1), target="model"
            )
    reference = None
    advance = None
    if with_simulation:
        if progress is not None:
            total = budget.fault_episodes * faults.fault_runs(spec, fused)
            if paired is None:
                total += plan_paired(spec, quick=quick, points=sim_samples).total_episodes
            advance = progress("sensitivity", total)
        with _timed(stage_s, "sobol_sensors"):
            reference = _sensor_reference(spec, factors, budget, method, variant, fused, seed)
        if paired is None:
            with _timed(stage_s, "simulator"):
                paired = paired_sensitivity(
                    spec,
                    seed=child_seed(seed, 3),
                    quick=quick,
                    points=sim_samples,
                    judge=judge,
                    workers=workers,
                    progress=advance,
                    scheduler=scheduler,
                    checkpoints=checkpoints,
                )
    fault_seed = int(child_seed(seed, 4).generate_state(1)[0]) if with_simulation else None
    campaign: dict[str, Any] = {
        "seed": fault_seed,
        "episodes": budget.fault_episodes,
        "workers": workers,
        "advance": advance,
        "scheduler": scheduler,
        "checkpoints": checkpoints,
    }
    with _timed(stage_s, "faults"):
        single, correlated = faults.fault_campaigns(spec, fused, variant, **campaign)
    # The declared fault modes, with every add-on and each one off (docs/sensors.md).
    with _timed(stage_s, "fault_modes"):
        modes = faults.fault_mode_study(spec, **campaign)
    agreements: tuple[Agreement, ...] = ()
    if with_simulation:
        agreements = ranking.agreement(single, spec.sensor_names)
    # Beside the simulator the model side is the like-for-like reference (sensors only):
    # the safety, availability and efficiency rankings read it beside the paired campaign.
    model_side = primary if reference is None else reference
    rankings = ranking.build_rankings(
        spec.sensor_names, model_side, paired if with_simulation else None
    )
    warned = [*_warnings(primary, screening, reference), *rankings.notes]
    if quick:
        warned = quick_warnings(warned, budget.samples)
    found = tuple(dict.fromkeys([*notes, *warned]))
    for message in found:
        log.warning("%s", message)
    return SensitivityResult(
        method=method,
        target="simulator" if with_simulation else "model",
        samples=budget.samples,
        mission=0,
        local=local,
        screening=screening,
        global_model=primary,
        model_like_sim=reference,
        simulation=None,
        single_fault=single,
        correlated_fault=correlated,
        agreement=agreements,
        ranking=rankings,
        stage_s=stage_s,
        warnings=found,
        fault_modes=modes,
        paired=paired if with_simulation else None,
    )
