"""The safety argument drawn in Goal Structuring Notation, as a hand-written SVG.

GSN shapes (GSN Community Standard v3): goal = rectangle, strategy = parallelogram,
solution = circle, context = rounded rectangle, assumption = oval marked "A"; "supported by"
is a line with a filled arrowhead, "in context of" one with a hollow arrowhead. Every text
comes from :func:`safetykit.report.context.argument` and is XML-escaped here, so spec strings
stay literal. Pure Python, no matplotlib: the text stays text.
"""

from __future__ import annotations

import textwrap
from html import escape
from typing import Any

WIDTH = 1000
FONT = 13
LINE = 16
CHAR_W = 0.56 * FONT  # average DejaVu Sans glyph width at FONT, for wrapping
COLOURS = {
    "met": "#1a7f37",
    "not met": "#c62828",
    "not evaluated": "#b26a00",
    "inconclusive": "#b26a00",
}


def _lines(text: str, width_px: float, max_lines: int = 6) -> list[str]:
    lines = textwrap.wrap(text, max(8, int(width_px / CHAR_W)))
    if len(lines) > max_lines:
        lines = lines[: max_lines - 1] + [lines[max_lines - 1][:-1] + "…"]
    return lines


def _text(cx: float, top: float, lines: list[str], bold_first: bool = False, fill="#111") -> str:
    out = [
        f'<text x="{cx:.1f}" y="{top:.1f}" text-anchor="middle" font-size="{FONT}" fill="{fill}">'
    ]
    for i, line in enumerate(lines):
        weight = ' font-weight="bold"' if bold_first and i == 0 else ""
        dy = 0 if i == 0 else LINE
        out.append(f'<tspan x="{cx:.1f}" dy="{dy}"{weight}>{escape(line)}</tspan>')
    out.append("</text>")
    return "".join(out)


def _node_lines(node: dict[str, Any], width: float, extra: str = "") -> list[str]:
    body = _lines(node["text"], width - 16)
    return [node["id"] + (f"  {extra}" if extra else ""), *body]


def _height(lines: list[str]) -> float:
    return LINE * len(lines) + 16


def _goal(x, y, w, lines, stroke="#222") -> str:
    h = _height(lines)
    return (
        f'<rect x="{x:.1f}" y="{y:.1f}" width="{w:.1f}" height="{h:.1f}" fill="#fff" '
        f'stroke="{stroke}" stroke-width="2"/>' + _text(x + w / 2, y + 18, lines, True)
    )


def _strategy(x, y, w, lines) -> str:
    h, s = _height(lines), 18
    points = (
        f"{x + s:.1f},{y:.1f} {x + w:.1f},{y:.1f} {x + w - s:.1f},{y + h:.1f} {x:.1f},{y + h:.1f}"
    )
    return f'<polygon points="{points}" fill="#fff" stroke="#222" stroke-width="2"/>' + _text(
        x + w / 2, y + 18, lines, True
    )


def _oval(x, y, w, lines, marker: str = "") -> str:
    h = _height(lines) + 14
    shape = (
        f'<ellipse cx="{x + w / 2:.1f}" cy="{y + h / 2:.1f}" rx="{w / 2:.1f}" ry="{h / 2:.1f}" '
        'fill="#f7f7f7" stroke="#222" stroke-width="1.5"/>'
    )
    if marker == "C":  # context: rounded rectangle
        shape = (
            f'<rect x="{x:.1f}" y="{y:.1f}" width="{w:.1f}" height="{h:.1f}" rx="{h / 2.5:.1f}" '
            'fill="#f7f7f7" stroke="#222" stroke-width="1.5"/>'
        )
    label = ""
    if marker == "A":
        label = (
            f'<text x="{x + 0.86 * w:.1f}" y="{y + h + 4:.1f}" font-size="{FONT}" '
            'font-weight="bold">A</text>'
        )
    return shape + _text(x + w / 2, y + 25, lines, True) + label


def _solution(cx, cy, r, node) -> str:
    fill = "#fff" if node["run"] else "#eee"
    lines = _lines(node["text"], 2 * r - 10, 4)
    return (
        f'<circle cx="{cx:.1f}" cy="{cy:.1f}" r="{r:.1f}" fill="{fill}" stroke="#222" '
        'stroke-width="2"/>'
        + _text(cx, cy - (len(lines) * LINE) / 2 + 2, [node["id"], *lines], True)
    )


def _arrow(x1, y1, x2, y2, hollow: bool = False) -> str:
    marker = "ctx" if hollow else "sup"
    return (
        f'<line x1="{x1:.1f}" y1="{y1:.1f}" x2="{x2:.1f}" y2="{y2:.1f}" stroke="#333" '
        f'stroke-width="1.5" marker-end="url(#{marker})"/>'
    )


