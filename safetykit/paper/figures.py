"""The paper-validation document: Fig. 4-7 and the sweep constant fit redrawn, its HTML and PDF.

Everything here reads a frozen :class:`safetykit.paper.results.ValidationResult` (and, with
``--model-grid``, a :class:`~safetykit.paper.modelgrid.ModelGridResult`) and draws or formats
it; nothing is recomputed (the error percentages, the fit and the verdicts are all in the
result). Figures use the safety case's matplotlib setup (Agg, SVG with text kept as text,
embedded as ``data:`` URIs); :func:`draw_figures` returns them keyed as :data:`CAPTIONS`. The
HTML goes through the same jinja2 environment (autoescape, ``StrictUndefined``) and the same
confined weasyprint renderer as the safety case.
"""

from __future__ import annotations

import math
from typing import Any

from safetykit import ReportError
from safetykit.paper.claims import ROBOT_NAMES
from safetykit.paper.grid import KHEPERA_SENSORS
from safetykit.paper.modelgrid import pct, success_holds_one
from safetykit.paper.results import Z95
from safetykit.report import RC, Figures, finish, render_pdf, render_template, templates_dir

MODEL_STYLE = {
    "corrected": {"color": "#1f77b4", "marker": "o", "ls": "-"},
    "paper": {"color": "#d62728", "marker": "s", "ls": "--"},
    "calibrated": {"color": "#2ca02c", "marker": "^", "ls": ":"},
}
SIM_STYLE = {"color": "#222222", "marker": "D", "capsize": 2, "lw": 0, "elinewidth": 1}

CAPTIONS = {
    "fig4a": "Fig. 4a redrawn: traversal time under perfect sensing, 20 boxes of 0.6 m, "
    "against the path length d, per robot. Simulator: mean of the episodes that reached the "
    "goal with its 95 % CI (hollow: more than 5 % timeouts, not compared). Models: Eq. 3 "
    "(T0) in each variant. Lower panels: model error against the simulator [%] (the paper's "
    "insets).",
    "fig4b": "Fig. 4b redrawn: Khepera III traversal time, d = 3 m, clusters by box side "
    "(0.2 to 0.8 m), obstacle count 5 to 20 within each cluster. Lower panel: model error "
    "against the simulator [%] (the paper's inset).",
    "fig5": "Fig. 5 redrawn: Pioneer 3-DX with a faulty Kinect, N(0, 1 m) errors, 20 boxes of "
    "0.6 m: (a) traversal time and (b) red-zone entries against the path length d; lower "
    "panels: model error (time [%], entries).",
    "fig6": "Fig. 6 redrawn: Pioneer 3-DX, Kinect sigma 0.1 to 0.5 m, 15 boxes of 0.4 m, "
    "d = 10 m: (a) traversal time and (b) red-zone entries against sigma; lower panels: "
    "model error (time [%], entries).",
    "fig7ab": "Fig. 7a, b redrawn: Khepera III, correlated errors (circulant C), primary "
    "sensor on the axis, sigma = 2 b_Y (reported reading): (a) extra traversal time over the "
    "fault-free baseline (simulator: paired restricted means, as in Fig. 7c), (b) red-zone "
    "entries; both injections (scaling reported, filled; Cholesky alongside, hollow).",
    "fig7c": "Fig. 7c redrawn: Khepera III, one faulty sensor at a time (sigma = 2 b_Y): extra "
    "time over the fault-free baseline. Simulator: paired difference of restricted mean "
    "times (timeouts at the timeout) with its 95 % CI; models: E[T] - E[T] of the baseline.",
    "calibration": "Sweep constant fit (docs/model.md E2): y = 1 - (d/v)/T_sim against "
    "x = mu_O R (R + b_Y Pr(miss)) at every comparable reported point; the slope is c. "
    "Lines: the fit, pi (corrected) and 1 (paper).",
}


def _reported(result: Any, figure: str) -> list[Any]:
    points = [p for p in result.points if p.figure == figure and p.reported]
    return sorted(points, key=lambda p: p.x_value)


def _rows(result: Any) -> dict[tuple[str, str], Any]:
    return {(r.point, r.source): r for r in result.rows}


def _num(value: float | None) -> float:
    return math.nan if value is None else float(value)


