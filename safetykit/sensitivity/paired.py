"""Paired-world simulator sensitivity: a Sobol design over fault severities, the same worlds
at every point, a surrogate's indices (docs/sensitivity-paired.md).

Factors (:func:`paired_factors`): the severity in [0, 1] of every fault mode each sensor
lists under ``sensors[].faults`` (0 = nominal, 1 = the fault as declared,
:func:`~safetykit.sensitivity.dose.scaled_fault`), a default noise for a sensor listing
none, and the ``sensitivity.extra_factors`` that change what the simulator does but not the
worlds it draws (an obstacle count would unpair the points). The design is ``points``
scrambled Sobol points (:class:`scipy.stats.qmc.Sobol`, a power of 2, seeded from a
:class:`numpy.random.SeedSequence`); every point drives the *same* ``episodes`` episodes of
the first mission (episode ``i`` is ``SeedSequence([seed, mission, i])`` at every point:
the same worlds and streams, common random numbers), all points as one batch of chunks
through the one executor (:func:`~safetykit.sensitivity.dose.run_variants`: local processes
or the Dask cluster).

Per point, the means of :data:`~safetykit.results.paired.OUTPUTS` and their noise; the
indices are the surrogate estimator's (:func:`safetykit.sensitivity.surrogate.fit_indices`),
with its halving check, on each output that varies. The estimator gets the per-episode
outputs: the indices are those of the response averaged over infinitely many worlds, and their
intervals (and each sensor's share interval, ``PairedOutput.share_ci``) come from a bootstrap
over the design points and the worlds together (docs/sensitivity-paired.md, "Intervals").
The dose-response curves and the simulator margins are :mod:`safetykit.sensitivity.dose`.

"""

from __future__ import annotations

import logging
import math
import pickle
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import qmc

from safetykit.errors import OptionError
from safetykit.results.paired import (
    OUTPUTS,
    Convergence,
    PairedFactor,
    PairedOutput,
    PairedSensitivity,
)
from safetykit.sensitivity.dose import (
    DOSE_EPISODES,
    QUICK_DOSE_EPISODES,
    SCALING,
    CurvePlan,
    LevelJudge,
    dose_response,
    dose_runs,
    dose_work,
    ladder,
    plan_curves,
    run_variants,
    scaled_fault,
    traversal_time,
)
from safetykit.sensitivity.factors import check_samples, child_seed, rare_events, typed_value
from safetykit.sensitivity.faults import mission_subset
from safetykit.sensitivity.surrogate import fit_indices, group_intervals, halving_check
from safetykit.sim.checkpoint import ChunkStore
from safetykit.sim.engine import ENGINE
from safetykit.sim.params import SimParams, params_from_spec
from safetykit.sim.work import StageWork, simulator_stage, workers_of
from safetykit.spec import RobotSpec
from safetykit.spec.sensors import envelope_faults, fault_label

log = logging.getLogger(__name__)

POINTS, QUICK_POINTS = 256, 128
"""Sobol points of the design (powers of 2)."""
POINTS_PER_TERM = 3
"""The design has at least this many points per term of a linear surrogate (factors + 1),
rounded up to a power of 2: the surrogate's basis may use a third of the points."""
EPISODES, QUICK_EPISODES = 16, 4
"""Paired episodes per design point."""
CONF_LEVEL, RESAMPLES = 0.95, 200
FITTED = ("min_clearance_m", "collisions", "success_rate", "time_s")
"""Outputs the surrogate is fitted to (``timeout_rate`` is ``1 - success_rate``)."""


# ----------------------------------------------------------------------------- factors
#: SimParams fields a world is drawn from (safetykit.sim.world): a factor changing one of
#: them draws other worlds from the same seeds, which unpairs the design.
WORLD_FIELDS = (
    "arena_w",
    "arena_h",
    "obstacle_count",
    "count_fixed",
    "cylinders",
    "mean_radius",
    "size_spread",
    "clustering_k",
    "missions",
    "wall_margin",
    "site",
    "footprint",
    "r_red",
    "movers",
)
EXTRA = ("paired", "all", "none")
"""Which ``extra_factors`` enter the design: those that keep the worlds (default), all, none."""


