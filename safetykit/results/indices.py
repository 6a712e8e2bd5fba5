"""Results of the sensitivity analysis (:mod:`safetykit.sensitivity`); the rankings are in
:mod:`safetykit.results.ranking`."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Annotated, Any

from pydantic import Field

from safetykit.results.ablation import FaultModeStudy
from safetykit.results.analytic import SensorSensitivity
from safetykit.results.paired import PairedSensitivity
from safetykit.results.ranking import Rankings
from safetykit.results.record import Record

#: Keys that differ between equal runs (wall times, worker counts): kept out of the file.
VOLATILE = ("wall_s", "workers")


def _steady(value: Any) -> Any:
    """``value`` without :data:`VOLATILE` keys at any depth, so equal runs write equal files."""
    if isinstance(value, dict):
        return {k: _steady(v) for k, v in value.items() if k not in VOLATILE}
    if isinstance(value, list):
        return [_steady(v) for v in value]
    return value


def _factors_out(data: dict[str, Any]) -> list[dict[str, Any]]:
    """The file's ``factors``: ``[{"name", "bounds"}]`` from the fields' two tuples."""
    pairs = zip(data.pop("factors"), data.pop("bounds"), strict=True)
    return [{"name": n, "bounds": b} for n, b in pairs]


def _factors_in(data: Any, method: str) -> Any:
    """The fields ``factors`` and ``bounds`` of a file entry of ``method``."""
    if not isinstance(data, dict) or "bounds" in data:
        return data
    if data.get("method") != method:
        raise ValueError(f"not a {method} analysis")
    factors = data.get("factors") or []
    names, bounds = [f["name"] for f in factors], [f["bounds"] for f in factors]
    return {**data, "factors": names, "bounds": bounds}


@dataclass(frozen=True)
class FactorIndices(Record):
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


@dataclass(frozen=True)
class OutputIndices(Record):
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


@dataclass(frozen=True)
class SobolResult(Record):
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
        """``{output: {factor: indices}}`` as the file has them."""
        return {
            name: {f: i.to_dict() for f, i in o.indices.items()} for name, o in self.outputs.items()
        }

    def json_out(self, data: dict[str, Any]) -> dict[str, Any]:
        outputs = data.pop("outputs")
        info = {
            n: {k: v for k, v in o.items() if k not in ("output", "indices")}
            for n, o in outputs.items()
        }
        return {
            "method": "sobol",
            "factors": _factors_out(data),
            **data,
            "outputs": {n: o["indices"] for n, o in outputs.items()},
            "output_info": info,
        }

    @classmethod
    def json_in(cls, data: Any) -> Any:
        data = _factors_in(data, "sobol")
        if isinstance(data, dict) and "output_info" in data:
            info, indices = data["output_info"], data["outputs"]
            outputs = {n: {"output": n, "indices": indices[n], **info[n]} for n in indices}
            data = {**data, "outputs": outputs}
        return data


@dataclass(frozen=True)
class MorrisIndices(Record):
    """Morris elementary-effect statistics of one factor [output unit per unit of the
    factor's range]: ``mu_star`` (mean |EE|), its bootstrap CI half-width, ``sigma``."""

    mu_star: float | None
    mu_star_conf: float | None
    sigma: float | None


@dataclass(frozen=True)
class MorrisResult(Record):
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
        """``{output: {factor: indices}}`` as the file has them."""
        return {n: {f: i.to_dict() for f, i in o.items()} for n, o in self.outputs.items()}

    def json_out(self, data: dict[str, Any]) -> dict[str, Any]:
        return {"method": "morris", "factors": _factors_out(data), **data}

    @classmethod
    def json_in(cls, data: Any) -> Any:
        return _factors_in(data, "morris")


@dataclass(frozen=True)
class LocalSensitivity(Record):
    """Exact local derivatives (docs/model.md item 6) at one sigma point, for every mission.

    ``missions[i]`` maps sensor name to dE[T]/dsigma [s/m] and dE[CC]/dsigma [1/m]; it is
    empty where the model is outside its validity domain.
    """

    point: str
    sigmas_m: tuple[float, ...]
    lengths_m: tuple[float, ...]
    missions: tuple[Mapping[str, SensorSensitivity], ...]

    def json_out(self, data: dict[str, Any]) -> dict[str, Any]:
        pairs = zip(data.pop("lengths_m"), data["missions"], strict=True)
        return data | {"missions": [{"length_m": d, "sensitivity": m} for d, m in pairs]}

    @classmethod
    def json_in(cls, data: Any) -> Any:
        if not isinstance(data, dict) or "lengths_m" in data:
            return data
        missions = data.get("missions") or []
        lengths = [m["length_m"] for m in missions]
        return {**data, "lengths_m": lengths, "missions": [m["sensitivity"] for m in missions]}


@dataclass(frozen=True)
class FaultEffect(Record):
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


@dataclass(frozen=True)
class FaultCampaign(Record):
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

    def json_out(self, data: dict[str, Any]) -> dict[str, Any]:
        baseline = {k: {"time_s": t, "collisions": c} for k, (t, c) in data["baseline"].items()}
        return data | {"baseline": baseline}

    @classmethod
    def json_in(cls, data: Any) -> Any:
        if not isinstance(data, dict) or not isinstance(data.get("baseline"), dict):
            return data
        baseline = {
            k: (v["time_s"], v["collisions"]) if isinstance(v, dict) else v
            for k, v in data["baseline"].items()
        }
        return {**data, "baseline": baseline}


@dataclass(frozen=True)
class Agreement(Record):
    """How the simulator's indices of one output compare with the model's (short text)."""

    output: str
    confirmed: tuple[str, ...]
    unresolved: tuple[str, ...]
    disagreed: tuple[str, ...]
    rank_correlation: float | None
    text: str


@dataclass(frozen=True)
class SensitivityResult(Record):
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
    global_model: Annotated[SobolResult | MorrisResult | None, Field(alias="model")]
    model_like_sim: SobolResult | MorrisResult | None
    simulation: SobolResult | MorrisResult | None
    single_fault: FaultCampaign | None
    correlated_fault: FaultCampaign | None
    agreement: tuple[Agreement, ...]
    ranking: Rankings
    stage_s: Annotated[Mapping[str, float], Field(exclude=True)] = field(
        default_factory=dict, compare=False
    )
    warnings: tuple[str, ...] = ()
    fault_modes: FaultModeStudy | None = None  # fault modes and their ablation (simulator)
    #: The simulator's paired-world campaign, or None (not read back from a file).
    paired: PairedSensitivity | None = field(default=None, compare=False)

    @property
    def ranking_rule(self) -> str:
        """The rankings' rules, one sentence per group."""
        return "; ".join(f"{g}: {rule}" for g, rule in self.ranking.rules().items())

    def json_out(self, data: dict[str, Any]) -> dict[str, Any]:
        primary = data["model"]
        outputs = {} if primary is None else primary["outputs"]
        paired = None if data["paired"] is None else _steady(data["paired"])
        head = {k: data.pop(k) for k in ("method", "target", "samples", "mission")}
        del data["ranking"]  # at the top of the file; its rules here, as ranking_info
        return {
            **head,
            "outputs": outputs,
            **data,
            "paired": paired,
            "ranking_info": self.ranking.info(),
        }

    @classmethod
    def json_in(cls, data: Any) -> Any:
        # The paired campaign's per-point arrays are not in the file (its entry is a
        # summary of them, with the fitted indices), so a results file reads back without it.
        return {**data, "paired": None} if isinstance(data, dict) else data
