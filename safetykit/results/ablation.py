"""Results of the fault-mode campaigns and their ablation (:mod:`safetykit.sensitivity.faults`).

Every fault a spec lists (``sensors[i].faults``) is injected alone into the nominal robot, in
the simulator, with every declared controller add-on and once more with each add-on switched
off; each run is paired with that configuration's fault-free baseline (the same worlds and
streams). docs/sensors.md, "Ablation", says how the rankings are made.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any


def _ci(value: tuple[float, float] | None) -> list[float] | None:
    return None if value is None else list(value)


@dataclass(frozen=True)
class FaultModeEffect:
    """One fault of one sensor under one controller configuration, against its baseline.

    Means of per-episode paired differences with 95 % t intervals: extra red-zone entries
    [-], extra time [s] (timeouts count at the timeout), change of the success rate [-];
    ``blocked_s`` is the mean time per episode the faulty robot pushed against an obstacle
    (moves cancelled by contact) [s].
    """

    sensor: str
    fault: str
    mode: str
    configuration: str
    mission: int
    length_m: float
    extra_collisions: float
    extra_collisions_ci95: tuple[float, float]
    extra_time_s: float
    extra_time_ci95: tuple[float, float]
    success_change: float
    success_change_ci95: tuple[float, float]
    blocked_s: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "sensor": self.sensor,
            "fault": self.fault,
            "mode": self.mode,
            "configuration": self.configuration,
            "mission": self.mission,
            "length_m": self.length_m,
            "extra_collisions": self.extra_collisions,
            "extra_collisions_ci95": _ci(self.extra_collisions_ci95),
            "extra_time_s": self.extra_time_s,
            "extra_time_ci95": _ci(self.extra_time_ci95),
            "success_change": self.success_change,
            "success_change_ci95": _ci(self.success_change_ci95),
            "blocked_s": self.blocked_s,
        }


@dataclass(frozen=True)
class ConfigurationRanking:
    """The sensor ranking of one controller configuration.

    Attributes
    ----------
    configuration
        ``all add-ons`` or ``without <add-on>``.
    addons
        The add-ons on in this configuration.
    baseline
        Fault-free outcomes: ``time_s`` (mean, timeouts at the timeout), ``collisions``,
        ``success_rate``, ``blocked_s``.
    order
        Sensors, most harmful first (by the study's ``metric``, the worst of each sensor's
        faults; ties keep the spec's order).
    scores
        The sensor's score: its worst fault's effect on the study's metric.
    worst
        The label of each sensor's worst fault.
    rank_correlation
        Spearman correlation of ``scores`` with the all-add-ons configuration's (None for
        that one, or when either has no spread).
    depends
        True when switching this add-on off changes the ranking: a most harmful sensor of
        the all-add-ons ranking is overtaken (another's interval lies wholly above it), or
        the rank correlation falls below the study's threshold (only when some effect is
        resolved).
    ranks
        1 + the number of sensors whose score interval lies wholly above this one's
        (overlapping sensors share a rank).
    intervals
        The 95 % interval of each sensor's score.
    resolved
        Some sensor's score interval lies above 0.
    """

    configuration: str
    addons: tuple[str, ...]
    baseline: Mapping[str, float]
    order: tuple[str, ...]
    scores: Mapping[str, float]
    worst: Mapping[str, str]
    rank_correlation: float | None = None
    depends: bool = False
    ranks: Mapping[str, int] = field(default_factory=dict)
    intervals: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    resolved: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {
            "configuration": self.configuration,
            "ranks": dict(self.ranks),
            "intervals": {s: list(b) for s, b in self.intervals.items()},
            "resolved": self.resolved,
            "addons": list(self.addons),
            "baseline": dict(self.baseline),
            "order": list(self.order),
            "scores": dict(self.scores),
            "worst": dict(self.worst),
            "rank_correlation": self.rank_correlation,
            "depends": self.depends,
        }


@dataclass(frozen=True)
class FaultModeStudy:
    """The fault-mode campaigns with their ablation, on one mission.

    ``rankings`` holds one ranking per configuration for each metric that ranks the sensors
    (``extra_collisions``: safety, ``success_loss``: availability, each when some fault's
    95 % interval lies above 0 in some configuration; else ``extra_time_s``) and
    ``dependences`` says in words which mechanisms each ranking depends on; ``metric``,
    ``configurations`` and ``dependence`` repeat the first of them.
    """

    metric: str
    mission: int
    episodes: int
    seed: int
    configurations: tuple[ConfigurationRanking, ...]
    effects: tuple[FaultModeEffect, ...]
    dependence: str
    threshold: float = 0.7
    rankings: Mapping[str, tuple[ConfigurationRanking, ...]] = field(default_factory=dict)
    dependences: Mapping[str, str] = field(default_factory=dict)
    notes: tuple[str, ...] = field(default_factory=tuple)

    def to_dict(self) -> dict[str, Any]:
        return {
            "metric": self.metric,
            "mission": self.mission,
            "episodes": self.episodes,
            "seed": self.seed,
            "threshold": self.threshold,
            "dependence": self.dependence,
            "configurations": [c.to_dict() for c in self.configurations],
            "rankings": {m: [c.to_dict() for c in r] for m, r in self.rankings.items()},
            "dependences": dict(self.dependences),
            "effects": [e.to_dict() for e in self.effects],
            "notes": list(self.notes),
        }
