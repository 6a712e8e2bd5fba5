"""Results of the sensitivity analysis (:mod:`safetykit.sensitivity`); the rankings are in
:mod:`safetykit.results.ranking`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from safetykit.results.ablation import FaultModeStudy
from safetykit.results.analytic import SensorSensitivity
from safetykit.results.ranking import Rankings


def _maybe(value: Any) -> Any:
    return None if value is None else value.to_dict()


#: Keys that differ between equal runs (wall times, worker counts): kept out of the file.
VOLATILE = ("wall_s", "workers")


def _steady(value: Any) -> Any:
    """``value`` without :data:`VOLATILE` keys at any depth, so equal runs write equal files."""
    if isinstance(value, dict):
        return {k: _steady(v) for k, v in value.items() if k not in VOLATILE}
    if isinstance(value, list):
        return [_steady(v) for v in value]
    return value


def _factors(names, bounds) -> list[dict[str, Any]]:
    return [{"name": n, "bounds": list(b)} for n, b in zip(names, bounds, strict=True)]


@dataclass(frozen=True)
class FactorIndices:
    """Sobol indices of one factor for one output, with bootstrap CI half-widths [-].

    ``None`` everywhere when the output was not informative (see :class:`OutputIndices`).
    ``noise`` (simulator only): what episode noise adds to this ST, estimated from the paired
    episodes of the A and AB_i points (common random numbers), ``Var(e_A - e_ABi) / (2 E V)``.
    """

    S1: float | None
    S1_conf: float | None
    ST: float | None
    ST_conf: float | None
    noise: float | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "S1": self.S1,
            "S1_conf": self.S1_conf,
            "ST": self.ST,
            "ST_conf": self.ST_conf,
            "noise": self.noise,
        }


@dataclass(frozen=True)
class OutputIndices:
    """Sobol indices of every factor for one output, and whether they can be trusted.

    Attributes
    ----------
    informative : false when the output has (numerically) zero variance or non-finite
        values; ``indices`` then holds ``None`` and ``note`` says why.
    variance : sample variance of the output over the Sobol design [output unit^2].
    converged : the indices at N/2 and N agree within their CI (or 0.01) and every CI
        half-width is at most 0.05; ``note`` names what failed.
    noise_floor : simulator only: the largest factor ``noise`` [-]; near 1 or above, the
        indices are mostly episode noise.
    """

    output: str
    informative: bool
    variance: float
    indices: Mapping[str, FactorIndices]
    converged: bool
    note: str = ""
    noise_floor: float | None = None

    def info(self) -> dict[str, Any]:
        return {
            "informative": self.informative,
            "variance": self.variance,
            "converged": self.converged,
            "note": self.note,
            "noise_floor": self.noise_floor,
        }


@dataclass(frozen=True)
class SobolResult:
    """Sobol first-order and total indices over a factor box (SALib, Saltelli/Jansen).

    ``samples`` is the base sample N; ``evaluations`` = N (factors + 2). For the simulator,
    ``episodes_per_point`` episodes are averaged per design point.
    """

    target: str
    samples: int
    evaluations: int
    factors: tuple[str, ...]
    bounds: tuple[tuple[float, float], ...]
    outputs: Mapping[str, OutputIndices]
    seed: int
    conf_level: float
    num_resamples: int
    mission: int = 0
    episodes_per_point: int | None = None
    warnings: tuple[str, ...] = ()

    def indices_dict(self) -> dict[str, Any]:
        return {
            name: {f: i.to_dict() for f, i in out.indices.items()}
            for name, out in self.outputs.items()
        }

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": "sobol",
            "target": self.target,
            "samples": self.samples,
            "evaluations": self.evaluations,
            "factors": _factors(self.factors, self.bounds),
            "mission": self.mission,
            "episodes_per_point": self.episodes_per_point,
            "seed": self.seed,
            "conf_level": self.conf_level,
            "num_resamples": self.num_resamples,
            "outputs": self.indices_dict(),
            "output_info": {name: out.info() for name, out in self.outputs.items()},
            "warnings": list(self.warnings),
        }


@dataclass(frozen=True)
class MorrisIndices:
    """Morris elementary-effect statistics of one factor [output unit per unit of the
    factor's range]: ``mu_star`` (mean |EE|), its bootstrap CI half-width, ``sigma``."""

    mu_star: float | None
    mu_star_conf: float | None
    sigma: float | None

    def to_dict(self) -> dict[str, Any]:
        return {"mu_star": self.mu_star, "mu_star_conf": self.mu_star_conf, "sigma": self.sigma}


@dataclass(frozen=True)
class MorrisResult:
    """Morris screening (SALib): ``trajectories`` x (factors + 1) evaluations."""

    target: str
    trajectories: int
    levels: int
    factors: tuple[str, ...]
    bounds: tuple[tuple[float, float], ...]
    outputs: Mapping[str, Mapping[str, MorrisIndices]]
    informative: Mapping[str, bool]
    seed: int
    mission: int = 0
    episodes_per_point: int | None = None
    warnings: tuple[str, ...] = ()

    def indices_dict(self) -> dict[str, Any]:
        return {n: {f: i.to_dict() for f, i in o.items()} for n, o in self.outputs.items()}

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": "morris",
            "target": self.target,
            "trajectories": self.trajectories,
            "levels": self.levels,
            "factors": _factors(self.factors, self.bounds),
            "mission": self.mission,
            "episodes_per_point": self.episodes_per_point,
            "seed": self.seed,
            "outputs": self.indices_dict(),
            "informative": dict(self.informative),
            "warnings": list(self.warnings),
        }