def _sim_errorbar(
    ax, xs, rows, attr="time_s", ci="time_ci95", label="simulator", hollow_censored=True
) -> None:
    """Simulator means with 95 % CIs; hollow markers where the point is censored."""
    for censored in (False, True):
        chosen = [
            (x, r)
            for x, r in zip(xs, rows, strict=True)
            if (r.censored and hollow_censored) == censored and getattr(r, attr) is not None
        ]
        if not chosen:
            continue
        face = "white" if censored else SIM_STYLE["color"]
        name = f"{label} (>5 % timeouts)" if censored else label
        _errorbar(ax, [c[0] for c in chosen], [r for _, r in chosen], attr, ci, face, name)
    if rows and all(getattr(r, attr) is None for r in rows):
        ax.text(
            0.5,
            0.5,
            "simulator: no episode reached the goal",
            ha="center",
            transform=ax.transAxes,
            fontsize=7,
            color="#b26a00",
        )


def _errorbar(ax, xs, rows, attr: str, ci: str, face: Any, label: str) -> None:
    """Simulator rows' ``attr`` at ``xs`` with their 95 % CIs ``ci`` as error bars."""
    y = [_num(getattr(r, attr)) for r in rows]
    bounds = [getattr(r, ci) or (math.nan, math.nan) for r in rows]
    err = [
        [max(v - lo, 0) for v, (lo, _) in zip(y, bounds, strict=True)],
        [max(hi - v, 0) for v, (_, hi) in zip(y, bounds, strict=True)],
    ]
    ax.errorbar(xs, y, yerr=err, mfc=face, label=label, **SIM_STYLE)


def _models(ax, xs, result, points, attr="time_s", sources=("corrected", "paper", "calibrated")):
    rows = _rows(result)
    for source in sources:
        y = [_num(getattr(rows[p.key, source], attr)) for p in points]
        ax.plot(xs, y, label=source, ms=4, lw=1, **MODEL_STYLE[source])


def _error_panel(ax, xs, result, points, attr="time_error_pct", label="error [%]") -> None:
    """The paper's inset as a panel below: model error against the simulator, per variant."""
    rows = _rows(result)
    ordered = sorted(set(xs))
    spacing = min((b - a for a, b in zip(ordered, ordered[1:], strict=False)), default=1.0)
    width = 0.6 * spacing / len(MODEL_STYLE)
    for k, source in enumerate(MODEL_STYLE):
        values = [_num(getattr(rows[p.key, source], attr)) for p in points]
        ax.bar([x + (k - 1) * width for x in xs], values, width, color=MODEL_STYLE[source]["color"])
    ax.axhline(0, color="#444", lw=0.6)
    ax.set_ylabel(label, fontsize=7)


def _axes(columns: int):
    """A 7.2 x 3.6 in figure of ``columns`` (main, error) axis pairs."""
    fig = Figures.figure(figsize=(7.2, 3.6))
    grid = fig.add_gridspec(2, columns, height_ratios=[3.0, 1.1], hspace=0.08, wspace=0.3)
    pairs = []
    for j in range(columns):
        main = fig.add_subplot(grid[0, j])
        pairs.append((main, fig.add_subplot(grid[1, j], sharex=main)))
        main.tick_params(labelbottom=False)
    return fig, pairs


# ----------------------------------------------------------------------------- figures
def fig4a(result: Any) -> str:
    robots = list(dict.fromkeys(p.robot for p in _reported(result, "4a")))
    fig, pairs = _axes(max(len(robots), 1))
    rows = _rows(result)
    for (ax, err), robot in zip(pairs, robots, strict=False):
        points = [p for p in _reported(result, "4a") if p.robot == robot]
        xs = [p.x_value for p in points]
        _sim_errorbar(ax, xs, [rows[p.key, "simulator"] for p in points])
        _models(ax, xs, result, points)
        _error_panel(err, xs, result, points)
        ax.set_title(ROBOT_NAMES.get(robot, robot))
        err.set_xlabel("path length d [m]")
    pairs[0][0].set_ylabel("traversal time [s]")
    pairs[0][0].legend(fontsize=6, loc="upper left")
    return finish(fig)


