"""Frozen result objects and the JSON results file (CONTRACTS.md section 3).

Every stage of the pipeline returns one of these dataclasses; the report reads only them.
:meth:`Assessment.to_dict` gives the JSON contract; :func:`write_json` writes it atomically,
with every non-finite number turned into ``null`` and a warning.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from safetykit.spec import RobotSpec

ASSESSMENT_SCHEMA = "safetykit.assessment/1"


# ----------------------------------------------------------------------------- model
@dataclass(frozen=True)
class SensorSensitivity:
    """Exact local sensitivity of one sensor (MODEL.md, Eq. 7 corrected).

    Attributes
    ----------
    time
        dE[T]/dsigma_i [s/m].
    collisions
        dE[CC]/dsigma_i [1/m].
    """

    time: float
    collisions: float


@dataclass(frozen=True)
class MissionModel:
    """The closed-form model for one mission.

    ``expected_time_s`` and ``expected_collisions`` are ``None`` where the model is outside its
    validity domain (``valid`` is then false and ``warnings`` says why).
    """

    length_m: float
    expected_time_perfect_s: float | None
    expected_time_s: float | None
    expected_collisions: float | None
    p_obstacle_yellow: float
    p_miss: float
    p_miss_raw: float
    valid: bool
    warnings: tuple[str, ...]
    sensitivity: Mapping[str, SensorSensitivity]
    domain: Mapping[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "length_m": self.length_m,
            "expected_time_perfect_s": self.expected_time_perfect_s,
            "expected_time_s": self.expected_time_s,
            "expected_collisions": self.expected_collisions,
            "p_obstacle_yellow": self.p_obstacle_yellow,
            "p_miss": self.p_miss,
            "p_miss_raw": self.p_miss_raw,
            "valid": self.valid,
            "warnings": list(self.warnings),
            "sensitivity": {
                name: {"time": s.time, "collisions": s.collisions}
                for name, s in self.sensitivity.items()
            },
            "domain": dict(self.domain),
        }


@dataclass(frozen=True)
class ModelResult:
    """The closed-form model for every mission of a spec, in one variant."""

    variant: str
    fused_sigma_m: float
    fused_bias_m: float
    weight_sum: float
    correlation_min_eigenvalue: float
    correlation_repair_distance: float | None
    missions: tuple[MissionModel, ...]
    warnings: tuple[str, ...] = ()

    def to_dict(self) -> dict[str, Any]:
        return {
            "variant": self.variant,
            "fused_sigma_m": self.fused_sigma_m,
            "fused_bias_m": self.fused_bias_m,
            "weight_sum": self.weight_sum,
            "correlation_min_eigenvalue": self.correlation_min_eigenvalue,
            "correlation_repair_distance": self.correlation_repair_distance,
            "warnings": list(self.warnings),
            "missions": [m.to_dict() for m in self.missions],
        }


# ----------------------------------------------------------------------------- criteria
@dataclass(frozen=True)
class CriterionResult:
    """One acceptance criterion judged on one source for one mission.

    ``bound`` is the conservative end of the confidence interval (the upper bound for a
    ``max`` criterion, the lower bound for a ``min`` one); for the deterministic model it
    equals ``value``. ``passed`` is ``False`` when the value could not be computed.
    """

    metric: str
    source: str
    kind: str
    limit: float
    confidence: float | None
    mission: int
    length_m: float
    value: float | None
    bound: float | None
    passed: bool
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "metric": self.metric,
            "source": self.source,
            "kind": self.kind,
            "limit": self.limit,
            "confidence": self.confidence,
            "mission": self.mission,
            "length_m": self.length_m,
            "value": self.value,
            "bound": self.bound,
            "pass": self.passed,
            "note": self.note,
        }


def verdict_of(criteria: tuple[CriterionResult, ...]) -> str:
    """``pass``, ``fail`` or ``none`` (no criteria), CONTRACTS.md section 3."""
    if not criteria:
        return "none"
    return "pass" if all(c.passed for c in criteria) else "fail"


# ----------------------------------------------------------------------------- sweep
@dataclass(frozen=True)
class SweepMission:
    """One mission's metrics along a fused-sigma sweep (:func:`safetykit.sweep.sigma_sweep`).

    The model tuples run over :attr:`SweepResult.fused_sigma_m` (``None`` where the model is
    outside its validity domain); the ``sim_*`` tuples over :attr:`SweepResult.sim_fused_sigma_m`
    and are ``None`` when this mission was not simulated. CIs are 95 % normal intervals of the
    per-episode mean, clipped at 0; times are over the successful episodes only (a timeout
    is censored), ``None`` at a point where no episode succeeded.

    Attributes
    ----------
    length_m : planned path length d [m].
    expected_time_s : model E[T] [s]. expected_collisions : model E[CC] [-].
    p_miss : model Pr(miss) as used by the variant [-].
    sim_time_mean_s, sim_time_ci95 : simulated mean traversal time and its CI [s].
    sim_collisions_mean, sim_collisions_ci95 : simulated mean red-zone entries and CI [-].
    sim_success_rate : fraction of episodes that reached the goal [-].
    """

    length_m: float
    expected_time_s: tuple[float | None, ...]
    expected_collisions: tuple[float | None, ...]
    p_miss: tuple[float, ...]
    sim_time_mean_s: tuple[float | None, ...] | None = None
    sim_time_ci95: tuple[tuple[float, float] | None, ...] | None = None
    sim_collisions_mean: tuple[float, ...] | None = None
    sim_collisions_ci95: tuple[tuple[float, float], ...] | None = None
    sim_success_rate: tuple[float, ...] | None = None

    def to_dict(self) -> dict[str, Any]:
        # to_jsonable (below) turns the tuples into lists and non-finite numbers into null.
        return {
            "length_m": self.length_m,
            "expected_time_s": self.expected_time_s,
            "expected_collisions": self.expected_collisions,
            "p_miss": self.p_miss,
            "sim_time_mean_s": self.sim_time_mean_s,
            "sim_time_ci95": self.sim_time_ci95,
            "sim_collisions_mean": self.sim_collisions_mean,
            "sim_collisions_ci95": self.sim_collisions_ci95,
            "sim_success_rate": self.sim_success_rate,
        }


@dataclass(frozen=True)
class SweepResult:
    """Model (and simulator) metrics against the fused sigma, every sensor's sigma scaled.

    Attributes
    ----------
    variant : model variant of the curves.
    sensor_names : sensor order of ``sigma_profile`` and ``correlation``.
    sigma_profile : ``(n,)`` per-sensor sigmas at scale 1 [m]: the spec's, or 1 m each
        (``profile_source == "uniform"``) when the spec's sigmas are all zero.
    profile_source : ``spec`` or ``uniform``.
    scale : sweep factors applied to ``sigma_profile`` at the model points [-].
    fused_sigma_m : fused sigma of the variant at the model points [m], from 0 to the top.
    sim_scale, sim_fused_sigma_m : the same at the simulated points, or ``None``.
    sim_episodes_per_point : episodes simulated per point, or ``None``.
    sim_mission : index of the simulated mission, or ``None``.
    spec_fused_sigma_m : the spec's own fused sigma (the assessed operating point) [m].
    yellow_band_m : b_Y [m]; the sweep's top is a multiple of it.
    correlation : ``(n, n)`` correlation matrix of the sensor errors as used [-].
    correlation_min_eigenvalue : its smallest eigenvalue [-].
    missions : per-mission curves.
    """

    variant: str
    sensor_names: tuple[str, ...]
    sigma_profile: tuple[float, ...]
    profile_source: str
    scale: tuple[float, ...]
    fused_sigma_m: tuple[float, ...]
    sim_scale: tuple[float, ...] | None
    sim_fused_sigma_m: tuple[float, ...] | None
    sim_episodes_per_point: int | None
    sim_mission: int | None
    spec_fused_sigma_m: float
    yellow_band_m: float
    correlation: tuple[tuple[float, ...], ...]
    correlation_min_eigenvalue: float
    missions: tuple[SweepMission, ...]

    def to_dict(self) -> dict[str, Any]:
        return {
            "variant": self.variant,
            "sensor_names": self.sensor_names,
            "sigma_profile": self.sigma_profile,
            "profile_source": self.profile_source,
            "scale": self.scale,
            "fused_sigma_m": self.fused_sigma_m,
            "sim_scale": self.sim_scale,
            "sim_fused_sigma_m": self.sim_fused_sigma_m,
            "sim_episodes_per_point": self.sim_episodes_per_point,
            "sim_mission": self.sim_mission,
            "spec_fused_sigma_m": self.spec_fused_sigma_m,
            "yellow_band_m": self.yellow_band_m,
            "correlation": self.correlation,
            "correlation_min_eigenvalue": self.correlation_min_eigenvalue,
            "missions": [m.to_dict() for m in self.missions],
        }


# ----------------------------------------------------------------------------- assessment
@dataclass(frozen=True)
class SpecInfo:
    """Where the spec came from: its name, path, sha256 and the exact text read."""

    name: str
    path: str
    sha256: str
    text: str

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "path": self.path, "sha256": self.sha256}


@dataclass(frozen=True)
class RunInfo:
    """Provenance of one run. Only ``started`` and ``wall_s`` differ between equal runs."""

    started: str
    seed: int
    wall_s: float
    command: str
    versions: Mapping[str, str]
    stage_s: Mapping[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "started": self.started,
            "seed": self.seed,
            "wall_s": self.wall_s,
            "command": self.command,
            "versions": dict(self.versions),
            "stage_s": dict(self.stage_s),
        }


@dataclass(frozen=True)
class Assessment:
    """Everything one ``safetykit assess`` run found, as one frozen object.

    ``model`` is the variant the criteria are judged on; ``alternative_model`` the other one,
    for comparison. ``simulation``, ``sensitivity`` and ``ranking`` are ``None`` when that
    stage was switched off. The report renders from this object alone.
    """

    tool_version: str
    run: RunInfo
    spec_info: SpecInfo
    spec: RobotSpec
    model: ModelResult
    alternative_model: ModelResult
    simulation: Any | None
    sensitivity: Any | None
    ranking: tuple[Any, ...] | None
    criteria: tuple[CriterionResult, ...]
    verdict: str
    warnings: tuple[str, ...] = ()
    sweep: SweepResult | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": ASSESSMENT_SCHEMA,
            "tool": {"name": "safetykit", "version": self.tool_version},
            "run": self.run.to_dict(),
            "spec": self.spec_info.to_dict(),
            "model": self.model.to_dict(),
            "model_alternative": self.alternative_model.to_dict(),
            "simulation": None if self.simulation is None else self.simulation.to_dict(),
            "sensitivity": None if self.sensitivity is None else self.sensitivity.to_dict(),
            "ranking": None if self.ranking is None else [r.to_dict() for r in self.ranking],
            "criteria": [c.to_dict() for c in self.criteria],
            "sweep": None if self.sweep is None else self.sweep.to_dict(),
            "verdict": self.verdict,
            "warnings": list(self.warnings),
        }


# ----------------------------------------------------------------------------- JSON
def to_jsonable(value: Any, path: str, warnings: list[str]) -> Any:
    """Convert numpy scalars and arrays to plain JSON; non-finite numbers become ``None``.

    Each non-finite number found adds a warning naming its key path to ``warnings``.
    """
    if isinstance(value, Mapping):
        return {
            str(k): to_jsonable(v, f"{path}.{k}" if path else str(k), warnings)
            for k, v in value.items()
        }
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v, f"{path}[{i}]", warnings) for i, v in enumerate(value)]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist(), path, warnings)
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        number = float(value)
        if not math.isfinite(number):
            warnings.append(f"{path} was not finite ({number}) and is written as null")
            return None
        return number
    return value


def assessment_json(assessment: Assessment) -> str:
    """The results file's text: sorted keys off, stable order, non-finite numbers as null."""
    notes: list[str] = []
    data = to_jsonable(assessment.to_dict(), "", notes)
    if notes:
        data["warnings"] = list(data.get("warnings", [])) + notes
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