@dataclass(frozen=True)
class LocalSensitivity:
    """Exact local derivatives (docs/model.md item 6) at one sigma point, for every mission.

    ``missions[i]`` maps sensor name to dE[T]/dsigma [s/m] and dE[CC]/dsigma [1/m]; it is
    empty where the model is outside its validity domain.
    """

    point: str
    sigmas_m: tuple[float, ...]
    lengths_m: tuple[float, ...]
    missions: tuple[Mapping[str, SensorSensitivity], ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "point": self.point,
            "sigmas_m": list(self.sigmas_m),
            "missions": [
                {
                    "length_m": length,
                    "sensitivity": {
                        n: {"time": s.time, "collisions": s.collisions} for n, s in m.items()
                    },
                }
                for length, m in zip(self.lengths_m, self.missions, strict=True)
            ],
        }


@dataclass(frozen=True)
class FaultEffect:
    """Extra time [s] and collisions [-] of one fault over the perfect-sensing baseline.

    The simulator's values are means of per-episode paired differences (the same worlds and
    streams: common random numbers) with 95 % t intervals; the model's are exact (no CI).
    ``None`` where the model is outside its validity domain.
    """

    sensor: str
    source: str
    mission: int
    length_m: float
    extra_time_s: float | None
    extra_time_ci95: tuple[float, float] | None
    extra_collisions: float | None
    extra_collisions_ci95: tuple[float, float] | None

    def to_dict(self) -> dict[str, Any]:
        ci = lambda c: None if c is None else list(c)  # noqa: E731
        return {
            "sensor": self.sensor,
            "source": self.source,
            "mission": self.mission,
            "length_m": self.length_m,
            "extra_time_s": self.extra_time_s,
            "extra_time_ci95": ci(self.extra_time_ci95),
            "extra_collisions": self.extra_collisions,
            "extra_collisions_ci95": ci(self.extra_collisions_ci95),
        }


