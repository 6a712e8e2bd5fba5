"""The model-validation grid (docs/model-validation.md): fixed before anything is fitted.

Every closed-form variant (``corrected``, ``paper``, ``calibrated``, ``persistent``) is
compared with the simulator on one fixed grid of error structures: sensor sigma x error
correlation time x sensor bias x obstacle density, both perception rules, two built-in
robots, each point a built-in spec changed by :meth:`RobotSpec.with_values`. The grid is split
into a *fitting* and a *held-out* half by :func:`split` (a seeded permutation within each
robot and perception rule, :data:`SPLIT_SEED`), written down before the first run; every
variant is reported on the held-out half. :func:`run_model_grid` simulates every point,
evaluates the variants and returns one frozen :class:`ModelGridResult`. Everything here is
fixed before the first run:

- **What is fitted.** Only the persistent variant's approach-speed fraction f (docs/model.md,
  "The persistent variant"): the approach window is traversed at ``v_cap + f (v - v_cap)``,
  v_cap the speed cap's bound for a reading at r_Y, v the cruise speed. f minimises the mean
  relative E[CC] error over the *fitting* points whose simulated E[CC] is at least
  :data:`MIN_COLLISIONS` (:func:`fit_approach_fraction`). ``calibrated`` keeps its stored
  constant (fitted by the paper study on another grid), so on this grid it is out of sample.
- **The errors** (:func:`error_tables`), per variant and half: mean relative E[CC] error
  ``|model - sim| / sim`` where the simulator's E[CC] >= :data:`MIN_COLLISIONS`; mean
  ``|time error|`` ``|model - sim| / sim`` where at most :data:`CENSORED_LIMIT` of the
  episodes timed out; success "not modelled" (no variant predicts it).
- **The default rule** (:func:`default_variant`, :data:`DEFAULT_RULE`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, replace
from itertools import product
from typing import Any

import numpy as np
from scipy import interpolate, optimize

from safetykit import model
from safetykit.judge import wilson_interval
from safetykit.model import persistence
from safetykit.paper.run import CENSORED_LIMIT, ProgressFactory, simulator_digest
from safetykit.sim import simulate
from safetykit.spec import RobotSpec, load_spec

SPLIT_SEED = 20261215
"""Seed of the split's permutation; fixed with the grid before the first run."""
EPISODES = 300
"""Simulated episodes per grid point in the full run."""
QUICK_EPISODES = 40
"""Episodes per grid point with ``--quick`` (its numbers are indicative only)."""
PERCEPTIONS = ("nearest", "fused")
CORRELATION_TIMES = (0.3, 1.0, 2.0)
"""Error correlation times [s] of every sensor (white errors give no simulated collision)."""
FRACTION_NODES = (0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0)
"""Approach-speed fractions at which the fitting points evaluate the persistent variant."""


@dataclass(frozen=True)
class RobotLevels:
    """One robot's levels: the error sigma [m] and bias [m] of every sensor, obstacle counts,
    the perception rules and the mission length [m] (its spec's first mission)."""

    sigmas: tuple[float, ...]
    biases: tuple[float, ...]
    obstacles: tuple[int, ...]
    perceptions: tuple[str, ...]
    mission_m: float


LEVELS: Mapping[str, RobotLevels] = {
    # Khepera III: b_Y = 0.06 m, 9 IR sensors, 15 boxes in 5 m x 5 m by default.
    "khepera3": RobotLevels((0.03, 0.05, 0.08), (0.0, 0.02), (10, 20), PERCEPTIONS, 3.0),
    # Pioneer 3-DX: b_Y = 0.5 m, one Kinect (one sensor: nearest and fused coincide, so only
    # nearest), 20 boxes in 25 m x 25 m by default.
    "pioneer3dx": RobotLevels((0.15, 0.3, 0.5), (0.0, 0.15), (20, 40), ("nearest",), 10.0),
}
"""The grid's levels per robot; 72 Khepera III points and 36 Pioneer 3-DX points."""


