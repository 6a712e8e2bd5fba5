"""Evidence about each sensor and the combined ranking (paper Sec. III-E, Exp. III and IV).

Local derivatives of the model, how the simulator's global indices and single-fault deltas
(:mod:`safetykit.sensitivity.faults`) agree with the model's, and one ordered list of sensors.
:mod:`safetykit.sensitivity.analysis` runs the global analyses and calls these.

Ranking rule (:func:`rank_sensors`): every evidence source gives each sensor a share of that
source's total over the sensors (negative values count as 0); the score is the mean share
over the sources available, its interval the mean of the shares at the ends of each value's
CI. ``rank`` = 1 + the number of sensors whose interval lies wholly above this sensor's, so
sensors whose intervals overlap share a rank (``tied_with``). A sensor is ``critical`` when
its model Sobol ST of the ranked output is at least :data:`CRITICAL_ST` or its score interval
reaches the top sensor's.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy import stats

from safetykit import fusion, model
from safetykit.results import (
    Agreement,
    FaultCampaign,
    LocalSensitivity,
    MorrisResult,
    RankingEntry,
    SensorSensitivity,
    SobolResult,
)
from safetykit.spec import RobotSpec

CRITICAL_ST = 0.1
"""Model total index at or above which a sensor is critical [-]."""
DETECT = 0.05
"""A simulator index whose CI lies above this (and above the noise floor) is an effect [-]."""
NOISE_DOMINATED = 0.5
"""A simulator output whose largest ST noise floor reaches this can only leave sensors
unresolved: it neither confirms nor contradicts the model [-]."""
RANKED_OUTPUTS = ("expected_collisions", "p_miss", "expected_time")
"""The model output the ranking uses: the first informative one (safety first)."""
SIM_OUTPUTS = ("expected_collisions", "expected_time")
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
            names = spec.sensor_names
            missions.append(
                {
                    n: SensorSensitivity(float(t), float(c))
                    for n, t, c in zip(names, dt, dc, strict=True)
                }
            )
        tables.append(LocalSensitivity(point, tuple(map(float, sigmas)), lengths, tuple(missions)))
    return tuple(tables)


# ----------------------------------------------------------------------------- evidence
@dataclass(frozen=True)
class Evidence:
    """One source of evidence about every sensor: ``(n,)`` values and CI half-widths."""

    key: str
    label: str
    values: np.ndarray
    half_widths: np.ndarray


def global_values(result, output: str, sensors: Sequence[str]):
    """``(values, half_widths)`` of the sensors for one output: Sobol ST, or Morris mu* over
    the largest mu* of any factor; ``None`` when the output is not informative."""
    if isinstance(result, SobolResult):
        out = result.outputs.get(output)
        if out is None or not out.informative:
            return None
        return (
            np.array([out.indices[s].ST for s in sensors]),
            np.array([out.indices[s].ST_conf for s in sensors]),
        )
    if isinstance(result, MorrisResult) and result.informative.get(output):
        found = result.outputs[output]
        scale = max(i.mu_star or 0.0 for i in found.values()) or 1.0
        return (
            np.array([found[s].mu_star for s in sensors]) / scale,
            np.array([found[s].mu_star_conf for s in sensors]) / scale,
        )
    return None


def model_evidence(result, sensors) -> Evidence | None:
    """The model's global index of the first informative output of :data:`RANKED_OUTPUTS`."""
    index = "ST" if isinstance(result, SobolResult) else "relative mu*"
    for output in RANKED_OUTPUTS:
        if (found := global_values(result, output, sensors)) is not None:
            return Evidence("model", f"model {index}({LABELS[output]})", *found)
    return None


FAULT_METRICS = (
    ("extra_collisions", "extra_collisions_ci95", "sim extra collisions, single fault"),
    ("extra_time_s", "extra_time_ci95", "sim extra time (s), single fault"),
)


