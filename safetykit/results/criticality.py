"""Criticality of each sensor's fault modes against their sourced envelopes, and the safety
ranking's stability over independent seeds (docs/results.md, ``criticality`` and
``ranking_stability``; docs/sensitivity-paired.md, "Criticality").

:func:`safetykit.sensitivity.criticality.criticality` makes the entries from the
dose-response ladder; :func:`safetykit.sensitivity.criticality.ranking_stability` the
stability record.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal, get_args

from safetykit.results.record import Record

CriticalityStatus = Literal["critical", "not_critical", "inconclusive"]
CRITICALITY_STATUSES: tuple[CriticalityStatus, ...] = get_args(CriticalityStatus)
STATUS_ORDER: Mapping[str, int] = {"critical": 0, "inconclusive": 1, "not_critical": 2}
"""The safety ranking's order of a sensor's worst mode: critical first."""
SAFETY_METRICS = ("collisions_per_km",)
"""The simulator criteria a margin is judged on: safety only (not time, not success)."""
EFFECT_OUTPUTS = ("collisions", "min_clearance_m", "impact_speed_mps")
"""The paired changes at the envelope each entry reports: red-zone entries per episode, the
least clearance [m] and each episode's largest impact speed [m/s] (0 without a collision)."""


@dataclass(frozen=True)
class Effect(Record):
    """A signed paired change (fault at its envelope minus nominal, the same episodes) and
    its 95 % Student-t interval."""

    value: float
    ci95: tuple[float, float]


@dataclass(frozen=True)
class Criticality(Record):
    """One sensor's fault mode judged against its envelope.

    Attributes
    ----------
    sensor, mode : the sensor and the fault mode (noise, bias, drift, stuck, dropout, blind).
    envelope : the fault's size as declared (or the kind's default), in ``unit``: noise
        sigma, bias value, drift rate, dropout p; stuck and blind: share of time 1.
    unit : the unit of ``envelope`` and ``margin`` (m, raw, m/s, p, share of time).
    source : where ``envelope`` comes from (``datasheet: ...``, ``measured: ...``,
        ``choice: ...``).
    label : the fault as declared, e.g. ``dropout p = 0.9``.
    margin : ``[lo, hi]`` in ``unit``: ``lo`` the largest searched size below the first
        failing one at which every safety criterion passes (0 when none passes, nothing
        ruled out), ``hi`` the smallest searched size at which one fails (``null``: none fails
        up to ``searched_to``); ``null`` when nothing can be bracketed (no safety
        criterion, or the nominal robot already fails one).
    margin_ratio : ``margin[0] / envelope`` (below 1: the plausible fault can break a
        safety criterion); ``null`` with ``margin``.
    effect : per output of :data:`EFFECT_OUTPUTS`, the signed paired change at the envelope.
    status : ``critical`` (a searched size at or below the envelope fails: the bracket lies
        wholly below it), ``not_critical`` (``lo`` at or beyond the envelope), else
        ``inconclusive`` (the bracket straddles the envelope, or nothing was decided).
    searched_to : the largest size searched, in ``unit``.
    episodes : paired episodes per searched level.
    episodes_needed : for an inconclusive entry, the episodes at which the envelope level's
        safety rows would decide (when known), else ``null``.
    limiting_criterion : the safety metric that fails at ``hi``.
    note : why the status is what it is, in words.
    """

    sensor: str
    mode: str
    envelope: float
    unit: str
    source: str
    label: str
    margin: tuple[float, float | None] | None
    margin_ratio: float | None
    effect: Mapping[str, Effect]
    status: CriticalityStatus
    searched_to: float
    episodes: int
    episodes_needed: int | None = None
    limiting_criterion: str | None = None
    note: str = ""

    @property
    def order(self) -> tuple[int, float]:
        """Sort key of the safety ranking: status, then the smaller margin ratio."""
        ratio = self.margin_ratio if self.margin_ratio is not None else float("inf")
        return STATUS_ORDER[self.status], ratio


def _harm(entry: Criticality) -> tuple[float, float]:
    """More collisions, then less clearance, at the envelope: the worse of two equal modes."""
    hits, clearance = entry.effect.get("collisions"), entry.effect.get("min_clearance_m")
    return (
        -(hits.value if hits is not None else 0.0),
        clearance.value if clearance is not None else 0.0,
    )


def worst_mode(entries: Sequence[Criticality], sensor: str) -> Criticality | None:
    """The sensor's worst mode (critical first, then the smallest margin ratio; between
    modes equal on both, the larger collision and then clearance effect at the envelope), or
    ``None`` when it has no entry."""
    mine = [e for e in entries if e.sensor == sensor]
    return min(mine, key=lambda e: (e.order, _harm(e))) if mine else None


def critical_sensors(entries: Sequence[Criticality]) -> tuple[str, ...]:
    """The sensors with a critical mode, in the entries' order."""
    return tuple(dict.fromkeys(e.sensor for e in entries if e.status == "critical"))


@dataclass(frozen=True)
class RankingStability(Record):
    """The safety ranking's critical set on independent seeds.

    Attributes
    ----------
    seeds : the episode seeds: the ranking's own (the dose-response's) first, then the
        fresh ones derived from it (``numpy.random.SeedSequence``).
    critical_sets : per seed, the sensors with a critical mode, in spec order.
    stable : true only where every set is the same.
    moved : the sensors in some sets but not in all.
    episodes : paired episodes per fault on each fresh seed (nominal and envelope level).
    rule : how each set is decided.
    note : the finding in words (which sensors move; whether the ranking is settled).
    """

    seeds: tuple[int, ...]
    critical_sets: tuple[tuple[str, ...], ...]
    stable: bool
    moved: tuple[str, ...] = ()
    episodes: int = 0
    rule: str = ""
    note: str = ""
