"""Context of the report's model-margin table and chart, read from a frozen MarginsResult.

Pure data (docs/margins.md): per sensor its nominal sigma and bias, the largest of each at
which every model criterion still passes, and what fails first; ``null`` margins are shown
as beyond the searched range (or the reason in the notes).
"""

from __future__ import annotations

from typing import Any

from safetykit.report.text import fmt


def _margin(value: float | None, searched_to: float) -> str:
    return f"> {fmt(searched_to, 3)}" if value is None else fmt(value, 4)


def _bracket(entry: Any, key: str) -> str:
    """A simulator bracket ``[lo, hi]``: lo the largest level that passed, hi the smallest
    that failed; ``–`` for an end not found (the notes say why)."""
    found = (entry or {}).get(key)
    if not found:
        return "–"
    lo, hi = found
    return f"[{'–' if lo is None else fmt(lo, 3)}, {'–' if hi is None else fmt(hi, 3)}]"


def margins(result: Any) -> dict[str, Any] | None:
    """The margins section's context, or ``None`` when the margins were not computed."""
    if result is None:
        return None
    rows = [
        {
            "sensor": m.sensor,
            "sigma_nominal": fmt(m.sigma_nominal_m, 4),
            "sigma_max": _margin(m.sigma_max_m, m.searched_to_m)
            if m.sigma_max_m is not None or result.criteria
            else "–",
            "bias_nominal": fmt(m.bias_nominal_m, 4),
            "bias_max": _margin(m.bias_max_m, m.searched_to_m)
            if m.bias_max_m is not None or result.criteria
            else "–",
            "limiting": m.limiting_criterion or "–",
            "bias_limiting": m.bias_limiting_criterion or "–",
            "sim_sigma": _bracket(result.simulation.get(m.sensor), "sigma_max_m"),
            "sim_bias": _bracket(result.simulation.get(m.sensor), "bias_max_m"),
        }
        for m in result.model
    ]
    fused = result.fused
    return {
        "variant": result.variant,
        "criteria": ", ".join(result.criteria) or "none",
        "has_criteria": bool(result.criteria),
        "rows": rows,
        "fused_sigma_max": "–" if fused.sigma_max_m is None else fmt(fused.sigma_max_m, 4),
        "fused_nominal": fmt(fused.sigma_nominal_m, 4),
        "fused_scale": "–" if fused.scale is None else fmt(fused.scale, 3),
        "fused_limiting": fused.limiting_criterion or "–",
        "fused_notes": list(fused.notes),
        "notes": list(result.notes),
        "simulated": bool(result.simulation),
        "sim_notes": sorted(
            {f"{s}: {n}" for s, e in result.simulation.items() for n in e.get("notes", ())}
        ),
    }
