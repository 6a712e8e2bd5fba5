"""Criticality of each sensor's fault modes against their sourced envelopes, and the safety
ranking's stability over independent seeds (docs/sensitivity-paired.md, "Criticality").

:func:`criticality` reads the dose-response ladder (:mod:`safetykit.sensitivity.dose`: every
fault of every sensor's envelope at severities 0 .. 3 x, paired with the nominal episodes)
and judges each level on the *safety* criteria alone (:data:`SAFETY_METRICS`: not time, not
success). Per sensor and mode: ``envelope`` the fault as declared (severity 1), ``margin``
the bracket ``[lo, hi]`` (``hi`` the first searched size that fails, ``lo`` the largest below
it that passes, 0 when none does), ``margin_ratio = lo / envelope``, the signed paired
effects at the envelope and the status: ``critical`` where a size at or below the envelope
fails (the bracket lies wholly below it), ``not_critical`` where ``lo`` reaches the envelope,
``inconclusive`` otherwise.

:func:`ranking_stability` repeats the ranking's critical set on fresh seeds: per seed only
two levels per fault (the nominal robot and the fault at its envelope, paired, in fresh
worlds), a sensor critical on that seed where a fault's envelope level fails a safety
criterion.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import replace

import numpy as np

from safetykit.results.criteria import CriterionResult
from safetykit.results.criticality import (
    EFFECT_OUTPUTS,
    SAFETY_METRICS,
    Criticality,
    CriticalityStatus,
    Effect,
    RankingStability,
    critical_sensors,
)
from safetykit.results.paired import DoseCurve, DoseLevel, PairedFactor, PairedSensitivity
from safetykit.sensitivity.dose import (
    DOSE_EPISODES,
    QUICK_DOSE_EPISODES,
    LevelJudge,
    judge_level,
    magnitude,
    run_variants,
    scaled_fault,
    traversal_time,
)
from safetykit.sensitivity.faults import mission_subset
from safetykit.sensitivity.paired import paired_factors
from safetykit.sim.checkpoint import ChunkStore
from safetykit.sim.params import params_from_spec
from safetykit.sim.work import StageWork, simulator_stage
from safetykit.spec import RobotSpec
from safetykit.spec.sensors import fault_source

EXTRA_SEEDS = 2
"""Fresh seeds the stability check adds to the ranking's own."""
_STABILITY_KEY = 2**31 - 3  # roots the fresh seeds (no episode uses it)
RULE = (
    "per sensor and fault mode, every searched severity of the dose-response judged on the "
    "safety criteria alone (collisions_per_km): margin [lo, hi] with hi the smallest searched "
    "size that fails and lo the largest below it that passes (0 when none passes); "
    "margin_ratio = lo / envelope; critical where a size at or below the envelope fails, "
    "not_critical where lo reaches the envelope, inconclusive otherwise"
)


# ----------------------------------------------------------------------------- judging
def safety_status(rows: Sequence[CriterionResult]) -> str:
    """The status of a level on the safety rows alone: ``fail`` if one fails, ``pass`` if
    every one passes, ``none`` without a safety row, else ``inconclusive``."""
    found = {r.status for r in rows if r.metric in SAFETY_METRICS}
    if not found:
        return "none"
    if "fail" in found:
        return "fail"
    return "pass" if found == {"pass"} else "inconclusive"


def _needed(level: DoseLevel) -> int | None:
    known = [
        r.episodes_needed
        for r in level.criteria
        if r.metric in SAFETY_METRICS and r.status == "inconclusive" and r.episodes_needed
    ]
    return max(known) if known else None


def _effects(level: DoseLevel | None) -> dict[str, Effect]:
    if level is None:
        return {}
    found = {}
    for name in (n for n in EFFECT_OUTPUTS if n in level.differences):  # all, since 2026-12
        d = level.differences[name]
        found[name] = Effect(float(d.mean), (float(d.lo), float(d.hi)))
    return found


