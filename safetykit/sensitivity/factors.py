"""The factors of the global analysis, its design sizes and its vectorised evaluators.

The factors are every sensor's sigma on ``sensitivity.sigma_bounds``, the spec's
``extra_factors`` (dotted spec paths) and, when the correlation is not independent,
``correlation_lambda`` on [0, 1], which scales the off-diagonal correlation:
``rho_lambda = (1 - lambda) I + lambda rho``. :func:`model_evaluator` turns the model into
an :data:`Evaluator` for :mod:`safetykit.sensitivity.analysis`; :class:`Budget` holds the
design sizes of its stage, :func:`child_seed` the seed streams of every design.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from safetykit import model
from safetykit.errors import OptionError, SpecError
from safetykit.model import fusion, persistence
from safetykit.spec import RobotSpec

QUICK_SAMPLES = 256
MORRIS_TRAJECTORIES, QUICK_MORRIS_TRAJECTORIES = 64, 16
SIM_SAMPLES, QUICK_SIM_SAMPLES = 64, 16
FAULT_EPISODES, QUICK_FAULT_EPISODES = 200, 40
LAMBDA = "correlation_lambda"
MIN_DIFFERING = 10
"""An output needs at least this many (and 1 %) design points off its most common value."""

#: ``(points, factors)`` design -> ``{output: (points,)}``, NaN at unusable points.
Evaluator = Callable[[np.ndarray], Mapping[str, np.ndarray]]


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
MODEL_FIELDS = {
    "body.cruise_speed": "v",
    "duty_cycle": "tau",
    "zones.red": "r_R",
    "zones.yellow": "r_Y",
    "environment.arena.width": "width",
    "environment.arena.height": "height",
    "environment.obstacles.count": "count",
    "environment.obstacles.density": "density",
    "environment.obstacles.side": "size",
    "environment.obstacles.diameter": "size",
    "environment.obstacles.mean_radius": "mu_R",
    "environment.obstacles.clustering_k": "k",
}
_SENSOR_FIELD = re.compile(r"sensors\[(\d+)\]\.(weight|error\.bias|error\.sigma)$")
_MISSION_LENGTH = re.compile(r"missions\[(\d+)\]\.length$")
_PART = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def is_independent(fused: fusion.FusedErrors) -> bool:
    """True when the correlation matrix is the identity."""
    matrix = fused.correlation.matrix
    return bool(np.allclose(matrix, np.eye(matrix.shape[0]), rtol=0.0, atol=1e-12))


def typed_value(spec: RobotSpec, path: str, value: float):
    """``value`` as an int where the spec's field is an int (the spec's ints are strict)."""
    node: Any = spec.model_dump(by_alias=True)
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
            ends.append(spec.with_values({path: typed_value(spec, path, bound)}))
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
    """The global analysis' factors of a spec, and notes about them: every sensor's sigma on
    ``sensitivity.sigma_bounds``; with ``extra`` the spec's ``extra_factors``; with
    ``correlation`` (default: when the correlation is not the identity) ``correlation_lambda``
    on [0, 1]."""
    low, high = spec.sensitivity.sigma_bounds
    sigma_bounds = (float(low), float(high))
    factors = [Factor(n, "sigma", sigma_bounds, sensor=i) for i, n in enumerate(spec.sensor_names)]
    notes = []
    for i, extra_factor in enumerate(spec.sensitivity.extra_factors if extra else ()):
        path, (low, high) = extra_factor.path, extra_factor.bounds
        bounds = (float(low), float(high))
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
    elif factor.path is None:  # every other kind is "path", which always has one
        raise ValueError(f"factor {factor.name!r} of kind {factor.kind!r} has no path")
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
    if variant != "paper":  # the paper variant uses the weights as printed (docs/model.md)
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
        ar_coefficient=persistence.fused_ar_coefficient(spec, fused),
    )
    return model.evaluate(inputs, variant)


def model_evaluator(spec, factors, *, variant, fused, mission: int = 0) -> Evaluator:
    """E[T] [s], E[CC] [-] and Pr(miss) [-] of one mission as an :data:`Evaluator`;
    points outside the validity domain are NaN."""

    def evaluate(X: np.ndarray) -> dict[str, np.ndarray]:
        out = model_outputs(spec, factors, X, variant=variant, fused=fused, mission=mission)
        names = ("expected_time", "expected_collisions", "p_miss")
        return {name: np.where(out.valid, getattr(out, name), np.nan) for name in names}

    return evaluate


# ----------------------------------------------------------------------------- design
def rare_events(y: np.ndarray, points: str, verdict: str) -> str:
    """Why the design's outputs ``y`` are too few events for indices (fewer than
    :data:`MIN_DIFFERING`, and 1 %, of its ``points`` off the most common value), or ``""``."""
    values, counts = np.unique(y, return_counts=True)
    differ = y.size - int(counts.max())
    if differ < max(MIN_DIFFERING, 0.01 * y.size):
        return (
            f"only {differ} of {y.size} {points} differ from the most common value "
            f"{values[np.argmax(counts)]:.4g} (rare events): {verdict}"
        )
    return ""


def child_seed(seed: np.random.SeedSequence | int | None, index: int) -> np.random.SeedSequence:
    """The ``index``-th independent stream of ``seed``; unlike ``spawn()`` it mutates nothing,
    so the same seed always gives the same streams."""
    seq = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    return np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, index))


def check_samples(samples, what: str = "samples") -> int:
    """``samples`` if it is a power of 2 >= 4 (a Sobol base sample), else :class:`OptionError`."""
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)):
        raise OptionError(f"{what} must be an integer power of 2, got {samples!r}")
    if samples < 4 or samples & (samples - 1):
        raise OptionError(f"{what} must be a power of 2 (the Sobol base sample N), got {samples}")
    return int(samples)


@dataclass(frozen=True)
class Budget:
    """Design sizes: model Sobol N, Morris trajectories, simulator N and episodes per fault."""

    samples: int
    trajectories: int
    sim_samples: int
    fault_episodes: int

    @classmethod
    def of(cls, spec: RobotSpec, quick: bool, method: str, samples=None, sim_samples=None):
        """Defaults (``quick`` or not) with the given overrides, checked to be powers of 2."""
        n = min(spec.sensitivity.samples, QUICK_SAMPLES) if quick else spec.sensitivity.samples
        n = check_samples(n if samples is None else samples, "samples")
        trajectories = QUICK_MORRIS_TRAJECTORIES if quick else MORRIS_TRAJECTORIES
        n_sim = sim_samples or (QUICK_SIM_SAMPLES if quick else SIM_SAMPLES)
        fault_episodes = QUICK_FAULT_EPISODES if quick else FAULT_EPISODES
        return cls(
            samples=n,
            trajectories=n if method == "morris" and samples else trajectories,
            sim_samples=check_samples(n_sim, "simulator samples"),
            fault_episodes=min(fault_episodes, spec.simulation.episodes),
        )