DEFS = (
    '<defs><marker id="sup" viewBox="0 0 10 10" refX="10" refY="5" markerWidth="8" '
    'markerHeight="8" orient="auto"><path d="M0,0 L10,5 L0,10 z" fill="#333"/></marker>'
    '<marker id="ctx" viewBox="0 0 10 10" refX="10" refY="5" markerWidth="8" markerHeight="8" '
    'orient="auto"><path d="M0,0 L10,5 L0,10 z" fill="#fff" stroke="#333"/></marker></defs>'
)


def gsn_svg(arg: dict[str, Any]) -> str:
    """The GSN diagram of a safety argument (``context.argument``) as an SVG document."""
    parts: list[str] = []
    goal_w, side_w = 400, 250
    goal_x = (WIDTH - goal_w) / 2
    goal_lines = _node_lines(arg["goal"], goal_w, f"verdict: {arg['goal']['verdict']}")
    y = 10
    parts.append(_goal(goal_x, y, goal_w, goal_lines))
    goal_h = _height(goal_lines)
    for i, ctx in enumerate(arg["contexts"]):
        lines = _node_lines(ctx, side_w - 20, "")
        cx = 5 if i == 0 else WIDTH - side_w - 5
        parts.append(_oval(cx, y, side_w, lines, "C"))
        edge = goal_x if i == 0 else goal_x + goal_w
        end = cx + side_w if i == 0 else cx
        parts.append(_arrow(edge, y + goal_h / 2, end, y + goal_h / 2, hollow=True))
    y_strategy = y + max(goal_h, 150) + 35
    strat_w = 420
    strat_x = (WIDTH - strat_w) / 2
    strat_lines = _node_lines(arg["strategy"], strat_w - 30)
    parts.append(_arrow(WIDTH / 2, y + goal_h, WIDTH / 2, y_strategy))
    parts.append(_strategy(strat_x, y_strategy, strat_w, strat_lines))
    strat_h = _height(strat_lines)
    a_lines = _node_lines(arg["assumption"], side_w - 40)
    a_x = WIDTH - side_w - 5
    parts.append(_oval(a_x, y_strategy - 10, side_w, a_lines, "A"))
    parts.append(
        _arrow(strat_x + strat_w - 9, y_strategy + strat_h / 2, a_x, y_strategy + strat_h / 2, True)
    )
    ovals = [a_lines]
    if "fidelity" in arg:  # the simulator-fidelity assumption, left of the strategy
        f_lines = _node_lines(arg["fidelity"], side_w - 40)
        ovals.append(f_lines)
        parts.append(_oval(5, y_strategy - 10, side_w, f_lines, "A"))
        parts.append(
            _arrow(
                strat_x + 9, y_strategy + strat_h / 2, 5 + side_w, y_strategy + strat_h / 2, True
            )
        )
    claims = arg["claims"] or [
        {
            "id": "G2",
            "text": "No acceptance criteria were given: the assessment makes no safety claim",
            "status": "not evaluated",
            "rows": "",
            "evidence": [],
        }
    ]
    oval_bottom = y_strategy - 10 + max(_height(lines) + 14 for lines in ovals)
    y_claims = max(y_strategy + max(strat_h, 90) + 40, oval_bottom + 24)
    n = len(claims)
    gap = 14
    claim_w = min(260, (WIDTH - 10 - gap * (n - 1)) / n)
    left = (WIDTH - (n * claim_w + gap * (n - 1))) / 2
    claim_bottom = y_claims
    positions = []
    for k, claim in enumerate(claims):
        x = left + k * (claim_w + gap)
        lines = _node_lines(claim, claim_w, claim["status"]) + (
            [claim["rows"]] if claim["rows"] else []
        )
        colour = COLOURS.get(claim["status"], "#222")
        parts.append(_arrow(WIDTH / 2, y_strategy + strat_h, x + claim_w / 2, y_claims))
        parts.append(_goal(x, y_claims, claim_w, lines, colour))
        positions.append((x + claim_w / 2, y_claims + _height(lines)))
        claim_bottom = max(claim_bottom, y_claims + _height(lines))
    radius = 62
    y_sol = claim_bottom + 45 + radius
    solutions = arg["solutions"]
    spacing = WIDTH / (len(solutions) + 1)
    centres = {s["id"]: (spacing * (i + 1), y_sol) for i, s in enumerate(solutions)}
    for (px, bottom), claim in zip(positions, claims, strict=True):
        for node in claim["evidence"]:
            sx, sy = centres[node["id"]]
            parts.append(_arrow(px, bottom, sx, sy - radius))
    for node in solutions:
        parts.append(_solution(*centres[node["id"]], radius, node))
    height = y_sol + radius + 10
    return (
        f'<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 {WIDTH} {height:.0f}" '
        f'width="{WIDTH}" height="{height:.0f}" font-family="DejaVu Sans, sans-serif">'
        + DEFS
        + "".join(parts)
        + "</svg>"
    )