@dataclass(frozen=True)
class ModelGridPoint:
    """One point: a built-in robot with every sensor's error set, and its half of the split.

    ``half`` is ``fit`` or ``held-out`` (:func:`split`).
    """

    key: str
    robot: str
    perception: str
    sigma_m: float
    correlation_time_s: float
    bias_m: float
    obstacles: int
    mission_m: float
    half: str = ""

    def updates(self, spec: RobotSpec) -> dict[str, Any]:
        """The :meth:`RobotSpec.with_values` updates of this point for its robot's spec."""
        out: dict[str, Any] = {
            "controller.perception": self.perception,
            "environment.obstacles.count": self.obstacles,
            "missions": [{"length": self.mission_m}],
        }
        for i in range(len(spec.sensors)):
            out[f"sensors[{i}].error.sigma"] = self.sigma_m
            out[f"sensors[{i}].error.bias"] = self.bias_m
            out[f"sensors[{i}].error.correlation_time"] = self.correlation_time_s
        return out

    def spec(self, base: RobotSpec | None = None) -> RobotSpec:
        """The point's spec (``base``: the robot's built-in spec, loaded if not given)."""
        base = base or load_spec(self.robot)
        return base.with_values(self.updates(base))


def split(points: Sequence[ModelGridPoint], seed: int = SPLIT_SEED) -> tuple[ModelGridPoint, ...]:
    """The points with ``half`` set, in their order: the fixed rule of docs/model-validation.md.

    Within each stratum (robot, perception), in grid order, a permutation drawn from
    ``numpy.random.default_rng([seed, stratum index])`` puts the first ``ceil(n / 2)`` points
    in ``fit`` and the rest in ``held-out``; strata are numbered in order of first appearance.
    """
    strata: dict[tuple[str, str], list[int]] = {}
    for i, p in enumerate(points):
        strata.setdefault((p.robot, p.perception), []).append(i)
    half = [""] * len(points)
    for number, members in enumerate(strata.values()):
        order = np.random.default_rng([seed, number]).permutation(len(members))
        cut = (len(members) + 1) // 2
        for rank, j in enumerate(order):
            half[members[j]] = "fit" if rank < cut else "held-out"
    return tuple(replace(p, half=h) for p, h in zip(points, half, strict=True))


def model_grid(levels: Mapping[str, RobotLevels] | None = None) -> tuple[ModelGridPoint, ...]:
    """The full factorial grid of :data:`LEVELS` (robot, perception, sigma, correlation time,
    bias, obstacles; in that nesting order), split by :func:`split`."""
    points = []
    for robot, lv in (levels or LEVELS).items():
        for perception, sigma, t, bias, count in product(
            lv.perceptions, lv.sigmas, CORRELATION_TIMES, lv.biases, lv.obstacles
        ):
            key = f"{robot}/{perception}/s{sigma:g}/T{t:g}/b{bias:g}/n{count}"
            points.append(
                ModelGridPoint(key, robot, perception, sigma, t, bias, count, lv.mission_m)
            )
    return split(points)


# ----------------------------------------------------------------------------- results
@dataclass(frozen=True)
class SimValues:
    """The simulator at one point: mean red-zone entries per mission and its 95 % CI, the mean
    time of the episodes that arrived [s] and its CI, the success rate and its Wilson CI."""

    collisions: float
    collisions_ci95: tuple[float, float]
    time_s: float | None
    time_ci95: tuple[float, float] | None
    success_rate: float
    success_ci95: tuple[float, float]
    timeouts: int
    episodes: int


@dataclass(frozen=True)
class Prediction:
    """One variant at one point: E[T] [s], E[CC] [-] (``None`` outside its domain), success
    rate (``None``: not modelled)."""

    time_s: float | None
    collisions: float | None
    success: float | None = None


@dataclass(frozen=True)
class PointOutcome:
    """One point's simulator values, every variant's prediction and, for the fitting points
    the fit uses, the persistent variant's E[CC] at :data:`FRACTION_NODES`."""

    point: ModelGridPoint
    sim: SimValues
    predictions: Mapping[str, Prediction]
    nodes: tuple[float, ...] = ()