def simulator_evidence(single: FaultCampaign | None, simulated, sensors) -> Evidence | None:
    """The simulator's single-fault extra collisions, else extra time (first simulated
    mission; whichever has a CI above 0 for some sensor: paired, many episodes per fault),
    else its global index of collisions, else of time (if not noise-dominated)."""
    effects = [] if single is None else [e for e in single.effects if e.source == "simulator"]
    first = {e.sensor: e for e in effects if e.mission == effects[0].mission}
    for attr, ci, label in FAULT_METRICS if len(first) == len(sensors) else ():
        values = np.array([getattr(first[s], attr) for s in sensors])
        cis = np.array([getattr(first[s], ci) for s in sensors])
        if np.any(cis[:, 0] > 0):
            return Evidence("simulator", label, values, (cis[:, 1] - cis[:, 0]) / 2)
    for output in SIM_OUTPUTS if isinstance(simulated, SobolResult | MorrisResult) else ():
        found = global_values(simulated, output, sensors)
        floor = getattr(simulated.outputs[output], "noise_floor", None) or 0.0
        if found is not None and floor < NOISE_DOMINATED and np.any(found[0] - found[1] > 0):
            return Evidence("simulator", f"sim global index({LABELS[output]})", *found)
    return None


def local_evidence(local: Sequence[LocalSensitivity], sensors) -> Evidence | None:
    """|dE[CC]/dsigma_i| of the first mission at the operating point, else the box centre."""
    for table in local:
        if table.missions and table.missions[0]:
            values = np.abs([table.missions[0][s].collisions for s in sensors])
            if np.any(values > 0):
                return Evidence(
                    "local",
                    f"|dE[CC]/dsigma| (1/m) at the {table.point}",
                    values,
                    np.zeros(len(sensors)),
                )
    return None


# ----------------------------------------------------------------------------- agreement
def _pick(sensors, mask) -> tuple[str, ...]:
    return tuple(s for s, m in zip(sensors, mask, strict=True) if m)


def _spearman(a: np.ndarray, b: np.ndarray) -> float | None:
    if np.ptp(a) > 0 and np.ptp(b) > 0:
        return float(stats.spearmanr(a, b).statistic)
    return None


def global_agreement(reference, simulated, output: str, sensors) -> Agreement:
    """Which model indices of one output the simulator's global indices confirm.

    ``reference`` is the model over the simulator's factors (like for like). Important in
    the model: index >= :data:`CRITICAL_ST`. An effect in the simulator: index minus its CI
    above :data:`DETECT` and above its noise floor (what episode noise adds to that ST,
    from the paired episodes). Confirmed: both; unresolved: important, the simulator cannot
    tell; disagreed:
    the simulator's CI wholly below ``CRITICAL_ST`` for an important sensor, or an effect the
    model lacks. A noise-dominated output (:data:`NOISE_DOMINATED`) only leaves unresolved.
    """
    label = LABELS[output]
    sim, ref = global_values(simulated, output, sensors), global_values(reference, output, sensors)
    if sim is None or ref is None:
        source = simulated if sim is None else reference
        out = getattr(source, "outputs", {}).get(output)
        why = getattr(out, "note", "") or "zero variance or rare events"
        text = f"{label}: the {source.target} output is not informative ({why}); no comparison."
        return Agreement(output, (), (), (), None, text)
    out = simulated.outputs.get(output) if isinstance(simulated, SobolResult) else None
    noise = None if out is None else out.noise_floor
    noisy = noise is not None and noise >= NOISE_DOMINATED
    floors = [max(DETECT, (out and out.indices[s].noise) or 0.0) for s in sensors]
    floor = np.array(floors)
    important = ref[0] >= CRITICAL_ST
    detects = (sim[0] - sim[1] > floor) & (not noisy)
    null = (sim[0] + sim[1] < CRITICAL_ST) & (not noisy)
    disagree = (important & null) | (~important & detects)
    groups = important & detects, important & ~detects & ~null, disagree
    confirmed, unresolved, disagreed = (_pick(sensors, g) for g in groups)
    rho = _spearman(sim[0], ref[0])
    text = (
        f"{label}: the simulator confirms {', '.join(confirmed) or 'none'}; cannot resolve "
        f"{', '.join(unresolved) or 'none'}; disagrees on {', '.join(disagreed) or 'none'}"
        + ("" if rho is None else f"; rank correlation with the model {rho:.2f}")
    )
    if noise is not None:
        text += f". Episode noise adds up to ~{noise:.2f} to a simulator ST (paired episodes)"
        text += ": noise-dominated, more episodes per point are needed" if noisy else ""

    return Agreement(output, confirmed, unresolved, disagreed, rho, text + ".")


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
    model_ = {e.sensor: getattr(e, attr) or 0.0 for e in single.effects
              if e.source == "model" and e.mission == first}  # fmt: skip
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
    text = (f"single fault at sigma = {single.sigma_m:g} m, {name}, mission {first}, "
            f"{single.episodes} paired episodes: significant in the simulator: {shown}; the "
            f"model's largest: {model_shown}")  # fmt: skip
    text += "" if rho is None else f"; rank correlation {rho:.2f}"
    key = "single_fault_" + ("time" if attr == "extra_time_s" else "collisions")
    return Agreement(key, confirmed, (), disagreed, rho, text + ".")


