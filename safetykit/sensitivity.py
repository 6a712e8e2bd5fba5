"""Sensitivity of a robot's safety to its sensors: Morris and Sobol analyses (Sec. III-E).

The only module that imports SALib, always inside a function so ``safetykit --help`` stays
fast. :func:`sobol_analysis` and :func:`morris_analysis` are generic (factor names, bounds, a
vectorised function); :func:`model_evaluator` and :func:`simulator_outputs` turn the model and
the simulator into such functions; :func:`analyse` is the pipeline stage. The factors are every
sensor's sigma on ``sensitivity.sigma_bounds``, the spec's ``extra_factors`` and, when the
correlation is not independent, ``correlation_lambda`` on [0, 1], which scales the off-diagonal
correlation: ``rho_lambda = (1 - lambda) I + lambda rho``.

The model's outputs are E[T], E[CC] and Pr(miss) of the *first* mission: d only scales E[T]
and E[CC] (Eq. 5/6) and Pr(miss) does not depend on it, so the indices are the same for every
mission unless a factor is a mission's length. Local derivatives, fault campaigns and the
ranking are in :mod:`safetykit.ranking`.
"""

from __future__ import annotations

import logging
import re
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, replace
from functools import partial

import numpy as np

from safetykit import fusion, model, ranking
from safetykit.errors import SpecError, UsageError
from safetykit.results import (
    FactorIndices,
    MorrisIndices,
    MorrisResult,
    OutputIndices,
    SensitivityResult,
    SobolResult,
)
from safetykit.spec import RobotSpec

log = logging.getLogger(__name__)

CONF_LEVEL, NUM_RESAMPLES = 0.95, 200
CONVERGENCE_CI = 0.05
"""Largest acceptable bootstrap CI half-width of an index [-]."""
CONVERGENCE_ABS = 0.01
"""Index moves between N/2 and N below this never count as unconverged [-]."""
CONSTANT_SPREAD = 1e-9
"""An output whose range is at most this fraction of its largest magnitude is constant."""
MIN_DIFFERING = 10
"""An output needs at least this many (and 1 %) design points off its most common value."""
QUICK_SAMPLES = 256
MORRIS_TRAJECTORIES, QUICK_MORRIS_TRAJECTORIES, MORRIS_LEVELS = 64, 16, 4
SIM_SAMPLES, QUICK_SIM_SAMPLES = 64, 16
SIM_EPISODES_PER_POINT, QUICK_SIM_EPISODES_PER_POINT = 8, 2
FAULT_EPISODES, QUICK_FAULT_EPISODES = 200, 40
LAMBDA = "correlation_lambda"
METHODS = ("sobol", "morris")

#: ``(points, factors)`` design -> ``{output: (points,)}``, NaN at unusable points; it may
#: also return ``(outputs, {output: (factors,) ST noise floors})`` (the simulator).
Evaluator = Callable[[np.ndarray], Mapping[str, np.ndarray] | tuple]


# ----------------------------------------------------------------------------- seeds
def child_seed(seed: np.random.SeedSequence | int | None, index: int) -> np.random.SeedSequence:
    """The ``index``-th independent stream of ``seed``; unlike ``spawn()`` it mutates nothing,
    so the same seed always gives the same streams."""
    seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, index))


def salib_seed(seed: np.random.SeedSequence) -> int:
    """A positive int seed for SALib (its ``seed=0`` or ``None`` falls back to global state)."""
    return int(seed.generate_state(1)[0]) or 1