@dataclass(frozen=True)
class ModelGridResult:
    """A run of the model grid: outcomes, the fit, the error tables, the default rule's
    outcome and the provenance (``simulator_digest`` of :func:`safetykit.paper.run.
    simulator_digest`). ``fit`` is an :class:`ApproachFit`, ``errors`` a tuple of
    :class:`VariantErrors`, ``default`` a :class:`DefaultChoice`."""

    outcomes: tuple[PointOutcome, ...]
    fit: Any
    errors: tuple[Any, ...]
    default: Any
    episodes: int
    seed: int
    quick: bool
    wall_s: float
    started: str
    simulator_digest: str
    command: str = ""


# ----------------------------------------------------------------------------- evaluation
def simulate_point(spec: RobotSpec, *, seed: int, episodes: int, workers: int | None) -> SimValues:
    """:class:`SimValues` of the spec's first mission (``episodes`` episodes, ``seed``)."""
    m = simulate(
        spec, seed=seed, episodes=episodes, workers=workers, keep_trajectories=0, missions=(0,)
    ).missions[0]
    return SimValues(
        collisions=float(m.collisions_mean),
        collisions_ci95=(float(m.collisions_ci95[0]), float(m.collisions_ci95[1])),
        time_s=None if m.time_mean_s is None else float(m.time_mean_s),
        time_ci95=None if m.time_ci95 is None else (float(m.time_ci95[0]), float(m.time_ci95[1])),
        success_rate=float(m.success_rate),
        success_ci95=wilson_interval(m.successes, m.episodes),
        timeouts=int(m.timeouts),
        episodes=int(m.episodes),
    )


def closed_forms(spec: RobotSpec) -> dict[str, Prediction]:
    """``corrected``, ``paper`` and ``calibrated`` (its stored constant) at the spec's first
    mission."""
    out = {}
    for variant in ("corrected", "paper", "calibrated"):
        m = model.model_for_spec(spec, variant).missions[0]
        out[variant] = Prediction(m.expected_time_s, m.expected_collisions)
    return out


def persistent_at(spec: RobotSpec, fractions: Sequence[float]) -> list[Prediction]:
    """The persistent variant at approach-speed fractions (docs/model.md): E[T] and E[CC];
    ``None`` outside its validity domain. Success is not modelled."""
    done: dict[float, Prediction] = {}  # fractions that give the same speed share one value
    for f in fractions:
        speed = persistence.approach_speed_for_spec(spec, f)
        if speed not in done:
            m = persistence.evaluate_spec(spec, 0, approach_speed=speed)
            ok = m.valid
            done[speed] = Prediction(
                m.expected_time if ok else None, m.expected_collisions if ok else None
            )
    return [done[persistence.approach_speed_for_spec(spec, f)] for f in fractions]


def _persistent_task(args: tuple[RobotSpec, tuple[float, ...]]) -> list[Prediction]:
    return persistent_at(*args)


def _map_persistent(tasks, workers: int | None) -> list[list[Prediction]]:
    """:func:`persistent_at` of every ``(spec, fractions)``, on ``workers`` processes."""
    if not tasks:
        return []
    if workers is not None and workers <= 1:
        return [persistent_at(*t) for t in tasks]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(_persistent_task, tasks))


def fit_on_fitting_half(points, sims, evaluate) -> tuple[Any, dict[int, list[Prediction]]]:
    """Fit the approach-speed fraction from the fitting half alone.

    ``evaluate(indices)`` returns, per index, the persistent variant's :class:`Prediction` at
    :data:`FRACTION_NODES`; it is called only for the fitting points the fit scores
    (:func:`fit_scores`), so no held-out value (model or simulator) reaches the fit.
    Returns the :class:`ApproachFit` and the node predictions by index.
    """
    scored = [i for i, p in enumerate(points) if fit_scores(p, sims[i])]
    values = evaluate(scored) if scored else []
    nodes = dict(zip(scored, values, strict=True))
    records = [(sims[i].collisions, [v.collisions or 0.0 for v in nodes[i]]) for i in scored]
    return fit_approach_fraction(records, FRACTION_NODES), nodes


