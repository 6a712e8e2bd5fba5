"""The fused-sigma sweep: model and simulator metrics as every sensor gets noisier.

The report's "curves against the fused sigma" are computed here, in the pipeline, so the
report only draws them. Every sensor's sigma is scaled by one factor ``s``; the fused sigma is
homogeneous of degree one in the sigmas (``sigma_f(s * sigma) = s * sigma_f(sigma)``, docs/model.md
"Sensor fusion"), so the factors are chosen to put the fused sigma on an even grid from 0 to
``TOP_OVER_BAND * b_Y``, where the miss probability is substantial (about 0.25 for unbiased
errors in the ``corrected`` variant). A spec whose sigmas are all zero (perfect sensing) is
swept along a uniform profile, 1 m for every sensor before scaling.

The model is evaluated at ``MODEL_POINTS`` points in one vectorised call per mission
(:func:`safetykit.model.evaluate`); the simulator at ``SIM_POINTS`` points in one
:func:`safetykit.sim.simulate` call with per-episode sigmas, for the first mission only.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Callable
from typing import TypedDict

import numpy as np

from safetykit import model
from safetykit.model import fusion
from safetykit.results import SweepMission, SweepResult
from safetykit.sim import simulate
from safetykit.sim.checkpoint import ChunkStore
from safetykit.spec import RobotSpec

log = logging.getLogger(__name__)

MODEL_POINTS = 41
"""Model points on the fused-sigma grid (0 included)."""
SIM_POINTS = 5
"""Simulated points, evenly spread over the same range (0 included)."""
TOP_OVER_BAND = 1.5
"""Top of the sweep as a multiple of the yellow band b_Y."""
SIM_EPISODES = 200
"""Episodes per simulated point (capped by the spec's ``simulation.episodes``)."""
QUICK_SIM_EPISODES = 40
"""Episodes per simulated point in a quick run."""
Z95 = 1.959963984540054
"""Two-sided 95 % standard normal quantile."""

#: A progress reporter: called with a stage name and its total, returns an ``advance(n)``.
ProgressFactory = Callable[[str, int], Callable[[int], None]]


def sigma_profile(spec: RobotSpec) -> tuple[np.ndarray, str]:
    """The per-sensor sigmas ``(n,)`` [m] the sweep scales, and where they come from: the
    spec's if any is positive (``spec``), else 1 m for every sensor (``uniform``)."""
    sigmas = np.asarray(spec.sigmas, dtype=float)
    if np.any(sigmas > 0):
        return sigmas, "spec"
    return np.ones_like(sigmas), "uniform"


def _variant_fused_sigma(
    fused: fusion.FusedErrors, variant: str, sigmas: np.ndarray, injection: str
) -> float:
    """Fused sigma of ``sigmas`` with the weights the variant uses (raw for ``paper``) [m]."""
    weights = fused.weights_raw if variant == "paper" else fused.weights_normalised
    return float(fusion.fused_sigma(weights, sigmas, fused.correlation.matrix, injection))


def _optional(values: np.ndarray, valid: np.ndarray) -> tuple[float | None, ...]:
    return tuple(float(x) if ok else None for x, ok in zip(values, valid, strict=True))


def _mean_ci(values: np.ndarray) -> tuple[float, tuple[float, float]]:
    """Mean of ``(episodes,)`` non-negative samples (at least one) and its 95 % normal
    interval, clipped at 0 (times and counts cannot be negative)."""
    mean = float(values.mean())
    half = Z95 * float(values.std(ddof=1)) / math.sqrt(values.size) if values.size > 1 else 0.0
    return mean, (max(0.0, mean - half), mean + half)


def _model_curves(
    spec: RobotSpec, variant: str, fused: fusion.FusedErrors, grid: np.ndarray
) -> list[SweepMission]:
    """E[T], E[CC], Pr(miss) of every mission at the fused sigmas ``grid`` [m]."""
    missions = []
    for index, mission in enumerate(spec.missions):
        inputs = model.model_inputs_for_spec(spec, variant, index, fused)
        out = model.evaluate(dataclasses.replace(inputs, sigma_f=grid), variant)
        missions.append(
            SweepMission(
                length_m=float(mission.length_m),
                expected_time_s=_optional(out.expected_time, out.valid),
                expected_collisions=_optional(out.expected_collisions, out.valid),
                p_miss=tuple(float(p) for p in out.p_miss),
            )
        )
    return missions


class _SimulatedStats(TypedDict):
    """The ``sim_*`` fields of a :class:`SweepMission`, from :func:`_simulated`."""

    sim_time_mean_s: tuple[float | None, ...]
    sim_time_ci95: tuple[tuple[float, float] | None, ...]
    sim_collisions_mean: tuple[float, ...]
    sim_collisions_ci95: tuple[tuple[float, float], ...]
    sim_success_rate: tuple[float, ...]


def _simulated(
    spec: RobotSpec,
    profile: np.ndarray,
    scales: np.ndarray,
    *,
    seed: int,
    episodes: int,
    workers: int | None,
    progress: ProgressFactory | None,
    scheduler: str | None = None,
    checkpoints: ChunkStore | None = None,
) -> _SimulatedStats:
    """Simulate the first mission at every factor of ``scales`` in one batched call: episode
    block ``j`` (``episodes`` rows) runs with sigmas ``scales[j] * profile``; ``checkpoints``
    keeps the finished chunks so an interrupted run resumes (``None``: none)."""
    first = spec.model_copy(update={"missions": spec.missions[:1]})
    sigmas = np.repeat(scales[:, None] * profile[None, :], episodes, axis=0)
    total = sigmas.shape[0]
    report = progress("sigma sweep", total) if progress else None
    result = simulate(
        first,
        seed=seed,
        episodes=total,
        sigmas=sigmas,
        workers=workers,
        scheduler=scheduler,
        checkpoints=checkpoints,
        keep_trajectories=0,
        progress=report,
    )
    mission = result.missions[0]
    times = np.asarray(mission.times_s, dtype=float).reshape(len(scales), episodes)
    collisions = np.asarray(mission.collisions, dtype=float).reshape(len(scales), episodes)
    success = np.asarray(mission.success, dtype=bool).reshape(len(scales), episodes)
    # As in the simulator's own summary, times are over the successful episodes only: a
    # timeout is censored, not a traversal time.
    time_stats = [
        _mean_ci(row[ok]) if ok.any() else (None, None)
        for row, ok in zip(times, success, strict=True)
    ]
    collision_stats = [_mean_ci(row) for row in collisions]  # episodes >= 2 per row
    return {
        "sim_time_mean_s": tuple(m for m, _ in time_stats),
        "sim_time_ci95": tuple(ci for _, ci in time_stats),
        "sim_collisions_mean": tuple(m for m, _ in collision_stats),
        "sim_collisions_ci95": tuple(ci for _, ci in collision_stats),
        "sim_success_rate": tuple(float(s) for s in success.mean(axis=1)),
    }


def sigma_sweep(
    spec: RobotSpec,
    *,
    fused: fusion.FusedErrors,
    variant: str,
    seed: int,
    with_simulation: bool,
    quick: bool,
    workers: int | None = None,
    progress: ProgressFactory | None = None,
    scheduler: str | None = None,
    checkpoints: ChunkStore | None = None,
) -> SweepResult:
    """Model (and simulator) metrics against the fused sigma, every sensor's sigma scaled.

    Parameters
    ----------
    with_simulation, quick
        Also simulate the first mission at ``SIM_POINTS`` points (``quick``: fewer episodes
        per point), episodes keyed by (``seed``, mission, episode).
    progress
        Optional progress reporter; called once with ``("sigma sweep", episodes)``.
    checkpoints
        Where finished chunks are kept so an interrupted run resumes; ``None`` keeps none.

    Returns
    -------
    SweepResult
        Curves of ``variant`` on a fused-sigma grid from 0 to ``TOP_OVER_BAND * b_Y`` [m],
        and the correlation matrix used.
    """
    profile, source = sigma_profile(spec)
    injection = spec.fusion.injection
    unit = _variant_fused_sigma(fused, variant, profile, injection)
    if not unit > 0:  # the noisy sensors carry no weight: sweep them all instead
        profile, source = np.ones_like(profile), "uniform"
        unit = _variant_fused_sigma(fused, variant, profile, injection)
    top = TOP_OVER_BAND * spec.yellow_band
    scale = np.linspace(0.0, top / unit, MODEL_POINTS)
    grid = scale * unit
    missions = _model_curves(spec, variant, fused, grid)

    sim_scale = sim_grid = episodes = sim_mission = None
    if with_simulation:
        episodes = QUICK_SIM_EPISODES if quick else SIM_EPISODES
        episodes = max(2, min(episodes, spec.simulation.episodes))
        sim_scale = np.linspace(0.0, top / unit, SIM_POINTS)
        sim_grid = sim_scale * unit
        stats = _simulated(
            spec,
            profile,
            sim_scale,
            seed=seed,
            episodes=episodes,
            workers=workers,
            progress=progress,
            scheduler=scheduler,
            checkpoints=checkpoints,
        )
        missions[0] = dataclasses.replace(missions[0], **stats)
        sim_mission = 0
        log.info("sigma sweep simulated %d points x %d episodes", SIM_POINTS, episodes)

    spec_sigma = fused.raw_fused_sigma_m if variant == "paper" else fused.fused_sigma_m
    rho = fused.correlation.matrix
    return SweepResult(
        variant=variant,
        sensor_names=tuple(spec.sensor_names),
        sigma_profile=tuple(float(s) for s in profile),
        profile_source=source,
        scale=tuple(float(s) for s in scale),
        fused_sigma_m=tuple(float(s) for s in grid),
        sim_scale=None if sim_scale is None else tuple(float(s) for s in sim_scale),
        sim_fused_sigma_m=None if sim_grid is None else tuple(float(s) for s in sim_grid),
        sim_episodes_per_point=episodes,
        sim_mission=sim_mission,
        spec_fused_sigma_m=float(spec_sigma),
        yellow_band_m=float(spec.yellow_band),
        correlation=tuple(tuple(float(x) for x in row) for row in rho),
        correlation_min_eigenvalue=float(fused.correlation.min_eigenvalue),
        missions=tuple(missions),
    )
