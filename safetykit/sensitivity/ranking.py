"""Evidence about each sensor and the three sensor rankings (paper Sec. III-E, Exp. III, IV).

Local derivatives of the model, how the simulator's single-fault deltas
(:mod:`safetykit.sensitivity.faults`) agree with the model's, and the rankings.
:mod:`safetykit.sensitivity.analysis` runs the global analyses and calls these.

Rankings (:func:`build_rankings`, docs/results.md ``ranking``): three, never merged.
*safety* reads the simulator's minimum clearance (its collisions beside it) and the model's
E[CC] (else Pr(miss)); *availability* the simulator's success rate (the model has none);
*efficiency* the simulator's episode time and the model's E[T]. Beside the simulator the
model side is the model over the sensors' sigmas alone (like for like,
:func:`safetykit.sensitivity.analysis.analyse`). A source's share of a sensor is the sum of
the total Sobol indices of the sensor's factors (Morris: its mu* over the sum of every
factor's mu*), its interval the sums of the interval ends, clipped to [0, 1]. Score and
rank come from the simulator when it ran and its output varied (it is the evidence about this
robot), else from the model (``basis``). ``rank`` = 1 + the number of sensors whose interval
lies wholly above, so overlapping sensors share a rank (``tied_with``); ``critical``: the
interval's lower end is at least :data:`CRITICAL_SHARE`; ``agree`` is false exactly when the
model's and the simulator's intervals lie on opposite sides of :data:`CRITICAL_SHARE` (one
says critical, the other rules it out): a validation finding, listed, never averaged away.
A ranking whose source failed its convergence check (the simulator's halving check, the
model Sobol's N/2 check; Morris has none) is ``provisional``.

Where the simulator's dose-response ran, :func:`rank_by_criticality` reorders the safety
ranking by criticality (docs/results.md ``criticality``): a sensor's worst fault mode
decides (critical before inconclusive before not_critical, then the smaller margin ratio,
then the larger Sobol share), ``critical`` is that mode's status, ``rank`` 1 + the number of
sensors strictly before it by (status, margin ratio), ``tied_with`` the sensors of the same
status and margin ratio; score and interval stay the Sobol share (supporting evidence).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import Protocol

import numpy as np
from scipy import stats

from safetykit import model
from safetykit.model import fusion
from safetykit.results import (
    Agreement,
    FaultCampaign,
    LocalSensitivity,
    MorrisResult,
    SensorSensitivity,
    SobolResult,
)
from safetykit.results.criticality import STATUS_ORDER, Criticality, worst_mode
from safetykit.results.ranking import (
    GROUPS,
    Basis,
    Finding,
    GroupRanking,
    RankedSensor,
    Rankings,
    Side,
)
from safetykit.spec import RobotSpec

CRITICAL_SHARE = 0.1
"""A sensor whose share's interval starts at or above this is critical in its group [-]."""
LABELS = {"expected_collisions": "E[CC]", "p_miss": "Pr(miss)", "expected_time": "E[T]"}


# ----------------------------------------------------------------------------- local
def local_tables(spec: RobotSpec, fused, variant: str) -> tuple[LocalSensitivity, ...]:
    """Exact dE[T]/dsigma_i [s/m] and dE[CC]/dsigma_i [1/m] (docs/model.md item 6), per mission,
    at the spec's sigmas and at the centre of the sigma box (every sensor at the mean of
    ``sigma_bounds``): at perfect sensing every derivative is 0, since dPm/dsigma_f -> 0."""
    weights = fused.weights_raw if variant == "paper" else fused.weights_normalised
    rho, injection = fused.correlation.matrix, spec.fusion.injection
    lengths = tuple(float(m.length_m) for m in spec.missions)
    centre = np.full(len(spec.sensors), float(np.mean(spec.sensitivity.sigma_bounds)))
    tables = []
    for point, sigmas in (("operating point", spec.sigmas), ("sigma box centre", centre)):
        missions: list[dict[str, SensorSensitivity]] = []
        for i in range(len(spec.missions)):
            inputs = model.model_inputs_for_spec(spec, variant, i, fused)
            sigma_f = fusion.fused_sigma(weights, sigmas, rho, injection)
            inputs = replace(inputs, sigma_f=sigma_f)
            if not bool(model.evaluate(inputs, variant).valid):
                missions.append({})
                continue
            dt, dc = model.local_sensitivities(inputs, variant, weights, sigmas, rho, injection)
            rows = zip(spec.sensor_names, dt, dc, strict=True)
            missions.append({n: SensorSensitivity(float(t), float(c)) for n, t, c in rows})
        tables.append(LocalSensitivity(point, tuple(map(float, sigmas)), lengths, tuple(missions)))
    return tuple(tables)