def run_model_grid(
    points: Sequence[ModelGridPoint] | None = None,
    *,
    seed: int = 0,
    episodes: int = EPISODES,
    quick: bool = False,
    workers: int | None = 2,
    progress: ProgressFactory | None = None,
    command: str = "",
) -> ModelGridResult:
    """Simulate every point, fit on the fitting half, report on the held-out half.

    Order of work: simulate every point; evaluate the persistent variant at
    :data:`FRACTION_NODES` on the fitting points whose simulated E[CC] is at least
    :data:`MIN_COLLISIONS` (the points the fit scores); fit the approach-speed fraction on
    them (:func:`fit_approach_fraction`); evaluate every variant, the persistent one at the
    fitted fraction and at cruise speed, at every point; tabulate the errors per half and
    apply the default rule. ``workers`` processes simulate and evaluate the persistent variant.
    """
    start = time.time()
    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(start))
    points = tuple(points if points is not None else model_grid())
    bases = {robot: load_spec(robot) for robot in sorted({p.robot for p in points})}
    specs = [p.spec(bases[p.robot]) for p in points]
    advance = progress("model grid", 3 * len(points)) if progress else None
    sims = []
    for spec in specs:
        sims.append(simulate_point(spec, seed=seed, episodes=episodes, workers=workers))
        if advance:
            advance(1)

    def at_nodes(indices):
        return _map_persistent([(specs[i], FRACTION_NODES) for i in indices], workers)

    fit, nodes = fit_on_fitting_half(points, sims, at_nodes)
    if advance:
        advance(len(points))
    # the cruise window (f = 1, the last node) is known at the scored points: not again
    wanted = [(fit.fraction,) if i in nodes else (fit.fraction, 1.0) for i in range(len(specs))]
    finals = _map_persistent(list(zip(specs, wanted, strict=True)), workers)
    outcomes = []
    for i, p in enumerate(points):
        predictions = closed_forms(specs[i])
        cruise = nodes[i][-1] if i in nodes else finals[i][1]
        predictions["persistent"], predictions["persistent, cruise window"] = finals[i][0], cruise
        at = tuple(v.collisions or 0.0 for v in nodes.get(i, ()))
        outcomes.append(PointOutcome(p, sims[i], predictions, at))
    if advance:
        advance(len(points))
    errors = error_tables(outcomes)
    return ModelGridResult(
        outcomes=tuple(outcomes),
        fit=fit,
        errors=errors,
        default=default_variant(errors),
        episodes=episodes,
        seed=seed,
        quick=quick,
        wall_s=round(time.time() - start, 1),
        started=started,
        simulator_digest=simulator_digest(),
        command=command,
    )


MIN_COLLISIONS = 0.02
"""E[CC] errors are relative, so only points with a simulated E[CC] at least this count."""
GOAL_COLLISIONS_PCT = 25.0
GOAL_TIME_PCT = 10.0
CANDIDATES = ("corrected", "paper", "calibrated", "persistent")
"""The variants the default rule chooses from (``persistent, cruise window`` is a reference)."""
VARIANTS = (*CANDIDATES, "persistent, cruise window")
DEFAULT_RULE = (
    "the default variant is the candidate (corrected, paper, calibrated, persistent) that "
    f"meets both goals on the held-out half (mean relative E[CC] error < {GOAL_COLLISIONS_PCT:g}"
    f" % where the simulator's E[CC] >= {MIN_COLLISIONS:g}, mean |time error| < "
    f"{GOAL_TIME_PCT:g} %) with the lowest held-out E[CC] error; if none meets them, "
    "corrected stays the default and the model is not corroborated by the simulator"
)
"""Stated in code and docs/model-validation.md before the first run."""


@dataclass(frozen=True)
class ApproachFit:
    """The fitted approach-speed fraction: ``fraction`` in [0, 1], the objective (mean relative
    E[CC] error over the ``points`` scored fitting points) there and at every node [%]."""

    fraction: float
    objective_pct: float | None
    points: int
    node_objective_pct: tuple[float, ...]
    note: str


