"""Dose-response curves per sensor and the simulator margins bracketed from them
(docs/sensitivity-paired.md, "Dose-response" and "Margins").

A curve injects one fault into one sensor, the others nominal, at a ladder of severities
(multiples of the fault as declared, :data:`SEVERITIES`, up to three times it); every
level drives the same episodes as severity 0 (the nominal robot), so each level's change
is a paired difference. Curves: one per design factor (:func:`plan_curves`), and a metre
noise and a positive metre bias for every sensor that declares none (the margins need
them). A level is judged by the caller's :data:`LevelJudge` (the project's criteria rules,
:func:`safetykit.judge.criteria.judge_dose_level`, on the first mission's rows): ``pass``
when every row passes, ``fail`` when one fails, else ``inconclusive``. The margin bracket of
a sensor's noise sigma (bias) is ``[lo, hi]``: ``hi`` the smallest searched magnitude that
fails, ``lo`` the largest below it that passes (:func:`bracket`).

What the paired design shares with the curves is here too: a fault at a severity
(:func:`scaled_fault`, :func:`magnitude`), the margins' default noise (:func:`default_noise`)
and the paired runner (:func:`run_variants`, per-episode outcomes of many variants in one batch).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from safetykit.errors import OptionError
from safetykit.results import CriterionResult, MissionSimulation
from safetykit.results.paired import (
    OUTPUTS,
    DoseCurve,
    DoseLevel,
    DoseResponse,
    MarginBracket,
    PairedFactor,
)
from safetykit.sensitivity.faults import estimate, mission_subset
from safetykit.sim.batch import ChunkOutput
from safetykit.sim.campaign import run_variant_chunks
from safetykit.sim.checkpoint import ChunkStore
from safetykit.sim.engine import summarise
from safetykit.sim.params import SimParams, params_from_spec
from safetykit.sim.work import simulator_stage
from safetykit.spec import RobotSpec
from safetykit.spec.sensors import KIND_ENVELOPES, BiasFault, NoiseFault, fault_label

#: Judges one level: ``(spec with the one mission, the level's simulation, mission, rng)``
#: -> ``(criteria rows, status)``; :func:`safetykit.judge.criteria.judge_dose_level`.
LevelJudge = Callable[
    [RobotSpec, MissionSimulation, int, np.random.Generator],
    tuple[tuple[CriterionResult, ...], str],
]

IMPACT = "impact_speed_mps"
"""The paired difference a level also reports beside :data:`~safetykit.results.paired.OUTPUTS`:
each episode's largest impact speed [m/s] (0 without a collision; docs/simulator.md, "Impact
speed"), the hazard's severity beside its count."""

SEVERITIES = (0.0, 0.25, 0.5, 1.0, 2.0, 3.0)
"""Default ladder: multiples of the declared fault [-]."""
QUICK_SEVERITIES = (0.0, 0.5, 1.0, 2.0)
DOSE_EPISODES, QUICK_DOSE_EPISODES = 16, 8
"""Paired episodes per level."""

EXPOSURE_MODES = ("stuck", "blind")
"""Modes without a magnitude to scale: their severity is the share of the time exposed."""
MAGNITUDES = {"noise": "sigma", "bias": "value", "drift": "rate", "dropout": "p"}
"""The field a severity scales in every other mode (a dropout's ``p`` at most 1)."""
SCALING = {
    "noise": "sigma x severity",
    "bias": "value x severity",
    "drift": "rate x severity",
    "dropout": "p x severity (at most 1)",
    "stuck": "onset delayed by (1 - severity) d / v: on for the last share severity of a "
    "nominal traversal; as declared from severity 1",
    "blind": "onset delayed by (1 - severity) d / v: on for the last share severity of a "
    "nominal traversal; as declared from severity 1",
}

_CRITERIA_KEY = 2**31 - 2  # the criteria bootstraps' seed key (no episode uses it)


# ----------------------------------------------------------------------------- faults at a severity
def default_noise(spec: RobotSpec, sensor: int):
    """The metre noise a margin curve searches for a sensor whose faults have none: its
    kind's envelope noise (:data:`~safetykit.spec.sensors.KIND_ENVELOPES`), else white noise
    of the yellow band ``b_Y``; with the persistence of the sensor's own error model
    (``error.correlation_time``). No global ceiling sets it (docs/sensors.md, "Fault
    envelopes")."""
    item = spec.sensors[sensor]
    tau = float(item.error.correlation_time)
    kind = [f for f in KIND_ENVELOPES.get(item.kind, ()) if isinstance(f, NoiseFault)]
    if kind:
        return kind[0].model_copy(update={"correlation_time": tau})
    band = float(spec.zones.yellow - spec.zones.red)
    source = "choice: the yellow band b_Y, the margin search's reference noise"
    return NoiseFault(mode="noise", sigma=band, correlation_time=tau, source=source)


