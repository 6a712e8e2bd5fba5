"""Acceptance-criteria rows and the whole :class:`Assessment` of one run."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Annotated, Any

from pydantic import Field

from safetykit.results.analytic import ModelResult
from safetykit.results.criteria import CriterionResult, Verdict
from safetykit.results.criticality import Criticality, RankingStability
from safetykit.results.diagnosis import Diagnosis
from safetykit.results.frames import assessment_frames
from safetykit.results.indices import SensitivityResult
from safetykit.results.margins import MarginsResult
from safetykit.results.ranking import Rankings
from safetykit.results.rare import MissionRareEvent
from safetykit.results.record import Record, Resolve
from safetykit.results.simulated import SimulationResult
from safetykit.results.sweeps import SweepResult
from safetykit.results.validation import ValidationResult
from safetykit.spec import RobotSpec

if TYPE_CHECKING:
    import pandas as pd

ASSESSMENT_SCHEMA = "safetykit.assessment/3"
"""Version 3: the file is written and read by the types of :mod:`safetykit.results`, and its
JSON Schema is generated from them (``safetykit schema --results``, docs/results-schema.json).
Version 2 made ``ranking`` three rankings (safety, availability, efficiency), with
``ranking_converged`` and ``ranking_findings`` (docs/results.md)."""


@dataclass(frozen=True)
class SpecInfo(Record):
    """Where the spec came from: its name, path, the sha256 of the exact text read, and that
    text (so a results file says what was assessed and reads back without the spec file)."""

    name: str
    path: str
    sha256: str
    text: str = field(default="", compare=False)


def site_provenance(spec: RobotSpec) -> dict[str, Any] | None:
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
class RunInfo(Record):
    """Provenance of one run. Only ``started`` and ``wall_s`` differ between equal runs."""

    started: str
    seed: int
    wall_s: float
    command: str
    versions: Mapping[str, str]
    stage_s: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Assessment(Record):
    """Everything one ``safetykit assess`` run found, as one frozen object.

    ``model`` is the variant the criteria are judged on; ``alternative_model`` the other one,
    for comparison. ``simulation``, ``sensitivity`` and ``ranking`` are ``None`` when that
    stage was switched off; ``ranking`` holds the three rankings (iterating it gives the
    headline safety ranking). The report renders from this object alone. ``spec``, the
    parsed spec, is not in the file (its name, path and digest are, as ``spec_info``).
    ``criticality`` (one entry per sensor and fault mode, against its sourced envelope) and
    ``ranking_stability`` (the critical set on independent seeds) are ``None`` without the
    simulator's dose-response.
    """

    tool_version: str
    run: RunInfo
    spec_info: Annotated[SpecInfo, Field(alias="spec")]
    spec: Annotated[RobotSpec, Field(exclude=True, alias="robot_spec")] = field(compare=False)
    model: ModelResult
    alternative_model: Annotated[ModelResult, Field(alias="model_alternative")]
    simulation: SimulationResult | None
    sensitivity: SensitivityResult | None
    ranking: Rankings | None
    criteria: tuple[CriterionResult, ...]
    verdict: Verdict
    warnings: tuple[str, ...] = ()
    sweep: SweepResult | None = None
    diagnosis: Diagnosis | None = None
    margins: MarginsResult | None = None
    validation: ValidationResult | None = None
    rare_event: tuple[MissionRareEvent, ...] | None = None
    criticality: tuple[Criticality, ...] | None = None
    ranking_stability: RankingStability | None = None

    def json_out(self, data: dict[str, Any]) -> dict[str, Any]:
        ranking = self.ranking
        tool = {"name": "safetykit", "version": data.pop("tool_version")}
        head = {"schema": ASSESSMENT_SCHEMA, "tool": tool, "run": data.pop("run")}
        head["spec"] = data.pop("spec") | {"site": site_provenance(self.spec)}
        for key in ("model", "model_alternative", "simulation", "sensitivity", "ranking"):
            head[key] = data.pop(key)
        head["ranking_converged"] = None if ranking is None else ranking.converged
        findings = None if ranking is None else [f.to_dict() for f in ranking.findings]
        return head | {"ranking_findings": findings} | data

    @classmethod
    def json_schema(cls, fields: dict[str, Any], resolve: Resolve) -> dict[str, Any]:
        own = {k: v for k, v in fields["properties"].items() if k != "tool_version"}
        text = {"type": "string"}
        tool = {"type": "object", "properties": {"name": text, "version": text}}
        head: dict[str, Any] = {"schema": {"const": ASSESSMENT_SCHEMA}}
        head["tool"] = tool | {"required": ["version"]}
        ranking: dict[str, Any] = {"ranking_converged": {"type": ["boolean", "null"]}}
        ranking["ranking_findings"] = {"type": ["array", "null"], "items": {"type": "object"}}
        required = ["schema", "tool", *(k for k in fields["required"] if k != "tool_version")]
        return fields | {"properties": head | own | ranking, "required": required}

    @classmethod
    def json_in(cls, data: Any) -> Any:
        if not isinstance(data, dict) or "tool" not in data:
            return data
        fields = {**data, "tool_version": data["tool"]["version"]}
        sensitivity = data.get("sensitivity")
        if data.get("ranking") is not None and sensitivity is not None:
            ranking = Rankings.from_file(data["ranking"], sensitivity["ranking_info"])
            fields |= {"ranking": ranking, "sensitivity": {**sensitivity, "ranking": ranking}}
        return fields

    def to_frames(self) -> dict[str, pd.DataFrame]:
        """The results as tidy pandas tables, one row per record, units in column names.

        Keys: ``criteria``, ``ranking``, ``model``, ``model_alternative``,
        ``local_sensitivity``, ``simulation``, ``sobol``, ``morris``, ``faults``,
        ``sweep``, ``diagnosis``, ``margins``, ``validation``, ``rare_event`` and
        ``criticality`` (columns in
        :mod:`safetykit.results.frames`).
        A stage that was switched off gives an empty frame with its columns, never a missing
        key.
        """
        return assessment_frames(self)
