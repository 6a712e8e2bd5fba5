"""Acceptance-criteria rows and the whole :class:`Assessment` of one run."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from safetykit.results.analytic import ModelResult
from safetykit.results.sweeps import SweepResult
from safetykit.spec import RobotSpec

if TYPE_CHECKING:
    import pandas as pd

    from safetykit.results.diagnosis import Diagnosis
    from safetykit.results.margins import MarginsResult
    from safetykit.results.ranking import Rankings
    from safetykit.results.rare import MissionRareEvent
    from safetykit.results.validation import ValidationResult

ASSESSMENT_SCHEMA = "safetykit.assessment/2"
"""Version 2: ``ranking`` is three rankings (safety, availability, efficiency), with
``ranking_converged`` and ``ranking_findings`` (docs/results.md)."""


#: The three outcomes of a criterion row (docs/results.md, ``criteria``).
STATUSES = ("pass", "fail", "inconclusive")


@dataclass(frozen=True)
class CriterionResult:
    """One acceptance criterion judged on one source for one mission.

    ``bound`` is the conservative end of the confidence interval (the upper bound for a
    ``max`` criterion, the lower bound for a ``min`` one) and ``opposite_bound`` the other
    one-sided bound at the same confidence; for the deterministic model both equal
    ``value``. ``status`` is ``pass`` (``bound`` meets the limit), ``fail``
    (``opposite_bound`` violates it) or ``inconclusive`` (neither, or not evaluated:
    ``value`` is then ``None``). ``passed`` is ``status == "pass"``. ``episodes_needed`` is
    set only for an inconclusive row: the episodes per mission at which the observed
    estimate's bounds would decide, or ``None`` when more episodes cannot decide it
    (not evaluated, the estimate on the limit, more than the search's cap).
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
    opposite_bound: float | None
    status: str
    passed: bool
    episodes_needed: int | None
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
            "opposite_bound": self.opposite_bound,
            "status": self.status,
            "pass": self.passed,
            "episodes_needed": self.episodes_needed,
            "note": self.note,
        }


def verdict_of(criteria: tuple[CriterionResult, ...]) -> str:
    """The run's verdict from its rows (docs/results.md): ``fail`` if any row fails, else
    ``inconclusive`` if any row is inconclusive, else ``pass``; ``none`` without criteria."""
    if not criteria:
        return "none"
    statuses = {c.status for c in criteria}
    if "fail" in statuses:
        return "fail"
    return "inconclusive" if "inconclusive" in statuses else "pass"


@dataclass(frozen=True)
class SpecInfo:
    """Where the spec came from: its name, path, sha256 and the exact text read."""

    name: str
    path: str
    sha256: str
    text: str

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "path": self.path, "sha256": self.sha256}


def site_provenance(spec: Any) -> dict[str, Any] | None:
    """The results file's ``spec.site`` (docs/results.md): which map the site was read from,
    its digest and grid, and how many polygons were drawn on it; None for a walled arena."""
    site = getattr(spec, "site", None)
    if site is None:
        return None
    env = spec.environment
    return {
        "map": env.map,
        "map_sha256": site.map.sha256 if env.map is not None else None,
        "resolution_m": site.grid.resolution,
        "shape": list(site.grid.shape),
        "origin": list(site.grid.origin),
        "polygons": len(site.shapes),
        "keep_out": sum(kind == "keep_out" for _, kind, _ in site.shapes),
        "stations": len(env.stations),
    }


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
    stage was switched off; ``ranking`` holds the three rankings (iterating it gives the
    headline safety ranking). The report renders from this object alone.
    """

    tool_version: str
    run: RunInfo
    spec_info: SpecInfo
    spec: RobotSpec
    model: ModelResult
    alternative_model: ModelResult
    simulation: Any | None
    sensitivity: Any | None
    ranking: Rankings | None
    criteria: tuple[CriterionResult, ...]
    verdict: str
    warnings: tuple[str, ...] = ()
    sweep: SweepResult | None = None
    diagnosis: Diagnosis | None = None
    margins: MarginsResult | None = None
    validation: ValidationResult | None = None
    rare_event: tuple[MissionRareEvent, ...] | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "schema": ASSESSMENT_SCHEMA,
            "tool": {"name": "safetykit", "version": self.tool_version},
            "run": self.run.to_dict(),
            "spec": {**self.spec_info.to_dict(), "site": site_provenance(self.spec)},
            "model": self.model.to_dict(),
            "model_alternative": self.alternative_model.to_dict(),
            "simulation": None if self.simulation is None else self.simulation.to_dict(),
            "sensitivity": None if self.sensitivity is None else self.sensitivity.to_dict(),
            "ranking": None if self.ranking is None else self.ranking.to_dict(),
            "ranking_converged": None if self.ranking is None else self.ranking.converged,
            "ranking_findings": None
            if self.ranking is None
            else [f.to_dict() for f in self.ranking.findings],
            "criteria": [c.to_dict() for c in self.criteria],
            "sweep": None if self.sweep is None else self.sweep.to_dict(),
            "diagnosis": None if self.diagnosis is None else self.diagnosis.to_dict(),
            "margins": None if self.margins is None else self.margins.to_dict(),
            "validation": None if self.validation is None else self.validation.to_dict(),
            "rare_event": None
            if self.rare_event is None
            else [r.to_dict() for r in self.rare_event],
            "verdict": self.verdict,
            "warnings": list(self.warnings),
        }

    def to_frames(self) -> dict[str, pd.DataFrame]:
        """The results as tidy pandas tables, one row per record, units in column names.

        Keys: ``criteria``, ``ranking``, ``model``, ``model_alternative``,
        ``local_sensitivity``, ``simulation``, ``sobol``, ``morris``, ``faults``,
        ``sweep``, ``diagnosis``, ``margins``, ``validation`` and ``rare_event`` (columns in
        :mod:`safetykit.results.frames`).
        A stage that was switched off gives an empty frame with its columns, never a missing
        key.
        """
        from safetykit.results.frames import assessment_frames  # pandas only when asked

        return assessment_frames(self)
