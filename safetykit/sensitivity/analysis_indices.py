"""Sobol and Morris indices with SALib (Sec. III-E): the only module that imports SALib,
always inside a function, so ``safetykit --help`` stays fast. :func:`sobol_analysis` and
:func:`morris_analysis` are generic (factor names, bounds, a vectorised function);
:func:`simulator_analysis` runs them on the simulator (kept for direct use); the seed streams
(:func:`child_seed`, :func:`salib_seed`) root every design and bootstrap. The pipeline stage
that calls them is :func:`safetykit.sensitivity.analysis.analyse`.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import replace
from functools import partial

import numpy as np

from safetykit.results import (
    FactorIndices,
    MorrisIndices,
    MorrisResult,
    OutputIndices,
    SobolResult,
)
from safetykit.sensitivity.factors import Evaluator, check_samples, simulator_outputs

CONF_LEVEL, NUM_RESAMPLES = 0.95, 200
CONVERGENCE_CI = 0.05
"""Largest acceptable bootstrap CI half-width of an index [-]."""
CONVERGENCE_ABS = 0.01
"""Index moves between N/2 and N below this never count as unconverged [-]."""
CONSTANT_SPREAD = 1e-9
"""An output whose range is at most this fraction of its largest magnitude is constant."""
MIN_DIFFERING = 10
"""An output needs at least this many (and 1 %) design points off its most common value."""
MORRIS_LEVELS = 4


# ----------------------------------------------------------------------------- seeds
def child_seed(seed: np.random.SeedSequence | int | None, index: int) -> np.random.SeedSequence:
    """The ``index``-th independent stream of ``seed``; unlike ``spawn()`` it mutates nothing,
    so the same seed always gives the same streams."""
    seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, index))


def salib_seed(seed: np.random.SeedSequence) -> int:
    """A positive int seed for SALib (its ``seed=0`` or ``None`` falls back to global state)."""
    return int(seed.generate_state(1)[0]) or 1


# ----------------------------------------------------------------------------- SALib wrappers
def _problem(names: Sequence[str], bounds: Sequence[tuple[float, float]]) -> dict:
    return {"num_vars": len(names), "names": list(names), "bounds": [list(b) for b in bounds]}


def _evaluate(evaluate: Evaluator, X: np.ndarray) -> tuple[Mapping[str, np.ndarray], Mapping]:
    found = evaluate(X)
    return found if isinstance(found, tuple) else (found, {})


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
    values, counts = np.unique(y, return_counts=True)
    differ = y.size - int(counts.max())
    if differ < max(MIN_DIFFERING, 0.01 * y.size):
        return (
            f"only {differ} of {y.size} design points differ from the most common "
            f"value {values[np.argmax(counts)]:.4g} (rare events): indices not informative"
        )
    return ""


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
    noise: np.ndarray | None = None,
) -> OutputIndices:
    """Sobol S1 and ST with bootstrap CIs and the convergence check, for one output.

    ``y`` is ``(samples (factors + 2),)`` in SALib's order; ``noise`` the factors' ST noise
    floors, if known. An output that is not finite or has zero variance is returned as not
    informative (``None`` indices), never as NaN.
    """
    y = np.asarray(y, dtype=float)
    if reason := _not_informative(y):
        blank = dict.fromkeys(problem["names"], FactorIndices(None, None, None, None))
        variance = float(np.var(y)) if np.all(np.isfinite(y)) else float("nan")
        return OutputIndices(name, False, variance, blank, False, reason)
    full = _sobol(problem, y, seed, conf_level, resamples)
    problems = _convergence(problem, y, samples, full, seed, conf_level, resamples)
    indices = {
        factor: FactorIndices(
            float(full["S1"][j]),
            float(full["S1_conf"][j]),
            float(full["ST"][j]),
            float(full["ST_conf"][j]),
            noise=None if noise is None else float(noise[j]),
        )
        for j, factor in enumerate(problem["names"])
    }
    note = "may not have converged: " + "; ".join(problems) if problems else ""
    floor = None if noise is None else float(np.max(noise))
    return OutputIndices(name, True, float(np.var(y)), indices, not problems, note, floor)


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
    outputs, noise = _evaluate(evaluate, X)
    found = {
        name: sobol_output(
            problem, name, y, samples, value, conf_level, num_resamples, noise.get(name)
        )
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
    outputs, _ = _evaluate(evaluate, X)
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


# ----------------------------------------------------------------------------- simulator
def simulator_analysis(
    spec, factors, *, method: str, samples: int, episodes: int, seed, workers=None, advance=None
) -> SobolResult | MorrisResult:
    """Sobol (``samples`` = N) or Morris (``samples`` trajectories) on the simulator.

    Sensor sigmas only: one ``simulate`` call takes per-episode sigmas, while another
    obstacle count or correlation would need one call per point. Each point is the mean of
    ``episodes`` episodes, so the indices carry episode noise (``noise`` per factor).
    """
    names, bounds = [f.name for f in factors], [f.bounds for f in factors]
    stride = len(names) + (2 if method == "sobol" else 1)
    sim_seed = int(child_seed(seed, 1).generate_state(1)[0])
    evaluate = partial(
        simulator_outputs,
        spec,
        stride=stride,
        seed=sim_seed,
        episodes=episodes,
        workers=workers,
        advance=advance,
    )
    analysis = sobol_analysis if method == "sobol" else morris_analysis
    found = analysis(names, bounds, evaluate, samples, seed, target="simulator")
    return replace(found, episodes_per_point=episodes)
