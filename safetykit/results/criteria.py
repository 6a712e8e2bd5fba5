"""Acceptance-criteria rows: one criterion judged on one source for one mission, the metric
names each source judges, and the verdict of a run from its rows (docs/results.md,
``criteria``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Annotated, Literal, get_args

from pydantic import Field

from safetykit.results.record import Record

#: The metrics the closed-form model judges, and those the simulator judges.
MODEL_METRICS = ("p_miss", "time_overhead", "collisions_per_km")
SIMULATION_METRICS = ("success_rate", "time_overhead", "collisions_per_km", "impact_speed_mps")

#: The three outcomes of a criterion row (docs/results.md, ``criteria``).
Status = Literal["pass", "fail", "inconclusive"]
STATUSES: tuple[Status, ...] = get_args(Status)
#: The verdict of a run: its rows' worst status, ``none`` without criteria.
Verdict = Literal["pass", "fail", "inconclusive", "none"]


@dataclass(frozen=True)
class CriterionResult(Record):
    """One acceptance criterion judged on one source for one mission.

    ``bound`` is the conservative end of the confidence interval (the upper bound for a
    ``max`` criterion, the lower bound for a ``min`` one) and ``opposite_bound`` the other
    one-sided bound at the same confidence; for the deterministic model both equal
    ``value``. ``status`` is ``pass`` (``bound`` meets the limit), ``fail``
    (``opposite_bound`` violates it) or ``inconclusive`` (neither, or not evaluated:
    ``value`` is then ``None``). ``passed`` is ``status == "pass"``. ``episodes_needed`` is
    set only for an inconclusive simulator row: the episodes per mission a fresh run (another
    seed, judged alone) needs to pass it with 80 % power if the true value were half the
    limit (a ``min`` criterion: midway from the limit to the best value; docs/results.md,
    "Episodes needed"), or ``None`` when no number reaches that power (not evaluated, the
    planning value on the limit, more than the search's cap).
    ``counts_in_verdict`` says whether the row is evidence the verdict rests on
    (docs/results.md, "Which rows count"): every simulator row does; a model row only where
    the ``validation`` rows corroborate the model for its mission and metric, never in the
    ``calibrated`` variant. A row that does not count keeps its status and its note says why.
    ``censored`` (simulator ``time_overhead`` rows) counts the episodes that timed out: their
    times are censored at the timeout, so ``value`` and the bounds are of the mean time
    restricted to the timeout, a lower bound of the mean time to arrive; ``None`` for the
    other rows.
    ``exceeding``, ``exceedance_bound`` and ``p_max`` (simulator ``impact_speed_mps`` rows;
    ``None`` for the others, docs/results.md, "Impact speed") are the episodes whose largest
    impact speed is above the limit, the one-sided Clopper-Pearson upper bound at
    ``confidence`` of the per-episode probability of such an impact, and the probability the
    criterion tolerates; ``value`` is then the largest impact speed observed [m/s].
    """

    metric: str
    source: str
    kind: str
    limit: float
    confidence: float | None
    mission: int
    length_m: float
    value: float | None
    bound: float | None
    opposite_bound: float | None
    status: Status
    passed: Annotated[bool, Field(alias="pass")]
    episodes_needed: int | None
    note: str = ""
    counts_in_verdict: bool = True
    censored: int | None = None
    exceeding: int | None = None
    exceedance_bound: float | None = None
    p_max: float | None = None


#: A criterion on one mission, whatever the source: ``(metric, kind, limit, mission)``.
CriterionKey = tuple[str, str, float, int]


def criterion_key(row: CriterionResult) -> CriterionKey:
    """The criterion and mission a row judges (the model and simulator rows of one
    criterion on one mission share it)."""
    return (row.metric, row.kind, row.limit, row.mission)


def uncounted_criteria(criteria: tuple[CriterionResult, ...]) -> tuple[CriterionKey, ...]:
    """The criteria (per mission) without any row that counts in the verdict, in row order."""
    counted = {criterion_key(c) for c in criteria if c.counts_in_verdict}
    keys = dict.fromkeys(criterion_key(c) for c in criteria)
    return tuple(k for k in keys if k not in counted)


def verdict_of(criteria: tuple[CriterionResult, ...]) -> Verdict:
    """The run's verdict from the rows that count in it (docs/results.md, "Which rows
    count"): ``fail`` if a counting row fails, else ``inconclusive`` if a counting row is
    inconclusive or a criterion has no counting row for a mission, else ``pass``; ``none``
    without criteria. A row that does not count (a model row the validation does not
    corroborate) sets nothing, whether it passes or fails."""
    if not criteria:
        return "none"
    statuses = {c.status for c in criteria if c.counts_in_verdict}
    if "fail" in statuses:
        return "fail"
    if "inconclusive" in statuses or uncounted_criteria(criteria):
        return "inconclusive"
    return "pass"


def decided_by(criteria: tuple[CriterionResult, ...]) -> tuple[CriterionResult, ...]:
    """The counting rows that set the verdict: the failing ones of a ``fail``, the
    inconclusive ones of an ``inconclusive`` (with :func:`uncounted_criteria`, the criteria
    no row decides), every counting row of a ``pass``; none of ``none``."""
    verdict = verdict_of(criteria)
    counting = [c for c in criteria if c.counts_in_verdict]
    if verdict in ("fail", "inconclusive"):
        return tuple(c for c in counting if c.status == verdict)
    return tuple(counting)
