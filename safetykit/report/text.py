"""Fixed wording of the report and the number formatting it uses (no computation).

The assumptions and errata are those of the design note docs/model.md (the model's validity
domain and the known errata of the paper's printed equations); which errata a run applied
follows from the model variant alone.
"""

from __future__ import annotations

import math
from typing import Any

VERDICT_LABELS = {"pass": "PASS", "fail": "FAIL", "none": "NO CRITERIA"}

METRIC_LABELS = {
    "collisions_per_km": "collisions per km",
    "time_overhead": "time overhead E[T]/(d/v) − 1",
    "p_miss": "Pr(miss)",
    "success_rate": "success rate",
}

SECTIONS = {
    "summary": 1,
    "argument": 2,
    "system": 3,
    "domain": 4,
    "analytic": 5,
    "simulation": 6,
    "sensitivity": 7,
    "limitations": 8,
}

ASSUMPTIONS = (
    (
        "A1",
        "Obstacles are static, unknown to the planner and placed as a Poisson process (or "
        "gamma-clustered with shape k); the robot drives a planned path of length d at the "
        "cruise speed v and only deviates to avoid obstacles.",
    ),
    (
        "A2",
        "Each sensor's range error is Gaussian, N(bias, sigma²), fresh every duty cycle, "
        "correlated across sensors by the stated correlation matrix; the fused error is the "
        "weighted sum with normalised weights (paper Sec. III-E, IV-C.4).",
    ),
    (
        "A3",
        "A miss is a fused reading that overshoots the yellow band b_Y; every miss in the "
        "region of interest leads to a red-zone entry (Eq. 5, 6).",
    ),
    (
        "A4",
        "The region of interest is small against the path (R << d); the model underestimates "
        "the time of short paths (erratum E4).",
    ),
    (
        "A5",
        "The model holds only inside its validity domain: 1 − π mu_O R² > 0, D > 0 and at most "
        "one obstacle encounter per duty cycle (p = π v tau R mu_O ≤ 1).",
    ),
    (
        "A6",
        "The simulator is a 2D geometric world (rigid discs, exact ray casting, the zone "
        "controller of Algorithm 1), not a physics engine; it is evidence for the model, not a "
        "test of the real robot.",
    ),
)

ERRATA = (
    ("E1", "Eq. 5/6 drop the π of Eq. 3; corrected keeps it.", ("corrected",)),
    ("E2", "Three sweep widths appear (π R, R, 2R); an open question for validation.", ()),
    ("E4", "The dropped term of Eq. 1 → 2 underestimates T on short paths.", ()),
    (
        "E5",
        "F_O is applied to an area; corrected uses the Poisson / negative-binomial count.",
        ("corrected",),
    ),
    (
        "E6",
        "Eq. 4 divides Pr(miss) by Pr(O_Y) so it can exceed 1; corrected uses P(e > b_Y), "
        "paper clips the raw value to [0, 1] and flags it.",
        ("corrected", "paper"),
    ),
    ("E7", "Eq. 7 lacks the factor b_Y; corrected uses the exact derivative.", ("corrected",)),
    ("E8", "Eq. 7's chain rule counts w_i twice; corrected does not.", ("corrected",)),
    (
        "E9",
        "The fused-variance formula of IV-C.4 is dimensionally wrong; both variants use "
        "sigma_f = sqrt(wᵀ Σ w).",
        ("corrected", "paper"),
    ),
    (
        "E10",
        "The paper's weights sum to 0.996; corrected normalises them, paper uses them raw.",
        ("corrected",),
    ),
    ("E11", "Correlated injection is described two ways; both are offered (injection).", ()),
    ("E12", "The arena size is always an explicit spec value.", ("corrected", "paper")),
    ("E14", "safetykit's sigma is always metres, never raw sensor units.", ("corrected", "paper")),
)


def applied_errata(variant: str) -> list[dict[str, Any]]:
    """The errata list with whether this variant applies each correction."""
    return [
        {"id": key, "text": text, "applied": variant in variants, "noted": not variants}
        for key, text, variants in ERRATA
    ]


def fmt(value: Any, digits: int = 4) -> str:
    """A number with ``digits`` significant digits; ``None`` or non-finite as a dash."""
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    number = float(value)
    if not math.isfinite(number):
        return "–"
    if number == 0:
        return "0"
    return f"{number:.{digits}g}"


def fmt_ci(interval: Any, digits: int = 4) -> str:
    """A confidence interval ``[lo, hi]``, or a dash."""
    if interval is None:
        return "–"
    low, high = interval
    return f"[{fmt(low, digits)}, {fmt(high, digits)}]"


def limit_text(kind: str, limit: float) -> str:
    return f"≤ {fmt(limit)}" if kind == "max" else f"≥ {fmt(limit)}"


def mission_label(index: int, length_m: float) -> str:
    """Missions are numbered from 0, as in the results file and the console table."""
    return f"{index} ({fmt(length_m, 4)} m)"
