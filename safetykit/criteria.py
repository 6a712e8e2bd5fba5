"""Acceptance criteria: each metric judged per mission and per source, on a confidence bound.

One :class:`~safetykit.results.CriterionResult` per criterion, mission and source. The model
is deterministic, so its bound is its value. The simulator's bounds are one-sided at the
criterion's confidence and always the conservative end:

- ``success_rate``: Clopper-Pearson lower bound (exact binomial).
- ``collisions_per_km``: the larger of the exact Poisson upper bound on the total count and a
  bootstrap percentile upper bound of the per-episode mean (collisions come in bursts, so a
  pure Poisson bound can be too narrow).
- ``time_overhead``: bootstrap percentile upper bound of the mean traversal time. Timed-out
  episodes enter at the timeout, which understates their time: such rows say so.

A criterion that a source cannot evaluate (the simulator switched off, the model outside its
validity domain) does not pass: it gets ``value = None`` and a note.
"""

from __future__ import annotations

import numpy as np
from scipy import stats

from safetykit.results import CriterionResult, ModelResult
from safetykit.spec import Criterion, RobotSpec

MODEL_METRICS = ("p_miss", "time_overhead", "collisions_per_km")
SIMULATION_METRICS = ("success_rate", "time_overhead", "collisions_per_km")
BOOTSTRAP_RESAMPLES = 2000


def passes(kind: str, limit: float, bound: float | None) -> bool:
    """Whether a conservative bound meets a ``max`` or ``min`` limit."""
    if bound is None:
        return False
    return bound <= limit if kind == "max" else bound >= limit


def _row(criterion: Criterion, source: str, mission: int, length: float, value, bound, note=""):
    return CriterionResult(
        metric=criterion.metric,
        source=source,
        kind=criterion.kind,
        limit=criterion.limit,
        confidence=None if source == "model" else criterion.confidence,
        mission=mission,
        length_m=length,
        value=None if value is None else float(value),
        bound=None if bound is None else float(bound),
        passed=passes(criterion.kind, criterion.limit, bound),
        note=note,
    )


def model_rows(spec: RobotSpec, model: ModelResult) -> list[CriterionResult]:
    """Rows for the metrics the closed-form model provides (``source: model``)."""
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
            rows.append(_row(criterion, "model", i, d, value, value))
    return rows


def _bootstrap_upper(samples: np.ndarray, confidence: float, rng: np.random.Generator) -> float:
    """One-sided percentile bootstrap upper bound of the mean (scipy.stats.bootstrap)."""
    if samples.size < 2 or np.all(samples == samples[0]):
        return float(samples.mean()) if samples.size else float("nan")
    result = stats.bootstrap(
        (samples,),
        np.mean,
        confidence_level=confidence,
        alternative="less",
        method="percentile",
        n_resamples=BOOTSTRAP_RESAMPLES,
        rng=rng,
    )
    return float(result.confidence_interval.high)


def poisson_upper(count: int, confidence: float) -> float:
    """Exact one-sided upper confidence bound of a Poisson mean given ``count`` events."""
    return float(stats.chi2.ppf(confidence, 2 * count + 2) / 2)


def clopper_pearson_lower(successes: int, trials: int, confidence: float) -> float:
    """Exact one-sided lower confidence bound of a binomial proportion."""
    if successes == 0:
        return 0.0
    return float(stats.beta.ppf(1 - confidence, successes, trials - successes + 1))


def simulation_rows(spec: RobotSpec, simulation, rng: np.random.Generator) -> list[CriterionResult]:
    """Rows for the metrics the simulator measures (``source: simulation``).

    ``simulation`` is a :class:`~safetykit.results.SimulationResult` or ``None`` (switched
    off: every simulator criterion is then reported as not evaluated).
    """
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
            rows.append(_simulation_row(spec, criterion, i, simulation.missions[i], rng))
    return rows


def _simulation_row(spec, criterion, index, mission, rng) -> CriterionResult:
    c = criterion.confidence
    d = mission.length_m
    n = int(mission.episodes)
    note = ""
    if criterion.metric == "success_rate":
        value = mission.successes / n
        bound = clopper_pearson_lower(int(mission.successes), n, c)
        note = f"Clopper-Pearson lower bound, {mission.successes}/{n} episodes"
    elif criterion.metric == "collisions_per_km":
        km = n * d / 1000
        total = int(mission.collisions_total)
        value = total / km
        per_km = np.asarray(mission.collisions, dtype=float) / (d / 1000)
        bound = max(poisson_upper(total, c) / km, _bootstrap_upper(per_km, c, rng))
        note = f"{total} collisions in {km:.3g} km planned; max of exact Poisson and bootstrap"
    else:
        nominal = d / spec.body.cruise_speed
        overhead = np.asarray(mission.times_s, dtype=float) / nominal - 1
        value = float(overhead.mean())
        bound = _bootstrap_upper(overhead, c, rng)
        note = "bootstrap percentile bound of the mean"
        if mission.timeouts:
            note += f"; {mission.timeouts} timed-out episodes enter at the timeout (understated)"
    return _row(criterion, "simulation", index, d, value, bound, note)


def judge(
    spec: RobotSpec, model: ModelResult, simulation, rng: np.random.Generator
) -> tuple[CriterionResult, ...]:
    """Every acceptance criterion of ``spec`` judged on the model and the simulator."""
    return tuple(model_rows(spec, model) + simulation_rows(spec, simulation, rng))


def exit_code(criteria: tuple[CriterionResult, ...]) -> int:
    """docs/cli.md: 0 if every criterion passed (or none were given), else 1."""
    return 0 if all(c.passed for c in criteria) else 1
