"""Fault injection campaigns on the model and the simulator (paper Exp. III and IV), and the
fault-mode campaigns with their controller ablation (docs/sensors.md).

The faulty sensor gets the top of ``sensitivity.sigma_bounds``, every other sensor is perfect
(or, correlated, shares the fault through the spec's correlation); the simulator half is
paired with one perfect-sensing baseline run (common random numbers). Also the simulator
helpers the sensitivity stage shares: :func:`mission_subset` and :func:`run_simulator`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np
from scipy import stats

from safetykit import model
from safetykit.model import fusion
from safetykit.results import (
    ConfigurationRanking,
    FaultCampaign,
    FaultEffect,
    FaultModeEffect,
    FaultModeStudy,
)
from safetykit.results.paired import Estimate
from safetykit.sim import simulate
from safetykit.sim.campaign import simulate_variants
from safetykit.sim.checkpoint import ChunkStore
from safetykit.sim.params import params_from_spec
from safetykit.spec import RobotSpec
from safetykit.spec.sensors import envelope_faults, fault_label


# ----------------------------------------------------------------------------- faults
def mission_subset(spec: RobotSpec, missions: Sequence[int]) -> RobotSpec:
    """A copy of ``spec`` with only the given missions (in that order)."""
    if tuple(missions) == tuple(range(len(spec.missions))):
        return spec
    kept = [spec.missions[i].model_dump(mode="json", exclude_none=True) for i in missions]
    return spec.with_values({"missions": kept})


def run_simulator(
    spec,
    *,
    seed: int,
    episodes: int,
    sigmas=None,
    workers=None,
    advance=None,
    scheduler=None,
    checkpoints: ChunkStore | None = None,
):
    """One ``simulate`` call keeping no trajectories; ``advance(n)`` receives increments;
    local processes or the Dask cluster of ``scheduler`` (the one executor); ``checkpoints``
    keeps the finished chunks so an interrupted run resumes (``None``: none)."""
    return simulate(
        spec,
        seed=seed,
        episodes=episodes,
        workers=workers,
        sigmas=sigmas,
        keep_trajectories=0,
        progress=advance,
        scheduler=scheduler,
        checkpoints=checkpoints,
    )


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


def estimate(values: np.ndarray) -> Estimate:
    """The mean of ``values`` and its 95 % Student-t interval (a point for one value or
    no spread)."""
    mean = float(np.mean(values))
    sd = float(np.std(values, ddof=1)) if values.size > 1 else 0.0
    if sd == 0.0:
        return Estimate(mean, mean, mean)
    half = float(stats.t.ppf(0.975, values.size - 1)) * sd / math.sqrt(values.size)
    return Estimate(mean, mean - half, mean + half)


def _paired(diff: np.ndarray) -> tuple[float, tuple[float, float]]:
    """Mean of paired differences and its 95 % t interval (:func:`estimate`)."""
    found = estimate(diff)
    return found.mean, (found.lo, found.hi)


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


def _sim_faults(spec, rows, base, missions, simulate_case) -> list[FaultEffect]:
    """The paired simulator effects of each sensor's fault row against ``base``;
    ``simulate_case(spec, row)`` runs the campaign's episodes with the sigmas ``row``."""
    effects = []
    for p, name in enumerate(spec.sensor_names):
        run = simulate_case(spec, rows[p])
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
    scheduler: str | None = None,
    checkpoints: ChunkStore | None = None,
) -> tuple[FaultCampaign, FaultCampaign | None]:
    """Single-fault injection (Exp. III) and its correlated version (Exp. IV), module
    docstring: sigmas as :func:`fault_sigmas`, every bias 0. The model covers every mission;
    the simulator (``seed`` not ``None``) the missions ``sim_missions``, ``episodes`` episodes
    per fault. The correlated campaign is ``None`` for an independent spec. ``checkpoints``
    keeps the finished chunks so an interrupted run resumes (``None``: none).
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

    def simulate_case(case: RobotSpec, row: np.ndarray | None = None):
        assert seed is not None
        return run_simulator(
            case,
            seed=seed,
            episodes=episodes,
            sigmas=None if row is None else np.tile(row, (episodes, 1)),
            workers=workers,
            advance=advance,
            scheduler=scheduler,
            checkpoints=checkpoints,
        )

    base = None if seed is None else simulate_case(mission_subset(single_spec, sim_missions))
    campaigns: list[FaultCampaign | None] = []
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
            effects += _sim_faults(sub, rows, base, sim_missions, simulate_case)
            for k, index in enumerate(sim_missions):
                m = base.missions[k]
                baseline[f"simulator:{index}"] = float(np.mean(m.times_s)), float(m.collisions_mean)
        ran = episodes if base else None
        campaigns.append(FaultCampaign(kind, sigma, reading, ran, seed, baseline, tuple(effects)))
    single, correlated = campaigns
    assert single is not None  # only the correlated campaign is skipped
    return single, correlated


def fault_runs(spec: RobotSpec, fused) -> int:
    """Simulator runs of :func:`fault_campaigns` (the baseline and one per campaign and
    sensor) and of :func:`fault_mode_study` (per configuration, a baseline and one per fault)."""
    independent = bool(np.allclose(fused.correlation.matrix, np.eye(len(spec.sensors))))
    sigma_runs = 1 + len(spec.sensors) * (1 if independent else 2)
    configurations = 1 + len(spec.controller.addons)
    return sigma_runs + configurations * (1 + len(declared_faults(spec)))


# ----------------------------------------------------------------------------- fault modes
#: Rank correlation below which switching an add-on off counts as changing the ranking.
DEPENDENCE_RHO = 0.7
#: The effects that may rank the sensors, in order of preference (safety, availability, time).
MODE_METRICS = ("extra_collisions", "success_loss", "extra_time_s")
#: Each of these ranks the sensors when some fault moves it measurably (95 % interval above 0)
#: in some configuration; the time only when neither does.
RANKED_METRICS = ("extra_collisions", "success_loss")
METRIC_LABELS = {
    "extra_collisions": "extra red-zone entries per mission",
    "success_loss": "loss of success rate",
    "extra_time_s": "extra mission time (s)",
}


def declared_faults(spec: RobotSpec) -> list[tuple[int, object]]:
    """``(sensor index, fault)`` for every fault of every sensor's envelope: the faults it
    lists, else its kind's (:func:`~safetykit.spec.sensors.envelope_faults`)."""
    found: list[tuple[int, object]] = []
    for i, sensor in enumerate(spec.sensors):
        found += [(i, f) for f in envelope_faults(sensor)]
    return found


