"""Reproduce the paper's experiments (Sec. IV, Fig. 4-7): model against simulator, point by point.

The experiment grid is data (:mod:`safetykit.paper.grid`); :func:`run_validation` simulates
every distinct configuration once, evaluates both model variants (and the ``calibrated`` sweep
constant fitted to this run, :mod:`safetykit.paper.calibration`) at every point, judges the paper's
claims (:mod:`safetykit.paper.claims`) and returns one frozen :class:`ValidationResult` that
the report, the CSV and the Markdown summary only read.

Every point (every reading of the paper's ambiguities, :data:`~safetykit.paper.grid.DECISIONS`)
shares one seed, so episode ``i`` of two points with the same arena, obstacles and path length
drives through the same world: extra times of a faulty sensor are paired differences against
the fault-free baseline.
"""

from __future__ import annotations

import csv
import io
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from safetykit import DomainError
from safetykit.paper import calibration
from safetykit.paper.grid import DECISIONS, GridPoint, model_spec, paper_grid
from safetykit.paper.results import Z95, RunSummary, SourceRow, ValidationResult
from safetykit.sim import behaviour_digest, simulate
from safetykit.spec import RobotSpec, load_spec

FULL_EPISODES = 1000
"""Episodes per simulated point in the full run (the paper ran 10)."""
QUICK_EPISODES = 100
"""Episodes per simulated point in ``--quick``."""
CENSORED_LIMIT = 0.05
"""A simulated point with more timed-out episodes than this fraction is *censored*: the mean
time of the episodes that arrived describes only the easier worlds, and collision counts of
timed-out episodes cover more than one mission, so the point is shown (flagged) but left out
of the model comparisons (errors, fit, claims 1, 3 and 4). Fixed before any run."""

#: A progress reporter: called with a stage name and its total, returns an ``advance(n)``.
ProgressFactory = Callable[[str, int], Callable[[int], None]]


# ----------------------------------------------------------------------------- simulation
@dataclass(frozen=True)
class SimOutcome:
    """One simulated configuration: the simulator's summary and the per-episode times.

    ``mission`` is the :class:`~safetykit.results.MissionSimulation` of its only mission, or
    ``None`` when the configuration could not be simulated (``note`` says why).
    """

    mission: Any | None
    note: str
    robot_steps: int


def _outcome(spec: RobotSpec | None, advance, **options: Any) -> SimOutcome:
    """One configuration simulated (``options``: :func:`~safetykit.sim.simulate`'s), or why
    it was not."""
    note = "not simulated: the mission does not fit this arena"
    if spec is not None:
        try:
            result = simulate(spec, keep_trajectories=0, progress=advance, **options)
        except DomainError as exc:
            note = f"not simulated: {exc}"
        else:
            return SimOutcome(result.missions[0], "", int(result.robot_steps))
    if advance:
        advance(options["episodes"])
    return SimOutcome(None, note, 0)


def mean_ci(samples: np.ndarray) -> tuple[float, tuple[float, float]]:
    """Mean of ``(episodes,)`` samples and its 95 % normal confidence interval."""
    values = np.asarray(samples, dtype=float)
    mean = float(values.mean())
    half = Z95 * float(values.std(ddof=1)) / math.sqrt(values.size) if values.size > 1 else 0.0
    return mean, (mean - half, mean + half)


def restricted_times(mission: Any) -> np.ndarray:
    """Per-episode times with every timeout at the timeout, ``(episodes,)`` [s].

    Their mean is the restricted mean traversal time (horizon: the timeout), an unbiased
    statistic under censoring at a fixed horizon; differences of two configurations over the
    same episodes (same worlds) are paired.
    """
    return np.minimum(np.asarray(mission.times_s, dtype=float), float(mission.timeout_s))


def simulator_row(point: GridPoint, outcome: SimOutcome, base: SimOutcome | None) -> SourceRow:
    """The simulator's row of one point.

    ``time_s`` is the simulator's own mean over the episodes that reached the goal, with its
    bootstrap CI; collisions are over every episode. ``extra_time_s`` is the paired difference
    against ``base`` over the episodes that reached the goal in both runs (:func:`paired_extra`:
    episode ``i`` of both shares its world and streams), the fault's added timeouts its own
    column, and the restricted-time difference (:func:`restricted_times`) kept beside them.
    """
    mission = outcome.mission
    if mission is None:
        return SourceRow(point.key, "simulator", False, False, outcome.note)
    censored = mission.timeouts > CENSORED_LIMIT * mission.episodes
    extra = extra_ci = pairs = added = restricted = None
    if base is not None and base.mission is not None:
        extra, extra_ci, pairs, added = paired_extra(mission, base.mission)
        restricted = mean_ci(restricted_times(mission) - restricted_times(base.mission))[0]
    note = ""
    if censored:
        note = (
            f"{mission.timeouts} of {mission.episodes} episodes timed out at "
            f"{mission.timeout_s:.4g} s: not compared with the model"
        )
    return SourceRow(
        point=point.key,
        source="simulator",
        valid=mission.time_mean_s is not None,
        censored=censored,
        note=note,
        time_s=mission.time_mean_s,
        time_ci95=None if mission.time_ci95 is None else tuple(mission.time_ci95),
        collisions=mission.collisions_mean,
        collisions_ci95=tuple(mission.collisions_ci95),
        extra_time_s=extra,
        extra_time_ci95=extra_ci,
        success_rate=mission.success_rate,
        timeouts=mission.timeouts,
        episodes=mission.episodes,
        extra_pairs=pairs,
        extra_timeouts=added,
        extra_time_restricted_s=restricted,
    )