def scaled_fault(fault, severity: float, traversal_s: float):
    """``fault`` at ``severity`` (1 = as declared), or ``None`` at severity 0 (nominal).

    Magnitudes scale linearly (a dropout's ``p`` at most 1). A stuck or blind fault has no
    magnitude: below severity 1 its onset is delayed by ``(1 - severity) traversal_s``
    (``traversal_s`` = d / v, the nominal traversal time), so it covers the last share
    ``severity`` of a nominal traversal; from severity 1 it is as declared.
    """
    s = float(severity)
    if s <= 0.0:
        return None
    if (field := MAGNITUDES.get(fault.mode)) is not None:
        value = getattr(fault, field) * s
        return fault.model_copy(update={field: min(1.0, value) if field == "p" else value})
    if s >= 1.0:  # exposure modes: as declared
        return fault
    return fault.model_copy(update={"onset": fault.onset + (1.0 - s) * traversal_s})


def traversal_time(params: SimParams, mission: int) -> float:
    """The nominal traversal time d / v of ``mission`` [s]."""
    return params.missions[mission].length_m / params.cruise_speed


def magnitude(fault, severity: float) -> tuple[float, str]:
    """The fault's size at ``severity`` and its unit (exposure modes: the share of time)."""
    field = MAGNITUDES.get(fault.mode)
    if field is None:
        return min(1.0, severity), "share of time"
    value, units = getattr(fault, field) * severity, getattr(fault, "units", "m")
    if field == "p":
        return min(1.0, value), "p"
    return value, f"{units}/s" if field == "rate" else units


# ----------------------------------------------------------------------------- running
@dataclass(frozen=True, eq=False)
class Episodes:
    """The paired episodes of one variant, ``(episodes,)`` arrays in episode order."""

    params: SimParams
    chunks: tuple[ChunkOutput, ...]
    collisions: np.ndarray
    success: np.ndarray
    min_clearance: np.ndarray
    time_s: np.ndarray
    steps: int
    impact_speed: np.ndarray | None = None

    @classmethod
    def of(cls, params: SimParams, chunks: Sequence[ChunkOutput]) -> Episodes:
        order = np.argsort(np.concatenate([c.episodes for c in chunks]))

        def cat(name: str) -> np.ndarray:
            return np.concatenate([getattr(c, name) for c in chunks])[order]

        steps = cat("steps")
        recorded = all(c.impact_speed_max is not None for c in chunks)
        return cls(
            params,
            tuple(chunks),
            cat("collisions").astype(float),
            cat("success").astype(float),
            cat("min_clearance").astype(float),
            steps * params.tau,
            int(steps.sum()),
            cat("impact_speed_max").astype(float) if recorded else None,
        )

    def values(self, output: str) -> np.ndarray:
        """Per-episode values of one of :data:`~safetykit.results.paired.OUTPUTS`, or of
        :data:`IMPACT` (each episode's largest impact speed, 0 without a collision)."""
        if output == "timeout_rate":
            return 1.0 - self.success
        if output == IMPACT:
            zeros = np.zeros_like(self.collisions)
            return zeros if self.impact_speed is None else self.impact_speed
        named = {"min_clearance_m": self.min_clearance, "success_rate": self.success}
        return named.get(output, self.time_s if output == "time_s" else self.collisions)


def run_variants(
    variants: Sequence[SimParams],
    *,
    seed: int,
    episodes: int,
    mission: int = 0,
    workers: int | None = None,
    scheduler: str | None = None,
    checkpoints: ChunkStore | None = None,
    progress: Callable[[int], None] | None = None,
) -> tuple[list[Episodes], int]:
    """Every variant's episodes ``0 .. episodes - 1`` of ``mission``, as one parallel batch
    (:func:`safetykit.sim.campaign.run_variant_chunks`, keyed as :func:`safetykit.sim.simulate`
    keys them), and the worker count used; ``checkpoints`` keeps the finished chunks so an
    interrupted run resumes (``None``: none)."""
    chunks, count = run_variant_chunks(
        variants,
        seed=seed,
        episodes=episodes,
        mission=mission,
        workers=workers,
        scheduler=scheduler,
        checkpoints=checkpoints,
        progress=progress,
    )
    return [Episodes.of(p, c) for p, c in zip(variants, chunks, strict=True)], count


# ----------------------------------------------------------------------------- curves
@dataclass(frozen=True)
class CurvePlan:
    """One curve to run: a sensor's fault at severity 1 and what the curve is for."""

    sensor: str
    index: int
    mode: str
    fault: object
    label: str
    role: str