def configurations(spec: RobotSpec) -> list[tuple[str, tuple[str, ...]]]:
    """``(label, add-ons)``: every declared add-on on, then each one switched off."""
    on: tuple[str, ...] = tuple(spec.controller.addons)
    return [("all add-ons", on)] + [(f"without {a}", tuple(x for x in on if x != a)) for a in on]


def _effect(sensor, fault, label, mission, length, run, base) -> FaultModeEffect:
    """The paired changes of collisions, time and success of ``run`` against ``base``."""
    (mc, cc), (mt, ct), (ms, cs) = (
        _paired(np.asarray(getattr(run, k), float) - np.asarray(getattr(base, k), float))
        for k in ("collisions", "times_s", "success")
    )
    blocked = 0.0 if run.blocked_s is None else float(np.mean(run.blocked_s))
    name = fault_label(fault)
    return FaultModeEffect(
        sensor, name, fault.mode, label, mission, length, mc, cc, mt, ct, ms, cs, blocked
    )


def _score(effect: FaultModeEffect, metric: str) -> tuple[float, float, float]:
    """(value, lower, upper 95 % bound) of one effect on a ranking metric (larger = worse)."""
    if metric == "extra_collisions":
        return (effect.extra_collisions, *effect.extra_collisions_ci95)
    if metric == "success_loss":
        low, high = effect.success_change_ci95
        return -effect.success_change, -high, -low
    return (effect.extra_time_s, *effect.extra_time_ci95)


def _ranking(label, addons, base, effects, sensors, metric) -> ConfigurationRanking:
    """Sensors by their worst fault; overlapping 95 % intervals share a rank."""
    scores, worst, bounds = {}, {}, {}
    for sensor in sensors:
        mine = [e for e in effects if e.sensor == sensor]
        top = max(mine, key=lambda e: _score(e, metric)[0])
        value, low, high = _score(top, metric)
        scores[sensor], worst[sensor], bounds[sensor] = value, top.fault, (low, high)
    order = tuple(sorted(sensors, key=lambda s: -scores[s]))  # stable: ties keep spec order
    ranks = {s: 1 + sum(bounds[o][0] > bounds[s][1] for o in sensors) for s in sensors}
    baseline = {
        "time_s": float(np.mean(base.times_s)),
        "collisions": float(base.collisions_mean),
        "success_rate": float(base.success_rate),
        "blocked_s": 0.0 if base.blocked_s is None else float(np.mean(base.blocked_s)),
    }
    found = (label, addons, baseline, order, scores, worst)
    resolved = any(bounds[s][0] > 0 for s in sensors)
    return ConfigurationRanking(*found, ranks=ranks, intervals=bounds, resolved=resolved)


def _top(r: ConfigurationRanking) -> set[str]:
    return {s for s, k in r.ranks.items() if k == 1} if r.resolved else set()


def _names(found: set[str], sensors: list[str], most: int = 4) -> str:
    """Sensor names in spec order, at most ``most`` of them ("none resolved" if empty)."""
    ordered = sorted(found, key=sensors.index)
    if not ordered:
        return "none resolved"
    more = len(ordered) - most
    return ", ".join(ordered[:most]) + (f" and {more} more" if more > 0 else "")


