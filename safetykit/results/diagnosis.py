"""The diagnosis of the failing criterion rows: sensing, or the environment and controller.

Every assessment also judges its criteria on the spec with perfect sensing
(:func:`safetykit.spec.variants.perfect_sensing`) in the same worlds: the same seed and
episode keys in the simulator, the model at fused sigma 0 (Eq. 3, ``p_miss`` 0).
:func:`diagnose` pairs each criterion row with its perfect-sensing row (docs/results.md,
``diagnosis``):

- a row that passes has cause ``none``;
- a row that fails or is inconclusive and fails with perfect sensing too
  (``fails_with_perfect_sensing``) has cause ``environment_or_controller`` and no sensors:
  removing every sensor error does not fix it;
- a row that fails or is inconclusive only with the spec's sensing (its perfect-sensing row
  passes) has cause ``sensing`` and names the sensors by :data:`SENSOR_RULE`;
- a row that fails or is inconclusive while its perfect-sensing row is inconclusive is
  undiagnosed: cause ``none``, with a note (the evidence decides neither; more episodes);
- a row that was not evaluated (no value: the simulator switched off) has cause ``none``
  with a note: there is no evidence to diagnose.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from safetykit.results.assessment import CriterionResult

CAUSES = ("sensing", "environment_or_controller", "none")

#: How a ``sensing`` row names its sensors (also in the results file, ``diagnosis.rule``).
SENSOR_RULE = (
    "the sensors with nominal error (sigma, bias or response noise) whose single fault has a "
    "significant effect on the failing metric in the single-fault campaign (simulator rows: "
    "the 95 % interval of the paired difference above 0, at the row's mission, else the "
    "campaign's; model rows: the exact effect above 0), largest effect first; "
    "collisions_per_km is judged on extra collisions, time_overhead and success_rate on extra "
    "time (timeouts count at the timeout); p_miss names every sensor with nominal error and a "
    "nonzero fusion weight. Without a campaign, or when it singles out none of them, every "
    "sensor with nominal error is named"
)

#: The single-fault effect a metric is judged on.
EFFECT_OF = {
    "collisions_per_km": "extra_collisions",
    "time_overhead": "extra_time_s",
    "success_rate": "extra_time_s",
}

CI_OF = {"extra_collisions": "extra_collisions_ci95", "extra_time_s": "extra_time_ci95"}


@dataclass(frozen=True)
class DiagnosedRow:
    """One criterion row and its cause (docs/results.md, ``diagnosis.criteria``)."""

    metric: str
    source: str
    mission: int
    status: str
    fails_with_perfect_sensing: bool
    cause: str
    sensors: tuple[str, ...]
    perfect_status: str | None
    note: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "metric": self.metric,
            "source": self.source,
            "mission": self.mission,
            "status": self.status,
            "fails_with_perfect_sensing": self.fails_with_perfect_sensing,
            "cause": self.cause,
            "sensors": list(self.sensors),
            "perfect_sensing_status": self.perfect_status,
            "note": self.note,
        }


@dataclass(frozen=True)
class Diagnosis:
    """The perfect-sensing rows and the diagnosis of every criterion row.

    ``perfect_sensing`` holds the criteria judged on the perfect-sensing variant (its
    simulator rows not evaluated when ``simulated`` is false: ``--no-sim``).
    """

    perfect_sensing: tuple[CriterionResult, ...]
    criteria: tuple[DiagnosedRow, ...]
    simulated: bool
    rule: str = SENSOR_RULE

    def to_dict(self) -> dict[str, Any]:
        return {
            "perfect_sensing": {
                "criteria": [c.to_dict() for c in self.perfect_sensing],
                "simulated": self.simulated,
            },
            "criteria": [r.to_dict() for r in self.criteria],
            "rule": self.rule,
        }

    def by_cause(self, cause: str) -> tuple[DiagnosedRow, ...]:
        """The rows with this cause, in the criteria's order."""
        return tuple(r for r in self.criteria if r.cause == cause)

    @property
    def blamed_sensors(self) -> tuple[str, ...]:
        """Every sensor a ``sensing`` row names, first appearance first."""
        return tuple(dict.fromkeys(s for r in self.by_cause("sensing") for s in r.sensors))