@dataclass(frozen=True)
class VariantErrors:
    """One variant's errors on one half (``fit`` or ``held-out``).

    ``collisions_*``: over the points with simulated E[CC] >= :data:`MIN_COLLISIONS`, the mean
    relative error and its signed mean [%]; ``time_*``: over the points with at most
    :data:`CENSORED_LIMIT` timeouts, the mean |time error| and signed mean [%]; ``outside``:
    points where the variant is outside its validity domain; ``success_inside``: points whose
    success CI holds the prediction (``None``: not modelled).
    """

    variant: str
    half: str
    collisions_points: int
    collisions_mre_pct: float | None
    collisions_bias_pct: float | None
    time_points: int
    time_mape_pct: float | None
    time_bias_pct: float | None
    outside: int
    success_points: int
    success_inside: int | None

    @property
    def meets_goals(self) -> bool:
        """Both goals met (a goal without points is not met)."""
        c, t = self.collisions_mre_pct, self.time_mape_pct
        return c is not None and t is not None and c < GOAL_COLLISIONS_PCT and t < GOAL_TIME_PCT


@dataclass(frozen=True)
class DefaultChoice:
    """The default rule's outcome: the ``variant``, whether the model is ``corroborated`` (a
    candidate met the goals), the rule and the reason in words."""

    variant: str
    corroborated: bool
    rule: str
    reason: str


# ----------------------------------------------------------------------------- the fit
def fit_scores(point, sim) -> bool:
    """Whether a point enters the fit: a fitting point with simulated E[CC] >= the floor."""
    return point.half == "fit" and sim.collisions >= MIN_COLLISIONS


def _objective(curves, sims: np.ndarray, f) -> np.ndarray:
    """Mean relative E[CC] error [%] at fractions ``f`` (array)."""
    f = np.atleast_1d(np.asarray(f, dtype=float))
    model = np.array([np.maximum(c(f), 0.0) for c in curves])  # (points, len(f))
    return 100.0 * np.mean(np.abs(model - sims[:, None]) / sims[:, None], axis=0)


def fit_approach_fraction(
    records: Sequence[tuple[float, Sequence[float]]], nodes: Sequence[float]
) -> ApproachFit:
    """Fit f in [0, 1] minimising the mean relative E[CC] error over ``records``.

    ``records`` holds ``(simulated E[CC], persistent E[CC] at each of nodes)`` of the scored
    fitting points; between nodes each point's E[CC] is its monotone cubic interpolant
    (:class:`scipy.interpolate.PchipInterpolator`). The objective is scanned on 201 fractions
    and refined by :func:`scipy.optimize.minimize_scalar` (bounded) around the best one. No
    record: f = 1 (the cruise speed, the variant before the fit).
    """
    x = np.asarray(nodes, dtype=float)
    if not records:
        note = f"no fitting point with a simulated E[CC] >= {MIN_COLLISIONS:g}"
        return ApproachFit(1.0, None, 0, (), f"{note}: f = 1 (cruise speed)")
    sims = np.array([s for s, _ in records], dtype=float)
    curves = [interpolate.PchipInterpolator(x, np.asarray(v, float)) for _, v in records]
    scan = np.linspace(x[0], x[-1], 201)
    values = _objective(curves, sims, scan)
    best = int(np.argmin(values))
    lo, hi = scan[max(best - 1, 0)], scan[min(best + 1, scan.size - 1)]
    fraction, objective = float(scan[best]), float(values[best])
    if hi > lo:
        res = optimize.minimize_scalar(
            lambda f: float(_objective(curves, sims, f)[0]), bounds=(lo, hi), method="bounded"
        )
        if res.fun < objective:
            fraction, objective = float(res.x), float(res.fun)
    at_nodes = tuple(float(v) for v in _objective(curves, sims, x))
    note = (
        f"f = {fraction:.3f} from {len(records)} fitting points (mean relative E[CC] error "
        f"{objective:.1f} % there; at the nodes {', '.join(f'{v:.0f}' for v in at_nodes)} %)"
    )
    return ApproachFit(fraction, objective, len(records), at_nodes, note)