def _simulator_changes(spec: RobotSpec, path: str, bounds, mission: int) -> tuple[bool, bool]:
    """Whether ``path`` at its two bounds gives the simulator different parameters, and
    whether it changes what the worlds are drawn from (:data:`WORLD_FIELDS`)."""
    ends = []
    for bound in bounds:
        changed = spec.with_values({path: typed_value(spec, path, bound)})
        ends.append(params_from_spec(mission_subset(changed, [mission])))
    world = any(
        pickle.dumps(getattr(ends[0], f)) != pickle.dumps(getattr(ends[1], f)) for f in WORLD_FIELDS
    )
    return pickle.dumps(ends[0]) != pickle.dumps(ends[1]), world


def paired_factors(
    spec: RobotSpec, *, mission: int = 0, extra: str = "paired"
) -> tuple[tuple[PairedFactor, ...], tuple[str, ...]]:
    """The design's factors (module docstring) and notes about them.

    A fault mode listed twice by one sensor enters once, as its first fault (two faults of one
    mode cannot be on together, docs/sensors.md). ``extra`` (:data:`EXTRA`) also admits the
    extra factors that change the worlds (``all``: the points no longer share their worlds'
    effect), or none.
    """
    if extra not in EXTRA:
        raise OptionError(f"extra must be one of {EXTRA}, got {extra!r}")
    factors, notes = [], []
    for i, sensor in enumerate(spec.sensors):
        listed = list(envelope_faults(sensor))  # declared, else the kind's (docs/sensors.md)
        source = "declared" if sensor.faults else "default"
        seen: set[str] = set()
        for fault in listed:
            if fault.mode in seen:
                notes.append(
                    f"{sensor.name}: {fault_label(fault)} is left out of the design (a second "
                    f"{fault.mode} fault; the design scales the first one listed)"
                )
                continue
            seen.add(fault.mode)
            label, how = fault_label(fault), SCALING[fault.mode]
            named = (f"{sensor.name}.{fault.mode}", "fault", sensor.name, i, fault.mode, label, how)
            factors.append(PairedFactor(*named, (0.0, 1.0), source, fault))
        if source == "default":
            shown = ", ".join(fault_label(f) for f in listed)
            notes.append(f"{sensor.name} lists no faults: its kind's envelope, {shown}")
    for item in spec.sensitivity.extra_factors if extra != "none" else ():
        bounds = (float(item.bounds[0]), float(item.bounds[1]))
        changes, world = _simulator_changes(spec, item.path, bounds, mission)
        if not changes:
            notes.append(f"{item.path} does not change the simulator: left out of the design")
            continue
        if world and extra == "paired":
            notes.append(
                f"{item.path} changes the worlds the episodes are drawn from: left out of the "
                "paired design (it would unpair the points; extra='all' includes it)"
            )
            continue
        label, how = f"{item.path} on {list(bounds)}", "the field's value, uniform on its bounds"
        described = (item.path, "path", None, None, None, label, how)
        factors.append(PairedFactor(*described, bounds, "extra", path=item.path))
    return tuple(factors), tuple(notes)


# ----------------------------------------------------------------------------- design
def sobol_design(dimensions: int, points: int, seed: np.random.SeedSequence) -> np.ndarray:
    """``(points, dimensions)`` scrambled Sobol points in the unit cube (its first half is
    itself balanced: the halving check refits on it)."""
    check_samples(points, "points")
    sampler = qmc.Sobol(d=dimensions, scramble=True, seed=np.random.default_rng(seed))
    return sampler.random_base2(int(math.log2(points)))