def _dependence(rankings: list[ConfigurationRanking], metric: str) -> tuple[list, str]:
    """Compare each ablated ranking with the all-add-ons one; the sentence that says so.

    An ablated ranking departs when either is resolved (some fault's interval above 0) and a
    most harmful sensor of the all-add-ons ranking (rank 1: no other sensor's interval
    wholly above) is not among the ablated ranking's most harmful (another sensor's interval
    now lies wholly above it), or the rank correlation of the scores is below
    :data:`DEPENDENCE_RHO`.
    """
    full = rankings[0]
    sensors = list(full.order)
    out, depends = [full], []
    for r in rankings[1:]:
        a = np.array([full.scores[s] for s in sensors])
        b = np.array([r.scores[s] for s in sensors])
        rho = float(stats.spearmanr(a, b).statistic) if np.ptp(a) > 0 and np.ptp(b) > 0 else None
        moved = not _top(full) <= _top(r)  # a most harmful sensor is overtaken
        low = rho is not None and rho < DEPENDENCE_RHO
        changed = (full.resolved or r.resolved) and (moved or low)
        out.append(replace(r, rank_correlation=rho, depends=changed))
        if changed:
            top = f"most harmful {_names(_top(r), sensors)}"
            top += f" instead of {_names(_top(full), sensors)}" if moved else ""
            corr = "" if rho is None else f", rank correlation {rho:.2f}"
            depends.append(f"{r.configuration.removeprefix('without ')} ({top}{corr})")
    what = METRIC_LABELS[metric]
    lead = _names(_top(full), sensors)
    if not (full.resolved or any(r.resolved for r in rankings)):
        text = (
            f"No fault changes the {what} measurably in any configuration: the ranking "
            "is not resolved, and nothing can be said about which add-on it depends on."
        )
    elif not depends:
        text = (
            f"The ranking by {what} (most harmful: {lead}) does not depend on any single "
            "add-on: switching each off keeps the most harmful sensors and the order "
            f"(rank correlation >= {DEPENDENCE_RHO:g})."
        )
    else:
        text = f"The ranking by {what} (most harmful: {lead}) depends on: {'; '.join(depends)}."
    return out, text


def fault_mode_study(
    spec: RobotSpec,
    *,
    seed: int | None,
    episodes: int,
    workers: int | None = None,
    advance: Callable[[int], None] | None = None,
    mission: int = 0,
    scheduler: str | None = None,
    checkpoints: ChunkStore | None = None,
) -> FaultModeStudy | None:
    """Every declared fault alone, under every controller configuration (the ablation).

    For each configuration of :func:`configurations` one fault-free baseline run of the
    nominal robot and one run per fault of :func:`declared_faults` (``episodes`` each, the
    same seed: paired worlds and streams), on ``mission``. ``None`` without a seed (no
    simulator). The sensors are ranked by the worst of their faults on each metric of
    :data:`RANKED_METRICS` that some fault moves measurably in some configuration (safety:
    extra red-zone entries; availability: lost successes), else on the extra time; the
    first ranked metric is the study's ``metric``. ``checkpoints`` keeps the finished chunks
    so an interrupted run resumes (``None``: none).
    """
    if seed is None:
        return None
    nominal = params_from_spec(mission_subset(spec, [mission]))
    faults = declared_faults(spec)
    configs = configurations(spec)
    variants = []
    for _, addons in configs:
        params = nominal.with_controller(addons=addons)
        variants += [params] + [params.with_faults([(i, f)]) for i, f in faults]
    runs = simulate_variants(
        variants,
        seed=seed,
        episodes=episodes,
        workers=workers,
        progress=advance,
        scheduler=scheduler,
        checkpoints=checkpoints,
    )
    length = float(spec.missions[mission].length_m)
    per_config, width = [], 1 + len(faults)
    for k, (label, addons) in enumerate(configs):
        base, faulty = runs[k * width], runs[k * width + 1 : (k + 1) * width]
        effects = [
            _effect(spec.sensor_names[i], f, label, mission, length, run, base)
            for (i, f), run in zip(faults, faulty, strict=True)
        ]
        per_config.append((label, addons, base, effects))
    every = [e for *_, effects in per_config for e in effects]
    metrics = [m for m in RANKED_METRICS if any(_score(e, m)[1] > 0 for e in every)]
    rankings, texts = {}, {}
    for metric in metrics or [MODE_METRICS[-1]]:
        ranked = [
            _ranking(label, addons, base, effects, spec.sensor_names, metric)
            for label, addons, base, effects in per_config
        ]
        found, texts[metric] = _dependence(ranked, metric)
        rankings[metric] = tuple(found)
    metric = next(iter(rankings))
    return FaultModeStudy(
        metric=metric,
        mission=mission,
        episodes=episodes,
        seed=seed,
        configurations=rankings[metric],
        effects=tuple(every),
        dependence=texts[metric],
        threshold=DEPENDENCE_RHO,
        rankings=rankings,
        dependences=texts,
    )