def fig4b(result: Any) -> str:
    points = sorted(_reported(result, "4b"), key=lambda p: (p.box_side_m, p.x_value))
    rows = _rows(result)
    xs, labels, x = [], [], 0.0
    for i, p in enumerate(points):
        if i and p.box_side_m != points[i - 1].box_side_m:
            x += 1.0  # a gap between clusters
        xs.append(x)
        labels.append(f"{p.x_value:g}")
        x += 1.0
    fig, [(ax, err)] = _axes(1)
    _sim_errorbar(ax, xs, [rows[p.key, "simulator"] for p in points])
    for source, style in MODEL_STYLE.items():
        y = [_num(rows[p.key, source].time_s) for p in points]
        ax.plot(xs, y, lw=0, ms=4, label=source, color=style["color"], marker=style["marker"])
    for side in sorted({p.box_side_m for p in points}):
        at = [x for x, p in zip(xs, points, strict=True) if p.box_side_m == side]
        ax.text(
            sum(at) / len(at),
            1.02,
            f"{side:g} m boxes",
            ha="center",
            transform=ax.get_xaxis_transform(),
            fontsize=7,
        )
    _error_panel(err, xs, result, points)
    err.set_xticks(xs, labels, fontsize=6)
    err.set_xlabel("obstacle count n (clusters: box side)")
    ax.set_ylabel("traversal time [s]")
    ax.legend(fontsize=6, loc="upper left")
    return finish(fig)


def _two_panel(result: Any, figure: str, xlabel: str) -> str:
    points = _reported(result, figure)
    rows = _rows(result)
    xs = [p.x_value for p in points]
    fig, [(a, a_err), (b, b_err)] = _axes(2)
    sims = [rows[p.key, "simulator"] for p in points]
    _sim_errorbar(a, xs, sims)
    _models(a, xs, result, points)
    _error_panel(a_err, xs, result, points)
    _sim_errorbar(b, xs, sims, "collisions", "collisions_ci95")
    _models(b, xs, result, points, "collisions")
    _error_panel(b_err, xs, result, points, "collisions_error", "error [entries]")
    a.set_ylabel("traversal time [s]")
    b.set_ylabel("red-zone entries per mission")
    for ax, err, tag in ((a, a_err, "(a)"), (b, b_err, "(b)")):
        err.set_xlabel(xlabel)
        ax.set_title(tag, loc="left")
    b.legend(fontsize=6)
    return finish(fig)


def fig7ab(result: Any) -> str:
    rows = _rows(result)
    fig, (a, b) = Figures.subplots(1, 2, figsize=(7.2, 3.0))
    panels = ((a, "extra_time_s", "extra_time_ci95"), (b, "collisions", "collisions_ci95"))
    for injection, shift, face in (("scaling", -0.15, None), ("cholesky", 0.15, "white")):
        reading = (injection, "5x5", "band", "white")
        points = [
            p
            for p in result.points
            if p.figure == "7ab"
            and (p.injection, p.arena, p.sigma_reading, p.persistence) == reading
        ]
        points.sort(key=lambda p: p.x_value)
        xs = [p.x_value + shift for p in points]
        for ax, attr, ci in panels:
            sims = [rows[p.key, "simulator"] for p in points]
            sim_face = face or SIM_STYLE["color"]
            _errorbar(ax, xs, sims, attr, ci, sim_face, f"simulator, {injection}")
            m = [_num(getattr(rows[p.key, "corrected"], attr)) for p in points]
            colour, label = MODEL_STYLE["corrected"]["color"], f"corrected, {injection}"
            ax.plot(xs, m, lw=0, marker="o", color=colour, mfc=face or colour, ms=4, label=label)
    labels = ("(a)", "extra traversal time [s]"), ("(b)", "red-zone entries per mission")
    for ax, (tag, label) in zip((a, b), labels, strict=True):
        ax.set_xticks(range(9), KHEPERA_SENSORS)
        ax.set_xlabel("primary (faulty) sensor")
        ax.set_ylabel(label)
        ax.set_title(tag, loc="left")
    b.legend(fontsize=6)
    return finish(fig)


