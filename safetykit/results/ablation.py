"""Results of the fault-mode campaigns and their ablation (:mod:`safetykit.sensitivity.faults`).

Every fault a spec lists (``sensors[i].faults``) is injected alone into the nominal robot, in
the simulator, with every declared controller add-on and once more with each add-on switched
off; each run is paired with that configuration's fault-free baseline (the same worlds and
streams). docs/sensors.md, "Ablation", says how the rankings are made.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

from safetykit.results.record import Record


@dataclass(frozen=True)
class FaultModeEffect(Record):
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


@dataclass(frozen=True)
class ConfigurationRanking(Record):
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


@dataclass(frozen=True)
class FaultModeStudy(Record):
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
