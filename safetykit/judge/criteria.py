"""Acceptance criteria, three-valued: each metric judged per mission and source on both bounds.

One :class:`~safetykit.results.CriterionResult` per criterion, mission and source
(docs/results.md, ``criteria``). Every row gets two one-sided bounds at the criterion's
confidence ``c``: the *conservative* one (``bound``: the upper bound for a ``max``
criterion, the lower for a ``min``) and the *opposite* one. Its ``status`` is

- ``pass`` when the conservative bound meets the limit,
- ``fail`` when the opposite bound violates it (for ``max`` at ``c``: the lower bound at
  ``c`` lies above the limit, so the metric exceeds the limit with confidence ``c``),
- ``inconclusive`` otherwise: the evidence neither passes nor fails, and so is every row
  that could not be evaluated (the simulator switched off, the model out of its domain).

The model is a point value: both bounds are its value, so its rows pass or fail by value.
The simulator's bounds, per metric:

- ``success_rate``: exact Clopper-Pearson bounds of the binomial proportion.
- ``collisions_per_km``: burst-aware bounds (collisions come in bursts: one contact episode
  makes several red-zone entries). The episodes are the independent units: the rate is
  ``P(an episode collides) x E[collisions | it collides] / km``, bounded by the product of
  the Clopper-Pearson bounds of the colliding episodes and the t bounds of the mean burst
  size, each at ``1 - (1 - c) / 2`` (Bonferroni). Without a collision the upper bound is the
  Clopper-Pearson bound at ``c`` of colliding episodes, one collision each (the rule of three
  on episodes, ``3 / (n d)`` per km): no burst was seen to size.
- ``time_overhead``: percentile bootstrap bounds of the mean. A timed-out episode's time is
  censored at the timeout (the simulator stops it there): the row then judges the mean time
  restricted to the timeout (``E[min(T, timeout)]``, the restricted mean of a Kaplan-Meier
  curve censored at the timeout, whose nonparametric estimate is the mean of the capped
  times), a lower bound of the mean time to arrive; ``censored`` counts those episodes and
  the note says so. A ``max`` row passes on censored data only where that restricted
  bound meets the limit; its opposite (lower) bound is a valid lower bound of the
  unrestricted mean too, so a fail stands. Whether missions arrive at all is the
  ``success_rate`` criterion's question.

Rare-event evidence (docs/rare-events.md, "Criteria"): each ``collisions_per_km`` row has
one estimator, chosen before the run by its criterion: ``method: rare_event`` plans the
rare-event estimate (subset simulation or importance sampling) of its mission, and the row
is judged on it, the lognormal one-sided bounds of the collision probability (Student t
quantiles for the estimated CoV) at the criterion's confidence times ``E[collisions |
collision] / km``, whenever that estimate met its own validity checks (converged, with a
conditional collision count); otherwise, and for ``method: crude``, on the crude bounds.
The other estimate, where there is one (``--rare-event`` runs it for a crude criterion), is
a check only: its interval is in the note, which says ``DISAGREE`` where the two intervals
do not overlap. Never the smaller of the two: picking the tighter of two bounds after seeing
both under-covers.

An inconclusive simulator row gets ``episodes_needed``: the smallest number of episodes per
mission of a fresh run (judged alone: another seed) at which the row passes with probability
:data:`POWER` (80 %) if the true value were the criterion's :func:`alternative` (half the
limit of a ``max`` criterion; for a ``min`` one the midpoint of the limit and the best
value), computed from the row's own bound: exact binomial sums for success and for the
colliding episodes (the bursts keeping the observed mean and spread), the normal form of
the bootstrap for a mean (the observed spread kept); :func:`smallest_powered_n` over
:func:`success_power_at`, :func:`collision_power_at` and :func:`mean_power_at`. ``None``
when no number of episodes reaches the power (the alternative on the limit, or beyond
:data:`MAX_EPISODES_NEEDED`) or the row was not evaluated.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Iterable
from dataclasses import replace

import numpy as np
from scipy import special, stats

from safetykit.judge.intervals import (
    burst_mean_bounds,
    burst_rate_bounds,
    clopper_pearson_lower,
    clopper_pearson_upper,
)
from safetykit.rare.subset import lognormal_bounds
from safetykit.results import CriterionResult, MissionSimulation, ModelResult, verdict_of
from safetykit.results.criteria import MODEL_METRICS, SIMULATION_METRICS, Status
from safetykit.results.validation import ValidationResult
from safetykit.spec import Criterion, RobotSpec
from safetykit.spec.config import IMPACT_METRIC

BOOTSTRAP_RESAMPLES = 2000
#: Beyond this many episodes per mission ``episodes_needed`` is ``None`` (more episodes
#: than any campaign runs: the planning value is, for practical purposes, on the limit).
MAX_EPISODES_NEEDED = 10**9
#: docs/cli.md, "Exit codes": of a verdict.
EXIT_CODES = {"pass": 0, "none": 0, "fail": 1, "inconclusive": 4}

#: The probability that a fresh run of ``n`` episodes per mission passes the row.
PowerAt = Callable[[int], float]
#: A row's ``episodes_needed``, computed when asked (only inconclusive rows ask).
Plan = Callable[[], int | None]
#: The power ``episodes_needed`` plans for (docs/results.md, "Episodes needed").
POWER = 0.8
#: The simulator metrics a dose-response level is judged on: every one but impact speed,
#: whose fail is one counterexample, which on a level's few paired episodes says nothing
#: about the fault (the nominal robot makes them too; docs/results.md, "Impact speed").
DOSE_METRICS = tuple(m for m in SIMULATION_METRICS if m != IMPACT_METRIC)


# ----------------------------------------------------------------------------- status rules
def meets(kind: str, limit: float, x: float) -> bool:
    """Whether ``x`` satisfies a ``max`` (``x <= limit``) or ``min`` (``x >= limit``) limit."""
    return x <= limit if kind == "max" else x >= limit


def passes(kind: str, limit: float, bound: float | None) -> bool:
    """Whether a conservative bound meets a ``max`` or ``min`` limit (``None``: no)."""
    return bound is not None and not math.isnan(bound) and meets(kind, limit, bound)


def ends(kind: str, lower: float | None, upper: float | None) -> tuple[float | None, float | None]:
    """``(conservative, opposite)`` of a one-sided pair: the upper bound first for ``max``."""
    return (upper, lower) if kind == "max" else (lower, upper)


def status_of(kind: str, limit: float, bound: float | None, opposite: float | None) -> Status:
    """``pass`` if ``bound`` meets the limit, ``fail`` if ``opposite`` strictly violates it,
    else ``inconclusive``. A missing (``None`` or NaN) bound decides nothing: without a
    conservative bound a row cannot pass (an ``impact_speed_mps`` row on too few episodes),
    without an opposite one it cannot fail."""
    if bound is not None and not math.isnan(bound) and meets(kind, limit, bound):
        return "pass"
    if opposite is not None and not math.isnan(opposite) and not meets(kind, limit, opposite):
        return "fail"
    return "inconclusive"


def _bootstrap_bounds(
    samples: np.ndarray, confidence: float, rng: np.random.Generator
) -> tuple[float, float]:
    """One-sided percentile bootstrap lower and upper bounds of the mean at ``confidence``
    (scipy.stats.bootstrap; both read from the same bootstrap distribution)."""
    if samples.size < 2 or np.all(samples == samples[0]):
        mean = float(samples.mean()) if samples.size else float("nan")
        return mean, mean
    result = stats.bootstrap(
        (samples,),
        np.mean,
        confidence_level=confidence,
        alternative="less",
        method="percentile",
        n_resamples=BOOTSTRAP_RESAMPLES,
        rng=rng,
    )
    lower = float(stats.quantile(result.bootstrap_distribution, 1 - confidence))
    return lower, float(result.confidence_interval.high)


# ----------------------------------------------------------------------------- planning
def alternative(metric: str, kind: str, limit: float) -> float:
    """The true value ``episodes_needed`` plans for (docs/results.md, "Episodes needed"):
    half the limit of a ``max`` criterion; for a ``min`` criterion the midpoint of the limit
    and the best value (1 for ``success_rate``; twice the limit for another metric, the
    mirror of half the limit)."""
    if kind == "max":
        return limit / 2.0
    return (limit + 1.0) / 2.0 if metric == "success_rate" else 2.0 * limit


def _binomial_power(n: int, p: float, passing: Callable[[np.ndarray, int], np.ndarray]) -> float:
    """``P(passing(K, n))`` for ``K ~ Binomial(n, p)``: the exact sum over every ``k`` with
    probability above 1e-12 on either tail (the rest cannot move the power's second digit)."""
    p = min(max(p, 0.0), 1.0)
    # Ten standard deviations and five counts either side hold all but < 1e-12 of the mass
    # (the Poisson-like right tail of a small mean included); cheaper than binom.ppf.
    mean, sd = n * p, math.sqrt(n * p * (1.0 - p))
    lo = max(int(mean - 10.0 * sd) - 5, 0)
    hi = min(int(mean + 10.0 * sd) + 5, n)
    k = np.arange(lo, hi + 1)
    # The pmf from log-gamma ufuncs: the same numbers as stats.binom.pmf without its
    # per-call argument checks, which dominate inside a search of many sums.
    if p in (0.0, 1.0):
        pmf = (k == (0 if p == 0.0 else n)).astype(float)
    else:
        log = special.gammaln(n + 1) - special.gammaln(k + 1) - special.gammaln(n - k + 1)
        pmf = np.exp(log + k * math.log(p) + (n - k) * math.log1p(-p))
    return float(np.sum(pmf * passing(k, n)))


def _cp_lower(k: np.ndarray, n: int, confidence: float) -> np.ndarray:
    """:func:`clopper_pearson_lower` of an array of counts (the beta quantile as
    ``betaincinv``, the inverse it is)."""
    with np.errstate(invalid="ignore"):
        return np.where(k <= 0, 0.0, special.betaincinv(k, n - k + 1, 1 - confidence))


def _cp_upper(k: np.ndarray, n: int, confidence: float) -> np.ndarray:
    """:func:`clopper_pearson_upper` of an array of counts."""
    with np.errstate(invalid="ignore"):
        return np.where(k >= n, 1.0, special.betaincinv(k + 1, n - k, confidence))


def success_power_at(kind: str, limit: float, confidence: float, truth: float) -> PowerAt:
    """The probability that the Clopper-Pearson conservative bound of ``n`` episodes meets
    the limit when the true success rate is ``truth``: an exact binomial sum."""

    def passing(k: np.ndarray, n: int) -> np.ndarray:
        if kind == "min":
            return _cp_lower(k, n, confidence) >= limit
        return _cp_upper(k, n, confidence) <= limit

    return lambda n: _binomial_power(n, truth, passing)


def collision_power_at(
    kind: str,
    limit: float,
    confidence: float,
    truth_per_km: float,
    length_m: float,
    burst_mean: float,
    burst_sd: float,
) -> PowerAt:
    """The probability that the burst-aware conservative bound (:func:`burst_rate_bounds`)
    of ``n`` episodes meets the limit when the true rate is ``truth_per_km``, the bursts
    having the observed mean and spread: colliding episodes ``K ~ Binomial(n, truth d /
    burst_mean)``, summed exactly over ``k``; the burst-size bounds at ``k`` colliding
    episodes are the t bounds with the observed mean and spread (:func:`burst_mean_bounds`)."""
    km = length_m / 1000.0
    each = 1.0 - (1.0 - confidence) / 2.0
    p = truth_per_km * km / burst_mean

    def passing(k: np.ndarray, n: int) -> np.ndarray:
        kk = np.maximum(k, 2)
        half = special.stdtrit(kk - 1, each) * burst_sd / np.sqrt(kk)
        half = np.where(k >= 2, half, 0.0)
        if kind == "max":
            rate = np.where(
                k <= 0,
                _cp_upper(k, n, confidence),
                _cp_upper(k, n, each) * (burst_mean + half),
            )
            return rate / km <= limit
        low = _cp_lower(k, n, each) * np.where(k >= 1, np.maximum(1.0, burst_mean - half), 1.0)
        return low / km >= limit

    return lambda n: _binomial_power(n, p, passing)


def mean_power_at(kind: str, limit: float, confidence: float, truth: float, sd: float) -> PowerAt:
    """The probability that the bound of a mean of ``n`` episodes, in the normal form of the
    bootstrap (``mean +/- z_c sd / sqrt(n)``), meets the limit when the true mean is
    ``truth``: ``Phi(|limit - truth| sqrt(n) / sd - z_c)`` on the limit's good side, else 0."""
    z = float(stats.norm.ppf(confidence))
    gap = limit - truth if kind == "max" else truth - limit

    def power(n: int) -> float:
        if gap <= 0:
            return 0.0
        if sd <= 0:
            return 1.0
        return float(stats.norm.cdf(gap * math.sqrt(n) / sd - z))

    return power


def impact_power_at(confidence: float, p_max: float, truth: float = 0.0) -> PowerAt:
    """The probability that an ``impact_speed_mps`` row of ``n`` episodes passes when each
    episode exceeds the limit with probability ``truth``: no episode may exceed it and the
    Clopper-Pearson upper bound of 0 in ``n`` (``1 - (1 - c)^(1/n)``) must be at most
    ``p_max``, so ``(1 - truth)^n`` from ``n >= ln(1 - c) / ln(1 - p_max)``, else 0. The
    planning alternative (half the limit: every impact slower than it) has ``truth`` 0."""

    def power(n: int) -> float:
        if clopper_pearson_upper(0, n, confidence) > p_max:
            return 0.0
        return (1.0 - truth) ** n

    return power


@functools.lru_cache(maxsize=4096)
def _needed_impact(confidence: float, p_max: float) -> int | None:
    """:func:`smallest_powered_n` of :func:`impact_power_at` at the planning alternative
    (no exceedance): the smallest ``n`` with ``(1 - p_max)^n <= 1 - c``, cached."""
    return smallest_powered_n(impact_power_at(confidence, p_max), start=1)


@functools.lru_cache(maxsize=4096)
def _needed_success(kind: str, limit: float, confidence: float, truth: float) -> int | None:
    """:func:`smallest_powered_n` of :func:`success_power_at`, once per set of arguments (the
    dose-response judges many levels with the same criterion)."""
    return smallest_powered_n(success_power_at(kind, limit, confidence, truth))


@functools.lru_cache(maxsize=4096)
def _needed_collisions(*args: float | str) -> int | None:
    """:func:`smallest_powered_n` of :func:`collision_power_at` (same arguments), cached."""
    return smallest_powered_n(collision_power_at(*args))  # type: ignore[arg-type]


def smallest_powered_n(power_at: PowerAt, start: int = 2) -> int | None:
    """The smallest ``n >= start`` at which ``power_at(n)`` reaches :data:`POWER`, or
    ``None`` up to :data:`MAX_EPISODES_NEEDED`.

    Doubling then bisection; the power of a discrete count saw-tooths slightly in ``n``, so
    the result is the first ``n`` the bisection finds with the power reached (it holds
    there, computed exactly), not always the very smallest.
    """
    low, high = start - 1, start
    while power_at(high) < POWER:
        if high >= MAX_EPISODES_NEEDED:
            return None
        low, high = high, min(2 * high, MAX_EPISODES_NEEDED)
    while high - low > 1:
        mid = (low + high) // 2
        low, high = (low, mid) if power_at(mid) >= POWER else (mid, high)
    return high


# ----------------------------------------------------------------------------- rows
def _row(
    criterion: Criterion,
    source: str,
    mission: int,
    length: float,
    value: float | None,
    interval: tuple[float | None, float | None] | None,
    note: str = "",
    planning: Plan | None = None,
    seed: int | None = None,
) -> CriterionResult:
    """A row from the estimate and its ``(lower, upper)`` bounds (``None``: not evaluated).

    ``planning`` (the episodes a fresh run needs for :data:`POWER` at the criterion's
    :func:`alternative`) gives ``episodes_needed`` of an inconclusive row, and its note says
    what it plans for and, with ``seed``, which seed this evidence used.
    """
    kind, limit = criterion.kind, criterion.limit
    bound = opposite = None
    if interval is not None:
        bound, opposite = (None if x is None else float(x) for x in ends(kind, *interval))
    status: Status = "inconclusive" if value is None else status_of(kind, limit, bound, opposite)
    needed = None
    if status == "inconclusive" and planning is not None:
        needed = planning()
        truth = alternative(criterion.metric, kind, limit)
        plan = (
            f"episodes needed: {POWER:.0%} power to pass if the true value were {truth:.3g}"
            if needed is not None
            else f"no number of episodes gives {POWER:.0%} power at a true value of {truth:.3g}"
        )
        if needed is not None and seed is not None:
            plan += (
                f", in a fresh run judged alone: rerun with a seed other than {seed} (the same "
                "seed repeats these episodes)"
            )
        note = f"{note}; {plan}" if note else plan
    return CriterionResult(
        metric=criterion.metric,
        source=source,
        kind=kind,
        limit=limit,
        confidence=None if source == "model" else criterion.confidence,
        mission=mission,
        length_m=length,
        value=None if value is None else float(value),
        bound=bound,
        opposite_bound=opposite,
        status=status,
        passed=status == "pass",
        episodes_needed=needed,
        note=note,
    )


def model_rows(spec: RobotSpec, model: ModelResult) -> list[CriterionResult]:
    """Rows for the metrics the closed-form model provides (``source: model``): a point
    value, so pass or fail by value; inconclusive outside the validity domain."""
    rows = []
    for criterion in spec.acceptance:
        if criterion.metric not in MODEL_METRICS:
            continue
        for i, mission in enumerate(model.missions):
            d = mission.length_m
            if criterion.metric == "p_miss":
                value = mission.p_miss
            elif not mission.valid or mission.expected_time_s is None:
                reason = "; ".join(mission.warnings) or "outside the validity domain"
                rows.append(_row(criterion, "model", i, d, None, None, f"not evaluated: {reason}"))
                continue
            elif criterion.metric == "time_overhead":
                value = mission.expected_time_s / (d / spec.body.cruise_speed) - 1
            else:
                value = mission.expected_collisions / (d / 1000)  # type: ignore[operator]
            rows.append(_row(criterion, "model", i, d, value, (value, value)))
    return rows


def simulation_rows(
    spec: RobotSpec, simulation, rng: np.random.Generator, rare_event=None
) -> list[CriterionResult]:
    """Rows for the metrics the simulator measures (``source: simulation``).

    ``simulation`` is a :class:`~safetykit.results.SimulationResult` or ``None`` (switched
    off: every simulator criterion is then inconclusive, not evaluated); ``rare_event`` the
    :class:`~safetykit.results.rare.MissionRareEvent` of each mission, or ``None``.
    """
    rare = {r.mission: r for r in rare_event or ()}
    rows = []
    for criterion in spec.acceptance:
        if criterion.metric not in SIMULATION_METRICS:
            continue
        for i, mission in enumerate(spec.missions):
            d = mission.length_m
            if simulation is None:
                note = "not evaluated: the simulation was switched off"
                rows.append(_row(criterion, "simulation", i, d, None, None, note))
                continue
            row = _simulation_row(spec, criterion, i, simulation.missions[i], rng, simulation.seed)
            if criterion.metric == "collisions_per_km" and i in rare:
                row = _rare_event_row(criterion, row, rare[i])
            rows.append(row)
    return rows


def judge_dose_level(
    spec: RobotSpec, summary: MissionSimulation, mission: int, rng: np.random.Generator
) -> tuple[tuple[CriterionResult, ...], str]:
    """The simulator rows of one dose-response level and the level's status.

    ``spec`` has the one simulated mission, ``summary`` is its simulation; the rows are
    labelled ``mission``, one per criterion of :data:`DOSE_METRICS` (not impact speed). The
    status is ``fail`` when a row fails, ``pass`` when every row passes, ``none`` without a
    simulator criterion and ``inconclusive`` otherwise (the
    :data:`safetykit.sensitivity.dose.LevelJudge` of the dose-response).
    """
    rows = tuple(
        replace(_simulation_row(spec, criterion, 0, summary, rng), mission=mission)
        for criterion in spec.acceptance
        if criterion.metric in DOSE_METRICS
    )
    statuses = {r.status for r in rows}
    if not rows:
        return rows, "none"
    if "fail" in statuses:
        return rows, "fail"
    return rows, "pass" if statuses == {"pass"} else "inconclusive"


def _rare_event_row(criterion, crude: CriterionResult, rare) -> CriterionResult:
    """The row judged on the one estimator chosen before the run (module docstring): the
    rare-event estimate where the criterion plans it (``method: rare_event``) and it met its
    own validity checks (converged, with a conditional collision count), else the crude
    row; the other estimate's bounds are reported in the note as a check, flagged where
    the two intervals do not overlap."""
    usable = rare.converged and rare.collisions_given_collision is not None
    planned = criterion.method == "rare_event"
    method = rare.result.method.replace("_", " ")
    if not usable:
        why = "rare-event estimate not converged"
        tail = "judged on the crude bound" if planned else "no check"
        return replace(crude, note=f"{crude.note}; {why}: {tail}")
    factor = rare.per_km_factor()
    low, high = lognormal_bounds(
        rare.p_collision_per_episode, rare.cov, criterion.confidence, rare.result.cov_dof
    )
    rare_interval = (low * factor, high * factor)
    crude_interval = (crude.opposite_bound, crude.bound)
    if criterion.kind == "min":
        crude_interval = (crude.bound, crude.opposite_bound)
    apart = crude_interval[0] is not None and (
        rare_interval[0] > crude_interval[1] or rare_interval[1] < crude_interval[0]
    )
    flag = "; DISAGREE: the two intervals do not overlap" if apart else ""
    if not planned:
        check = (
            f"check: rare-event bounds ({method}, CoV {rare.cov:.2f}) "
            f"[{rare_interval[0]:.3g}, {rare_interval[1]:.3g}]{flag}"
        )
        return replace(crude, note=f"{crude.note}; {check}")
    where = (crude.mission, crude.length_m)
    row = _row(criterion, "simulation", *where, rare.collisions_per_km, rare_interval)
    lo, hi = crude_interval
    crude_text = "not evaluated" if lo is None or hi is None else f"[{lo:.3g}, {hi:.3g}]"
    note = (
        f"rare-event bound ({method}, {rare.result.evaluations} episodes, CoV {rare.cov:.2f}, "
        f"t with {rare.result.cov_dof or math.inf:.3g} degrees of freedom), chosen by the "
        f"plan (method: rare_event); check: crude bounds {crude_text}{flag}"
    )
    return replace(row, note=note)


def _sd(samples: np.ndarray) -> float:
    return float(samples.std(ddof=1)) if samples.size > 1 else 0.0


def _simulation_row(spec, criterion, index, mission, rng, seed=None) -> CriterionResult:
    c = criterion.confidence
    kind, limit = criterion.kind, criterion.limit
    truth = alternative(criterion.metric, kind, limit)
    d = mission.length_m
    n = int(mission.episodes)
    planning: Plan
    if criterion.metric == "success_rate":
        k = int(mission.successes)
        value = k / n
        interval = (clopper_pearson_lower(k, n, c), clopper_pearson_upper(k, n, c))
        planning = functools.partial(_needed_success, kind, limit, c, truth)
        note = f"Clopper-Pearson bounds, {k}/{n} episodes"
    elif criterion.metric == "collisions_per_km":
        km = n * d / 1000
        counts = np.asarray(mission.collisions, dtype=float)
        total = int(mission.collisions_total)
        value = total / km
        bursts = counts[counts > 0]
        each = 1.0 - (1.0 - c) / 2.0
        burst = burst_mean_bounds(bursts, each)
        low, high = burst_rate_bounds(bursts.size, n, burst, c)
        interval = (low / (d / 1000), high / (d / 1000))
        mean_burst = float(bursts.mean()) if bursts.size else 1.0
        planning = functools.partial(
            _needed_collisions, kind, limit, c, truth, d, mean_burst, _sd(bursts)
        )
        note = (
            f"{total} collisions in {bursts.size} of {n} episodes ({km:.3g} km planned); "
            "burst-aware bounds: colliding episodes (Clopper-Pearson) x mean burst size (t)"
        )
        if not bursts.size:
            note += "; no collision: the bound counts colliding episodes, one collision each"
    elif criterion.metric == IMPACT_METRIC:
        return _impact_row(criterion, index, mission, seed)
    else:
        nominal = d / spec.body.cruise_speed
        overhead = np.asarray(mission.times_s, dtype=float) / nominal - 1
        value = float(overhead.mean())
        interval = _bootstrap_bounds(overhead, c, rng)
        power = mean_power_at(kind, limit, c, truth, _sd(overhead))
        planning = functools.partial(smallest_powered_n, power)
        note = "bootstrap percentile bounds of the mean"
        censored = int(mission.timeouts)
        if censored:
            note += (
                f"; {censored} of {n} episodes timed out: their times are censored at the "
                f"timeout ({mission.timeout_s:.3g} s), so the value and bounds are of the mean "
                "time restricted to the timeout, a lower bound of the mean time to arrive"
            )
        row = _row(criterion, "simulation", index, d, value, interval, note, planning, seed)
        return replace(row, censored=censored)
    return _row(criterion, "simulation", index, d, value, interval, note, planning, seed)


def _impact_row(criterion, index: int, mission, seed: int | None) -> CriterionResult:
    """An ``impact_speed_mps`` row (docs/results.md, "Impact speed"): ``value`` the largest
    impact speed observed [m/s] (0 without a red-zone entry); the evidence is ``k``, the
    episodes whose largest impact is above the limit, of ``n``. The opposite bound is the
    largest observed speed (the robot certainly reached it), so any ``k > 0`` fails: an
    observed impact above the limit is a counterexample. The conservative bound is that same
    speed once ``n`` episodes suffice to bound the probability of exceeding it by ``p_max``
    (the Clopper-Pearson upper bound of 0 in ``n`` at ``c`` at most ``p_max``), else
    ``None``: too few episodes, the row cannot pass (inconclusive at ``k = 0``)."""
    c, limit, p_max = criterion.confidence, criterion.limit, criterion.tolerated
    d, n = mission.length_m, int(mission.episodes)
    largest = mission.impact_speed_max
    if largest is None and int(mission.collisions_total) == 0:
        largest = np.zeros(n)  # no red-zone entry at all: nothing to exceed the limit
    if largest is None:
        note = "not evaluated: the simulation did not record impact speeds"
        return _row(criterion, "simulation", index, d, None, None, note)
    largest = np.asarray(largest, dtype=float)
    k = int(np.count_nonzero(largest > limit))
    worst = float(largest.max()) if largest.size else 0.0
    upper = clopper_pearson_upper(k, n, c)
    enough = clopper_pearson_upper(0, n, c) <= p_max
    entries = int(mission.collisions_total)
    seen = (
        f"largest impact speed {worst:.3g} m/s over {entries} red-zone entries"
        if entries
        else "no red-zone entry"
    )
    prob = f"Clopper-Pearson {c:.0%} upper bound of that probability {upper:.3g}"
    if k:
        verdict = (
            f"{k} of {n} episodes with an impact above {limit:g} m/s: a counterexample; {prob}"
        )
    else:
        side = "<=" if upper <= p_max else ">"
        verdict = (
            f"0 of {n} episodes with an impact above {limit:g} m/s; {prob} {side} p_max {p_max:.3g}"
        )
    planning = functools.partial(_needed_impact, c, p_max)
    interval = (worst, worst if enough else None)
    row = _row(
        criterion, "simulation", index, d, worst, interval, f"{seen}; {verdict}", planning, seed
    )
    return replace(row, exceeding=k, exceedance_bound=upper, p_max=p_max)


# ----------------------------------------------------------------------------- counting
#: The validation metrics (:mod:`safetykit.judge.validation`) that must agree, on the row's
#: mission, for a model row of each criteria metric to count in the verdict: the model's E[T]
#: for ``time_overhead``, its E[CC] for ``collisions_per_km``, and both for ``p_miss``, which
#: is no simulator quantity but the input that drives the two (docs/results.md, "Which rows
#: count").
CORROBORATED_BY: dict[str, tuple[str, ...]] = {
    "time_overhead": ("time",),
    "collisions_per_km": ("collisions",),
    "p_miss": ("time", "collisions"),
}
#: Model variants that never judge: ``calibrated`` is rejected by its own paper study
#: (chi^2/dof about 200; docs/paper-validation.md, docs/model.md).
NEVER_JUDGES = ("calibrated",)


def _uncounted_reason(
    row: CriterionResult, variant: str, validation: ValidationResult | None
) -> str | None:
    """Why a model row does not count in the verdict, or ``None`` if it counts."""
    if variant in NEVER_JUDGES:
        return (
            f"the {variant} variant judges nothing (rejected by its own paper study, "
            "docs/paper-validation.md)"
        )
    if validation is None:
        return "no validation against the simulator (the simulation was switched off)"
    found = {(v.mission, v.metric): v for v in validation.rows if v.variant == variant}
    missing, disagree = [], []
    for metric in CORROBORATED_BY[row.metric]:
        v = found.get((row.mission, metric))
        if v is None:
            missing.append(metric)
        elif not v.agree:
            disagree.append(metric)
    if not missing and not disagree:
        return None
    parts = []
    if disagree:
        parts.append(f"the simulator does not corroborate the model's {' and '.join(disagree)}")
    if missing:
        parts.append(f"no validation of {' and '.join(missing)}")
    return f"{'; '.join(parts)} on mission {row.mission}"


def count_in_verdict(
    rows: Iterable[CriterionResult], variant: str, validation: ValidationResult | None
) -> tuple[CriterionResult, ...]:
    """``rows`` with ``counts_in_verdict`` set: simulator rows count (they are the
    evidence); a model row counts only where the ``validation`` rows of ``variant`` agree
    on its mission for every metric of :data:`CORROBORATED_BY`, never in a variant of
    :data:`NEVER_JUDGES`, never without a validation (``--no-sim``). A row that does not
    count keeps its status; its note says why."""
    out = []
    for row in rows:
        reason = None if row.source != "model" else _uncounted_reason(row, variant, validation)
        if reason is None:
            out.append(replace(row, counts_in_verdict=True))
            continue
        note = f"not counted in the verdict: {reason}"
        out.append(
            replace(row, counts_in_verdict=False, note=f"{row.note}; {note}" if row.note else note)
        )
    return tuple(out)


def judge(
    spec: RobotSpec,
    model: ModelResult,
    simulation,
    rng: np.random.Generator,
    rare_event=None,
    validation: ValidationResult | None = None,
) -> tuple[CriterionResult, ...]:
    """Every acceptance criterion of ``spec`` judged on the model and the simulator (and the
    rare-event estimates, if any: module docstring), each row marked whether it counts in
    the verdict (:func:`count_in_verdict` against ``validation``)."""
    rows = model_rows(spec, model) + simulation_rows(spec, simulation, rng, rare_event)
    return count_in_verdict(rows, model.variant, validation)


def exit_code(criteria: tuple[CriterionResult, ...]) -> int:
    """docs/cli.md: 0 pass (or no criteria), 1 a row fails, 4 inconclusive."""
    return EXIT_CODES[verdict_of(criteria)]


def fleet_exit_code(verdicts: Iterable[str]) -> int:
    """The exit code of several specs' verdicts: 1 if any fails, else 4 if any is
    inconclusive, else 0."""
    codes = {EXIT_CODES[v] for v in verdicts}
    return 1 if 1 in codes else 4 if 4 in codes else 0