def point_params(spec, factors, row, mission: int = 0, cache=None) -> tuple[SimParams, np.ndarray]:
    """The parameters of one design ``row`` (unit cube) and the row as simulated (an extra
    factor's value rounded for an integer field, rescaled to the unit cube); the nominal
    parameters with the extra factors' values are cached per value in ``cache``."""
    cache = {} if cache is None else cache
    updates, used = {}, np.array(row, dtype=float)
    for j, f in enumerate(factors):
        if f.kind == "path" and f.path is not None:
            low, high = f.bounds
            value = typed_value(spec, f.path, low + row[j] * (high - low))
            updates[f.path] = value
            used[j] = (value - low) / (high - low) if high > low else 0.0
    key = tuple(sorted(updates.items()))
    if key not in cache:
        cache[key] = params_from_spec(spec.with_values(updates) if updates else spec)
    params = cache[key]
    traversal = traversal_time(params, mission)
    faults = [
        (f.sensor_index, scaled)
        for f, s in zip(factors, row, strict=True)
        if f.kind == "fault" and (scaled := scaled_fault(f.fault, s, traversal)) is not None
    ]
    return (params.with_faults(faults) if faults else params), used


# ----------------------------------------------------------------------------- outputs
def point_noise(per_episode: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(noise_var, paired_noise_var)``, each ``(points,)``, of per-point means of
    ``per_episode`` ``(points, episodes)``.

    ``noise_var`` is each point's per-episode variance over the episodes; ``paired`` first
    subtracts each episode's mean over the points (a world's effect common to every point,
    which adds no variance between points), scaled by ``P / (P - 1)`` for that mean.
    """
    points, episodes = per_episode.shape
    if episodes < 2:
        nan = np.full(points, np.nan)
        return nan, nan
    naive = per_episode.var(axis=1, ddof=1) / episodes
    centred = per_episode - per_episode.mean(axis=0, keepdims=True)
    scale = points / (points - 1) if points > 1 else 1.0
    return naive, centred.var(axis=1, ddof=1) * scale / episodes


def not_informative(y: np.ndarray) -> str:
    """Why the per-point means ``y`` cannot give indices, or ``""``."""
    if np.ptp(y) <= 1e-9 * max(float(np.max(np.abs(y))), 1e-300):
        return f"constant ({float(y[0]):.4g}) over the design: no indices"
    return rare_events(y, "points", "no indices")


def fit_output(
    name, X, per_episode, names, *, seed, resamples, conf_level, groups=None
) -> PairedOutput:
    """One output: per-point means and noise, and (if it varies) the surrogate's indices
    and the halving check, fitted against the paired noise with the per-episode outputs
    (intervals over design points and worlds together); ``groups`` (sensor -> design
    columns) gives each sensor's share interval (``share_ci``)."""
    unit, group, _ = OUTPUTS[name]
    means = per_episode.mean(axis=1)
    naive, paired = point_noise(per_episode)
    if name not in FITTED:
        return PairedOutput(name, unit, group, means, naive, paired, False, note="1 - success_rate")
    if reason := not_informative(means):
        return PairedOutput(name, unit, group, means, naive, paired, False, note=reason)
    fit_seed, half_seed = (int(s) for s in seed.generate_state(2))
    # The surrogate is fitted against the pooled paired noise: per-point variances from a
    # few dozen episodes are too noisy to weight by (and 0 for an all-success point).
    points, episodes = per_episode.shape
    pooled = np.full(points, float(np.mean(paired)))
    dof = (points - 1) * (episodes - 1)
    options = {
        "resamples": resamples,
        "conf_level": conf_level,
        "noise_dof": dof,
        "per_episode": per_episode,
    }
    try:
        indices = fit_indices(X, means, pooled, list(names), seed=fit_seed, **options)
    except ValueError as exc:  # too few points for the factors: no indices, never converged
        reason = f"surrogate not fitted: {exc}"
        failed = Convergence(False, math.nan, math.nan, np.empty(0), None, reason)
        return PairedOutput(name, unit, group, means, naive, paired, True, None, failed, reason)
    check = halving_check(X, means, pooled, list(names), seed=half_seed, full=indices, **options)
    share_ci = group_intervals(indices, groups or {})
    # The rankings' convergence is the check on the sensor shares (PairedSensitivity.
    # share_convergence); a single factor's move is a diagnostic.
    note = "" if check.converged else f"per-factor halving check: {check.note}"
    return PairedOutput(
        name, unit, group, means, naive, paired, True, indices, check, note, share_ci
    )


