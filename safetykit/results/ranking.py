"""The three sensor rankings: safety, availability, efficiency (docs/results.md, ``ranking``).

Each group ranks the sensors on its own output: safety on the simulator's minimum clearance
(collisions beside it) and the model's E[CC] (else Pr(miss)); availability on the
simulator's success rate (the model has no such output); efficiency on the simulator's
episode time and the model's E[T]. Every entry carries the model's prediction and the
simulator's measurement side by side and whether they ``agree``; the two are never
averaged. :func:`safetykit.sensitivity.ranking.build_rankings` makes these objects.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

GROUPS = ("safety", "availability", "efficiency")
"""The three rankings, headline (safety) first."""
BASES = ("simulation", "model", "none")
"""Where a ranking's score and rank come from."""


def _ci(ci: tuple[float, float] | None) -> list[float] | None:
    return None if ci is None else [float(ci[0]), float(ci[1])]


@dataclass(frozen=True)
class Side:
    """One source's evidence about one sensor in one group.

    ``share`` is the sum of the total Sobol indices of the sensor's factors (the share of
    the output's variance the sensor explains, interactions counted in each factor) [-], or
    for Morris the sensor's mu* over the sum of every factor's mu*; ``ci95`` the sums of the
    interval ends, clipped to [0, 1]; ``output`` the output read; ``None`` share and
    interval when the output is not informative (``note`` says why). ``rank`` is the rank
    this source alone gives the sensor (same rule as :attr:`RankedSensor.rank`); ``also``
    another output of the group, ``{name: (share, lo, hi)}`` (the simulator's collisions
    beside its minimum clearance, when they vary).
    """

    output: str
    share: float | None
    ci95: tuple[float, float] | None
    rank: int | None = None
    note: str = ""
    also: Mapping[str, tuple[float, float, float]] = field(default_factory=dict)

    @property
    def informative(self) -> bool:
        return self.share is not None and self.ci95 is not None

    def to_dict(self) -> dict[str, Any]:
        found: dict[str, Any] = {
            "output": self.output,
            "share": self.share,
            "ci95": _ci(self.ci95),
            "rank": self.rank,
            "note": self.note,
        }
        for name, (share, lo, hi) in self.also.items():
            found[name] = {"share": share, "ci95": [lo, hi]}
        return found


@dataclass(frozen=True)
class RankedSensor:
    """One sensor's place in one group's ranking.

    ``score`` and ``ci95`` are the ``basis`` side's share and interval; ``rank`` is 1 + the
    number of sensors whose interval lies wholly above this one's (``tied_with``: the
    sensors whose intervals overlap this one's); ``critical`` and ``agree`` follow the
    rules in :attr:`GroupRanking.rule`; ``agree`` is ``None`` when there is nothing to
    compare (one side missing or not informative). ``provisional``: the ranking did not
    pass its convergence check.
    """

    sensor: str
    rank: int
    score: float
    ci95: tuple[float, float]
    critical: bool
    model: Side | None
    simulation: Side | None
    agree: bool | None
    basis: str
    provisional: bool
    tied_with: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "sensor": self.sensor,
            "rank": self.rank,
            "score": self.score,
            "ci95": _ci(self.ci95),
            "critical": self.critical,
            "model": None if self.model is None else self.model.to_dict(),
            "simulation": None if self.simulation is None else self.simulation.to_dict(),
            "agree": self.agree,
            "basis": self.basis,
            "provisional": self.provisional,
            "tied_with": list(self.tied_with),
        }


@dataclass(frozen=True)
class Finding:
    """A disagreement between the model and the simulator about one sensor: a validation
    finding, reported as found (never averaged away)."""

    group: str
    sensor: str
    model: Side
    simulation: Side
    text: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "group": self.group,
            "sensor": self.sensor,
            "model": self.model.to_dict(),
            "simulation": self.simulation.to_dict(),
            "text": self.text,
        }


@dataclass(frozen=True)
class GroupRanking:
    """One group's ranking: its entries best first, what it read, and its rules.

    ``basis`` is ``simulation`` (the simulator ran and its output varied), ``model`` (no
    simulator evidence: ``--no-sim``, or its output did not vary) or ``none`` (no source has
    this output: ``entries`` is empty). ``note`` says why when the basis is not the
    simulator or an output was not informative.
    """

    group: str
    basis: str
    model_output: str | None
    simulation_output: str | None
    entries: tuple[RankedSensor, ...]
    converged: bool
    rule: str
    note: str = ""

    @property
    def critical(self) -> tuple[str, ...]:
        """The critical sensors, best first."""
        return tuple(e.sensor for e in self.entries if e.critical)

    @property
    def disagreed(self) -> tuple[str, ...]:
        return tuple(e.sensor for e in self.entries if e.agree is False)

    def info(self) -> dict[str, Any]:
        return {
            "basis": self.basis,
            "model_output": self.model_output,
            "simulation_output": self.simulation_output,
            "converged": self.converged,
            "critical": list(self.critical),
            "rule": self.rule,
            "note": self.note,
        }


@dataclass(frozen=True)
class Rankings:
    """The three rankings of one assessment, their convergence and the validation findings.

    ``converged`` is the simulator campaign's halving check (with ``--no-sim``: the model
    Sobol's); an unconverged ranking is *provisional* in every entry. Iterating, ``len`` and
    indexing give the headline (safety) ranking's entries, best first.
    """

    safety: GroupRanking
    availability: GroupRanking
    efficiency: GroupRanking
    converged: bool
    findings: tuple[Finding, ...] = ()
    notes: tuple[str, ...] = field(default_factory=tuple)

    def group(self, name: str) -> GroupRanking:
        if name not in GROUPS:
            raise KeyError(f"unknown ranking {name!r}; use one of {GROUPS}")
        found: GroupRanking = getattr(self, name)
        return found

    @property
    def groups(self) -> tuple[GroupRanking, ...]:
        return (self.safety, self.availability, self.efficiency)

    @property
    def headline(self) -> tuple[RankedSensor, ...]:
        """The safety ranking: which sensors are critical."""
        return self.safety.entries

    @property
    def provisional(self) -> bool:
        return not self.converged

    def to_dict(self) -> dict[str, Any]:
        """``ranking`` of the results file: ``{group: [entry, ...]}``."""
        return {g.group: [e.to_dict() for e in g.entries] for g in self.groups}

    def info(self) -> dict[str, Any]:
        """Per group its basis, outputs, rule and note; the findings (``sensitivity``)."""
        return {
            "converged": self.converged,
            "groups": {g.group: g.info() for g in self.groups},
            "findings": [f.to_dict() for f in self.findings],
            "notes": list(self.notes),
        }

    def rules(self) -> Mapping[str, str]:
        return {g.group: g.rule for g in self.groups}