def fig7c(result: Any) -> str:
    rows = _rows(result)
    points = [p for p in _reported(result, "7c") if p.faulty]
    xs = [p.x_value for p in points]
    fig, ax = Figures.subplots(figsize=(7.2, 2.8))
    _sim_errorbar(
        ax,
        xs,
        [rows[p.key, "simulator"] for p in points],
        "extra_time_s",
        "extra_time_ci95",
        "simulator (paired)",
        hollow_censored=False,
    )
    _models(ax, xs, result, points, "extra_time_s", ("corrected", "paper"))
    ax.set_xticks(range(9), KHEPERA_SENSORS)
    ax.set_xlabel("faulty sensor")
    ax.set_ylabel("extra traversal time [s]")
    ax.legend(fontsize=6)
    return finish(fig)


def calibration_figure(result: Any) -> str:
    cal = result.calibration
    fig, ax = Figures.subplots(figsize=(5.0, 3.2))
    colours = {"I": "#1f77b4", "II": "#d62728", "III": "#2ca02c", "IV": "#9467bd"}
    for experiment in colours:
        obs = [o for o in cal.observations if o[0] == experiment]
        if obs:
            x, y, yerr = [o[1] for o in obs], [o[2] for o in obs], [Z95 * o[3] for o in obs]
            style = {"lw": 0, "elinewidth": 0.8, "marker": "o", "ms": 3}
            ax.errorbar(
                x, y, yerr=yerr, color=colours[experiment], label=f"Exp. {experiment}", **style
            )
    top = max((o[1] for o in cal.observations), default=0.1) * 1.1
    if cal.constant is not None:
        ax.plot([0, top], [0, cal.constant * top], "k-", lw=1, label=f"fit c = {cal.constant:.3g}")
    ax.plot([0, top], [0, math.pi * top], "--", color="#1f77b4", lw=1, label="c = pi")
    ax.plot([0, top], [0, top], ":", color="#d62728", lw=1, label="c = 1")
    ax.set_xlabel("x = mu_O R (R + b_Y Pr(miss))")
    ax.set_ylabel("y = 1 - (d/v) / T_sim")
    ax.legend(fontsize=6)
    return finish(fig)


def draw_figures(result: Any) -> dict[str, str]:
    """Every figure of the validation document as a ``data:`` URI, keyed as :data:`CAPTIONS`."""
    import matplotlib

    with matplotlib.rc_context(RC):
        return {
            "fig4a": fig4a(result),
            "fig4b": fig4b(result),
            "fig5": _two_panel(result, "5", "path length d [m]"),
            "fig6": _two_panel(result, "6", "Kinect sigma [m]"),
            "fig7ab": fig7ab(result),
            "fig7c": fig7c(result),
            "calibration": calibration_figure(result),
        }


TEMPLATE = "paper_validation.html.j2"


