"""The model grid's analysis: the one fitted number, the error tables, the default-variant rule.

Everything here is fixed before the first run (docs/model-validation.md):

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
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import interpolate, optimize

MIN_COLLISIONS = 0.02
"""E[CC] errors are relative, so only points with a simulated E[CC] at least this count."""
CENSORED_LIMIT = 0.05
"""Time errors skip points where more than this share of the episodes timed out (the
simulated mean time then describes only the easier worlds; as in the paper study)."""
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
        return ApproachFit(1.0, None, 0, (), "no fitting point with a simulated E[CC] >= "
                           f"{MIN_COLLISIONS:g}: f = 1 (cruise speed)")  # fmt: skip
    sims = np.array([s for s, _ in records], dtype=float)
    curves = [interpolate.PchipInterpolator(x, np.asarray(v, float)) for _, v in records]
    scan = np.linspace(x[0], x[-1], 201)
    values = _objective(curves, sims, scan)
    best = int(np.argmin(values))
    lo, hi = scan[max(best - 1, 0)], scan[min(best + 1, scan.size - 1)]
    fraction, objective = float(scan[best]), float(values[best])
    if hi > lo:
        res = optimize.minimize_scalar(lambda f: float(_objective(curves, sims, f)[0]),
                                       bounds=(lo, hi), method="bounded")  # fmt: skip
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
    rel_cc, rel_t, outside = [], [], 0
    success_points = 0
    for o in outcomes:
        if o.point.half != half:
            continue
        pred, sim = o.predictions[variant], o.sim
        success_points += 1
        if pred.collisions is None or pred.time_s is None:
            outside += 1
        if pred.collisions is not None and sim.collisions >= MIN_COLLISIONS:
            rel_cc.append(100.0 * (pred.collisions - sim.collisions) / sim.collisions)
        timed_ok = sim.time_s is not None and sim.timeouts <= CENSORED_LIMIT * sim.episodes
        if pred.time_s is not None and timed_ok:
            rel_t.append(100.0 * (pred.time_s - sim.time_s) / sim.time_s)
    inside = None
    if any(o.predictions[variant].success is not None for o in outcomes):
        inside = sum(
            1
            for o in outcomes
            if o.point.half == half
            and o.predictions[variant].success is not None
            and o.sim.success_ci95[0] <= o.predictions[variant].success <= o.sim.success_ci95[1]
        )
    return VariantErrors(
        variant=variant, half=half, collisions_points=len(rel_cc),
        collisions_mre_pct=_mean([abs(e) for e in rel_cc]), collisions_bias_pct=_mean(rel_cc),
        time_points=len(rel_t), time_mape_pct=_mean([abs(e) for e in rel_t]),
        time_bias_pct=_mean(rel_t), outside=outside, success_points=success_points,
        success_inside=inside,
    )  # fmt: skip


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
            f"time {_pct(closest.time_mape_pct)})"
        )
    return DefaultChoice("corrected", False, DEFAULT_RULE, reason + ": not corroborated")


def _pct(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f} %"