def judge_curve(curve: DoseCurve, fault, episodes: int) -> Criticality:
    """One curve's criticality entry (module docstring); ``fault`` is the curve's fault as
    declared (its ``source``)."""
    envelope, unit = magnitude(fault, 1.0)
    levels = curve.levels
    severities = [lv.severity for lv in levels]
    statuses = [safety_status(lv.criteria) for lv in levels]
    at_envelope = next((lv for lv in levels if abs(lv.severity - 1.0) < 1e-12), None)
    needed = None if at_envelope is None else _needed(at_envelope)
    base = Criticality(
        sensor=curve.sensor,
        mode=curve.mode,
        envelope=float(envelope),
        unit=unit,
        source=fault_source(fault),
        label=curve.reference,
        margin=None,
        margin_ratio=None,
        effect=_effects(at_envelope),
        status="inconclusive",
        searched_to=float(magnitude(fault, max(severities))[0]),
        episodes=episodes,
    )
    if all(s == "none" for s in statuses):
        return replace(base, note="the spec has no safety criterion on the simulator")
    if statuses[0] == "fail":
        note = "the nominal robot already fails a safety criterion: no margin to bracket"
        return replace(base, note=note)
    first = next((k for k, s in enumerate(statuses) if s == "fail"), None)
    below = range(len(levels) if first is None else first)
    passing = [k for k in below if statuses[k] == "pass"]
    if first is None and not passing:
        more = f" (about {needed} would decide the envelope level)" if needed else ""
        note = f"no searched level passes or fails at {episodes} episodes per level{more}"
        return replace(base, episodes_needed=needed, note=note)
    lo_s = severities[passing[-1]] if passing else 0.0
    lo = float(magnitude(fault, lo_s)[0]) if lo_s > 0 else 0.0
    hi = None if first is None else float(magnitude(fault, severities[first])[0])
    limiting = None
    if first is not None:
        limiting = next(
            r.metric
            for r in levels[first].criteria
            if r.metric in SAFETY_METRICS and r.status == "fail"
        )
    status: CriticalityStatus = "inconclusive"
    if first is not None and severities[first] <= 1.0 + 1e-12:
        status, note = "critical", f"fails {limiting} at {severities[first]:g} x the envelope"
        needed = None
    elif lo_s >= 1.0 - 1e-12:
        status, note = "not_critical", f"the safety criteria hold up to {lo_s:g} x the envelope"
        needed = None
    else:
        where = "none fails in the searched range" if hi is None else f"fails at {hi:g} {unit}"
        held = f"passes up to {lo_s:g} x" if lo_s > 0 else "no level passes below"
        note = f"the bracket straddles the envelope ({held}, {where})"
    if first is not None and any(s == "pass" for s in statuses[first + 1 :]):
        note += "; non-monotone: a larger level passes again"
    # The ladder scales the envelope, so lo / envelope is lo's severity.
    return replace(
        base,
        margin=(lo, hi),
        margin_ratio=float(lo_s),
        status=status,
        episodes_needed=needed,
        limiting_criterion=limiting,
        note=note,
    )


def criticality(paired: PairedSensitivity) -> tuple[Criticality, ...] | None:
    """Every fault factor's criticality entry from the paired campaign's dose-response
    (``None`` without one), in the design's order (spec order of the sensors)."""
    dose = paired.dose
    if dose is None:
        return None
    faults = {(f.sensor, f.mode): f.fault for f in paired.factors if f.kind == "fault"}
    entries = [
        judge_curve(curve, faults[(curve.sensor, curve.mode)], curve.episodes)
        for curve in dose.curves
        if "factor" in curve.role and (curve.sensor, curve.mode) in faults
    ]
    return tuple(entries)


# ----------------------------------------------------------------------------- stability
def stability_seeds(seed: int, extra: int = EXTRA_SEEDS) -> tuple[int, ...]:
    """The ranking's own seed and ``extra`` fresh ones derived from it (SeedSequence)."""
    fresh = np.random.SeedSequence([int(seed), _STABILITY_KEY]).generate_state(extra)
    return (int(seed), *(int(s) for s in fresh))


def stability_episodes(quick: bool) -> int:
    """Paired episodes per fault and seed: the dose-response's (8 with ``quick``)."""
    return QUICK_DOSE_EPISODES if quick else DOSE_EPISODES


