"""Model against simulator, per mission and metric: the ``validation`` block (docs/results.md).

Frozen rows filled by :func:`safetykit.judge.validation.validate`; the JSON, ``to_frames()`` and the
report only read them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from safetykit.results.record import Record

#: The metrics compared, in the order the rows come in.
VALIDATION_METRICS = ("time", "collisions", "success")


@dataclass(frozen=True)
class ValidationRow(Record):
    """One mission and metric: the model's value against the simulator's mean and its CI.

    Attributes
    ----------
    mission, length_m : which mission (index) and its planned length [m].
    metric : ``time`` (E[T] against the mean time of the successful episodes [s]),
        ``collisions`` (E[CC] against red-zone entries per mission [-]) or ``success``
        (the model's arrival probability against the simulated success rate [-]).
    variant : the model variant compared (the one the criteria are judged on).
    model, simulation : the two values. ci95 : the simulator's 95 % interval.
    tolerance : the relative tolerance of the spec (``model.validation_tolerance``).
    floor : the absolute floor of the widening, in the metric's unit.
    accepted : ``ci95`` widened on each side by ``max(tolerance * |simulation|, floor)``.
    agree : the model's value lies within ``accepted``. note : what to be careful of.
    """

    mission: int
    length_m: float
    metric: str
    variant: str
    model: float
    simulation: float
    ci95: tuple[float, float]
    tolerance: float
    floor: float
    accepted: tuple[float, float]
    agree: bool
    note: str = ""


@dataclass(frozen=True)
class ValidationResult(Record):
    """Every comparison of one assessment (``Assessment.validation``; ``None`` with --no-sim)."""

    rows: tuple[ValidationRow, ...]

    #: The file holds the rows as a plain list.
    JSON_AS: ClassVar[str | None] = "rows"

    @property
    def disagreements(self) -> tuple[ValidationRow, ...]:
        """The rows where the model lies outside the simulator's widened interval."""
        return tuple(r for r in self.rows if not r.agree)

    @property
    def corroborated(self) -> bool:
        """Every comparison agrees (vacuously true without rows)."""
        return not self.disagreements
