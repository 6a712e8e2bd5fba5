"""The diagnosis of the failing criterion rows: sensing, or the environment and controller.

Every assessment also judges its criteria on the spec with perfect sensing
(:func:`safetykit.spec.variants.perfect_sensing`) in the same worlds; :func:`diagnose` pairs
each criterion row with its perfect-sensing row. The rules are the records' module,
:mod:`safetykit.results.diagnosis` (docs/results.md, ``diagnosis``), and one more: a row
that fails or is inconclusive but does not count in the verdict (``counts_in_verdict``
false: a model row the validation does not corroborate) has cause ``none`` and a note, since
no cause is named from what is not evidence.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from safetykit.results import CriterionResult
from safetykit.results.diagnosis import CI_OF, EFFECT_OF, Cause, DiagnosedRow, Diagnosis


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
) -> tuple[bool, Cause, tuple[str, ...], str]:
    """``(fails_with_perfect_sensing, cause, sensors, note)`` of one row (module rules)."""
    fails = twin_status == "fail"
    if c.value is None:
        return fails, "none", (), "not evaluated: no evidence to diagnose"
    if c.status == "pass":
        return fails, "none", (), ""
    if not c.counts_in_verdict:
        # Not evidence the verdict rests on (a model row the validation does not corroborate):
        # naming a cause from it would state what the evidence does not show.
        return fails, "none", (), "not counted in the verdict: not diagnosed"
    if twin_status is None:
        return fails, "none", (), "perfect sensing not evaluated: no diagnosis"
    if fails:
        return fails, "environment_or_controller", (), "fails with perfect sensing too"
    if twin_status == "inconclusive":
        needed = ""
        if twin is not None and twin.episodes_needed is not None:
            needed = (
                f"; a fresh run of about {twin.episodes_needed} episodes per mission passes it "
                "with 80% power at the planning value"
            )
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
    """Pair each criterion row (the spec's sensing) with its perfect-sensing row and name its
    cause.

    Parameters
    ----------
    perfect, simulated
        The same criteria judged on the perfect-sensing variant, and whether it was simulated.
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
            )
        )
    return Diagnosis(perfect_sensing=tuple(perfect), criteria=tuple(rows), simulated=simulated)
