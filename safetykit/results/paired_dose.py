"""Results of the dose-response: one sensor's fault at a ladder of severities
(docs/sensitivity-paired.md).

:mod:`safetykit.sensitivity.dose` runs the curves and brackets the simulator margins from
them; :mod:`safetykit.results.paired` holds the paired design's results and re-exports
these classes.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from safetykit.results.criteria import CriterionResult

#: Statuses of a dose-response level: every mission-0 simulator criterion passes, one
#: fails, neither, or the spec has no simulator criterion.
LEVEL_STATUSES = ("pass", "fail", "inconclusive", "none")


@dataclass(frozen=True)
class Estimate:
    """A mean and its 95 % interval (Student t over the episodes)."""

    mean: float
    lo: float
    hi: float

    def to_dict(self) -> dict[str, Any]:
        return {"mean": self.mean, "ci95": [self.lo, self.hi]}


@dataclass(frozen=True)
class DoseLevel:
    """One severity of one dose-response curve.

    Attributes
    ----------
    severity : the multiple of the reference fault [-] (0 = nominal).
    magnitude : the fault's size at this severity in the curve's ``unit``.
    outputs : per output of :data:`OUTPUTS`, the mean and its interval.
    differences : the paired difference from severity 0 (same episodes) and its interval.
    status : every simulator criterion of the first mission passes (``pass``), one fails,
        neither (``inconclusive``), or ``none`` (no such criterion), by
        :func:`safetykit.judge.criteria.simulation_rows`.
    criteria : those rows (:meth:`to_dict` keeps their metric, status, bounds and
        ``episodes_needed``).
    """

    severity: float
    magnitude: float
    outputs: Mapping[str, Estimate]
    differences: Mapping[str, Estimate]
    status: str
    criteria: tuple[CriterionResult, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "severity": self.severity,
            "magnitude": self.magnitude,
            "outputs": {k: v.to_dict() for k, v in self.outputs.items()},
            "differences": {k: v.to_dict() for k, v in self.differences.items()},
            "status": self.status,
            "criteria": [
                {
                    "metric": r.metric,
                    "status": r.status,
                    "value": r.value,
                    "bound": r.bound,
                    "opposite_bound": r.opposite_bound,
                    "episodes_needed": r.episodes_needed,
                }
                for r in self.criteria
            ],
        }


@dataclass(frozen=True)
class DoseCurve:
    """One sensor's fault at a ladder of severities, the other sensors nominal.

    ``role`` is ``factor`` (a design factor's fault), ``margin`` (the metre noise or bias
    the margins need, when the spec declares none in metres) or ``factor+margin``.
    """

    sensor: str
    mode: str
    reference: str
    unit: str
    reference_magnitude: float
    role: str
    episodes: int
    levels: tuple[DoseLevel, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "sensor": self.sensor,
            "mode": self.mode,
            "reference": self.reference,
            "unit": self.unit,
            "reference_magnitude": self.reference_magnitude,
            "role": self.role,
            "episodes": self.episodes,
            "levels": [level.to_dict() for level in self.levels],
        }


@dataclass(frozen=True)
class MarginBracket:
    """A simulator margin of one sensor, bracketed from a dose-response curve.

    Attributes
    ----------
    sensor : the sensor's name.
    quantity : ``sigma_max_m`` (noise) or ``bias_max_m`` (bias, positive = reads long).
    lo : the largest searched magnitude [m] below ``hi`` at which every criterion passes;
        ``None`` when no searched level passes (``note``).
    hi : the smallest searched magnitude [m] at which a criterion fails; ``None`` when none
        fails up to ``searched_to_m`` (the margin lies beyond the searched range).
    limiting_criterion : the metric that fails at ``hi``.
    searched_to_m : the largest magnitude searched [m].
    magnitudes, statuses : every searched level [m] and its status.
    note : why an end is ``None``; non-monotone findings.
    """

    sensor: str
    quantity: str
    lo: float | None
    hi: float | None
    limiting_criterion: str | None
    searched_to_m: float
    magnitudes: tuple[float, ...]
    statuses: tuple[str, ...]
    note: str = ""

    @property
    def bracket(self) -> list[float | None]:
        """``[lo, hi]``, as ``margins.simulation`` holds it."""
        return [self.lo, self.hi]

    def to_dict(self) -> dict[str, Any]:
        return {
            "sensor": self.sensor,
            "quantity": self.quantity,
            "bracket": self.bracket,
            "limiting_criterion": self.limiting_criterion,
            "searched_to_m": self.searched_to_m,
            "magnitudes": list(self.magnitudes),
            "statuses": list(self.statuses),
            "note": self.note,
        }


@dataclass(frozen=True)
class DoseResponse:
    """Every dose-response curve and the margin brackets read from them."""

    mission: int
    seed: int
    episodes: int
    severities: tuple[float, ...]
    curves: tuple[DoseCurve, ...]
    margins: tuple[MarginBracket, ...]
    robot_steps: int
    wall_s: float
    notes: tuple[str, ...] = ()

    def curve(self, sensor: str, mode: str) -> DoseCurve:
        """The curve of ``sensor``'s fault ``mode`` (``KeyError`` if absent)."""
        for c in self.curves:
            if c.sensor == sensor and c.mode == mode:
                return c
        raise KeyError((sensor, mode))

    def simulation_margins(self) -> dict[str, dict[str, Any]]:
        """``margins.simulation`` (docs/results.md): per sensor ``{"sigma_max_m": [lo, hi],
        "bias_max_m": [lo, hi]}``, with the limiting criteria, searched ranges and notes."""
        found: dict[str, dict[str, Any]] = {}
        for m in self.margins:
            entry = found.setdefault(m.sensor, {"notes": []})
            entry[m.quantity] = m.bracket
            prefix = m.quantity.split("_", 1)[0]
            entry[f"{prefix}_limiting_criterion"] = m.limiting_criterion
            entry[f"{prefix}_searched_to_m"] = m.searched_to_m
            if m.note:
                entry["notes"].append(f"{m.quantity}: {m.note}")
        return found

    def to_dict(self) -> dict[str, Any]:
        return {
            "mission": self.mission,
            "seed": self.seed,
            "episodes": self.episodes,
            "severities": list(self.severities),
            "curves": [c.to_dict() for c in self.curves],
            "margins": self.simulation_margins(),
            "robot_steps": self.robot_steps,
            "wall_s": self.wall_s,
            "notes": list(self.notes),
        }
