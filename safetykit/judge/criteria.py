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
- ``collisions_per_km``: the exact Poisson bounds of the total count (chi-square form), and
  the percentile bootstrap of the per-episode mean; the upper bound is the larger of the two
  upper bounds and the lower the smaller of the two lower ones (collisions come in bursts,
  so a pure Poisson interval can be too narrow).
- ``time_overhead``: percentile bootstrap bounds of the mean. Timed-out episodes enter at the
  timeout, which understates their time: such rows say so.

Rare-event evidence (docs/rare-events.md): when a rare-event estimate (subset simulation
or importance sampling) of a mission's collisions ran (``method: rare_event`` or
``--rare-event``) and converged, a ``collisions_per_km`` simulator row is judged on its
bounds instead, the lognormal one-sided bounds of the collision probability at the
criterion's confidence times ``E[collisions | collision] / km``, if its conservative bound
is the tighter of the two (the smaller upper bound of a ``max`` criterion); both are valid
bounds of the same rate, and the note says which one judged the row and by which method.

An inconclusive simulator row gets ``episodes_needed``: the smallest number of episodes per
mission (same design, the episodes already run included) at which the same bounds, computed
with the observed rate, proportion or mean and spread unchanged, would decide, by the search
of :func:`smallest_deciding_n` over :func:`success_bounds_at`, :func:`collision_bounds_at`
and :func:`mean_bounds_at`. ``None`` when no number of episodes decides (the estimate lies on
the limit, or beyond :data:`MAX_EPISODES_NEEDED`) or the row was not evaluated.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable
from dataclasses import replace

import numpy as np
from scipy import stats

from safetykit.judge.intervals import (
    clopper_pearson_lower,
    clopper_pearson_upper,
    poisson_lower,
    poisson_upper,
)
from safetykit.rare.subset import lognormal_bounds
from safetykit.results import CriterionResult, MissionSimulation, ModelResult, verdict_of
from safetykit.results.criteria import MODEL_METRICS, SIMULATION_METRICS, Status
from safetykit.results.validation import ValidationResult
from safetykit.spec import Criterion, RobotSpec

BOOTSTRAP_RESAMPLES = 2000
#: Beyond this many episodes per mission ``episodes_needed`` is ``None`` (more episodes
#: than any campaign runs: the estimate is, for practical purposes, on the limit).
MAX_EPISODES_NEEDED = 10**9
#: docs/cli.md, "Exit codes": of a verdict.
EXIT_CODES = {"pass": 0, "none": 0, "fail": 1, "inconclusive": 4}

#: ``(lower, upper)`` one-sided bounds at the criterion's confidence, for ``n`` episodes.
BoundsAt = Callable[[int], tuple[float, float]]


# ----------------------------------------------------------------------------- status rules
def meets(kind: str, limit: float, x: float) -> bool:
    """Whether ``x`` satisfies a ``max`` (``x <= limit``) or ``min`` (``x >= limit``) limit."""
    return x <= limit if kind == "max" else x >= limit


def passes(kind: str, limit: float, bound: float | None) -> bool:
    """Whether a conservative bound meets a ``max`` or ``min`` limit (``None``: no)."""
    return bound is not None and not math.isnan(bound) and meets(kind, limit, bound)


def ends(kind: str, lower: float, upper: float) -> tuple[float, float]:
    """``(conservative, opposite)`` of a one-sided pair: the upper bound first for ``max``."""
    return (upper, lower) if kind == "max" else (lower, upper)


def status_of(kind: str, limit: float, bound: float | None, opposite: float | None) -> Status:
    """``pass`` if ``bound`` meets the limit, ``fail`` if ``opposite`` strictly violates it,
    else ``inconclusive`` (also when either bound is missing)."""
    if bound is None or opposite is None or math.isnan(bound) or math.isnan(opposite):
        return "inconclusive"
    if meets(kind, limit, bound):
        return "pass"
    return "inconclusive" if meets(kind, limit, opposite) else "fail"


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
def success_bounds_at(rate: float, confidence: float) -> BoundsAt:
    """Clopper-Pearson bounds at ``n`` episodes with the observed success ``rate`` kept
    (``rate * n`` successes, fractional)."""
    return lambda n: (
        clopper_pearson_lower(rate * n, n, confidence),
        clopper_pearson_upper(rate * n, n, confidence),
    )


def mean_bounds_at(mean: float, sd: float, confidence: float) -> BoundsAt:
    """The normal approximation of the bootstrap bounds of a mean at ``n`` episodes with the
    observed mean and standard deviation kept: ``mean -/+ z_c sd / sqrt(n)``."""
    z = float(stats.norm.ppf(confidence))
    return lambda n: (mean - z * sd / math.sqrt(n), mean + z * sd / math.sqrt(n))


def collision_bounds_at(
    per_episode: float, length_m: float, sd_per_km: float, confidence: float
) -> BoundsAt:
    """Collisions-per-km bounds at ``n`` episodes of ``length_m`` with the observed rate of
    ``per_episode`` collisions and per-km spread kept: the exact Poisson bounds of
    ``per_episode * n`` events over ``n d`` metres combined (outer ends) with the normal
    approximation of the bootstrap (:func:`mean_bounds_at`)."""
    rate_per_km = per_episode / (length_m / 1000)
    normal = mean_bounds_at(rate_per_km, sd_per_km, confidence)

    def bounds(n: int) -> tuple[float, float]:
        km = n * length_m / 1000
        low, high = normal(n)
        count = per_episode * n
        return (
            min(poisson_lower(count, confidence) / km, low),
            max(poisson_upper(count, confidence) / km, high),
        )

    return bounds