# ----------------------------------------------------------------------------- agreement
def _spearman(a: np.ndarray, b: np.ndarray) -> float | None:
    if np.ptp(a) > 0 and np.ptp(b) > 0:
        return float(stats.spearmanr(a, b).statistic)
    return None


def fault_agreement(single: FaultCampaign, attr: str, sensors) -> Agreement | None:
    """Model vs simulator single-fault deltas (paper Exp. III), first simulated mission.

    ``attr`` is ``extra_time_s`` or ``extra_collisions``. Confirmed: among the model's three
    largest positive deltas and significant in the simulator (95 % CI above 0); disagreed:
    among the simulator's three largest significant deltas but not the model's.
    """
    sim = {e.sensor: e for e in single.effects if e.source == "simulator"}
    if len(sim) != len(sensors):
        return None
    first = min(e.mission for e in sim.values())
    model_ = {
        e.sensor: getattr(e, attr) or 0.0
        for e in single.effects
        if e.source == "model" and e.mission == first
    }
    ci = "extra_time_ci95" if attr == "extra_time_s" else "extra_collisions_ci95"
    values = np.array([getattr(sim[s], attr) for s in sensors])
    order = [sensors[i] for i in np.argsort(-values) if getattr(sim[sensors[i]], ci)[0] > 0]
    model_top = [s for s in sorted(sensors, key=lambda s: -model_[s]) if model_[s] > 0][:3]
    confirmed = tuple(s for s in order if s in model_top)
    disagreed = tuple(s for s in order[:3] if s not in model_top)
    rho = _spearman(values, np.array([model_[s] for s in sensors]))
    name = "extra time (s)" if attr == "extra_time_s" else "extra collisions"
    shown = ", ".join(f"{s} {getattr(sim[s], attr):.3g}" for s in order[:4]) or "none"
    model_shown = ", ".join(f"{s} {model_[s]:.3g}" for s in model_top) or "none (all 0)"
    text = (
        f"single fault at sigma = {single.sigma_m:g} m, {name}, mission {first}, "
        f"{single.episodes} paired episodes: significant in the simulator: {shown}; the "
        f"model's largest: {model_shown}"
    )
    text += "" if rho is None else f"; rank correlation {rho:.2f}"
    key = "single_fault_" + ("time" if attr == "extra_time_s" else "collisions")
    return Agreement(key, confirmed, (), disagreed, rho, text + ".")


def agreement(single: FaultCampaign | None, sensors: Sequence[str]) -> tuple[Agreement, ...]:
    """The single-fault comparisons of the simulator with the model (when the simulator ran
    the campaign); the paired campaign's comparison is the rankings' ``agree``."""
    if single is None:
        return ()
    found = [fault_agreement(single, a, sensors) for a in ("extra_collisions", "extra_time_s")]
    return tuple(a for a in found if a is not None)


# ----------------------------------------------------------------------------- rankings
class SimulatedShares(Protocol):
    """What the rankings read from the simulator's paired-world campaign
    (:class:`safetykit.results.paired.PairedSensitivity`): per group, per sensor
    ``(score, lo, hi)``, and whether the halving check passed."""

    @property
    def converged(self) -> bool: ...

    def sensor_shares(self, group: str) -> Mapping[str, tuple[float, float, float]]: ...


#: Per group, the model outputs it reads (the first informative one) and its label.
MODEL_OUTPUTS: dict[str, tuple[str, ...]] = {
    "safety": ("expected_collisions", "p_miss"),
    "availability": (),
    "efficiency": ("expected_time",),
}
#: The simulator output each group reads (:data:`safetykit.results.paired.PRIMARY`).
SIM_OUTPUT = {"safety": "min_clearance_m", "availability": "success_rate", "efficiency": "time_s"}
_SENSOR_PATH = re.compile(r"sensors\[(\d+)\]\.")