def ladder(quick: bool = False, severities: Sequence[float] | None = None) -> tuple[float, ...]:
    """The severities of every curve, sorted, with 0 (the nominal robot) first."""
    chosen = QUICK_SEVERITIES if severities is None and quick else severities or SEVERITIES
    values = sorted({float(s) for s in chosen} | {0.0})
    if any(not math.isfinite(s) or s < 0 for s in values):
        raise OptionError(f"severities must be finite and >= 0, got {list(chosen)}")
    return tuple(values)


def plan_curves(spec: RobotSpec, factors: Sequence[PairedFactor]) -> list[CurvePlan]:
    """A curve per fault factor; plus, per sensor, a metre noise (:func:`default_noise`)
    unless its noise factor is in metres, and a bias of the yellow band ``b_Y`` (reads
    long) unless its bias factor is a positive metre bias: the margins are in metres."""
    plans: list[CurvePlan] = []
    band = float(spec.zones.yellow - spec.zones.red)
    for i, sensor in enumerate(spec.sensors):
        mine = [f for f in factors if f.kind == "fault" and f.sensor_index == i]
        by_mode = {f.mode: f.fault for f in mine}
        noise, bias = by_mode.get("noise"), by_mode.get("bias")
        noise_m = isinstance(noise, NoiseFault) and noise.units == "m"
        bias_m = isinstance(bias, BiasFault) and bias.units == "m" and bias.value > 0
        for f in mine:
            margin = (f.mode == "noise" and noise_m) or (f.mode == "bias" and bias_m)
            role = "factor+margin" if margin else "factor"
            plans.append(CurvePlan(sensor.name, i, str(f.mode), f.fault, f.reference, role))
        if not noise_m:
            fault = default_noise(spec, i)
            plans.append(CurvePlan(sensor.name, i, "noise_m", fault, fault_label(fault), "margin"))
        if not bias_m:
            fault = BiasFault(mode="bias", value=band)
            plans.append(CurvePlan(sensor.name, i, "bias_m", fault, fault_label(fault), "margin"))
    return plans


def levels_for(plan: CurvePlan, severities: Sequence[float]) -> tuple[float, ...]:
    """The severities a curve runs: exposure modes stop at 1 (the fault as declared is on
    for the whole episode), a dropout where ``p`` reaches 1."""
    fault = plan.fault
    if fault.mode in EXPOSURE_MODES:  # type: ignore[attr-defined]
        return tuple(s for s in severities if s <= 1.0)
    if fault.mode == "dropout":  # type: ignore[attr-defined]
        return tuple(s for s in severities if s * fault.p <= 1.0 + 1e-12)  # type: ignore[attr-defined]
    return tuple(severities)


def dose_runs(plans: Sequence[CurvePlan], severities: Sequence[float]) -> int:
    """Simulated variants of :func:`dose_response`: the nominal one and every level > 0."""
    return 1 + sum(sum(1 for s in levels_for(p, severities) if s > 0) for p in plans)


def dose_work(spec, plans, severities, episodes: int, workers: int, mission: int = 0):
    """The work of :func:`dose_response` as a :class:`safetykit.sim.work.StageWork`;
    ``.episodes`` is the progress total."""
    runs = dose_runs(plans, severities) * episodes
    return simulator_stage(spec, "sensitivity: dose-response", runs, (mission,), workers)


def _level(severity, fault, run, base, rows, status) -> DoseLevel:
    names = (*OUTPUTS, IMPACT)
    outputs = {name: estimate(run.values(name)) for name in names}
    differences = {name: estimate(run.values(name) - base.values(name)) for name in names}
    return DoseLevel(
        float(severity), float(magnitude(fault, severity)[0]), outputs, differences, status, rows
    )


def judge_level(judge: LevelJudge, spec_one, run: Episodes, mission: int, seed: int, key: int):
    """``judge`` on one level's simulation (``spec_one``: the spec with the one mission,
    :func:`~safetykit.sensitivity.faults.mission_subset`), its bootstraps seeded by the
    level's ``key``: ``(rows, status)``."""
    summary = summarise(run.params, mission, list(run.chunks), seed)
    rng = np.random.default_rng(np.random.SeedSequence([seed, mission, _CRITERIA_KEY, key]))
    return judge(spec_one, summary, mission, rng)


