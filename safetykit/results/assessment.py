"""Acceptance-criteria rows and the whole :class:`Assessment` of one run."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

from safetykit.results.analytic import ModelResult
from safetykit.results.criteria import CriterionResult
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
