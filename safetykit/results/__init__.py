"""Frozen, typed result records and the JSON results file (docs/results.md).

Every stage of the pipeline returns one of these dataclasses; the report reads only them.
One module per stage: :mod:`.analytic` (model), :mod:`.simulated` (simulator),
:mod:`.indices` (sensitivity), :mod:`.ranking` (the three sensor rankings), :mod:`.sweeps`
(fused-sigma sweep), :mod:`.assessment` (the whole run). :mod:`.record` makes them records:
one writer, one reader and one JSON Schema from their types; :mod:`.io` writes, reads
(:func:`load_results`) and publishes the files.
"""

from safetykit.results.ablation import ConfigurationRanking, FaultModeEffect, FaultModeStudy
from safetykit.results.analytic import MissionModel, ModelResult, SensorSensitivity
from safetykit.results.assessment import ASSESSMENT_SCHEMA, Assessment, RunInfo, SpecInfo
from safetykit.results.criteria import STATUSES, CriterionResult, verdict_of
from safetykit.results.criticality import Criticality, Effect, RankingStability
from safetykit.results.indices import (
    Agreement,
    FactorIndices,
    FaultCampaign,
    FaultEffect,
    LocalSensitivity,
    MorrisIndices,
    MorrisResult,
    OutputIndices,
    SensitivityResult,
    SobolResult,
)
from safetykit.results.io import (
    assessment_json,
    load_results,
    results_json_schema,
    write_atomic,
    write_json,
)
from safetykit.results.margins import FusedMargin, MarginsResult, SensorMargin
from safetykit.results.ranking import Finding, GroupRanking, RankedSensor, Rankings, Side
from safetykit.results.record import to_jsonable
from safetykit.results.simulated import MissionSimulation, SimulationResult, Trajectory
from safetykit.results.sweeps import SweepMission, SweepResult

__all__ = [
    "ASSESSMENT_SCHEMA",
    "STATUSES",
    "Agreement",
    "Assessment",
    "CriterionResult",
    "Criticality",
    "Effect",
    "ConfigurationRanking",
    "FactorIndices",
    "FaultCampaign",
    "FaultEffect",
    "FaultModeEffect",
    "FaultModeStudy",
    "FusedMargin",
    "LocalSensitivity",
    "MarginsResult",
    "MissionModel",
    "MissionSimulation",
    "ModelResult",
    "MorrisIndices",
    "MorrisResult",
    "OutputIndices",
    "Finding",
    "GroupRanking",
    "RankedSensor",
    "RankingStability",
    "Rankings",
    "Side",
    "RunInfo",
    "SensitivityResult",
    "SensorMargin",
    "SensorSensitivity",
    "SimulationResult",
    "SobolResult",
    "SpecInfo",
    "SweepMission",
    "SweepResult",
    "Trajectory",
    "assessment_json",
    "load_results",
    "results_json_schema",
    "to_jsonable",
    "verdict_of",
    "write_atomic",
    "write_json",
]
