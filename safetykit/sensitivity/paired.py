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
with its halving check, on each output that varies. The dose-response curves and the
simulator margins are :mod:`safetykit.sensitivity.dose`.

The factors and the design's points are :mod:`safetykit.sensitivity.paired_design`, the
per-point outputs and their fits :mod:`safetykit.sensitivity.paired_fit` (their names are
re-exported here); this module holds the sizes, the plan and the stage.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from safetykit.errors import OptionError
from safetykit.results.paired import OUTPUTS, PairedFactor, PairedSensitivity
from safetykit.sensitivity import dose as dose_module
from safetykit.sensitivity.dose import run_variants
from safetykit.sensitivity.dose import scaled_fault as scaled_fault
from safetykit.sensitivity.factors import check_samples
from safetykit.sensitivity.paired_design import EXTRA as EXTRA
from safetykit.sensitivity.paired_design import WORLD_FIELDS as WORLD_FIELDS
from safetykit.sensitivity.paired_design import paired_factors, point_params, sobol_design
from safetykit.sensitivity.paired_fit import FITTED as FITTED
from safetykit.sensitivity.paired_fit import MIN_DIFFERING as MIN_DIFFERING
from safetykit.sensitivity.paired_fit import fit_output
from safetykit.sensitivity.paired_fit import not_informative as not_informative
from safetykit.sensitivity.paired_fit import point_noise as point_noise
from safetykit.sim.engine import default_engine
from safetykit.sim.work import StageWork, simulator_stage, workers_of
from safetykit.spec import RobotSpec

log = logging.getLogger(__name__)

POINTS, QUICK_POINTS = 256, 128
"""Sobol points of the design (powers of 2)."""
POINTS_PER_TERM = 3
"""The design has at least this many points per term of a linear surrogate (factors + 1),
rounded up to a power of 2: the surrogate's basis may use a third of the points."""
EPISODES, QUICK_EPISODES = 16, 4
"""Paired episodes per design point."""
CONF_LEVEL, RESAMPLES = 0.95, 200


# ----------------------------------------------------------------------------- budget
def design_points(factors: int, quick: bool = False) -> int:
    """The default Sobol points: :data:`POINTS` (:data:`QUICK_POINTS`), raised to the power
    of 2 that gives :data:`POINTS_PER_TERM` points per linear term."""
    least = POINTS_PER_TERM * (factors + 1)
    return max(QUICK_POINTS if quick else POINTS, 2 ** math.ceil(math.log2(least)))


def child(seq: np.random.SeedSequence, index: int) -> np.random.SeedSequence:
    """The ``index``-th independent stream of ``seq`` (no state is mutated)."""
    return np.random.SeedSequence(seq.entropy, spawn_key=(*seq.spawn_key, index))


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
    curves: tuple  # of safetykit.sensitivity.dose.CurvePlan; empty without dose-response
    severities: tuple[float, ...]
    dose_episodes: int

    @property
    def dose_runs(self) -> int:
        """Simulated variants of the dose-response (the nominal one and every level > 0)."""
        if not self.curves:
            return 0
        levels = dose_module.levels_for
        return 1 + sum(sum(1 for s in levels(c, self.severities) if s > 0) for c in self.curves)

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
            found.append(
                dose_module.dose_work(
                    spec, self.curves, self.severities, self.dose_episodes, count, self.mission
                )
            )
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
    d_e = int(dose_episodes or dose_module.episodes_default(quick))
    if min(e, d_e) < 2:
        raise OptionError(f"episodes per point and per level must be at least 2, got {e}, {d_e}")
    factors, notes = paired_factors(spec, mission=mission, extra=extra)
    n = check_samples(points or design_points(len(factors), quick), "points")
    curves = tuple(dose_module.plan_curves(spec, factors)) if dose else ()
    return PairedPlan(
        factors, notes, n, e, mission, curves, dose_module.ladder(quick, severities), d_e
    )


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
    workers: int | None = None,
    scheduler: str | None = None,
    engine: str | None = None,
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
        Run the dose-response (:func:`safetykit.sensitivity.dose.dose_response`) at these
        severities with this many episodes per level (defaults there).
    workers, scheduler, engine, progress
        As in :func:`safetykit.sim.simulate`; ``progress`` receives episode increments
        (total :attr:`PairedPlan.total_episodes`).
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
    seed_int = int(sim_seed if sim_seed is not None else child(root, 1).generate_state(1)[0])
    factors, n, e = plan.factors, plan.points, plan.episodes
    X = sobol_design(len(factors), n, child(root, 0))
    cache: dict = {}
    built = [point_params(spec, factors, row, mission, cache) for row in X]
    X = np.array([used for _, used in built])
    runs, count = run_variants(
        [p for p, _ in built],
        seed=seed_int,
        episodes=e,
        mission=mission,
        workers=workers,
        scheduler=scheduler,
        engine=engine,
        progress=progress,
    )
    names = [f.name for f in factors]
    outputs = {
        name: fit_output(
            name,
            X,
            np.stack([r.values(name) for r in runs]),
            names,
            seed=child(root, 2 + k),
            resamples=resamples,
            conf_level=conf_level,
        )
        for k, name in enumerate(OUTPUTS)
    }
    steps, wall = sum(r.steps for r in runs), time.perf_counter() - start
    log.info("paired design: %d points x %d episodes, %d steps in %.1f s", n, e, steps, wall)
    response = None
    if plan.curves:
        response = dose_module.dose_response(
            spec,
            plan.curves,
            severities=plan.severities,
            episodes=plan.dose_episodes,
            seed=seed_int,
            mission=mission,
            workers=workers,
            scheduler=scheduler,
            engine=engine,
            progress=progress,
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
        engine=engine or default_engine(),
        conf_level=conf_level,
        notes=plan.notes,
    )