def _key(c: CriterionResult) -> tuple[str, str, int, str, float]:
    return (c.metric, c.source, c.mission, c.kind, c.limit)


def _campaign_sensors(
    row: CriterionResult, campaign: Any, noisy: Sequence[str]
) -> tuple[str, ...] | None:
    """Noisy sensors the campaign finds significant for the row's metric (``None``: it has no
    evidence for this row)."""
    attr = EFFECT_OF.get(row.metric)
    if campaign is None or attr is None:
        return None
    model = row.source == "model"
    effects = [e for e in campaign.effects if (e.source == "model") == model]
    if not effects:
        return None
    missions = {e.mission for e in effects}
    mission = row.mission if row.mission in missions else min(missions)
    scored = []
    for e in effects:
        value = getattr(e, attr)
        if e.mission != mission or e.sensor not in noisy or value is None:
            continue
        ci = getattr(e, CI_OF[attr])
        significant = value > 0 if model or ci is None else ci[0] > 0
        if significant:
            scored.append((-value, e.sensor))
    return tuple(name for _, name in sorted(scored))


def blamed_sensors(
    row: CriterionResult, campaign: Any, noisy: Sequence[str], weighted: Sequence[str]
) -> tuple[tuple[str, ...], str]:
    """The sensors a ``sensing`` row names (:data:`SENSOR_RULE`) and a note on the evidence."""
    if row.metric == "p_miss":
        return tuple(weighted) or tuple(noisy), "p_miss grows with the fused sigma"
    found = _campaign_sensors(row, campaign, noisy)
    if found is None:
        return tuple(noisy), "no single-fault campaign: every sensor with nominal error"
    if not found:
        return tuple(noisy), (
            "the single-fault campaign singles out none: every sensor with nominal error"
        )
    return found, "significant in the single-fault campaign"


def _cause(
    c: CriterionResult,
    twin: CriterionResult | None,
    twin_status: str | None,
    campaign: Any,
    noisy: Sequence[str],
    weighted: Sequence[str],
) -> tuple[bool, str, tuple[str, ...], str]:
    """``(fails_with_perfect_sensing, cause, sensors, note)`` of one row (module rules)."""
    fails = twin_status == "fail"
    if c.value is None:
        return fails, "none", (), "not evaluated: no evidence to diagnose"
    if c.status == "pass":
        return fails, "none", (), ""
    if twin_status is None:
        return fails, "none", (), "perfect sensing not evaluated: no diagnosis"
    if fails:
        return fails, "environment_or_controller", (), "fails with perfect sensing too"
    if twin_status == "inconclusive":
        needed = ""
        if twin is not None and twin.episodes_needed is not None:
            needed = f"; about {twin.episodes_needed} episodes per mission would decide it"
        note = "undiagnosed: inconclusive with perfect sensing too, the evidence decides neither"
        return fails, "none", (), note + needed
    sensors, note = blamed_sensors(c, campaign, noisy, weighted)
    return fails, "sensing", sensors, note


def diagnose(
    criteria: Sequence[CriterionResult],
    perfect: Sequence[CriterionResult],
    *,
    simulated: bool,
    campaign: Any = None,
    noisy: Sequence[str] = (),
    weighted: Sequence[str] = (),
) -> Diagnosis:
    """Pair each criterion row with its perfect-sensing row and name its cause.

    Parameters
    ----------
    criteria
        The assessment's rows (the spec's sensing).
    perfect
        The same criteria judged on the perfect-sensing variant.
    simulated
        Whether the perfect-sensing variant was simulated.
    campaign
        The sensitivity analysis' single-fault campaign (:class:`FaultCampaign`), if run.
    noisy, weighted
        The sensors with nominal error, and those of them with a nonzero fusion weight.
    """
    paired = {_key(c): c for c in perfect}
    rows = []
    for c in criteria:
        twin = paired.get(_key(c))
        twin_status = None if twin is None or twin.value is None else twin.status
        fails, cause, sensors, note = _cause(c, twin, twin_status, campaign, noisy, weighted)
        rows.append(
            DiagnosedRow(
                c.metric, c.source, c.mission, c.status, fails, cause, sensors, twin_status, note
            )  # fmt: skip
        )
    return Diagnosis(perfect_sensing=tuple(perfect), criteria=tuple(rows), simulated=simulated)
