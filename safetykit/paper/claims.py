"""The paper's six checkable claims (Sec. IV-C), judged on the reported readings; the summary.

Every claim gets one verdict word per model variant, ``holds``, ``partly holds`` or ``does not
hold`` (``not evaluated`` only when its points are missing from the grid), and the numbers it
rests on. The rules are fixed here, before any run, and stated in :attr:`Claim.test`. Claims
5 and 6 are about the simulated experiment (which sensor's fault costs most); the model's
ranking is shown next to them but does not enter the verdict. :func:`validation_markdown`
writes the claims table and the variants' errors as ``paper-validation.md``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from safetykit.paper.results import SourceRow
from safetykit.paper.texts import CLAIM_TEXTS, PERSISTENCE_S, RANKING_RHO, TREND_RHO

HOLDS, PARTLY, NOT, UNKNOWN = "holds", "partly holds", "does not hold", "not evaluated"
VERDICTS = (HOLDS, PARTLY, NOT, UNKNOWN)
ROBOT_NAMES = {
    "khepera3": "Khepera III",
    "pioneer3dx": "Pioneer 3-DX",
    "pioneer3at": "Pioneer 3-AT",
}


@dataclass(frozen=True)
class Claim:
    """One claim of the paper and what this run found.

    Attributes
    ----------
    number : 1 to 6. text : the claim. where : its place in the paper.
    test : the rule that decides the verdict.
    verdict : on the ``corrected`` variant. verdict_paper : on the ``paper`` variant.
    numbers : the evidence, in words and numbers.
    """

    number: int
    text: str
    where: str
    test: str
    verdict: str
    verdict_paper: str
    numbers: str


Rows = Mapping[tuple[str, str], SourceRow]


def spearman(a: Sequence[float], b: Sequence[float]) -> float:
    """Spearman rank correlation; NaN for fewer than 3 pairs or a constant series."""
    x, y = np.asarray(a, float), np.asarray(b, float)
    if x.size < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return math.nan
    return float(stats.spearmanr(x, y).statistic)


def _points(points, figure, reported=True):
    return [p for p in points if p.figure == figure and (p.reported or not reported)]


def _fmt(x: float | None, digits: int = 3) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.{digits}g}"


# ----------------------------------------------------------------------------- claims 1-4
def _claim_1(points, rows: Rows, variant: str) -> tuple[str, str]:
    """Model underestimates T (below the simulator's CI), less on longer paths (Fig. 4a)."""
    chosen = _points(points, "4a")
    if not chosen:
        return UNKNOWN, "no Fig. 4a points"
    under = total = 0
    parts, shrinking = [], []
    for robot in dict.fromkeys(p.robot for p in chosen):
        series = []
        for p in sorted((p for p in chosen if p.robot == robot), key=lambda p: p.x_value):
            model, sim = rows[p.key, variant], rows[p.key, "simulator"]
            if model.time_error_pct is None or model.time_s is None or sim.time_ci95 is None:
                continue
            total += 1
            under += model.time_s < sim.time_ci95[0]
            series.append((p.x_value, model.time_error_pct))
        if len(series) >= 2:
            d, e = np.array(series).T
            shrinking.append(abs(e[-1]) < abs(e[0]) and spearman(d, np.abs(e)) < 0)
            errs = ", ".join(f"{x:+.1f} % ({di:g} m)" for di, x in series)
            parts.append(f"{ROBOT_NAMES.get(robot, robot)}: {errs}")
    if not total:
        return UNKNOWN, "no comparable Fig. 4a point"
    a, b = under == total, bool(shrinking) and all(shrinking)
    verdict = HOLDS if a and b else PARTLY if under >= total / 2 or any(shrinking) else NOT
    text = (
        f"model below the simulator's 95 % CI at {under} of {total} points; |error| shrinks "
        f"with d for {sum(shrinking)} of {len(shrinking)} robots. " + "; ".join(parts)
    )
    return verdict, text


def _claim_2(points, rows: Rows, variant: str) -> tuple[str, str]:
    """T grows with obstacle size, in the simulator and in the model (Fig. 4b clusters)."""
    chosen = _points(points, "4b")
    if not chosen:
        return UNKNOWN, "no Fig. 4b points"
    sides = sorted({p.box_side_m for p in chosen})
    means = {}
    for source in ("simulator", variant):
        values = []
        for side in sides:
            times = [rows[p.key, source].time_s for p in chosen if p.box_side_m == side]
            t = [x for x in times if x is not None]
            values.append(
                float(np.mean(t))
                if len(t) == sum(p.box_side_m == side for p in chosen)
                else math.nan
            )
        means[source] = values
    grows = {s: bool(np.all(np.diff(v) > 0)) for s, v in means.items()}
    a, b = grows["simulator"], grows[variant]
    verdict = HOLDS if a and b else PARTLY if a or b else NOT
    text = "mean time over the counts per box side: " + "; ".join(
        f"{s:g} m: simulator {_fmt(means['simulator'][i], 4)} s, model "
        f"{_fmt(means[variant][i], 4)} s"
        for i, s in enumerate(sides)
    )
    return verdict, f"{text}. Increasing: simulator {a}, model {b}"


def _comparable(points, figure, rows: Rows, variant: str, metric: str):
    """``(point, model, simulator)`` values of ``metric`` where the simulator is comparable."""
    out = []
    for p in sorted(_points(points, figure), key=lambda p: p.x_value):
        model, sim = rows[p.key, variant], rows[p.key, "simulator"]
        m, s = getattr(model, metric), getattr(sim, metric)
        if sim.valid and not sim.censored and m is not None and s is not None:
            out.append((p, m, s))
    return out


def _censored(points, figures, rows: Rows) -> int:
    chosen = [p for f in figures for p in _points(points, f)]
    return sum(not rows[p.key, "simulator"].valid or rows[p.key, "simulator"].censored
               for p in chosen)  # fmt: skip


def _claim_3(points, rows: Rows, variant: str) -> tuple[str, str]:
    """E[T] and E[CC] under single-sensor errors follow the simulator's trend (Fig. 5, 6)."""
    follows = evaluable = 0
    parts = []
    for figure, axis in (("5", "d"), ("6", "sigma")):
        for metric, name in (("time_s", "E[T]"), ("collisions", "E[CC]")):
            pairs = _comparable(points, figure, rows, variant, metric)
            if len(pairs) < 3:
                parts.append(f"Fig. {figure} {name} over {axis}: {len(pairs)} comparable points")
                continue
            _, m, s = zip(*pairs, strict=True)
            rho = spearman(m, s)
            evaluable += 1
            follows += math.isfinite(rho) and rho >= TREND_RHO
            parts.append(f"Fig. {figure} {name} over {axis}: rho = {_fmt(rho, 2)} "
                         f"({len(pairs)} points)")  # fmt: skip
    if not evaluable:
        return UNKNOWN, "fewer than three comparable points per series: " + "; ".join(parts)
    verdict = HOLDS if follows == evaluable == 4 else PARTLY if follows else NOT
    censored = _censored(points, ("5", "6"), rows)
    return verdict, (
        f"{follows} of {evaluable} evaluable series follow (Spearman rho >= {TREND_RHO}); "
        f"{censored} points left out (timeouts > 5 %): " + "; ".join(parts)
    )


def _claim_4(points, rows: Rows, variant: str) -> tuple[str, str]:
    """E[CC] matches the simulator's mean collision count after rounding (Fig. 5b, 6b)."""
    pairs = _comparable(points, "5", rows, variant, "collisions")
    pairs += _comparable(points, "6", rows, variant, "collisions")
    if not pairs:
        return UNKNOWN, "no comparable Fig. 5 or 6 point"
    match = sum(round(m) == round(s) for _, m, s in pairs)
    verdict = HOLDS if match == len(pairs) else PARTLY if match >= len(pairs) / 2 else NOT
    detail = "; ".join(
        f"Fig. {p.figure} {p.x_label} = {p.x_value:g}: model {m:.2f}, simulator {s:.2f}"
        for p, m, s in pairs
    )
    censored = _censored(points, ("5", "6"), rows)
    return verdict, (
        f"rounded counts equal at {match} of {len(pairs)} comparable points ({censored} left "
        f"out, timeouts > 5 %). {detail}"
    )


# ----------------------------------------------------------------------------- claims 5-6
def _extra(points, rows: Rows, source="simulator"):
    """``{sensor: (extra time, ci or None)}`` of the points, in sensor order."""
    out = {}
    for p in sorted(points, key=lambda p: p.x_value):
        row = rows[p.key, source]
        if row.extra_time_s is not None:
            out[p.faulty] = (row.extra_time_s, row.extra_time_ci95)
    return out


def _ranking(extra) -> list[str]:
    return sorted(extra, key=lambda s: -extra[s][0])


def _listing(extra) -> str:
    return ", ".join(f"{s} {extra[s][0]:+.3g} s" for s in _ranking(extra))


def _faults(points, figure, reading="band", injection=None, arena="5x5", persistence="white"):
    return [
        p for p in points
        if p.figure == figure and p.faulty and p.sigma_reading == reading and p.arena == arena
        and p.radius == "half-side" and (injection is None or p.injection == injection)
        and p.persistence == persistence
    ]  # fmt: skip


def _rule_5(extra) -> tuple[str, list[str], bool]:
    """Claim 5's rule on one reading's extra times: ``(verdict, ranking, separated)``."""
    top, front = _ranking(extra), {"ds3", "ds4"}
    separated = False
    if set(top[:2]) == front:
        separated = min(extra[s][1][0] for s in top[:2]) > extra[top[2]][1][1]
    verdict = HOLDS if separated else PARTLY if front & set(top[:2]) else NOT
    return verdict, top, separated


def _claim_5(points, rows: Rows) -> tuple[str, str]:
    """ds3 and ds4 cost the most extra time when faulty (Fig. 7c), as their weights predict."""
    extra = _extra(_faults(points, "7c"), rows)
    if len(extra) < 3:
        return UNKNOWN, "fewer than three Fig. 7c sensors simulated"
    verdict, _, separated = _rule_5(extra)
    model = _ranking(_extra(_faults(points, "7c"), rows, "corrected"))
    others = []
    for reading in ("metres", "raw"):
        alt = _extra(_faults(points, "7c", reading), rows)
        if alt:
            others.append(f"{reading} reading: top {', '.join(_ranking(alt)[:2])}")
    text = (
        f"simulated extra time (band reading, white errors): {_listing(extra)}; top two "
        f"{'separated from the rest by their CIs' if separated else 'not separated by the CIs'}"
        f"; model (corrected) ranks {', '.join(model[:3])} first"
    )
    text += "; " + "; ".join(others) if others else ""
    persistent = _extra(_faults(points, "7c", persistence="persistent"), rows)
    if len(persistent) >= 3:
        alt_verdict, top, alt_separated = _rule_5(persistent)
        text += (
            f". Persistent errors (correlation_time {PERSISTENCE_S:g} s, side by side, not "
            f"the reported reading): {_listing(persistent)}; top two {', '.join(top[:2])} "
            f"({'separated' if alt_separated else 'not separated'}); the same rule gives "
            f"'{alt_verdict}'"
        )
    return verdict, text


def _rule_6(extra, independent) -> tuple[str, list[str], bool, float]:
    """Claim 6's rule on one injection: ``(verdict, ranking, separated, rho)``."""
    top = _ranking(extra)
    common = [s for s in extra if s in independent]
    rho = spearman([extra[s][0] for s in common], [independent[s][0] for s in common])
    first = top[0] == "ds3"
    separated = first and extra["ds3"][1][0] > extra[top[1]][1][1]
    like = math.isfinite(rho) and rho >= RANKING_RHO
    return HOLDS if separated and like else PARTLY if first or like else NOT, top, separated, rho


def _claim_6_reading(points, rows: Rows, persistence: str) -> tuple[str, list[str]]:
    """Claim 6's verdict (scaling injection) and text per injection for one persistence."""
    independent = _extra(_faults(points, "7c", persistence=persistence), rows)
    parts, verdict = [], UNKNOWN
    for injection in ("scaling", "cholesky"):
        extra = _extra(_faults(points, "7ab", injection=injection, persistence=persistence), rows)
        if len(extra) < 3:
            continue
        rule, top, separated, rho = _rule_6(extra, independent)
        if injection == "scaling":  # the reported injection decides the verdict
            verdict = rule
        parts.append(
            f"{injection}: {_listing(extra)}; most influential {top[0]}"
            f"{' (separated)' if separated else ''}; rho with independent errors {_fmt(rho, 2)}"
        )
    return verdict, parts


def _claim_6(points, rows: Rows) -> tuple[str, str]:
    """Correlated errors rank the sensors as independent ones do, ds3 most influential."""
    verdict, parts = _claim_6_reading(points, rows, "white")
    if verdict == UNKNOWN:
        return UNKNOWN, "fewer than three Fig. 7a/b sensors simulated"
    text = "white errors: " + "; ".join(parts)
    alt_verdict, alt = _claim_6_reading(points, rows, "persistent")
    if alt:
        text += (
            f". Persistent errors (correlation_time {PERSISTENCE_S:g} s, side by side, not the "
            f"reported reading): " + "; ".join(alt) + f"; the same rule gives '{alt_verdict}'"
        )
    return verdict, text


# ----------------------------------------------------------------------------- all
CLAIMS = tuple(
    (*texts, rule)
    for texts, rule in zip(CLAIM_TEXTS, (_claim_1, _claim_2, _claim_3, _claim_4, None, None),
                           strict=True)
)  # fmt: skip


def judge_claims(points, rows: Rows) -> tuple[Claim, ...]:
    """Judge the six claims on the reported readings (``rows`` keyed (point key, source))."""
    out = []
    for number, text, where, test, rule in CLAIMS:
        if rule is None:
            verdict, numbers = (_claim_5 if number == 5 else _claim_6)(points, rows)
            verdict_paper = verdict
        else:
            verdict, numbers = rule(points, rows, "corrected")
            verdict_paper, numbers_paper = rule(points, rows, "paper")
            numbers = f"corrected: {numbers}. paper variant: {numbers_paper}"
        out.append(Claim(number, text, where, test, verdict, verdict_paper, numbers))
    return tuple(out)


# ----------------------------------------------------------------------------- Markdown
def _md(value: float | None, digits: int = 3) -> str:
    return "-" if value is None or not math.isfinite(value) else f"{value:.{digits}g}"


def validation_markdown(result) -> str:
    """``paper-validation.md``: the claims table and the variants' errors, from the result."""
    run, cal = result.run, result.calibration
    kind = f"QUICK run, {run.episodes}" if run.quick else f"full run, {run.episodes}"
    lines = [
        "# Paper validation: model against simulator",
        "",
        f"Generated by `{run.command or 'safetykit reproduce'}` ({kind} episodes per point, "
        f"seed {run.seed}, started {run.started}, {run.wall_s:.0f} s, "
        f"{run.simulated_configurations} simulated configurations, {run.robot_steps} duty "
        f"cycles, simulator source {run.simulator_digest or 'unknown'}). Regenerate with "
        "`safetykit reproduce --out reports/validation` and copy "
        "`reports/validation/paper-validation.md` here; the PDF and the CSV (one row per point "
        "and source) are written next to it.",
        "",
    ]
    if run.quick:
        lines += ["**This summary comes from a quick run: its numbers are indicative only.**", ""]
    lines += [
        "## The paper's claims (Sec. IV-C)",
        "",
        "Judged on the reported readings by fixed rules (see the PDF); verdicts for the",
        "`corrected` variant and for the `paper` variant as printed.",
        "",
        "| # | claim | corrected | paper |",
        "|---|---|---|---|",
    ]
    lines += [f"| {c.number} | {c.text} | {c.verdict} | {c.verdict_paper} |" for c in result.claims]
    lines += ["", "The numbers behind each verdict:", ""]
    lines += [f"{c.number}. *{c.where}.* {c.numbers}" for c in result.claims]
    lines += [
        "",
        "## The variants' errors",
        "",
        "Mean |time error| in % over the comparable reported points (simulated, at most 5 %",
        "timeouts, model in its domain), time error = (model - simulator) / simulator; the",
        "number of points in brackets. Bias = mean signed time error over all experiments;",
        "E[CC] = mean |model - simulator| red-zone entries per mission.",
        "",
        "| variant | all | Exp. I | Exp. II | Exp. III | Exp. IV | bias % | E[CC] |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for variant, evaluation in (("corrected", "in-sample"), ("paper", "in-sample"),
                                ("calibrated", "in-sample"),
                                ("calibrated", "cross-validated")):  # fmt: skip
        cells = {e.scope: e for e in result.errors
                 if (e.variant, e.evaluation) == (variant, evaluation)}  # fmt: skip
        if "all" not in cells:
            continue
        by_scope = [
            f"{_md(cells[s].time_mape_pct)} ({cells[s].points})" if s in cells else "-"
            for s in ("all", "I", "II", "III", "IV")
        ]
        name = variant if evaluation == "in-sample" else f"{variant}, leave-one-experiment-out"
        lines.append(
            f"| {name} | " + " | ".join(by_scope) + f" | {_md(cells['all'].time_bias_pct)} | "
            f"{_md(cells['all'].collisions_mae)} |"
        )
    verdict = (
        "a `calibrated` variant is warranted"
        if cal.warranted
        else "no constant other than pi reduces the error clearly"
    )
    lines += [
        "",
        "## The sweep constant (docs/model.md E2)",
        "",
        f"Fitted `D = 1 - c mu_O R (R + b_Y Pr(miss))`: c = {_md(cal.constant, 4)} +- "
        f"{_md(cal.std_error, 2)} ({cal.points} points, chi^2/dof {_md(cal.chi2_dof)}). "
        f"Per experiment: "
        + ", ".join(f"Exp. {e} {_md(c)} +- {_md(s, 2)} ({n})" for e, c, s, n in cal.per_experiment)
        + f". Leave-one-experiment-out time error {_md(cal.cv_mape_pct)} % against "
        f"{_md(cal.corrected_mape_pct)} % for corrected. Rule: {cal.rule}. Verdict: {verdict}.",
        "",
        "## How the paper's ambiguities are read",
        "",
    ]
    lines += [f"- **{d.topic}**: reported {d.reported}. {d.why}" for d in result.decisions]
    lines += [
        "- **timeouts**: the simulator's time is its mean over the episodes that reached the "
        "goal; a point with more than 5 % timeouts is flagged and left out of the model "
        "comparisons. Fig. 7's extra times are paired differences of restricted times "
        "(timeouts at the timeout) against the fault-free baseline in the same worlds.",
        "",
    ]
    return "\n".join(lines)
