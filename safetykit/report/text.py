"""Fixed wording of the report, its number formatting and how it shows spec text.

The assumptions and errata are those of the design note docs/model.md (the model's validity
domain and the known errata of the paper's printed equations); which errata a run applied
follows from the model variant alone.

Everything a spec supplies is shown literally: the templates autoescape HTML, and
:func:`literal` replaces the characters a reader cannot see (controls, terminal escapes,
bidirectional overrides, zero-width marks) by visible escapes. :func:`listing` hard-wraps the
spec's own text in linear time: a renderer breaking one unbroken line of n characters itself
takes time quadratic in n (100,000 characters added 43 s to weasyprint).
"""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Any

from safetykit.results import MorrisResult, SobolResult

DISPLAY_FLOOR = 1e-12
"""Numbers of smaller magnitude print as ``0`` [-]: below any criterion limit and any Monte
Carlo resolution, they are floating-point residue (e.g. ``8.341e-266``, an underflowing
Gaussian tail); the results file keeps the exact values."""

LISTING_WIDTH = 100
"""Characters per line of the spec listing; longer lines continue on the next (marked)."""
LISTING_MAX_LINES = 1200
"""Listing lines (after wrapping) shown at most, about 14 pages; a note says what was cut."""
CONTINUATION = "↪ "
"""Marks a listing line that continues the line above it."""
DESCRIPTION_MAX = 600
"""Characters of the spec's description shown on the cover (so that the verdict stays on
page 1 even under a 200-character name); the rest is in the listing."""
RUNNING_TITLE_MAX = 60
"""Characters of the robot's name in the page headers (the cover shows it whole)."""
LONG_WORD = 20
"""A word of more characters does not fit a narrow table column: the table then gets fixed
column widths and wraps such words anywhere."""
FIGURE_LABEL_MAX = 40
"""Characters of a spec string in a figure (tick labels, annotations); tables show it whole."""
WAYPOINTS_SHOWN = 12
"""Waypoints of a mission listed in the domain table; the listing has them all."""

# Controls (C0 but tab and newline, DEL, C1), line and paragraph separators, bidirectional
# embeddings, overrides and isolates, zero-width and invisible operators, the byte-order mark,
# interlinear annotation marks and lone surrogates: shown as escapes, never interpreted.
_HIDDEN = re.compile(
    "[\x00-\x08\x0b-\x1f\x7f-\x9f\u061c\u200b-\u200f\u2028-\u202e"
    "\u2060-\u2064\u2066-\u206f\ufeff\ufff9-\ufffb\ud800-\udfff]"
)

VERDICT_LABELS = {
    "pass": "PASS",
    "fail": "FAIL",
    "inconclusive": "INCONCLUSIVE",
    "none": "NO CRITERIA",
}

STATUS_LABELS = {"pass": "pass", "fail": "FAIL", "inconclusive": "inconclusive"}
"""How a criterion row's status is shown (a failure stands out)."""

METRIC_LABELS = {
    "collisions_per_km": "collisions per km",
    "time_overhead": "time overhead E[T]/(d/v) − 1",
    "p_miss": "Pr(miss)",
    "success_rate": "success rate",
    "impact_speed_mps": "impact speed [m/s]",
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

ASSUMPTIONS = {
    "A1": "Obstacles are static, unknown to the planner and placed as a Poisson process (or "
    "gamma-clustered with shape k); the robot drives a planned path of length d at the "
    "cruise speed v and only deviates to avoid obstacles.",
    "A2": "Each sensor's range error is Gaussian, N(bias, sigma²), fresh every duty cycle, "
    "correlated across sensors by the stated correlation matrix; the fused error is the "
    "weighted sum with normalised weights (paper Sec. III-E, IV-C.4).",
    "A3": "A miss is a fused reading that overshoots the yellow band b_Y; every miss in the "
    "region of interest leads to a red-zone entry (Eq. 5, 6).",
    "A4": "The region of interest is small against the path (R << d); the model underestimates "
    "the time of short paths (erratum E4).",
    "A5": "The model holds only inside its validity domain: 1 − π mu_O R² > 0, D > 0 and at most "
    "one obstacle encounter per duty cycle (p = π v tau R mu_O ≤ 1).",
    "A6": "The simulator is a 2D geometric world (rigid discs, exact ray casting, the zone "
    "controller of Algorithm 1), not a physics engine; it is evidence for the model, not a "
    "test of the real robot.",
}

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


def fmt(value: Any, digits: int = 4, floor: float = DISPLAY_FLOOR) -> str:
    """A number with ``digits`` significant digits, for the report and the console.

    ``None`` and non-finite values print as a dash, booleans as yes/no, integers in full;
    a float of magnitude below ``floor`` (:data:`DISPLAY_FLOOR`) prints as ``0``.
    """
    if value is None:
        return "–"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    number = float(value)
    if not math.isfinite(number):
        return "–"
    if abs(number) < floor:
        return "0"
    return f"{number:.{digits}g}"


def literal(text: str) -> str:
    """``text`` with every invisible or interpreted character replaced by a visible escape.

    Controls, terminal escapes (ESC), bidirectional overrides, zero-width marks and the like
    (see ``_HIDDEN``) become ``\\x1b`` or ``\\u202e``; tab and newline stay. Linear in the
    length of ``text``.
    """
    return _HIDDEN.sub(_escape, text)


def _escape(match: re.Match[str]) -> str:
    code = ord(match.group())
    return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}"