def paired_extra(mission: Any, base: Any):
    """``(extra time, its 95 % CI, pairs, added timeouts)`` of ``mission`` over ``base``.

    The extra time is the mean per-episode difference over the episodes that reached the goal
    in both runs (``pairs`` of them; ``None`` and ``None`` if none did); ``added timeouts``
    counts the episodes that reached the goal in the baseline but not with the fault.
    """
    arrived, arrived_base = np.asarray(mission.success, bool), np.asarray(base.success, bool)
    both = arrived & arrived_base
    added = int(np.count_nonzero(arrived_base & ~arrived))
    if not both.any():
        return None, None, 0, added
    times, base_times = np.asarray(mission.times_s, float), np.asarray(base.times_s, float)
    extra, ci = mean_ci(times[both] - base_times[both])
    return extra, ci, int(both.sum()), added


def simulator_digest() -> str:
    """The simulator's version digest: 12 hex digits hashing the outcomes of a fixed
    reference batch (:func:`safetykit.sim.digest.behaviour_digest`), so moving code keeps it
    and a change of the simulated outcomes moves it (provenance of the calibration)."""
    return behaviour_digest()


# ----------------------------------------------------------------------------- the run
def run_validation(
    points: tuple[GridPoint, ...] | None = None,
    *,
    seed: int = 0,
    episodes: int = FULL_EPISODES,
    quick: bool = False,
    workers: int | None = None,
    progress: ProgressFactory | None = None,
    command: str = "",
    scheduler: str | None = None,
) -> ValidationResult:
    """Run the validation study: simulate, evaluate every model variant, fit, judge the claims.

    Parameters
    ----------
    points : the grid (default :func:`paper_grid`).
    seed : seed of every simulated episode (one seed for all points: common random numbers).
    episodes : simulated episodes per distinct configuration.
    quick : recorded in the result (a quick run is labelled as such everywhere).
    workers : simulator processes (default: the simulator's).
    progress : optional progress reporter (one ``simulator`` stage, one tick per episode).
    command : the command line, for the record.
    scheduler : the Dask cluster to simulate on instead of local processes.
    """
    start = time.time()
    started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime(start))
    points = tuple(points if points is not None else paper_grid())
    bases = {robot: load_spec(robot) for robot in sorted({p.robot for p in points})}
    resolved = {p.key: model_spec(p, bases[p.robot]) for p in points}
    unique: dict[str, RobotSpec | None] = {}  # every distinct configuration once
    for p in points:
        unique.setdefault(p.sim_key, resolved[p.key][0])
    advance = progress("simulator", episodes * len(unique)) if progress else None
    options = {"seed": seed, "episodes": episodes, "workers": workers, "scheduler": scheduler}
    outcomes = {key: _outcome(spec, advance, **options) for key, spec in unique.items()}
    by_key = {p.key: p for p in points}
    sim_rows = {}
    for p in points:
        base = outcomes[by_key[p.baseline].sim_key] if p.baseline in by_key else None
        sim_rows[p.key] = simulator_row(p, outcomes[p.sim_key], base)
    analysis = calibration.analyse(points, {k: v[1] for k, v in resolved.items()}, sim_rows)
    run = RunSummary(
        started=started,
        seed=seed,
        episodes=episodes,
        quick=quick,
        wall_s=round(time.time() - start, 1),
        robot_steps=sum(o.robot_steps for o in outcomes.values()),
        simulated_configurations=sum(o.mission is not None for o in outcomes.values()),
        command=command,
        simulator_digest=simulator_digest(),
    )
    return ValidationResult(
        points=points,
        rows=analysis.rows,
        calibration=analysis.calibration,
        errors=analysis.errors,
        readings=analysis.readings,
        claims=analysis.claims,
        decisions=DECISIONS,
        run=run,
    )


# ----------------------------------------------------------------------------- CSV
CSV_COLUMNS = (
    *("experiment", "figure", "point", "robot", "reported", "arena", "radius", "sigma_reading"),
    *("injection", "persistence", "faulty", "group", "x_label", "x_value", "path_length_m"),
    *("obstacles", "box_side_m", "source", "valid", "censored", "time_s", "time_ci_low"),
    *("time_ci_high", "time_error_pct", "collisions", "collisions_ci_low", "collisions_ci_high"),
    *("collisions_error", "extra_time_s", "extra_time_ci_low", "extra_time_ci_high"),
    *("extra_pairs", "extra_timeouts", "extra_time_restricted_s", "p_miss", "success_rate"),
    *("timeouts", "episodes", "controller", "note"),
)


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "" if not math.isfinite(value) else f"{value:.6g}"
    return str(value)


def validation_csv(result: ValidationResult) -> str:
    """``paper-validation.csv``: one row per grid point and source, :data:`CSV_COLUMNS`."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    points = {p.key: p for p in result.points}
    for row in result.rows:
        p = points[row.point]
        updates = dict(p.updates)
        derived = {
            "path_length_m": updates["missions"][0]["length"],
            "obstacles": updates["environment.obstacles.count"],
        }
        for name in ("time", "collisions", "extra_time"):
            low, high = getattr(row, f"{name}_ci95") or (None, None)
            derived[f"{name}_ci_low"], derived[f"{name}_ci_high"] = low, high
        # every other column is the row's (SourceRow) or the point's (GridPoint) field
        values = [
            derived[c] if c in derived else getattr(row if hasattr(row, c) else p, c)
            for c in CSV_COLUMNS
        ]
        writer.writerow([_cell(v) for v in values])
    return buffer.getvalue()