def _owner(factor: str, sensors: Sequence[str]) -> str | None:
    """The sensor a model factor belongs to: its sigma (named as the sensor) or a
    ``sensors[i].`` spec path; ``None`` for another factor."""
    if factor in sensors:
        return factor
    found = _SENSOR_PATH.match(factor)
    return sensors[int(found.group(1))] if found and int(found.group(1)) < len(sensors) else None


def _sum_by_sensor(result, output: str, sensors) -> dict[str, tuple[float, float, float]] | None:
    """Per sensor ``(share, lo, hi)`` of one model output (:class:`Side`), or ``None``."""
    if isinstance(result, SobolResult):
        out = result.outputs.get(output)
        if out is None or not out.informative:
            return None
        rows = {f: (i.ST or 0.0, i.ST_conf or 0.0) for f, i in out.indices.items()}
        scale = 1.0
    elif isinstance(result, MorrisResult) and result.informative.get(output):
        rows = {
            f: (i.mu_star or 0.0, i.mu_star_conf or 0.0) for f, i in result.outputs[output].items()
        }
        scale = sum(v for v, _ in rows.values()) or 1.0
    else:
        return None
    found = dict.fromkeys(sensors, (0.0, 0.0, 0.0))
    for factor, (value, half) in rows.items():
        if (sensor := _owner(factor, sensors)) is not None:
            s, lo, hi = found[sensor]
            found[sensor] = (
                s + value / scale,
                lo + (value - half) / scale,
                hi + (value + half) / scale,
            )
    return {s: (_unit(v), _unit(lo), _unit(hi)) for s, (v, lo, hi) in found.items()}


def _unit(x: float) -> float:
    return float(min(max(x, 0.0), 1.0))


def _sides(output: str, shares, sensors, note: str = "", also=None) -> dict[str, Side]:
    """Per sensor its :class:`Side`; ``shares`` ``None`` gives uninformative sides."""
    if shares is None:
        return {s: Side(output, None, None, None, note) for s in sensors}
    ranks = _ranks(sensors, {s: shares[s][1:] for s in sensors})

    def side(s: str) -> Side:
        beside = {} if also is None else {k: v[s] for k, v in also.items()}
        return Side(output, shares[s][0], shares[s][1:], ranks[s], note, beside)

    return {s: side(s) for s in sensors}


def _ranks(sensors, cis: Mapping[str, tuple[float, float]]) -> dict[str, int]:
    """1 + the number of sensors whose interval lies wholly above this one's."""
    return {s: 1 + sum(cis[o][0] > cis[s][1] for o in sensors) for s in sensors}


def _model_sides(result, group: str, sensors) -> tuple[dict[str, Side] | None, str, bool]:
    """The model's sides of a group (``None``: no such model output), the output read and
    whether its estimate converged (Sobol's N/2 check; Morris has none)."""
    outputs = MODEL_OUTPUTS[group]
    if not outputs or result is None:
        return None, "", True
    for output in outputs:
        if (shares := _sum_by_sensor(result, output, sensors)) is not None:
            out = result.outputs[output] if isinstance(result, SobolResult) else None
            return _sides(output, shares, sensors), output, bool(out and out.converged)
    why = getattr(getattr(result, "outputs", {}).get(outputs[-1]), "note", "") or "no variance"
    note = f"the model's {' and '.join(LABELS[o] for o in outputs)} did not vary usefully ({why})"
    return _sides(outputs[0], None, sensors, note), outputs[0], True


def _sim_sides(simulated, group: str, sensors) -> dict[str, Side] | None:
    """The simulator's sides of a group, or ``None`` when it did not run."""
    if simulated is None:
        return None
    output = SIM_OUTPUT[group]
    shares = dict(simulated.sensor_shares(group))
    informative = getattr(simulated, "informative", None)
    varied = informative(group) if callable(informative) else any(v[2] > 0 for v in shares.values())
    if not varied or any(s not in shares for s in sensors):
        return _sides(
            output, None, sensors, f"the simulator's {output} did not vary over the design"
        )
    also = None
    ranked = getattr(simulated, "ranked_outputs", None)
    if group == "safety" and callable(ranked) and "collisions" in ranked():
        also = {"collisions": simulated.sensor_shares(group, "collisions")}
    return _sides(output, shares, sensors, also=also)