def agreement(reference, simulated, single, sensors: Sequence[str]) -> tuple[Agreement, ...]:
    """Every comparison of the simulator with the model: global indices per output, then the
    single-fault deltas (when the simulator ran the campaign)."""
    found: list[Agreement | None] = [
        global_agreement(reference, simulated, o, sensors) for o in SIM_OUTPUTS
    ]
    if single is not None:
        found += [fault_agreement(single, a, sensors) for a in ("extra_collisions", "extra_time_s")]
    return tuple(a for a in found if a is not None)


# ----------------------------------------------------------------------------- ranking
def _fmt(value: float, half: float) -> str:
    return f"{value:.3g}" if half == 0 else f"{value:.3g} +/- {half:.2g}"


def rank_sensors(
    sensors: Sequence[str],
    evidence: Sequence[Evidence | None],
    critical_index: np.ndarray | None = None,
) -> tuple[tuple[RankingEntry, ...], str]:
    """One ordered list of sensors from several evidence sources (module docstring).

    Parameters
    ----------
    sensors
        Sensor names, ``(n,)``.
    evidence
        The sources; ``None`` entries (not available) are skipped.
    critical_index
        ``(n,)`` model Sobol ST of the ranked output, for the :data:`CRITICAL_ST` rule.

    Returns
    -------
    tuple
        The entries, best first, and the rule as a sentence naming the sources used.
    """
    sources = [e for e in evidence if e is not None and np.sum(np.clip(e.values, 0, None)) > 0]
    n = len(sensors)
    shares, lows, highs = np.zeros((3, max(len(sources), 1), n))
    for k, e in enumerate(sources):
        total = float(np.sum(np.clip(e.values, 0, None)))
        shares[k] = np.clip(e.values, 0, None) / total
        lows[k] = np.clip(e.values - e.half_widths, 0, None) / total
        highs[k] = np.clip(e.values + e.half_widths, 0, None) / total
    score, low, high = shares.mean(0), lows.mean(0), highs.mean(0)
    order = sorted(range(n), key=lambda i: (-score[i], i))
    top = order[0]
    entries = []
    for i in order:
        overlap = [sensors[j] for j in order if j != i and low[j] <= high[i] and low[i] <= high[j]]
        with_top = bool(sources) and high[i] >= low[top]
        important = critical_index is not None and critical_index[i] >= CRITICAL_ST
        text = "; ".join(f"{e.label} {_fmt(e.values[i], e.half_widths[i])}" for e in sources)
        entries.append(
            RankingEntry(
                sensor=sensors[i],
                rank=1 + int(np.sum(low > high[i])),
                score=float(score[i]),
                score_interval=(float(low[i]), float(high[i])),
                critical=bool(with_top or important),
                evidence=text or "no informative evidence: no output varied",
                tied_with=tuple(overlap),
                shares={e.key: float(shares[k, i]) for k, e in enumerate(sources)},
            )
        )
    used = ", ".join(e.label for e in sources) or "none (nothing varied)"
    rule = (
        f"score = mean over the evidence ({used}) of the sensor's share of that source's "
        "total over the sensors; interval from the CIs; rank = 1 + number of sensors whose "
        "interval lies wholly above; critical when the model ST of the ranked output is >= "
        f"{CRITICAL_ST} or the score interval reaches the top sensor's"
    )
    return tuple(entries), rule