def write_atomic(path: Path, payload: bytes) -> None:
    """Write ``payload`` to ``path`` through a temporary file and an atomic rename.

    A failure leaves any existing file at ``path`` untouched and no temporary file behind.
    """
    write_files_atomic({path: payload})


def write_files_atomic(outputs: Mapping[Path, bytes]) -> None:
    """Write several files so that either all of them are replaced or none is.

    Every payload goes to a temporary file beside its target first; only when all are
    written are they renamed into place. A failure leaves the old files and no temporary.
    """
    staged: list[tuple[str, Path]] = []
    umask = os.umask(0)
    os.umask(umask)
    try:
        for path, payload in outputs.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            staged.append((tmp, path))
            with os.fdopen(fd, "wb") as handle:
                handle.write(payload)
            os.chmod(tmp, 0o666 & ~umask)
        for tmp, path in staged:
            os.replace(tmp, path)
    except BaseException:
        for tmp, _ in staged:
            Path(tmp).unlink(missing_ok=True)
        raise


def write_json(assessment: Assessment, path: Path) -> None:
    """Write the results file of CONTRACTS.md section 3 atomically."""
    write_atomic(path, assessment_json(assessment).encode("utf-8"))


# ----------------------------------------------------------------------------- sensitivity
def _maybe(value: Any) -> Any:
    return None if value is None else value.to_dict()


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
    """Exact local derivatives (MODEL.md item 6) at one sigma point, for every mission.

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
class RankingEntry:
    """One sensor's place in the combined ranking (safetykit.ranking).

    ``score`` is the mean, over the evidence sources, of the sensor's share of that source's
    total [-]; ``score_interval`` carries the sources' CIs; ``rank`` is 1 + the number of
    sensors whose interval lies wholly above this one's, so overlapping sensors share a rank
    and are listed in ``tied_with``.
    """

    sensor: str
    rank: int
    score: float
    score_interval: tuple[float, float]
    critical: bool
    evidence: str
    tied_with: tuple[str, ...] = ()
    shares: Mapping[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return {
            "sensor": self.sensor,
            "rank": self.rank,
            "score": self.score,
            "score_interval": list(self.score_interval),
            "critical": self.critical,
            "evidence": self.evidence,
            "tied_with": list(self.tied_with),
            "shares": dict(self.shares),
        }


@dataclass(frozen=True)
class SensitivityResult:
    """Every sensitivity analysis of one spec (safetykit.sensitivity.analyse).

    ``global_model`` is the primary global analysis on the model (Sobol, or Morris when
    ``method`` is ``morris``); ``screening`` the Morris first pass; ``model_like_sim`` the
    model over the simulator's factors (the like-for-like reference of ``agreement``);
    ``simulation`` the simulator's global analysis. Sections not run are ``None``.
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
    ranking: tuple[RankingEntry, ...]
    ranking_rule: str
    stage_s: Mapping[str, float] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()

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
            "agreement": [a.to_dict() for a in self.agreement],
            "ranking_rule": self.ranking_rule,
            "warnings": list(self.warnings),
        }