def _fault_factors(paired: PairedSensitivity) -> list[PairedFactor]:
    return [f for f in paired.factors if f.kind == "fault" and f.sensor_index is not None]


def stability_runs(spec: RobotSpec, quick: bool = False) -> int:
    """Episodes :func:`ranking_stability` simulates: the nominal robot and every fault
    factor at its envelope, on each fresh seed (the progress total)."""
    factors, _ = paired_factors(spec)
    faults = sum(f.kind == "fault" for f in factors)
    return EXTRA_SEEDS * (1 + faults) * stability_episodes(quick)


def stability_work(spec: RobotSpec, quick: bool, workers: int) -> StageWork:
    """The work of :func:`ranking_stability` (:func:`stability_runs`) for the budget."""
    return simulator_stage(spec, "ranking stability", stability_runs(spec, quick), (0,), workers)


def compare_sets(
    names: Sequence[str], sets: Sequence[Sequence[str]]
) -> tuple[bool, tuple[str, ...], str]:
    """Whether the critical ``sets`` (one per seed) agree, the sensors that move (in some
    sets but not all, in the order of ``names``) and the finding in words."""
    union = set().union(*map(set, sets))
    moved = tuple(s for s in names if s in union and not all(s in x for x in sets))
    if not moved:
        shown = ", ".join(n for n in names if n in union) or "none"
        return True, moved, f"the same critical set on all {len(sets)} seeds ({shown})"
    note = (
        f"the critical set differs between the {len(sets)} seeds: {', '.join(moved)} "
        f"move{'s' if len(moved) == 1 else ''}; the safety ranking is not settled"
    )
    return False, moved, note


def ranking_stability(
    spec: RobotSpec,
    paired: PairedSensitivity,
    found: Sequence[Criticality],
    *,
    judge: LevelJudge,
    quick: bool = False,
    workers: int | None = None,
    scheduler: str | None = None,
    checkpoints: ChunkStore | None = None,
    progress: Callable[[int], None] | None = None,
) -> RankingStability:
    """The critical set on the ranking's seed (``found``) and on fresh seeds (module
    docstring), and whether they agree; ``checkpoints`` keeps the finished chunks so an
    interrupted run resumes (``None``: none)."""
    assert paired.dose is not None, "the stability check needs the dose-response's seed"
    mission, episodes = paired.dose.mission, stability_episodes(quick)
    seeds = stability_seeds(paired.dose.seed)
    factors = _fault_factors(paired)
    nominal = params_from_spec(spec)
    traversal = traversal_time(nominal, mission)
    variants = [nominal] + [
        nominal.with_faults([(f.sensor_index, scaled_fault(f.fault, 1.0, traversal))])
        for f in factors
    ]
    one = mission_subset(spec, [mission])
    order = {name: i for i, name in enumerate(spec.sensor_names)}
    sets = [tuple(sorted(critical_sensors(found), key=order.__getitem__))]
    nominal_fails = []
    for seed in seeds[1:]:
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
        base = safety_status(judge_level(judge, one, runs[0], mission, seed, 0)[0])
        nominal_fails.append(base == "fail")
        critical = set()
        if base != "fail":
            for k, (f, run) in enumerate(zip(factors, runs[1:], strict=True)):
                rows, _ = judge_level(judge, one, run, mission, seed, k + 1)
                if safety_status(rows) == "fail":
                    critical.add(str(f.sensor))
        sets.append(tuple(sorted(critical, key=order.__getitem__)))
    stable, moved, note = compare_sets(spec.sensor_names, sets)
    if any(nominal_fails):
        note += "; on a fresh seed the nominal robot already fails a safety criterion"
    rule = (
        "the first seed: the ranking's critical set (the dose-response ladder); each fresh "
        f"seed: the nominal robot and every fault at its envelope, {episodes} paired episodes "
        "in fresh worlds, a sensor critical where a fault's envelope level fails a safety "
        "criterion"
    )
    return RankingStability(
        seeds=seeds,
        critical_sets=tuple(sets),
        stable=stable,
        moved=moved,
        episodes=episodes,
        rule=rule,
        note=note,
    )