def agrees(model: Side | None, simulation: Side | None) -> bool | None:
    """False exactly when one side's CI lies wholly at or above :data:`CRITICAL_SHARE` and
    the other's wholly below it (one says critical, the other rules it out); ``None`` when
    a side is missing or not informative; else true."""
    if model is None or simulation is None or model.ci95 is None or simulation.ci95 is None:
        return None
    inside = [side[0] >= CRITICAL_SHARE for side in (model.ci95, simulation.ci95)]
    outside = [side[1] < CRITICAL_SHARE for side in (model.ci95, simulation.ci95)]
    return not ((inside[0] and outside[1]) or (outside[0] and inside[1]))


def _finding(group: str, sensor: str, model: Side, sim: Side) -> Finding:
    assert model.ci95 is not None and sim.ci95 is not None
    says = "in" if model.ci95[0] >= CRITICAL_SHARE else "out of"
    text = (
        f"{group}: the model puts {sensor} {says} the critical set "
        f"({LABELS.get(model.output, model.output)} share "
        f"{model.share:.3f} [{model.ci95[0]:.3f}, {model.ci95[1]:.3f}], model rank {model.rank}), "
        f"the simulator measures {sim.output} share {sim.share:.3f} [{sim.ci95[0]:.3f}, "
        f"{sim.ci95[1]:.3f}] (rank {sim.rank}): the two intervals lie on opposite sides of "
        f"{CRITICAL_SHARE}; the ranking follows the simulator"
    )
    return Finding(group, sensor, model, sim, text)


def _rule(basis: str, model_output: str, sim_output: str | None, morris: bool) -> str:
    index = (
        "the sensor's mu* over the sum of every factor's mu*"
        if morris
        else "sum of the total Sobol indices of the sensor's factors, bootstrap CIs"
    )
    source = {
        "simulation": f"the simulator's share of the variance of {sim_output} over the paired "
        "fault design (sum of the total Sobol indices of the sensor's factors, surrogate CIs)",
        "model": f"the model's share of {LABELS.get(model_output, model_output)} ({index})",
        "none": "no source has this output",
    }[basis]
    return (
        f"score and interval: {source}; rank = 1 + the number of sensors whose interval lies "
        f"wholly above (overlapping intervals share a rank); critical: the interval's lower "
        f"end is at least {CRITICAL_SHARE}; agree: false exactly when the model's and the "
        f"simulator's intervals lie on opposite sides of {CRITICAL_SHARE}, null when one is "
        "missing; never averaged"
    )


def _entries(group, sensors, chosen, model_sides, sim_sides, basis, provisional):
    """The entries of one group, best first, and its findings (disagreements)."""
    entries, findings = [], []
    order = {s: i for i, s in enumerate(sensors)}
    cis = {s: chosen[s].ci95 for s in sensors}
    for s in sensors:
        side = chosen[s]
        m = None if model_sides is None else model_sides[s]
        sim = None if sim_sides is None else sim_sides[s]
        agree = agrees(m, sim)
        if agree is False and m is not None and sim is not None:
            findings.append(_finding(group, s, m, sim))
        lo, hi = cis[s]
        tied = tuple(o for o in sensors if o != s and cis[o][0] <= hi and lo <= cis[o][1])
        entries.append(
            RankedSensor(
                sensor=s,
                rank=side.rank,
                score=side.share,
                ci95=(lo, hi),
                critical=lo >= CRITICAL_SHARE,
                model=m,
                simulation=sim,
                agree=agree,
                basis=basis,
                provisional=provisional,
                tied_with=tied,
            )
        )
    entries.sort(key=lambda e: (e.rank, -e.score, order[e.sensor]))
    return tuple(entries), findings