# ----- simulation
@dataclass(frozen=True, eq=False)
class Trajectory:
    """One simulated episode kept for the report's pictures.

    Attributes
    ----------
    mission, episode
        Which episode (indices).
    xy
        ``(steps + 1, 2)`` centre positions, start first [m].
    collision_points
        ``(c, 2)`` positions where an obstacle entered the true red zone [m].
    circles
        ``(k, 3)`` cylinders of that world: centre x, y, radius [m].
    boxes
        ``(k, 4)`` axis-aligned boxes: x_min, y_min, x_max, y_max [m].
    waypoints
        ``(points, 2)`` planned waypoints, start first, goal last [m].
    success
        The goal was reached before the timeout.
    """

    mission: int
    episode: int
    xy: np.ndarray
    collision_points: np.ndarray
    circles: np.ndarray
    boxes: np.ndarray
    waypoints: np.ndarray
    success: bool

    @property
    def start(self) -> np.ndarray:
        return self.waypoints[0]

    @property
    def goal(self) -> np.ndarray:
        return self.waypoints[-1]

    def to_dict(self) -> dict[str, Any]:
        return {
            "mission": self.mission,
            "episode": self.episode,
            "xy": self.xy,
            "collision_points": self.collision_points,
            "circles": self.circles,
            "boxes": self.boxes,
            "waypoints": self.waypoints,
            "success": self.success,
        }