# ----------------------------------------------------------------------------- margins
def bracket(curve: DoseCurve, quantity: str) -> MarginBracket:
    """The margin bracket ``[lo, hi]`` [m] of a metre noise or bias curve (module docstring);
    levels between are inconclusive at the curve's episodes."""
    mags = tuple(level.magnitude for level in curve.levels)
    statuses = tuple(level.status for level in curve.levels)
    searched = float(max(mags))
    if all(s == "none" for s in statuses):
        note = "the spec has no simulator criterion: no margin to bracket"
        return MarginBracket(
            curve.sensor, quantity, None, None, None, searched, mags, statuses, note
        )
    fails = [k for k, s in enumerate(statuses) if s == "fail"]
    first = fails[0] if fails else None
    passing = [k for k in range(len(mags) if first is None else first) if statuses[k] == "pass"]
    lo = mags[passing[-1]] if passing else None
    hi, limiting, notes = None, None, []
    if first is not None:
        hi = mags[first]
        limiting = next(r.metric for r in curve.levels[first].criteria if r.status == "fail")
        if any(s == "pass" for s in statuses[first + 1 :]):
            notes.append(
                "non-monotone: a larger level passes again (episode noise or a real effect)"
            )
    else:
        notes.append(
            f"no level up to {searched:g} m fails: the margin lies beyond the searched range"
        )
    if lo is None:
        base = curve.levels[0]
        if base.status == "fail":
            notes.append("the nominal robot already fails a criterion")
        else:
            needed = [r.episodes_needed for r in base.criteria if r.status == "inconclusive"]
            known = [n for n in needed if n is not None]
            more = (
                f" (the nominal rows pass with 80 % power at about {max(known)} episodes: "
                "docs/results.md, Episodes needed)"
                if known
                else ""
            )
            notes.append(
                f"no level passes every criterion at {curve.episodes} episodes per level{more}"
            )
    return MarginBracket(
        curve.sensor, quantity, lo, hi, limiting, searched, mags, statuses, "; ".join(notes)
    )


# ----------------------------------------------------------------------------- the stage
def dose_response(
    spec: RobotSpec,
    plans: Sequence[CurvePlan],
    *,
    severities: Sequence[float] = SEVERITIES,
    episodes: int = DOSE_EPISODES,
    seed: int,
    judge: LevelJudge,
    mission: int = 0,
    workers: int | None = None,
    scheduler: str | None = None,
    checkpoints: ChunkStore | None = None,
    progress: Callable[[int], None] | None = None,
) -> DoseResponse:
    """Every curve of ``plans`` at ``severities`` (:func:`levels_for`), ``episodes`` paired
    episodes per level, seeded as the design (``seed``, ``mission``), in one batch, each
    level judged by ``judge``; and the metre noise and bias margins of every sensor
    (:func:`bracket`). ``checkpoints`` keeps the finished chunks so an interrupted run resumes
    (``None``: none)."""
    if episodes < 2:
        raise OptionError(f"dose-response episodes must be at least 2, got {episodes}")
    start = time.perf_counter()
    ladder_ = ladder(False, severities)
    nominal = params_from_spec(spec)
    traversal = traversal_time(nominal, mission)
    variants, index = [nominal], []
    for k, plan in enumerate(plans):
        for s in levels_for(plan, ladder_):
            if s > 0:
                fault = scaled_fault(plan.fault, s, traversal)
                index.append((k, s))
                variants.append(nominal.with_faults([(plan.index, fault)]))
    runs, _ = run_variants(
        variants,
        seed=seed,
        episodes=episodes,
        mission=mission,
        workers=workers,
        scheduler=scheduler,
        checkpoints=checkpoints,
        progress=progress,
    )
    one = mission_subset(spec, [mission])
    base_rows, base_status = judge_level(judge, one, runs[0], mission, seed, 0)
    levels: dict[int, list[DoseLevel]] = {
        k: [_level(0.0, p.fault, runs[0], runs[0], base_rows, base_status)]
        for k, p in enumerate(plans)
    }
    for j, ((k, s), run) in enumerate(zip(index, runs[1:], strict=True)):
        rows, status = judge_level(judge, one, run, mission, seed, j + 1)
        levels[k].append(_level(s, plans[k].fault, run, runs[0], rows, status))
    curves = []
    for k, plan in enumerate(plans):
        ref, unit = magnitude(plan.fault, 1.0)
        shown = (plan.sensor, plan.mode, plan.label, unit, float(ref), plan.role)
        curves.append(DoseCurve(*shown, episodes, tuple(levels[k])))
    margins = [
        bracket(curve, "sigma_max_m" if curve.mode.startswith("noise") else "bias_max_m")
        for curve in curves
        if "margin" in curve.role
    ]
    notes = (
        f"levels judged on the first mission's simulator criteria at {episodes} episodes per "
        "level; an inconclusive level lies between the bracket's ends",
    )
    return DoseResponse(
        mission=mission,
        seed=seed,
        episodes=episodes,
        severities=ladder_,
        curves=tuple(curves),
        margins=tuple(margins),
        robot_steps=sum(r.steps for r in runs),
        wall_s=round(time.perf_counter() - start, 3),
        notes=notes,
    )