def check_samples(samples, what: str = "samples") -> int:
    """``samples`` if it is a power of 2 >= 4 (a Sobol base sample), else :class:`UsageError`."""
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)):
        raise UsageError(f"{what} must be an integer power of 2, got {samples!r}")
    if samples < 4 or samples & (samples - 1):
        raise UsageError(f"{what} must be a power of 2 (the Sobol base sample N), got {samples}")
    return int(samples)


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
    keys = ("S1", "S1_conf", "ST", "ST_conf")
    indices = {
        factor: FactorIndices(
            *(float(full[k][j]) for k in keys), noise=None if noise is None else float(noise[j])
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
        Base sample N, a power of 2 (:class:`UsageError` otherwise); N (factors + 2) points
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
    shape = tuple(names), tuple(map(tuple, bounds))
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


# ----------------------------------------------------------------------------- factors
@dataclass(frozen=True)
class Factor:
    """One input of the global analysis: a sensor's sigma [m], a spec field, or lambda [-]."""

    name: str
    kind: str
    bounds: tuple[float, float]
    sensor: int | None = None
    path: str | None = None


#: Spec fields the vectorised model recomputes exactly, and the model quantity each sets.
# fmt: off
MODEL_FIELDS = {
    "body.cruise_speed": "v", "duty_cycle": "tau", "zones.red": "r_R", "zones.yellow": "r_Y",
    "environment.arena.width": "width", "environment.arena.height": "height",
    "environment.obstacles.count": "count", "environment.obstacles.density": "density",
    "environment.obstacles.side": "size", "environment.obstacles.diameter": "size",
    "environment.obstacles.mean_radius": "mu_R", "environment.obstacles.clustering_k": "k",
}
# fmt: on
_SENSOR_FIELD = re.compile(r"sensors\[(\d+)\]\.(weight|error\.bias|error\.sigma)$")
_MISSION_LENGTH = re.compile(r"missions\[(\d+)\]\.length$")
_PART = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def is_independent(fused: fusion.FusedErrors) -> bool:
    """True when the correlation matrix is the identity."""
    matrix = fused.correlation.matrix
    return bool(np.allclose(matrix, np.eye(matrix.shape[0]), rtol=0.0, atol=1e-12))


def _typed(spec: RobotSpec, path: str, value: float):
    """``value`` as an int where the spec's field is an int (the spec's ints are strict)."""
    node = spec.model_dump(by_alias=True)
    for name, index in _PART.findall(path):
        node = node[int(index)] if index else node[name]
    return int(round(value)) if isinstance(node, int) else float(value)


def _check_path(spec: RobotSpec, index: int, path: str, bounds, variant, mission) -> str:
    """Validate an extra factor's bounds; a note if it does not enter the model, else ``""``.

    Raises :class:`SpecError` for bounds that make the spec invalid, a factor that duplicates
    a sensor sigma, or a model-relevant field the vectorised model cannot vary.
    """
    key = f"sensitivity.extra_factors[{index}]"
    ends = []
    for bound in bounds:
        try:
            ends.append(spec.with_values({path: _typed(spec, path, bound)}))
        except SpecError as exc:
            raise spec.error(f"{key}.bounds", f"{path} = {bound}: {exc.message}") from None
    sensor = _SENSOR_FIELD.match(path)
    if sensor and sensor.group(2) == "error.sigma":
        raise spec.error(f"{key}.path", f"{path} is already a factor (sigma_bounds)")
    length = _MISSION_LENGTH.match(path)
    if path in MODEL_FIELDS or sensor or (length and int(length.group(1)) == mission):
        return ""
    inputs = [model.model_inputs_for_spec(s, variant, mission) for s in ends]
    if inputs[0] == inputs[1]:
        return f"{path} does not enter the model: its model indices are 0 by construction"
    raise spec.error(
        f"{key}.path",
        f"{path} changes the model inputs but is not supported as a "
        f"model factor; supported: {', '.join(MODEL_FIELDS)}, sensors[i].weight, "
        "sensors[i].error.bias, missions[i].length",
    )


def factors_for_spec(
    spec: RobotSpec,
    fused: fusion.FusedErrors,
    *,
    variant: str = "corrected",
    correlation: bool | None = None,
    extra: bool = True,
    mission: int = 0,
) -> tuple[tuple[Factor, ...], tuple[str, ...]]:
    """The global analysis' factors of a spec, and notes about them.

    Every sensor's sigma on ``sensitivity.sigma_bounds``; with ``extra`` the spec's
    ``extra_factors``; with ``correlation`` (default: when the correlation is not the
    identity) ``correlation_lambda`` on [0, 1].
    """
    sigma_bounds = tuple(map(float, spec.sensitivity.sigma_bounds))
    factors = [Factor(n, "sigma", sigma_bounds, sensor=i) for i, n in enumerate(spec.sensor_names)]
    notes = []
    for i, extra_factor in enumerate(spec.sensitivity.extra_factors if extra else ()):
        path, bounds = extra_factor.path, tuple(map(float, extra_factor.bounds))
        if note := _check_path(spec, i, path, bounds, variant, mission):
            notes.append(note)
        factors.append(Factor(path, "path", bounds, path=path))
    if correlation if correlation is not None else not is_independent(fused):
        factors.append(Factor(LAMBDA, "lambda", (0.0, 1.0)))
    names = [f.name for f in factors]
    if len(set(names)) != len(names):
        duplicate = next(n for n in names if names.count(n) > 1)
        raise spec.error("sensitivity.extra_factors", f"factor name {duplicate!r} is used twice")
    return tuple(factors), tuple(notes)


# ----------------------------------------------------------------------------- model
def fused_sigma_rows(weights, sigmas, rho, injection: str, lam) -> np.ndarray:
    """Fused sigma [m] with per-row weights ``(m, n)``, sigmas ``(m, n)`` [m] and correlation
    ``rho_lambda = (1 - lam) I + lam rho`` (``lam`` ``(m,)``); :func:`fusion.fused_sigma` at
    ``lam = 1``. The variance is linear in ``lam`` for ``cholesky``."""
    lam = np.asarray(lam, dtype=float)[..., None]
    if injection == "cholesky":
        u = weights * sigmas
        variance = (1.0 - lam[..., 0]) * np.sum(u * u, -1) + lam[..., 0] * np.sum((u @ rho) * u, -1)
    else:  # scaling: Cov = rho_l D^2 rho_l, so var = sum_i s_i^2 ((rho_l w)_i)^2
        spread = (1.0 - lam) * weights + lam * (weights @ rho)
        variance = np.sum((sigmas * spread) ** 2, -1)
    return np.sqrt(np.maximum(variance, 0.0))


def _model_state(spec: RobotSpec, mission: int, m: int) -> dict:
    obstacles = spec.environment.obstacles
    nan = float("nan")
    return {
        "d": spec.missions[mission].length_m,
        "v": spec.body.cruise_speed,
        "tau": spec.duty_cycle,
        "r_R": spec.zones.red,
        "r_Y": spec.zones.yellow,
        "width": spec.environment.arena.width,
        "height": spec.environment.arena.height,
        "count": nan if obstacles.count is None else float(obstacles.count),
        "density": nan if obstacles.density is None else obstacles.density,
        "mu_R": spec.obstacle_mean_radius,
        "k": obstacles.clustering_k,
        "weights": np.tile(spec.weights, (m, 1)),
        "biases": np.tile(spec.biases, (m, 1)),
        "sigmas": np.tile(spec.sigmas, (m, 1)),
        "lam": np.ones(m),
    }


def _apply(state: dict, factor: Factor, x: np.ndarray, mission: int) -> None:
    if factor.kind == "sigma":
        state["sigmas"][:, factor.sensor] = x
    elif factor.kind == "lambda":
        state["lam"] = x
    elif (role := MODEL_FIELDS.get(factor.path)) is not None:
        state["mu_R" if role == "size" else role] = x / 2.0 if role == "size" else x
    elif match := _SENSOR_FIELD.match(factor.path):
        state["weights" if match.group(2) == "weight" else "biases"][:, int(match.group(1))] = x
    elif (match := _MISSION_LENGTH.match(factor.path)) and int(match.group(1)) == mission:
        state["d"] = x
    # any other path does not enter the model (checked by factors_for_spec)


def model_outputs(spec, factors, X, *, variant, fused, mission: int = 0) -> model.ModelOutputs:
    """The model (Eq. 3-6) at every row of the design ``X`` ``(m, factors)``, in one call."""
    state = _model_state(spec, mission, X.shape[0])
    for j, factor in enumerate(factors):
        _apply(state, factor, np.asarray(X[:, j], dtype=float), mission)
    count_mode = spec.environment.obstacles.count is not None
    mu_O = state["count"] / (state["width"] * state["height"]) if count_mode else state["density"]
    weights = state["weights"]
    if variant == "corrected":
        with np.errstate(divide="ignore", invalid="ignore"):
            weights = weights / weights.sum(axis=1, keepdims=True)
    sigma_f = fused_sigma_rows(
        weights, state["sigmas"], fused.correlation.matrix, spec.fusion.injection, state["lam"]
    )
    inputs = model.ModelInputs(
        d=state["d"],
        v=state["v"],
        tau=state["tau"],
        mu_O=mu_O,
        mu_R=state["mu_R"],
        r_R=state["r_R"],
        r_Y=state["r_Y"],
        mu_f=np.sum(weights * state["biases"], axis=1),
        sigma_f=sigma_f,
        k=state["k"],
    )
    return model.evaluate(inputs, variant)


def model_evaluator(spec, factors, *, variant, fused, mission: int = 0) -> Evaluator:
    """E[T] [s], E[CC] [-] and Pr(miss) [-] of one mission as an :data:`Evaluator`;
    points outside the validity domain are NaN."""

    def evaluate(X: np.ndarray) -> dict[str, np.ndarray]:
        out = model_outputs(spec, factors, X, variant=variant, fused=fused, mission=mission)
        keep = lambda a: np.where(out.valid, a, np.nan)  # noqa: E731
        return {
            "expected_time": keep(out.expected_time),
            "expected_collisions": keep(out.expected_collisions),
            "p_miss": keep(out.p_miss),
        }

    return evaluate


# ----------------------------------------------------------------------------- simulator
def simulator_outputs(
    spec, X, *, stride: int, seed: int, episodes: int, workers=None, advance=None
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray | None]]:
    """Per-point mean time [s] and collisions [-] of the spec's first mission, simulated.

    ``X`` is ``(points, sensors)`` sigmas [m]. The rows ``j::stride`` go into one ``simulate``
    call, ``episodes`` episodes per row, all calls with the same seed: row ``r`` of every
    group drives the same worlds and streams, which are common random numbers for the points
    the Sobol (stride = factors + 2) and Morris (stride = factors + 1) estimators difference.
    Times include timeouts at the timeout (censored: a lower bound of the time). Also returns
    each output's ST noise floors (:func:`paired_noise`) for a Sobol design.
    """
    sim_spec = ranking.mission_subset(spec, [0])
    times, collisions = np.empty((2, X.shape[0], episodes))
    for j in range(stride):
        rows = np.arange(j, X.shape[0], stride)
        sigmas = np.repeat(X[rows], episodes, axis=0)
        result = ranking.run_simulator(sim_spec, seed=seed, episodes=sigmas.shape[0],
                                       sigmas=sigmas, workers=workers, advance=advance)  # fmt: skip
        first = result.missions[0]
        times[rows] = np.asarray(first.times_s, dtype=float).reshape(rows.size, episodes)
        collisions[rows] = np.asarray(first.collisions, dtype=float).reshape(rows.size, episodes)
    sobol = stride == X.shape[1] + 2
    outputs, noise = {}, {}
    for name, per_episode in (("expected_time", times), ("expected_collisions", collisions)):
        outputs[name] = per_episode.mean(axis=1)
        noise[name] = paired_noise(per_episode, X.shape[1]) if sobol else None
    return outputs, noise


def paired_noise(per_episode: np.ndarray, factors: int) -> np.ndarray | None:
    """What episode noise adds to each factor's Sobol ST [-], ``(factors,)``.

    ``per_episode`` is ``(points, episodes)`` in Saltelli order (stride factors + 2). Row r
    of A and of AB_i share their worlds, so the episode differences ``d = y_A - y_ABi`` vary
    about the true difference only by noise: ``mean_r Var(d) / episodes`` is the noise of a
    point-mean difference, which Jansen's ``ST_i = E[(f_A - f_ABi)^2] / (2 V)`` gains / 2V.
    ``None`` for one episode per point or point means without variance.
    """
    episodes = per_episode.shape[1]
    variance = float(np.var(per_episode.mean(axis=1)))
    if episodes < 2 or not variance > 0:
        return None
    a = per_episode[0 :: factors + 2]
    pairs = (a - per_episode[i + 1 :: factors + 2] for i in range(factors))
    return np.array([np.mean(d.var(axis=1, ddof=1)) for d in pairs]) / episodes / (2 * variance)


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


# ----------------------------------------------------------------------------- pipeline
@dataclass(frozen=True)
class Budget:
    """Design sizes: model Sobol N, Morris trajectories, simulator N (or trajectories),
    episodes per simulator point and per fault."""

    samples: int
    trajectories: int
    sim_samples: int
    episodes: int
    fault_episodes: int

    @classmethod
    def of(cls, spec: RobotSpec, quick: bool, method: str, samples=None, sim_samples=None):
        """Defaults (``quick`` or not) with the given overrides, checked to be powers of 2."""
        n = min(spec.sensitivity.samples, QUICK_SAMPLES) if quick else spec.sensitivity.samples
        n = check_samples(n if samples is None else samples, "samples")
        trajectories = QUICK_MORRIS_TRAJECTORIES if quick else MORRIS_TRAJECTORIES
        n_sim = sim_samples or (QUICK_SIM_SAMPLES if quick else SIM_SAMPLES)
        return cls(
            samples=n,
            trajectories=n if method == "morris" and samples else trajectories,
            sim_samples=check_samples(n_sim, "simulator samples"),
            episodes=QUICK_SIM_EPISODES_PER_POINT if quick else SIM_EPISODES_PER_POINT,
            fault_episodes=min(QUICK_FAULT_EPISODES if quick else FAULT_EPISODES,
                               spec.simulation.episodes),
        )  # fmt: skip

    def simulator_episodes(self, spec, fused, method: str) -> int:
        """Episodes the simulator stages run (the progress bar's total)."""
        points = self.sim_samples * (len(spec.sensors) + (2 if method == "sobol" else 1))
        return points * self.episodes + ranking.fault_runs(spec, fused) * self.fault_episodes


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


def _timed(stage_s: dict, name: str, fn, *args, **kwargs):
    start = time.perf_counter()
    value = fn(*args, **kwargs)
    stage_s[name] = round(time.perf_counter() - start, 3)
    return value


def _simulator_stage(spec, factors, budget, method, variant, fused, seed, run, stage_s):
    """The model over the simulator's factors (sensor sigmas) and the simulator itself."""
    sigma_factors = tuple(f for f in factors if f.kind == "sigma")
    like = model_evaluator(spec, sigma_factors, variant=variant, fused=fused)
    bounds = [f.bounds for f in sigma_factors]
    if method == "sobol":
        reference = sobol_analysis(spec.sensor_names, bounds, like, budget.samples,
                                   child_seed(seed, 2), target="model")  # fmt: skip
    else:
        reference = morris_analysis(spec.sensor_names, bounds, like, budget.trajectories,
                                    child_seed(seed, 2), target="model")  # fmt: skip
    simulated = _timed(stage_s, "simulator", simulator_analysis, spec, sigma_factors,
                       method=method, samples=budget.sim_samples, episodes=budget.episodes,
                       seed=child_seed(seed, 3), **run)  # fmt: skip
    return reference, simulated


def _rank(spec, primary, single, simulated, local):
    sensors = spec.sensor_names
    model_ev = ranking.model_evidence(primary, sensors)
    critical = model_ev.values if model_ev and isinstance(primary, SobolResult) else None
    evidence = [model_ev, ranking.simulator_evidence(single, simulated, sensors),
                ranking.local_evidence(local, sensors)]  # fmt: skip
    return ranking.rank_sensors(sensors, evidence, critical)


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
) -> SensitivityResult:
    """The sensitivity stage: local, Morris, Sobol (model and simulator), faults, ranking.

    ``seed`` roots every stream here (SALib designs and bootstraps, simulator seeds);
    ``with_simulation`` adds the simulator's global analysis (sensor sigmas, first mission)
    and the simulator half of the fault campaigns; ``quick`` shrinks every design (N <= 256
    on the model, 16 on the simulator, fewer episodes); ``progress(stage, total)`` ->
    ``advance(n)`` is called once, for the simulator work; ``method`` is ``sobol`` (Morris
    as the screening pass) or ``morris`` alone; ``samples`` and ``sim_samples`` override
    the Sobol base N (or Morris trajectories) of the model and the simulator: powers of 2,
    else :class:`UsageError`. Defaults: ``sensitivity.samples`` and :data:`SIM_SAMPLES`.
    """
    if method not in METHODS:
        raise UsageError(f"unknown sensitivity method {method!r}; use one of {METHODS}")
    fused, variant = fused or fusion.resolve(spec), variant or spec.model.variant
    budget, stage_s = Budget.of(spec, quick, method, samples, sim_samples), {}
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
    run = {"workers": workers, "advance": None}
    if with_simulation:
        if progress is not None:
            run["advance"] = progress("sensitivity", budget.simulator_episodes(spec, fused, method))
        reference, simulated = _simulator_stage(spec, factors, budget, method, variant, fused,
                                                seed, run, stage_s)  # fmt: skip
    fault_seed = int(child_seed(seed, 4).generate_state(1)[0]) if with_simulation else None
    single, correlated = _timed(stage_s, "faults", ranking.fault_campaigns, spec, fused, variant,
                                seed=fault_seed, episodes=budget.fault_episodes, **run)  # fmt: skip
    agreements = ()
    if with_simulation:
        agreements = ranking.agreement(reference, simulated, single, spec.sensor_names)
    entries, rule = _rank(spec, primary, single, simulated, local)
    found = tuple(dict.fromkeys([*notes, *_warnings(primary, screening, reference, simulated)]))
    for message in found:
        log.warning("%s", message)
    return SensitivityResult(
        method=method, target="simulator" if with_simulation else "model",
        samples=budget.samples, mission=0, local=local, screening=screening,
        global_model=primary, model_like_sim=reference, simulation=simulated,
        single_fault=single, correlated_fault=correlated, agreement=agreements,
        ranking=entries, ranking_rule=rule, stage_s=stage_s, warnings=found,
    )  # fmt: skip
