"""The paper study's result types: one row per grid point and source, the run, the whole result.

Frozen, filled once by :mod:`safetykit.paper.run`; the calibration, the claims, the figures,
the CSV and the Markdown summary only read them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from safetykit.paper.grid import Decision, GridPoint

Z95 = 1.959963984540054
"""Two-sided 95 % standard normal quantile."""


@dataclass(frozen=True)
class SourceRow:
    """One source's numbers at one grid point (a row of ``paper-validation.csv``).

    Attributes
    ----------
    point : the :attr:`GridPoint.key`. source : ``simulator``, ``corrected``, ``paper`` or
        ``calibrated``.
    valid : the model is inside its validity domain / the point was simulated.
    censored : (simulator) more than :data:`safetykit.paper.run.CENSORED_LIMIT` of the
        episodes timed out.
    note : why a value is missing, or what to be careful of.
    time_s, time_ci95 : mean traversal time [s] (model: T0 of Eq. 3 at perfect sensing, else
        E[T] of Eq. 5) and the simulator's 95 % CI.
    collisions, collisions_ci95 : mean red-zone entries per mission [-] and CI.
    extra_time_s, extra_time_ci95 : time over the fault-free baseline [s] (Exp. III, IV;
        simulator: the mean paired per-episode difference over the episodes that reached the
        goal in both runs, the same worlds and streams, and its 95 % CI).
    p_miss : model miss probability [-]. success_rate, timeouts, episodes : simulator only.
    time_error_pct : (model - simulator) / simulator x 100 [%], the paper's inset.
    collisions_error : model - simulator [-].
    extra_pairs : (simulator) episodes that reached the goal in both runs, the extra time's
        sample. extra_timeouts : (simulator) episodes that reached the goal in the baseline
        but timed out with the fault: the fault's cost that no time difference measures.
    extra_time_restricted_s : (simulator) the paired difference of restricted times (a
        timeout counted at the timeout) over every episode [s], for comparison.
    """

    point: str
    source: str
    valid: bool
    censored: bool
    note: str
    time_s: float | None = None
    time_ci95: tuple[float, float] | None = None
    collisions: float | None = None
    collisions_ci95: tuple[float, float] | None = None
    extra_time_s: float | None = None
    extra_time_ci95: tuple[float, float] | None = None
    p_miss: float | None = None
    success_rate: float | None = None
    timeouts: int | None = None
    episodes: int | None = None
    time_error_pct: float | None = None
    collisions_error: float | None = None
    extra_pairs: int | None = None
    extra_timeouts: int | None = None
    extra_time_restricted_s: float | None = None


@dataclass(frozen=True)
class RunSummary:
    """Provenance of one validation run."""

    started: str
    seed: int
    episodes: int
    quick: bool
    wall_s: float
    robot_steps: int
    simulated_configurations: int
    command: str
    simulator_digest: str = ""


@dataclass(frozen=True)
class ValidationResult:
    """Everything one ``safetykit reproduce`` run found; the report and files only read it.

    ``calibration`` is a :class:`safetykit.paper.calibration.Calibration`, ``errors`` a tuple of
    :class:`safetykit.paper.calibration.VariantError`, ``readings`` of
    :class:`safetykit.paper.grid.ReadingError`, ``claims`` of
    :class:`safetykit.paper.claims.Claim`.
    """

    points: tuple[GridPoint, ...]
    rows: tuple[SourceRow, ...]
    calibration: Any
    errors: tuple[Any, ...]
    readings: tuple[Any, ...]
    claims: tuple[Any, ...]
    decisions: tuple[Decision, ...]
    run: RunSummary