def _group(group, sensors, model_result, simulated) -> tuple[GroupRanking, list[Finding]]:
    """One group's ranking (module docstring) and its validation findings."""
    model_sides, model_output, model_converged = _model_sides(model_result, group, sensors)
    sim_sides = _sim_sides(simulated, group, sensors)
    first = sensors[0]
    sim_ok = sim_sides is not None and sim_sides[first].informative
    model_ok = model_sides is not None and model_sides[first].informative
    basis: Basis = "simulation" if sim_ok else "model" if model_ok else "none"
    notes = [d[first].note for d in (sim_sides, model_sides) if d is not None and d[first].note]
    if simulated is None:
        notes.insert(0, "simulator not run: score and rank are the model's")
        if group == "availability":
            notes[0] = "simulator not run and the model has no availability output: not ranked"
    converged = bool(simulated.converged) if basis == "simulation" else model_converged
    chosen = sim_sides if basis == "simulation" else model_sides
    entries: tuple[RankedSensor, ...] = ()
    findings: list[Finding] = []
    if basis != "none" and chosen is not None:
        entries, findings = _entries(
            group, sensors, chosen, model_sides, sim_sides, basis, not converged
        )
    sim_output = SIM_OUTPUT[group] if simulated is not None else None
    rule = _rule(basis, model_output, sim_output, isinstance(model_result, MorrisResult))
    outputs = (model_output or None, sim_output)
    ranking = GroupRanking(group, basis, *outputs, entries, converged, rule, "; ".join(notes))
    return ranking, findings


def build_rankings(
    sensors: Sequence[str], model_result, simulated: SimulatedShares | None = None
) -> Rankings:
    """The safety, availability and efficiency rankings (module docstring, "Rankings").

    Parameters
    ----------
    sensors
        Sensor names in spec order; a model factor ``sensors[i].<field>`` belongs to
        ``sensors[i]``.
    model_result
        :class:`SobolResult`, :class:`MorrisResult` or ``None``.
    simulated
        The simulator's paired campaign, or ``None`` (``--no-sim``: the rankings are the
        model's, ``basis`` ``model``; availability is then empty).
    """
    sensors = tuple(sensors)
    groups, findings = {}, []
    for name in GROUPS:
        groups[name], found = _group(name, sensors, model_result, simulated)
        findings += found
    converged = all(g.converged for g in groups.values() if g.basis != "none")
    notes = () if converged else ("the ranking did not pass its convergence check: provisional",)
    return Rankings(**groups, converged=converged, findings=tuple(findings), notes=notes)


# ----------------------------------------------------------------------------- criticality
CRITICALITY_RULE = (
    "order: the sensor's worst fault mode by criticality (critical, then inconclusive, then "
    "not_critical; then the smaller margin_ratio; then the larger simulator share); rank = 1 + "
    "the number of sensors strictly before it by (status, margin_ratio); critical: its worst "
    "mode is critical (a fault at or below its sourced envelope fails a safety criterion); "
    "score and interval: the simulator's Sobol share of min clearance, supporting evidence "
    "only"
)


def rank_by_criticality(rankings: Rankings, found: Sequence[Criticality] | None) -> Rankings:
    """``rankings`` with the safety ranking ordered by ``found`` (module docstring); the
    availability and efficiency rankings unchanged; as given without criticality entries."""
    safety = rankings.safety
    if not found or not safety.entries:
        return rankings
    worst = {e.sensor: worst_mode(found, e.sensor) for e in safety.entries}
    inf = float("inf")

    def key(entry: RankedSensor) -> tuple[int, float]:
        mode = worst[entry.sensor]
        if mode is None:  # no fault judged: after every judged sensor
            return len(STATUS_ORDER), inf
        return mode.order

    spec_order = {e.sensor: i for i, e in enumerate(safety.entries)}
    ordered = sorted(safety.entries, key=lambda e: (key(e), -e.score, spec_order[e.sensor]))
    entries = []
    for entry in ordered:
        mode = worst[entry.sensor]
        before = sum(key(o) < key(entry) for o in ordered)
        tied = tuple(o.sensor for o in ordered if o is not entry and key(o) == key(entry))
        entries.append(
            replace(
                entry,
                rank=1 + before,
                critical=mode is not None and mode.status == "critical",
                tied_with=tied,
                criticality=None if mode is None else mode.status,
                worst_mode=None if mode is None else mode.mode,
                margin_ratio=None if mode is None else mode.margin_ratio,
            )
        )
    rule = f"{CRITICALITY_RULE}; the share's own rule: {safety.rule}"
    return replace(rankings, safety=replace(safety, entries=tuple(entries), rule=rule))
