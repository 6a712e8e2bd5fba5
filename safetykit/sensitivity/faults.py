"""Single-fault injection campaigns on the model and the simulator (paper Exp. III and IV).

The faulty sensor gets the top of ``sensitivity.sigma_bounds``, every other sensor is perfect
(or, correlated, shares the fault through the spec's correlation); the simulator half is
paired with one perfect-sensing baseline run (common random numbers). Also the simulator
helpers the sensitivity stage shares: :func:`mission_subset` and :func:`run_simulator`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from scipy import stats

from safetykit import fusion, model
from safetykit.results import FaultCampaign, FaultEffect
from safetykit.spec import RobotSpec


# ----------------------------------------------------------------------------- faults
def mission_subset(spec: RobotSpec, missions: Sequence[int]) -> RobotSpec:
    """A copy of ``spec`` with only the given missions (in that order)."""
    if tuple(missions) == tuple(range(len(spec.missions))):
        return spec
    kept = [spec.missions[i].model_dump(mode="json", exclude_none=True) for i in missions]
    return spec.with_values({"missions": kept})


def run_simulator(spec, *, seed: int, episodes: int, sigmas=None, workers=None, advance=None):
    """One ``simulate`` call keeping no trajectories; ``advance(n)`` receives increments."""
    from safetykit.sim import simulate

    return simulate(spec, seed=seed, episodes=episodes, workers=workers, sigmas=sigmas,
                    keep_trajectories=0, progress=advance)  # fmt: skip


def fault_sigmas(rho: np.ndarray, sigma: float, injection: str, correlated: bool) -> np.ndarray:
    """``(n, n)``: row p is every sensor's sigma [m] when sensor p is the faulty one.

    Independent (Exp. III): sensor p at ``sigma``, the others 0. Correlated (Exp. IV), with
    ``scaling``: the same rows, since the injection itself hands sensor j ``rho[p, j]`` times
    p's error (the paper's "ds1 gets 0.8 eps"); with ``cholesky`` sensor j gets
    ``sigma |rho[p, j]|`` and the spec's correlation (``E_c = L E``): the paper's error scales,
    but correlated ``rho[p, j]`` with p's error rather than fully.
    """
    n = rho.shape[0]
    if correlated and injection == "cholesky":
        return sigma * np.abs(rho)
    return sigma * np.eye(n)


def _readings(sigma: float, injection: str) -> tuple[str, str]:
    single = (
        f"sensor p alone at sigma = {sigma:g} m, every other sensor perfect, errors "
        "independent (paper Exp. III)"
    )
    if injection == "scaling":
        return single, (
            f"sensor p at sigma = {sigma:g} m; the 'scaling' injection gives "
            "sensor j rho[p, j] times the same error (paper Exp. IV reading)"
        )
    return single, (
        f"sensor p at sigma = {sigma:g} m, sensor j at sigma |rho[p, j]| x "
        f"{sigma:g} m, correlated by the spec's matrix through its Cholesky factor "
        "(E_c = L E): the paper's error scales, correlation rho[p, j] with p's error"
    )


def _paired(diff: np.ndarray) -> tuple[float, tuple[float, float]]:
    """Mean of paired differences and its 95 % t interval."""
    mean = float(np.mean(diff))
    if diff.size < 2:
        return mean, (mean, mean)
    half = float(stats.t.ppf(0.975, diff.size - 1) * np.std(diff, ddof=1) / np.sqrt(diff.size))
    return mean, (mean - half, mean + half)


def _model_faults(spec, fused, rows, variant):
    effects, baseline = [], {}
    for i, mission in enumerate(spec.missions):
        sigmas = np.vstack([np.zeros(rows.shape[1]), rows])
        out = model.model_outputs_for_sigmas(spec, sigmas, variant, i, fused=fused)
        t, c, ok = out.expected_time, out.expected_collisions, out.valid
        baseline[f"model:{i}"] = (float(t[0]), float(c[0])) if ok[0] else (None, None)
        for p, name in enumerate(spec.sensor_names):
            good = bool(ok[0] and ok[p + 1])
            dt, dc = (float(a[p + 1] - a[0]) if good else None for a in (t, c))
            effects.append(FaultEffect(name, "model", i, mission.length_m, dt, None, dc, None))
    return effects, baseline


def _sim_faults(spec, rows, base, missions, *, seed, episodes, workers, advance):
    effects = []
    for p, name in enumerate(spec.sensor_names):
        sigmas = np.tile(rows[p], (episodes, 1))
        run = run_simulator(spec, seed=seed, episodes=episodes, sigmas=sigmas, workers=workers,
                            advance=advance)  # fmt: skip
        for k, index in enumerate(missions):
            fault, perfect = run.missions[k], base.missions[k]
            dt = np.asarray(fault.times_s, float) - np.asarray(perfect.times_s, float)
            dc = np.asarray(fault.collisions, float) - np.asarray(perfect.collisions, float)
            (mt, ct), (mc, cc) = _paired(dt), _paired(dc)
            effects.append(
                FaultEffect(
                    name, "simulator", index, float(spec.missions[k].length_m), mt, ct, mc, cc
                )
            )
    return effects


def fault_campaigns(
    spec: RobotSpec,
    fused,
    variant: str,
    *,
    seed: int | None,
    episodes: int,
    workers: int | None = None,
    advance: Callable[[int], None] | None = None,
    sim_missions: Sequence[int] = (0,),
) -> tuple[FaultCampaign, FaultCampaign | None]:
    """Single-fault injection (Exp. III) and its correlated version (Exp. IV).

    The faulty sensor gets ``sigma_bounds[1]`` (see :func:`fault_sigmas`); every bias is 0.
    The model covers every mission; the simulator (``seed`` not ``None``) the missions
    ``sim_missions``, ``episodes`` episodes per fault, against one perfect-sensing baseline run
    with the same seed: the same worlds and streams, so differences are paired (common random
    numbers). The correlated campaign is ``None`` for an independent spec.
    """
    sigma = float(spec.sensitivity.sigma_bounds[1])
    fields = [
        f"sensors[{i}].error.{k}" for i in range(len(spec.sensors)) for k in ("sigma", "bias")
    ]
    zero = dict.fromkeys(fields, 0.0)
    correlated_spec = spec.with_values(zero)
    independent = bool(np.allclose(fused.correlation.matrix, np.eye(len(spec.sensors))))
    single_spec = correlated_spec.with_values({"fusion.correlation": "independent"})
    readings = _readings(sigma, spec.fusion.injection)
    base = None
    if seed is not None:
        base = run_simulator(mission_subset(single_spec, sim_missions), seed=seed,
                             episodes=episodes, workers=workers, advance=advance)  # fmt: skip
    campaigns = []
    for kind, case, reading in (
        ("single", single_spec, readings[0]),
        ("correlated", correlated_spec, readings[1]),
    ):
        if kind == "correlated" and independent:
            campaigns.append(None)
            continue
        case_fused = fusion.resolve(case)
        rows = fault_sigmas(
            case_fused.correlation.matrix, sigma, case.fusion.injection, kind == "correlated"
        )
        effects, baseline = _model_faults(case, case_fused, rows, variant)
        if base is not None:
            sub = mission_subset(case, sim_missions)
            effects += _sim_faults(
                sub,
                rows,
                base,
                sim_missions,
                seed=seed,
                episodes=episodes,
                workers=workers,
                advance=advance,
            )
            for k, index in enumerate(sim_missions):
                m = base.missions[k]
                baseline[f"simulator:{index}"] = (
                    float(np.mean(m.times_s)),
                    float(m.collisions_mean),
                )
        campaigns.append(
            FaultCampaign(
                kind, sigma, reading, episodes if base else None, seed, baseline, tuple(effects)
            )
        )
    return campaigns[0], campaigns[1]


def fault_runs(spec: RobotSpec, fused) -> int:
    """Simulator runs of :func:`fault_campaigns`: the baseline and one per (campaign, sensor)."""
    independent = bool(np.allclose(fused.correlation.matrix, np.eye(len(spec.sensors))))
    return 1 + len(spec.sensors) * (1 if independent else 2)
