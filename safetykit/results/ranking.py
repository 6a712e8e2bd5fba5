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
from typing import Any, ClassVar, Literal, get_args

from safetykit.results.record import Record, Resolve

Group = Literal["safety", "availability", "efficiency"]
GROUPS: tuple[Group, ...] = get_args(Group)
"""The three rankings, headline (safety) first."""
Basis = Literal["simulation", "model", "none"]
BASES: tuple[Basis, ...] = get_args(Basis)
"""Where a ranking's score and rank come from."""


@dataclass(frozen=True)
class Side(Record):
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

    JSON_ADDS_KEYS: ClassVar[bool] = True

    def json_out(self, data: dict[str, Any]) -> dict[str, Any]:
        also = data.pop("also")
        return data | {name: {"share": v[0], "ci95": [v[1], v[2]]} for name, v in also.items()}

    @classmethod
    def json_in(cls, data: Any) -> Any:
        if not isinstance(data, dict) or "also" in data:
            return data
        own = {"output", "share", "ci95", "rank", "note"}
        also = {k: (v["share"], *v["ci95"]) for k, v in data.items() if k not in own}
        return {k: v for k, v in data.items() if k in own} | {"also": also}


@dataclass(frozen=True)
class RankedSensor(Record):
    """One sensor's place in one group's ranking.

    ``score`` and ``ci95`` are the ``basis`` side's share and interval; ``rank`` is 1 + the
    number of sensors whose interval lies wholly above this one's (``tied_with``: the
    sensors whose intervals overlap this one's); ``critical`` and ``agree`` follow the
    rules in :attr:`GroupRanking.rule`; ``agree`` is ``None`` when there is nothing to
    compare (one side missing or not informative). ``provisional``: the ranking did not
    pass its convergence check. In the safety ranking, when the simulator's dose-response
    ran, ``criticality`` is the status of the sensor's worst fault mode (``worst_mode``,
    ``margin_ratio``; docs/results.md ``criticality``), which orders the entries and sets
    ``critical``; ``None`` elsewhere.
    """

    sensor: str
    rank: int
    score: float
    ci95: tuple[float, float]
    critical: bool
    model: Side | None
    simulation: Side | None
    agree: bool | None
    basis: Basis
    provisional: bool
    tied_with: tuple[str, ...] = ()
    criticality: str | None = None
    worst_mode: str | None = None
    margin_ratio: float | None = None


@dataclass(frozen=True)
class Finding(Record):
    """A disagreement between the model and the simulator about one sensor: a validation
    finding, reported as found (never averaged away)."""

    group: str
    sensor: str
    model: Side
    simulation: Side
    text: str


@dataclass(frozen=True)
class GroupRanking(Record):
    """One group's ranking: its entries best first, what it read, and its rules.

    ``basis`` is ``simulation`` (the simulator ran and its output varied), ``model`` (no
    simulator evidence: ``--no-sim``, or its output did not vary) or ``none`` (no source has
    this output: ``entries`` is empty). ``note`` says why when the basis is not the
    simulator or an output was not informative.
    """

    group: str
    basis: Basis
    model_output: str | None
    simulation_output: str | None
    entries: tuple[RankedSensor, ...]
    converged: bool
    rule: str
    note: str = ""

    #: In the file a group is its entries, best first (its rules are in the ``info``).
    JSON_AS: ClassVar[str | None] = "entries"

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
class Rankings(Record):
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

    def json_out(self, data: dict[str, Any]) -> dict[str, Any]:
        """``ranking`` of the results file: ``{group: [entry, ...]}`` (the groups' rules and
        the findings are in :meth:`info`, which the sensitivity entry holds)."""
        return {g: data[g] for g in GROUPS}

    @classmethod
    def json_schema(cls, fields: dict[str, Any], resolve: Resolve) -> dict[str, Any]:
        entries = {g: fields["properties"][g] for g in GROUPS}
        return {"type": "object", "properties": entries, "required": list(GROUPS)}

    @classmethod
    def from_file(cls, ranking: dict[str, Any], info: dict[str, Any]) -> dict[str, Any]:
        """The fields of a ranking from the file's ``ranking`` and ``ranking_info``."""
        groups = {g: {**info["groups"][g], "group": g, "entries": ranking[g]} for g in GROUPS}
        return groups | {k: info[k] for k in ("converged", "findings", "notes")}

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
