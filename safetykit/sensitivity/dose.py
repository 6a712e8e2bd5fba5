"""Dose-response curves per sensor and the simulator margins bracketed from them
(docs/sensitivity-paired.md, "Dose-response" and "Margins").

A curve injects one fault into one sensor, the others nominal, at a ladder of severities
(multiples of the fault as declared, :data:`SEVERITIES`, up to :data:`CAP` times it); every
level drives the same episodes as severity 0 (the nominal robot), so each level's change
is a paired difference. Curves: one per design factor (:func:`plan_curves`), and a metre
noise and a positive metre bias for every sensor that declares none (the margins need
them). A level is judged by the project's criteria rules
(:func:`safetykit.judge.criteria.simulation_rows`, the first mission's rows): ``pass`` when every
row passes, ``fail`` when one fails, else ``inconclusive``. The margin bracket of a sensor's
noise sigma (bias) is ``[lo, hi]``: ``hi`` the smallest searched magnitude that fails,
``lo`` the largest below it that passes (:func:`bracket`).

This module plans the curves and runs the stage (:func:`dose_response`). A level's
statistics and verdict and the margin bracket (:func:`estimate`, :func:`judge_level`,
:func:`bracket`) are in :mod:`safetykit.sensitivity.dose_margins`; what the paired design
shares with the curves, a fault at a severity (:func:`scaled_fault`, :func:`magnitude`), the
default noise (:func:`default_noise`) and the paired runner (:func:`run_variants`,
per-episode outcomes of many variants in one batch), in
:mod:`safetykit.sensitivity.dose_variants`. Both are re-exported here.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from safetykit.errors import OptionError
from safetykit.results.paired import (
    OUTPUTS,
    DoseCurve,
    DoseLevel,
    DoseResponse,
    PairedFactor,
)
from safetykit.sensitivity.dose_margins import bracket as bracket
from safetykit.sensitivity.dose_margins import estimate as estimate
from safetykit.sensitivity.dose_margins import judge_level as judge_level
from safetykit.sensitivity.dose_variants import EXPOSURE_MODES as EXPOSURE_MODES
from safetykit.sensitivity.dose_variants import SCALING as SCALING
from safetykit.sensitivity.dose_variants import Episodes as Episodes
from safetykit.sensitivity.dose_variants import default_noise as default_noise
from safetykit.sensitivity.dose_variants import magnitude as magnitude
from safetykit.sensitivity.dose_variants import run_variants as run_variants
from safetykit.sensitivity.dose_variants import scaled_fault as scaled_fault
from safetykit.sensitivity.dose_variants import traversal_time as traversal_time
from safetykit.sensitivity.faults import mission_subset
from safetykit.sim.params import params_from_spec
from safetykit.sim.work import simulator_stage
from safetykit.spec import RobotSpec

SEVERITIES = (0.0, 0.25, 0.5, 1.0, 2.0, 3.0)
"""Default ladder: multiples of the declared fault [-]."""
QUICK_SEVERITIES = (0.0, 0.5, 1.0, 2.0)
CAP = 3.0
"""The largest default severity: three times the declared fault."""
DOSE_EPISODES, QUICK_DOSE_EPISODES = 16, 8
"""Paired episodes per level."""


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


def episodes_default(quick: bool) -> int:
    return QUICK_DOSE_EPISODES if quick else DOSE_EPISODES


def plan_curves(spec: RobotSpec, factors: Sequence[PairedFactor]) -> list[CurvePlan]:
    """A curve per fault factor; plus, per sensor, a metre noise (:func:`default_noise`)
    unless its noise factor is in metres, and a bias of the yellow band ``b_Y`` (reads
    long) unless its bias factor is a positive metre bias: the margins are in metres."""
    from safetykit.spec.sensors import BiasFault, fault_label

    plans: list[CurvePlan] = []
    band = float(spec.zones.yellow - spec.zones.red)
    for i, sensor in enumerate(spec.sensors):
        mine = [f for f in factors if f.kind == "fault" and f.sensor_index == i]
        by_mode = {f.mode: f.fault for f in mine}
        noise, bias = by_mode.get("noise"), by_mode.get("bias")
        noise_m = noise is not None and noise.units == "m"
        bias_m = bias is not None and bias.units == "m" and bias.value > 0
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


def dose_work(spec, plans, severities, episodes: int, workers: int, mission: int = 0):
    """The work of :func:`dose_response` (one nominal run and every nonzero level) as a
    :class:`safetykit.sim.work.StageWork`; ``.episodes`` is the progress total."""
    runs = 1 + sum(sum(1 for s in levels_for(p, severities) if s > 0) for p in plans)
    return simulator_stage(spec, "sensitivity: dose-response", runs * episodes, (mission,), workers)


def _level(severity, fault, run, base, rows, status) -> DoseLevel:
    outputs = {name: estimate(run.values(name)) for name in OUTPUTS}
    differences = {name: estimate(run.values(name) - base.values(name)) for name in OUTPUTS}
    return DoseLevel(
        float(severity), float(magnitude(fault, severity)[0]), outputs, differences, status, rows
    )


# ----------------------------------------------------------------------------- the stage
def dose_response(
    spec: RobotSpec,
    plans: Sequence[CurvePlan],
    *,
    severities: Sequence[float] = SEVERITIES,
    episodes: int = DOSE_EPISODES,
    seed: int,
    mission: int = 0,
    workers: int | None = None,
    scheduler: str | None = None,
    engine: str | None = None,
    progress: Callable[[int], None] | None = None,
) -> DoseResponse:
    """Every curve of ``plans`` at ``severities`` (:func:`levels_for`), ``episodes`` paired
    episodes per level, seeded as the design (``seed``, ``mission``), in one batch; and the
    metre noise and bias margins of every sensor (:func:`bracket`)."""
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
        engine=engine,
        progress=progress,
    )
    one = mission_subset(spec, [mission])
    base_rows, base_status = judge_level(one, runs[0], mission, seed, 0)
    levels: dict[int, list[DoseLevel]] = {
        k: [_level(0.0, p.fault, runs[0], runs[0], base_rows, base_status)]
        for k, p in enumerate(plans)
    }
    for j, ((k, s), run) in enumerate(zip(index, runs[1:], strict=True)):
        rows, status = judge_level(one, run, mission, seed, j + 1)
        levels[k].append(_level(s, plans[k].fault, run, runs[0], rows, status))
    curves = []
    for k, plan in enumerate(plans):
        ref, unit = magnitude(plan.fault, 1.0)
        curves.append(
            DoseCurve(
                plan.sensor,
                plan.mode,
                plan.label,
                unit,
                float(ref),
                plan.role,
                episodes,
                tuple(levels[k]),
            )
        )
    margins = []
    for curve in curves:
        if "margin" in curve.role:
            kind = "sigma_max_m" if curve.mode.startswith("noise") else "bias_max_m"
            margins.append(bracket(curve, kind))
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