def literal_tree(value: Any) -> Any:
    """:func:`literal` applied to every string in nested dicts, lists and tuples."""
    if isinstance(value, str):
        return literal(value)
    if isinstance(value, dict):
        return {key: literal_tree(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(literal_tree(item) for item in value)
    return value


def literal_copy(value: Any, max_chars: int | None = None) -> Any:
    """``value`` with :func:`literal` applied to every string inside it, dict keys included.

    Walks dicts, lists, tuples, dataclasses and pydantic models (the Assessment and its spec)
    and rebuilds only what changed: with nothing to change, ``value`` itself comes back.
    ``max_chars`` also cuts longer strings (with "…"). For the figures, which read names
    from the Assessment: an SVG with a control character in it is not XML and is not drawn,
    and a 200-character tick label squeezes a plot to nothing.
    """
    if isinstance(value, str):
        text = literal(value)
        return text if max_chars is None or len(text) <= max_chars else text[:max_chars] + "…"
    if isinstance(value, dict):
        pairs = [(literal_copy(k, max_chars), literal_copy(v, max_chars)) for k, v in value.items()]
        if all(k is k2 and v is v2 for (k, v), (k2, v2) in zip(value.items(), pairs, strict=True)):
            return value
        return dict(pairs)
    if isinstance(value, (list, tuple)):
        items = [literal_copy(item, max_chars) for item in value]
        if all(a is b for a, b in zip(value, items, strict=True)):
            return value
        return value._make(items) if hasattr(value, "_make") else type(value)(items)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        names = [f.name for f in dataclasses.fields(value) if f.init]
        changes = _changed(value, names, max_chars)
        return dataclasses.replace(value, **changes) if changes else value
    fields = getattr(type(value), "model_fields", None)  # a pydantic model
    if fields is not None and hasattr(value, "model_copy"):
        updates = _changed(value, list(fields), max_chars)
        return value.model_copy(update=updates) if updates else value
    return value


def _changed(value: Any, names: list[str], max_chars: int | None) -> dict[str, Any]:
    """The attributes among ``names`` that :func:`literal_copy` changes, with their copies."""
    changes = {}
    for name in names:
        old = getattr(value, name)
        if (new := literal_copy(old, max_chars)) is not old:
            changes[name] = new
    return changes


def cut(text: str, limit: int, what: str) -> tuple[str, str]:
    """``text`` cut to ``limit`` characters, and a note saying so (``""`` if not cut)."""
    if len(text) <= limit:
        return text, ""
    return text[:limit] + " …", f"{what} cut: {limit:,} of {len(text):,} characters shown"


def listing(text: str, width: int = LISTING_WIDTH, max_lines: int = LISTING_MAX_LINES):
    """The spec's text as the report lists it: ``(text, note)``.

    Every character shown literally (:func:`literal`); lines longer than ``width`` are cut
    into pieces of ``width``, each continuation marked with :data:`CONTINUATION`; at most
    ``max_lines`` lines in all, with a note that says how much was left out. Linear time in
    ``len(text)``: the renderer never sees a line longer than ``width`` characters.
    """
    lines = literal(text.replace("\r\n", "\n")).split("\n")
    shown: list[str] = []
    total = 0
    for line in lines:
        pieces = max(1, -(-len(line) // width))
        total += pieces
        for k in range(min(pieces, max_lines - len(shown))):
            piece = line[k * width : (k + 1) * width]
            shown.append(piece if k == 0 else CONTINUATION + piece)
    note = ""
    if total > max_lines:
        note = (
            f"listing cut: the first {max_lines:,} of {total:,} lines shown "
            f"({len(text):,} characters in all); the spec file itself is the full record"
        )
    return "\n".join(shown), note


def fmt_ci(interval: Any, digits: int = 4) -> str:
    """A confidence interval ``[lo, hi]``, or a dash."""
    if interval is None:
        return "–"
    low, high = interval
    return f"[{fmt(low, digits)}, {fmt(high, digits)}]"


def limit_text(kind: str, limit: float) -> str:
    """A criterion's limit: the spec's own number, never floored to 0."""
    return f"≤ {fmt(limit, floor=0.0)}" if kind == "max" else f"≥ {fmt(limit, floor=0.0)}"


def mission_label(index: int, length_m: float) -> str:
    """Missions are numbered from 0, as in the results file and the console table."""
    return f"{index} ({fmt(length_m, 4)} m)"


OUTPUT_LABELS = {
    "expected_time": "E[T]",
    "expected_collisions": "E[CC]",
    "p_miss": "Pr(miss)",
    "time": "time",
    "collisions": "collisions",
}


def output_label(name: str) -> str:
    return OUTPUT_LABELS.get(name, name)


def sobol_results(sens: Any) -> list[tuple[str, SobolResult]]:
    """The Sobol analyses of a sensitivity result, labelled by what they ran on."""
    if sens is None:
        return []
    found = [
        ("model", sens.global_model),
        ("model over the simulator's factors", sens.model_like_sim),
        ("simulator", sens.simulation),
    ]
    return [(label, r) for label, r in found if isinstance(r, SobolResult)]


def morris_results(sens: Any) -> list[tuple[str, MorrisResult]]:
    """The Morris analyses of a sensitivity result (the screening pass, or the main one)."""
    if sens is None:
        return []
    found = [
        ("model screening", sens.screening),
        ("model", sens.global_model),
        ("simulator", sens.simulation),
    ]
    return [(label, r) for label, r in found if isinstance(r, MorrisResult)]