def smallest_deciding_n(kind: str, limit: float, bounds_at: BoundsAt, start: int) -> int | None:
    """The smallest ``n >= start`` whose bounds decide (:func:`status_of` is not
    ``inconclusive``), or ``None`` up to :data:`MAX_EPISODES_NEEDED`.

    Doubling then bisection: the bounds narrow as ``n`` grows, so once decided, decided.
    """

    def decides(n: int) -> bool:
        return status_of(kind, limit, *ends(kind, *bounds_at(n))) != "inconclusive"

    low, high = start - 1, max(start, 1)
    while not decides(high):
        if high >= MAX_EPISODES_NEEDED:
            return None
        low, high = high, min(2 * high, MAX_EPISODES_NEEDED)
    while high - low > 1:
        mid = (low + high) // 2
        low, high = (low, mid) if decides(mid) else (mid, high)
    return high


# ----------------------------------------------------------------------------- rows
def _row(
    criterion: Criterion,
    source: str,
    mission: int,
    length: float,
    value: float | None,
    interval: tuple[float, float] | None,
    note: str = "",
    planning: BoundsAt | None = None,
    episodes: int = 0,
) -> CriterionResult:
    """A row from the estimate and its ``(lower, upper)`` bounds (``None``: not evaluated).

    ``planning`` (bounds at ``n`` episodes) gives ``episodes_needed`` of an inconclusive row.
    """
    kind, limit = criterion.kind, criterion.limit
    bound = opposite = None
    if interval is not None:
        bound, opposite = (float(x) for x in ends(kind, *interval))
    status: Status = "inconclusive" if value is None else status_of(kind, limit, bound, opposite)
    needed = None
    if status == "inconclusive" and planning is not None:
        needed = smallest_deciding_n(kind, limit, planning, episodes + 1)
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
            row = _simulation_row(spec, criterion, i, simulation.missions[i], rng)
            if criterion.metric == "collisions_per_km" and i in rare:
                row = _tighter_rare_row(criterion, row, rare[i])
            rows.append(row)
    return rows


def judge_dose_level(
    spec: RobotSpec, summary: MissionSimulation, mission: int, rng: np.random.Generator
) -> tuple[tuple[CriterionResult, ...], str]:
    """The simulator rows of one dose-response level and the level's status.

    ``spec`` has the one simulated mission, ``summary`` is its simulation; the rows are
    labelled ``mission``. The status is ``fail`` when a row fails, ``pass`` when every row
    passes, ``none`` without a simulator criterion and ``inconclusive`` otherwise (the
    :data:`safetykit.sensitivity.dose.LevelJudge` of the dose-response).
    """
    rows = tuple(
        replace(_simulation_row(spec, criterion, 0, summary, rng), mission=mission)
        for criterion in spec.acceptance
        if criterion.metric in SIMULATION_METRICS
    )
    statuses = {r.status for r in rows}
    if not rows:
        return rows, "none"
    if "fail" in statuses:
        return rows, "fail"
    return rows, "pass" if statuses == {"pass"} else "inconclusive"


def _tighter_rare_row(criterion, crude: CriterionResult, rare) -> CriterionResult:
    """The row judged on the rare-event bounds if they converged and are tighter."""
    if not rare.converged or rare.collisions_given_collision is None:
        return replace(crude, note=crude.note + "; rare-event estimate not converged: unused")
    factor = rare.per_km_factor()
    low, high = lognormal_bounds(rare.p_collision_per_episode, rare.cov, criterion.confidence)
    where, interval = (crude.mission, crude.length_m), (low * factor, high * factor)
    row = _row(criterion, "simulation", *where, rare.collisions_per_km, interval)
    assert row.bound is not None
    tighter = crude.bound is None or (
        row.bound != crude.bound and meets(criterion.kind, crude.bound, row.bound)
    )
    if not tighter:
        return replace(crude, note=crude.note + f"; rare-event bound {row.bound:.3g} not tighter")
    method = rare.result.method.replace("_", " ")
    note = (
        f"rare-event bound ({method}, {rare.result.evaluations} episodes, CoV "
        f"{rare.cov:.2f}); crude bound {crude.bound:.3g}"
    )
    return replace(row, note=note)


def _sd(samples: np.ndarray) -> float:
    return float(samples.std(ddof=1)) if samples.size > 1 else 0.0


def _simulation_row(spec, criterion, index, mission, rng) -> CriterionResult:
    c = criterion.confidence
    d = mission.length_m
    n = int(mission.episodes)
    if criterion.metric == "success_rate":
        k = int(mission.successes)
        value = k / n
        interval = (clopper_pearson_lower(k, n, c), clopper_pearson_upper(k, n, c))
        planning = success_bounds_at(value, c)
        note = f"Clopper-Pearson bounds, {k}/{n} episodes"
    elif criterion.metric == "collisions_per_km":
        km = n * d / 1000
        total = int(mission.collisions_total)
        value = total / km
        per_km = np.asarray(mission.collisions, dtype=float) / (d / 1000)
        low, high = _bootstrap_bounds(per_km, c, rng)
        interval = (min(poisson_lower(total, c) / km, low), max(poisson_upper(total, c) / km, high))
        planning = collision_bounds_at(total / n, d, _sd(per_km), c)
        note = (
            f"{total} collisions in {km:.3g} km planned; outer bounds of exact Poisson, bootstrap"
        )
    else:
        nominal = d / spec.body.cruise_speed
        overhead = np.asarray(mission.times_s, dtype=float) / nominal - 1
        value = float(overhead.mean())
        interval = _bootstrap_bounds(overhead, c, rng)
        planning = mean_bounds_at(value, _sd(overhead), c)
        note = "bootstrap percentile bounds of the mean"
        if mission.timeouts:
            note += f"; {mission.timeouts} timed-out episodes enter at the timeout (understated)"
    return _row(criterion, "simulation", index, d, value, interval, note, planning, n)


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
