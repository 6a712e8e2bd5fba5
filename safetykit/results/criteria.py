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
SIMULATION_METRICS = ("success_rate", "time_overhead", "collisions_per_km")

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
    set only for an inconclusive row: the episodes per mission at which the observed
    estimate's bounds would decide, or ``None`` when more episodes cannot decide it
    (not evaluated, the estimate on the limit, more than the search's cap).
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


def verdict_of(criteria: tuple[CriterionResult, ...]) -> Verdict:
    """The run's verdict from its rows (docs/results.md): ``fail`` if any row fails, else
    ``inconclusive`` if any row is inconclusive, else ``pass``; ``none`` without criteria."""
    if not criteria:
        return "none"
    statuses = {c.status for c in criteria}
    if "fail" in statuses:
        return "fail"
    return "inconclusive" if "inconclusive" in statuses else "pass"