# ----------------------------------------------------------------------------- budget
def design_points(factors: int, quick: bool = False) -> int:
    """The default Sobol points: :data:`POINTS` (:data:`QUICK_POINTS`), raised to the power
    of 2 that gives :data:`POINTS_PER_TERM` points per linear term."""
    least = POINTS_PER_TERM * (factors + 1)
    return max(QUICK_POINTS if quick else POINTS, 2 ** math.ceil(math.log2(least)))


# ----------------------------------------------------------------------------- the stage
@dataclass(frozen=True)
class PairedPlan:
    """What :func:`paired_sensitivity` will run (:func:`plan_paired`): for the budget check
    and a progress bar's total before any episode runs."""

    factors: tuple[PairedFactor, ...]
    notes: tuple[str, ...]
    points: int
    episodes: int
    mission: int
    curves: tuple[CurvePlan, ...]  # empty without dose-response
    severities: tuple[float, ...]
    dose_episodes: int

    @property
    def dose_runs(self) -> int:
        """Simulated variants of the dose-response (:func:`.dose.dose_runs`)."""
        return dose_runs(self.curves, self.severities) if self.curves else 0

    @property
    def total_episodes(self) -> int:
        """Episodes of the design and the dose-response together (the progress total)."""
        return self.points * self.episodes + self.dose_runs * self.dose_episodes

    def stages(self, spec: RobotSpec, workers: int | None = None) -> list[StageWork]:
        """The work estimate (:func:`safetykit.budget.simulator_stage`), one per part."""
        count = workers_of(workers)
        design = self.points * self.episodes
        found = [
            simulator_stage(spec, "sensitivity: paired design", design, (self.mission,), count)
        ]
        if self.curves:
            levels = (self.curves, self.severities, self.dose_episodes)
            found.append(dose_work(spec, *levels, count, self.mission))
        return found


def plan_paired(
    spec: RobotSpec,
    *,
    quick: bool = False,
    points: int | None = None,
    episodes: int | None = None,
    dose: bool = True,
    severities: Sequence[float] | None = None,
    dose_episodes: int | None = None,
    mission: int = 0,
    extra: str = "paired",
) -> PairedPlan:
    """The factors, design size and dose-response curves of ``spec`` (keywords as in
    :func:`paired_sensitivity`); :class:`OptionError` for a bad size."""
    e = int(episodes or (QUICK_EPISODES if quick else EPISODES))
    d_e = int(dose_episodes or (QUICK_DOSE_EPISODES if quick else DOSE_EPISODES))
    if min(e, d_e) < 2:
        raise OptionError(f"episodes per point and per level must be at least 2, got {e}, {d_e}")
    factors, notes = paired_factors(spec, mission=mission, extra=extra)
    n = check_samples(points or design_points(len(factors), quick), "points")
    curves = tuple(plan_curves(spec, factors)) if dose else ()
    return PairedPlan(factors, notes, n, e, mission, curves, ladder(quick, severities), d_e)