@dataclass(frozen=True, eq=False)
class MissionSimulation:
    """Monte Carlo outcomes of one mission.

    ``time_mean_s`` and its interval are over the successful episodes (a timeout is censored,
    not a traversal time); ``None`` if none succeeded. ``collisions_per_km`` divides by the
    *planned* distance ``d * episodes``. The per-episode arrays (``(episodes,)``, not in
    :meth:`to_dict`) feed the criteria's bootstrap and the report's histograms: ``times_s``
    holds every episode's duration, timeouts at the timeout.
    """

    length_m: float
    episodes: int
    successes: int
    timeouts: int
    time_mean_s: float | None
    time_ci95: tuple[float, float] | None
    collisions_mean: float
    collisions_ci95: tuple[float, float]
    collisions_total: int
    collisions_per_km: float
    distance_total_m: float
    success_rate: float
    contacts_total: int
    min_clearance_m: float
    timeout_s: float
    times_s: np.ndarray
    collisions: np.ndarray
    success: np.ndarray
    travelled_m: np.ndarray

    def to_dict(self) -> dict[str, Any]:
        return {
            "length_m": self.length_m,
            "time_mean_s": self.time_mean_s,
            "time_ci95": None if self.time_ci95 is None else list(self.time_ci95),
            "collisions_mean": self.collisions_mean,
            "collisions_ci95": list(self.collisions_ci95),
            "collisions_per_km": self.collisions_per_km,
            "success_rate": self.success_rate,
            "timeouts": self.timeouts,
            "episodes": self.episodes,
            "successes": self.successes,
            "collisions_total": self.collisions_total,
            "contacts_total": self.contacts_total,
            "distance_total_m": self.distance_total_m,
            "min_clearance_m": self.min_clearance_m,
            "timeout_s": self.timeout_s,
        }


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """The batched Monte Carlo simulation of every mission of a spec (SIMULATOR.md).

    ``robot_steps`` counts duty cycles simulated over all episodes; ``engine`` is ``numpy``
    or ``numba``; ``ci_method`` says how the 95 % intervals were made. ``trajectories`` are
    left out of :meth:`to_dict` unless asked for.
    """

    episodes: int
    robot_steps: int
    wall_s: float
    seed: int
    workers: int
    engine: str
    ci_method: str
    missions: tuple[MissionSimulation, ...]
    trajectories: tuple[Trajectory, ...] = ()
    compile_s: float = 0.0

    def to_dict(self, include_trajectories: bool = False) -> dict[str, Any]:
        data: dict[str, Any] = {
            "episodes": self.episodes,
            "robot_steps": self.robot_steps,
            "wall_s": self.wall_s,
            "missions": [m.to_dict() for m in self.missions],
            "seed": self.seed,
            "workers": self.workers,
            "engine": self.engine,
            "ci_method": self.ci_method,
        }
        if include_trajectories:
            data["trajectories"] = [t.to_dict() for t in self.trajectories]
        return data