# ----------------------------------------------------------------------------- documents
def fmt(value: float | None, digits: int = 3) -> str:
    """A number for display: ``digits`` significant digits, ``-`` for missing or NaN."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:.{digits}g}"


def _ci(ci: tuple[float, float] | None, digits: int = 3) -> str:
    return "-" if ci is None else f"[{fmt(ci[0], digits)}, {fmt(ci[1], digits)}]"


def _point_rows(result: Any) -> list[dict[str, str]]:
    rows = _rows(result)
    out = []
    for p in result.points:
        if not p.reported:
            continue
        sim = rows[p.key, "simulator"]
        entry = {
            "figure": p.figure,
            "robot": p.robot,
            "where": f"{p.group} {p.faulty or ''} {p.x_label}={p.x_value:g}".strip(),
            "sim": f"{fmt(sim.time_s, 4)} {_ci(sim.time_ci95, 4)}" if sim.valid else sim.note,
            "success": fmt(sim.success_rate, 3),
            "flag": "timeouts" if sim.censored else "",
            "sim_cc": fmt(sim.collisions, 3),
            "extra": fmt(sim.extra_time_s, 3),
        }
        for source in MODEL_STYLE:
            row = rows[p.key, source]
            entry[source] = fmt(row.time_s, 4) if row.valid else "out of domain"
            entry[f"{source}_err"] = fmt(row.time_error_pct, 3)
        entry["corrected_cc"] = fmt(rows[p.key, "corrected"].collisions, 3)
        out.append(entry)
    return out


def validation_context(result: Any) -> dict[str, Any]:
    """The template's data: display strings read from the result, no computation."""
    cal, run = result.calibration, result.run
    verdict_class = {"holds": "pass", "partly holds": "warn", "does not hold": "fail"}
    return {
        "run": run,
        "quick": run.quick,
        "points": len(result.points),
        "reported_points": sum(p.reported for p in result.points),
        "claims": [
            {
                "c": c,
                "css": verdict_class.get(c.verdict, ""),
                "css_paper": verdict_class.get(c.verdict_paper, ""),
            }
            for c in result.claims
        ],
        "errors": [
            {
                "e": e,
                "mape": fmt(e.time_mape_pct, 3),
                "bias": fmt(e.time_bias_pct, 3),
                "max": fmt(e.time_max_abs_pct, 3),
                "cc": fmt(e.collisions_mae, 3),
            }
            for e in result.errors
        ],
        "calibration": {
            "c": cal,
            "constant": fmt(cal.constant, 4),
            "se": fmt(cal.std_error, 2),
            "ci": _ci(cal.ci95, 4),
            "chi2": fmt(cal.chi2_dof, 3),
            "z": fmt(None if cal.z_vs_pi is None else abs(cal.z_vs_pi), 3),
            "cv": fmt(cal.cv_mape_pct, 3),
            "corrected": fmt(cal.corrected_mape_pct, 3),
            "per": [(e, fmt(c, 3), fmt(s, 2), n) for e, c, s, n in cal.per_experiment],
            "held": [(e, fmt(c, 3)) for e, c in cal.held_out],
        },
        "decisions": result.decisions,
        "readings": [
            {"r": r, "corrected": fmt(r.corrected_mape_pct, 3), "paper": fmt(r.paper_mape_pct, 3)}
            for r in result.readings
        ],
        "point_rows": _point_rows(result),
    }


def validation_html(result: Any, templates=None, model_grid: Any = None) -> str:
    """The validation document's HTML (self-contained: figures as ``data:`` URIs).

    Raises
    ------
    ReportError
        A template is missing or broken, or a figure cannot be drawn.
    """

    try:
        context = validation_context(result)
        context["figure_uris"] = draw_figures(result)
        context["captions"] = CAPTIONS
        context["model_grid"] = None
        if model_grid is not None:
            context["model_grid"] = pdf_section(model_grid)
    except Exception as exc:
        raise ReportError(
            f"cannot build the validation report: {type(exc).__name__}: {exc}"
        ) from exc
    return render_template(TEMPLATE, templates or templates_dir(), context)


def validation_pdf(result: Any, templates=None, model_grid: Any = None) -> bytes:
    """The validation document as PDF bytes (the caller writes them atomically); with
    ``model_grid`` it carries the fixed grid's held-out error table (docs/model-validation.md)."""
    return render_pdf(validation_html(result, templates, model_grid), templates)


def error_rows(result, half: str = "held-out", prefix: str = "") -> list[dict[str, Any]]:
    """The model grid's error table of one half as display strings, one dict per variant;
    ``prefix`` opens the note of a success rate no variant models."""
    held, total = success_holds_one(result.outcomes, half)
    rows = []
    for e in result.errors:
        if e.half != half:
            continue
        success = (
            f"inside CI at {e.success_inside} of {e.success_points}"
            if e.success_inside is not None
            else f"not modelled ({prefix}CI holds 1 at {held} of {total})"
        )
        rows.append(
            {
                "variant": e.variant,
                "cc": f"{pct(e.collisions_mre_pct)} ({e.collisions_points})",
                "cc_bias": pct(e.collisions_bias_pct),
                "time": f"{pct(e.time_mape_pct)} ({e.time_points})",
                "time_bias": pct(e.time_bias_pct),
                "outside": e.outside,
                "success": success,
            }
        )
    return rows


def pdf_section(result) -> dict[str, Any]:
    """The validation PDF's section on the grid: display strings, no computation."""
    choice = result.default
    return {
        "points": len(result.outcomes),
        "episodes": result.episodes,
        "quick": result.quick,
        "seed": result.seed,
        "digest": result.simulator_digest,
        "fit": result.fit.note,
        "rows": error_rows(result),
        "rule": choice.rule,
        "outcome": (
            f"{choice.variant} is the default: {choice.reason}."
            if choice.corroborated
            else f"corrected stays the default: {choice.reason}."
        ),
    }