# ----------------------------------------------------------------------------- errors
def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def variant_errors(outcomes, variant: str, half: str) -> VariantErrors:
    """:class:`VariantErrors` of one variant over the outcomes of one half."""
    mine = [o for o in outcomes if o.point.half == half]
    rel_cc, rel_t, outside = [], [], 0
    for o in mine:
        pred, sim = o.predictions[variant], o.sim
        if pred.collisions is None or pred.time_s is None:
            outside += 1
        if pred.collisions is not None and sim.collisions >= MIN_COLLISIONS:
            rel_cc.append(100.0 * (pred.collisions - sim.collisions) / sim.collisions)
        timed_ok = sim.time_s is not None and sim.timeouts <= CENSORED_LIMIT * sim.episodes
        if pred.time_s is not None and timed_ok:
            rel_t.append(100.0 * (pred.time_s - sim.time_s) / sim.time_s)
    inside = None
    if any(o.predictions[variant].success is not None for o in outcomes):
        ci_and_model = [(o.sim.success_ci95, o.predictions[variant].success) for o in mine]
        inside = sum(s is not None and lo <= s <= hi for (lo, hi), s in ci_and_model)
    return VariantErrors(
        variant=variant,
        half=half,
        collisions_points=len(rel_cc),
        collisions_mre_pct=_mean([abs(e) for e in rel_cc]),
        collisions_bias_pct=_mean(rel_cc),
        time_points=len(rel_t),
        time_mape_pct=_mean([abs(e) for e in rel_t]),
        time_bias_pct=_mean(rel_t),
        outside=outside,
        success_points=len(mine),
        success_inside=inside,
    )


def error_tables(outcomes, variants: Sequence[str] = VARIANTS) -> tuple[VariantErrors, ...]:
    """Every variant's errors on the held-out half, then on the fitting half (in sample)."""
    present = [v for v in variants if outcomes and v in outcomes[0].predictions]
    return tuple(variant_errors(outcomes, v, half) for half in ("held-out", "fit") for v in present)


def stratum_errors(outcomes, half: str = "held-out") -> dict[str, tuple[VariantErrors, ...]]:
    """:func:`error_tables` of one half per stratum ``robot/perception`` (for reading)."""
    strata: dict[str, list] = {}
    for o in outcomes:
        strata.setdefault(f"{o.point.robot}/{o.point.perception}", []).append(o)
    return {
        name: tuple(e for e in error_tables(mine) if e.half == half)
        for name, mine in strata.items()
    }


def success_holds_one(outcomes, half: str = "held-out") -> tuple[int, int]:
    """``(points whose simulated success CI contains 1, points)`` on a half: how often the
    closed forms' implicit assumption (every mission arrives) is consistent."""
    mine = [o for o in outcomes if o.point.half == half]
    return sum(o.sim.success_ci95[1] >= 1.0 for o in mine), len(mine)


def default_variant(errors: Sequence[VariantErrors]) -> DefaultChoice:
    """Apply :data:`DEFAULT_RULE` to the held-out errors."""
    held = [e for e in errors if e.half == "held-out" and e.variant in CANDIDATES]
    passing = sorted(
        (e for e in held if e.meets_goals), key=lambda e: e.collisions_mre_pct or math.inf
    )
    if passing:
        best = passing[0]
        reason = (
            f"{best.variant} meets both goals on the held-out half (E[CC] "
            f"{best.collisions_mre_pct:.1f} %, time {best.time_mape_pct:.1f} %)"
        )
        return DefaultChoice(best.variant, True, DEFAULT_RULE, reason)
    scored = [e for e in held if e.collisions_mre_pct is not None]
    closest = min(scored, key=lambda e: e.collisions_mre_pct or math.inf, default=None)
    reason = "no candidate meets both goals on the held-out half"
    if closest is not None:
        reason += (
            f" (lowest E[CC] error: {closest.variant}, {closest.collisions_mre_pct:.1f} %, "
            f"time {pct(closest.time_mape_pct, ' %')})"
        )
    return DefaultChoice("corrected", False, DEFAULT_RULE, reason + ": not corroborated")


def pct(value: float | None, unit: str = "") -> str:
    """A percentage to one decimal (``unit`` after it), ``-`` when missing."""
    return "-" if value is None else f"{value:.1f}{unit}"
