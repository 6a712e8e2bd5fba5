"""Does the simulator corroborate the model? Per mission and metric, model against simulator.

Every ``assess`` with a simulation compares, for each mission, the judged model variant with
the simulator (docs/results.md, ``validation``):

- ``time``: the model's E[T] against the mean time of the episodes that reached the goal and
  its 95 % CI [s];
- ``collisions``: the model's E[CC] against the mean red-zone entries per mission and its CI;
- ``success``: the closed-form model assumes every mission arrives (its E[T] is finite, there
  is no timeout in it), so wherever it is valid it predicts success 1; the simulated success
  rate with its Wilson 95 % interval tests that assumption.

A row agrees when the model's value lies in the simulator's CI widened on each side by
``max(tolerance * |simulator mean|, floor)``: ``tolerance`` is the spec's relative
``model.validation_tolerance`` of the metric (model error the assessment accepts), ``floor``
an absolute widening for near-zero values (:data:`FLOORS`: one duty cycle for time, 0.01
red-zone entries per mission, 0.01 success). A mission with no simulated collision has a
bootstrap CI of [0, 0]; its upper end is raised to the rule-of-three bound 3 / episodes.
Rows exist only where both sides give a value (the model inside its validity domain, and for
time at least one successful episode).
"""

from __future__ import annotations

from typing import Any

from safetykit.judge.intervals import wilson_interval
from safetykit.results.analytic import ModelResult
from safetykit.results.validation import ValidationResult, ValidationRow

#: Absolute floor of the widening per count metric, in its unit (time: the duty cycle).
FLOORS: dict[str, float] = {"collisions": 0.01, "success": 0.01}
CENSORED_SHARE = 0.05
"""A time row gets a note when more than this share of the episodes timed out."""


def compare(
    mission: int,
    length_m: float,
    metric: str,
    variant: str,
    model: float,
    simulation: float,
    ci95: tuple[float, float],
    tolerance: float,
    floor: float,
    note: str = "",
) -> ValidationRow:
    """One :class:`ValidationRow`: does ``model`` lie in ``ci95`` widened on each side by
    ``max(tolerance * |simulation|, floor)``?"""
    widen = max(tolerance * abs(simulation), floor)
    lo, hi = ci95[0] - widen, ci95[1] + widen
    return ValidationRow(
        mission=mission,
        length_m=length_m,
        metric=metric,
        variant=variant,
        model=float(model),
        simulation=float(simulation),
        ci95=(float(ci95[0]), float(ci95[1])),
        tolerance=float(tolerance),
        floor=float(floor),
        accepted=(lo, hi),
        agree=bool(lo <= model <= hi),
        note=note,
    )


def _mission_rows(index, m, s, variant, tolerance, duty_cycle) -> list[ValidationRow]:
    floors = {**FLOORS, "time": float(duty_cycle)}  # one duty cycle: the time resolution
    found = []  # (metric, model, simulation, ci95, note)
    if m.expected_time_s is not None and s.time_mean_s is not None and s.time_ci95 is not None:
        note = ""
        if s.timeouts > CENSORED_SHARE * s.episodes:
            note = (
                f"{s.timeouts} of {s.episodes} episodes timed out: the simulated time is the "
                "mean of those that arrived"
            )
        found.append(("time", m.expected_time_s, s.time_mean_s, tuple(s.time_ci95), note))
    if m.expected_collisions is not None:
        lo, hi = s.collisions_ci95
        note = ""
        if s.collisions_total == 0:
            hi, note = max(hi, 3.0 / s.episodes), "no collision simulated: CI up to 3 / episodes"
        found.append(("collisions", m.expected_collisions, s.collisions_mean, (lo, hi), note))
    if m.expected_time_s is not None:
        ci95 = wilson_interval(s.successes, s.episodes)
        note = "the model assumes every mission arrives"
        found.append(("success", 1.0, s.success_rate, ci95, note))
    rows = []
    for metric, model, simulated, ci95, note in found:
        limits = (getattr(tolerance, metric), floors[metric])
        rows.append(
            compare(index, m.length_m, metric, variant, model, simulated, ci95, *limits, note)
        )
    return rows


def validate(
    model: ModelResult, simulation: Any | None, tolerance: Any, duty_cycle: float
) -> ValidationResult | None:
    """Compare the judged variant's ``model`` with ``simulation`` per mission and metric;
    ``None`` without one (``--no-sim``).

    Parameters
    ----------
    tolerance : the spec's ``model.validation_tolerance`` (attributes ``time``,
        ``collisions``, ``success``: relative tolerances [-]).
    duty_cycle : the spec's duty cycle tau [s], the absolute floor of the time comparison.
    """
    if simulation is None:
        return None
    rows: list[ValidationRow] = []
    for index, (m, s) in enumerate(zip(model.missions, simulation.missions, strict=True)):
        rows += _mission_rows(index, m, s, model.variant, tolerance, duty_cycle)
    return ValidationResult(tuple(rows))