@dataclass(frozen=True)
class FaultCampaign:
    """Single-fault injection (paper Exp. III) or its correlated version (Exp. IV).

    ``reading`` states what "one faulty sensor" means here (sigmas and correlation used);
    ``baseline`` maps ``"<source>:<mission>"`` to the perfect-sensing (time [s], collisions).
    """

    kind: str
    sigma_m: float
    reading: str
    episodes: int | None
    seed: int | None
    baseline: Mapping[str, tuple[float | None, float | None]]
    effects: tuple[FaultEffect, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind,
            "sigma_m": self.sigma_m,
            "reading": self.reading,
            "episodes": self.episodes,
            "seed": self.seed,
            "baseline": {k: {"time_s": t, "collisions": c} for k, (t, c) in self.baseline.items()},
            "effects": [e.to_dict() for e in self.effects],
        }


@dataclass(frozen=True)
class Agreement:
    """How the simulator's indices of one output compare with the model's (short text)."""

    output: str
    confirmed: tuple[str, ...]
    unresolved: tuple[str, ...]
    disagreed: tuple[str, ...]
    rank_correlation: float | None
    text: str

    def to_dict(self) -> dict[str, Any]:
        return {
            "output": self.output,
            "confirmed": list(self.confirmed),
            "unresolved": list(self.unresolved),
            "disagreed": list(self.disagreed),
            "rank_correlation": self.rank_correlation,
            "text": self.text,
        }


@dataclass(frozen=True)
class SensitivityResult:
    """Every sensitivity analysis of one spec (safetykit.sensitivity.analysis.analyse).

    ``global_model`` is the primary global analysis on the model (Sobol, or Morris when
    ``method`` is ``morris``); ``screening`` the Morris first pass; ``model_like_sim`` the
    model over the simulator's factors (the like-for-like reference of ``agreement``);
    ``simulation`` a SALib analysis of the simulator (``None`` from :func:`analyse`, whose
    simulator analysis is ``paired``: the paired-world campaign,
    :class:`~safetykit.results.paired.PairedSensitivity`). Sections not run are ``None``.
    ``ranking`` holds the safety, availability and efficiency rankings
    (:class:`~safetykit.results.ranking.Rankings`); the results file has them at the top
    level (``ranking``), their rules and findings here (``ranking_info``).
    ``stage_s`` (wall times [s]) stays out of :meth:`to_dict`, so equal runs write equal files.
    """

    method: str
    target: str
    samples: int
    mission: int
    local: tuple[LocalSensitivity, ...]
    screening: MorrisResult | None
    global_model: SobolResult | MorrisResult | None
    model_like_sim: SobolResult | MorrisResult | None
    simulation: SobolResult | MorrisResult | None
    single_fault: FaultCampaign | None
    correlated_fault: FaultCampaign | None
    agreement: tuple[Agreement, ...]
    ranking: Rankings
    stage_s: Mapping[str, float] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()
    fault_modes: FaultModeStudy | None = None  # fault modes and their ablation (simulator)
    paired: Any = None  # the simulator's paired-world campaign (results.paired), or None

    @property
    def ranking_rule(self) -> str:
        """The rankings' rules, one sentence per group."""
        return "; ".join(f"{g}: {rule}" for g, rule in self.ranking.rules().items())

    def to_dict(self) -> dict[str, Any]:
        primary = self.global_model
        return {
            "method": self.method,
            "target": self.target,
            "samples": self.samples,
            "mission": self.mission,
            "outputs": {} if primary is None else primary.indices_dict(),
            "model": _maybe(primary),
            "screening": _maybe(self.screening),
            "model_like_sim": _maybe(self.model_like_sim),
            "simulation": _maybe(self.simulation),
            "local": [entry.to_dict() for entry in self.local],
            "single_fault": _maybe(self.single_fault),
            "correlated_fault": _maybe(self.correlated_fault),
            "fault_modes": _maybe(self.fault_modes),
            "paired": None if self.paired is None else _steady(self.paired.to_dict()),
            "agreement": [a.to_dict() for a in self.agreement],
            "ranking_info": self.ranking.info(),
            "warnings": list(self.warnings),
        }