def paired_sensitivity(
    spec: RobotSpec,
    *,
    seed: int | np.random.SeedSequence | None = 0,
    sim_seed: int | None = None,
    quick: bool = False,
    points: int | None = None,
    episodes: int | None = None,
    dose: bool = True,
    severities: Sequence[float] | None = None,
    dose_episodes: int | None = None,
    mission: int = 0,
    judge: LevelJudge | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    checkpoints: ChunkStore | None = None,
    progress: Callable[[int], None] | None = None,
    resamples: int = RESAMPLES,
    conf_level: float = CONF_LEVEL,
    extra: str = "paired",
) -> PairedSensitivity:
    """The paired simulator sensitivity of ``spec``, with its dose-response and margins.

    Parameters
    ----------
    seed
        Roots the Sobol scrambling and the surrogates' bootstraps, and (without
        ``sim_seed``) the simulation seed: the same seed, the same result.
    sim_seed
        The episodes' seed (``SeedSequence([sim_seed, mission, i])``); pass the main
        simulation's seed to pair the design with its worlds.
    quick
        :data:`QUICK_POINTS` x :data:`QUICK_EPISODES` and the short dose ladder.
    points, episodes
        Sobol points (a power of 2; default :func:`design_points`) and paired episodes per
        point (default :data:`EPISODES`).
    dose, severities, dose_episodes
        Run the dose-response (:func:`safetykit.sensitivity.dose_response`) at these
        severities with this many episodes per level (defaults there).
    workers, scheduler, progress
        As in :func:`safetykit.sim.simulate`; ``progress`` receives episode increments
        (total :attr:`PairedPlan.total_episodes`).
    checkpoints
        Where finished chunks are kept so an interrupted run resumes; ``None`` keeps none.
    extra
        Which ``sensitivity.extra_factors`` enter the design (:func:`paired_factors`).
    """
    start = time.perf_counter()
    root = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
    plan = plan_paired(
        spec,
        quick=quick,
        points=points,
        episodes=episodes,
        dose=dose,
        severities=severities,
        dose_episodes=dose_episodes,
        mission=mission,
        extra=extra,
    )
    if plan.curves and judge is None:
        raise TypeError("the dose-response needs a judge (judge.criteria.judge_dose_level)")
    seed_int = int(sim_seed if sim_seed is not None else child_seed(root, 1).generate_state(1)[0])
    factors, n, e = plan.factors, plan.points, plan.episodes
    X = sobol_design(len(factors), n, child_seed(root, 0))
    cache: dict = {}
    built = [point_params(spec, factors, row, mission, cache) for row in X]
    X = np.array([used for _, used in built])
    executor: dict[str, Any] = {
        "workers": workers,
        "scheduler": scheduler,
        "progress": progress,
        "checkpoints": checkpoints,
    }
    runs, count = run_variants(
        [p for p, _ in built], seed=seed_int, episodes=e, mission=mission, **executor
    )
    names, fit = [f.name for f in factors], {"resamples": resamples, "conf_level": conf_level}
    groups = {
        sensor: tuple(j for j, f in enumerate(factors) if f.sensor == sensor)
        for sensor in dict.fromkeys(f.sensor for f in factors if f.sensor is not None)
    }
    outputs = {}
    for k, name in enumerate(OUTPUTS):
        per_episode = np.stack([r.values(name) for r in runs])
        outputs[name] = fit_output(
            name, X, per_episode, names, seed=child_seed(root, 2 + k), groups=groups, **fit
        )
    steps, wall = sum(r.steps for r in runs), time.perf_counter() - start
    log.info("paired design: %d points x %d episodes, %d steps in %.1f s", n, e, steps, wall)
    response = None
    if plan.curves and judge is not None:
        response = dose_response(
            spec,
            plan.curves,
            severities=plan.severities,
            episodes=plan.dose_episodes,
            seed=seed_int,
            judge=judge,
            mission=mission,
            **executor,
        )
    return PairedSensitivity(
        factors=factors,
        design=X,
        episodes=e,
        mission=mission,
        seed=seed_int,
        outputs=outputs,
        dose=response,
        robot_steps=steps,
        wall_s=round(wall, 3),
        workers=count,
        engine=ENGINE,
        conf_level=conf_level,
        notes=plan.notes,
    )
