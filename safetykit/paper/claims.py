"""The paper's six checkable claims (Sec. IV-C), judged on the reported readings; the summary.

Every claim gets one verdict word per model variant, ``holds``, ``partly holds`` or ``does not
hold``, ``not evaluable`` when every comparison it rests on is trivial (zero against zero:
:func:`trivial`), ``not evaluated`` only when its points are missing from the grid, and the
numbers it rests on. The rules are fixed here, before any run, and stated in
:attr:`Claim.test` (:data:`GENERAL_RULES` for all). A direction-dependent claim (claim 1: the
model *underestimates*) earns ``partly holds`` only with the direction right at least at half
its points. Claims 5 and 6 are about the simulated experiment (which sensor's fault costs
most), judged under the robot's controller (reported) and again under the declared Algorithm
1 without add-ons (:attr:`Claim.verdict_algorithm1`); their extra times are paired over the
episodes that reached the goal in both runs, the fault's added timeouts a column of their own
(:attr:`Claim.extra`). :func:`safetykit.paper.markdown.validation_markdown` writes
``paper-validation.md``.

This module judges claims 1-4 (on the model) and all six (:func:`judge_claims`). The verdict
words, rules, records and shared comparisons are in :mod:`safetykit.paper.claims_rules`
(re-exported here); claims 5 and 6 are judged in :mod:`safetykit.paper.claims_simulated`.
"""

from __future__ import annotations

import math

import numpy as np

from safetykit.paper.claims_rules import CONTROLLERS as CONTROLLERS
from safetykit.paper.claims_rules import GENERAL_RULES as GENERAL_RULES
from safetykit.paper.claims_rules import (
    HOLDS,
    NOT,
    NOT_EVALUABLE,
    PARTLY,
    ROBOT_NAMES,
    RULES,
    UNKNOWN,
    Claim,
    Rows,
    _fmt,
    _points,
    spearman,
    trivial,
)
from safetykit.paper.claims_rules import VERDICTS as VERDICTS
from safetykit.paper.claims_rules import ExtraRow as ExtraRow
from safetykit.paper.claims_simulated import _claim_5, _claim_6
from safetykit.paper.texts import CLAIM_TEXTS, TREND_RHO


# ----------------------------------------------------------------------------- claims 1-4
def _claim_1(points, rows: Rows, variant: str) -> tuple[str, str]:
    """Model underestimates T (below the simulator's CI), less on longer paths (Fig. 4a)."""
    chosen = _points(points, "4a")
    if not chosen:
        return UNKNOWN, "no Fig. 4a points"
    under = over = total = 0
    parts, shrinking = [], []
    for robot in dict.fromkeys(p.robot for p in chosen):
        series = []
        for p in sorted((p for p in chosen if p.robot == robot), key=lambda p: p.x_value):
            model, sim = rows[p.key, variant], rows[p.key, "simulator"]
            if model.time_error_pct is None or model.time_s is None or sim.time_ci95 is None:
                continue
            total += 1
            under += model.time_s < sim.time_ci95[0]
            over += model.time_s > sim.time_ci95[1]
            series.append((p.x_value, model.time_error_pct))
        if len(series) >= 2:
            d, e = np.array(series).T
            shrinking.append(abs(e[-1]) < abs(e[0]) and spearman(d, np.abs(e)) < 0)
            errs = ", ".join(f"{x:+.1f} % ({di:g} m)" for di, x in series)
            parts.append(f"{ROBOT_NAMES.get(robot, robot)}: {errs}")
    if not total:
        return UNKNOWN, "no comparable Fig. 4a point"
    a, b = under == total, bool(shrinking) and all(shrinking)
    # The claim's direction (underestimates) must be right to earn anything: shrinking
    # errors in the wrong direction do not make it partly true.
    verdict = HOLDS if a and b else PARTLY if under >= total / 2 else NOT
    text = (
        f"model below the simulator's 95 % CI at {under} of {total} points, above it at "
        f"{over} (the claim's direction is below); |error| shrinks with d for "
        f"{sum(shrinking)} of {len(shrinking)} robots. " + "; ".join(parts)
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
    follows = evaluable = flat = 0
    parts = []
    for figure, axis in (("5", "d"), ("6", "sigma")):
        for metric, name in (("time_s", "E[T]"), ("collisions", "E[CC]")):
            pairs = _comparable(points, figure, rows, variant, metric)
            if len(pairs) < 3:
                parts.append(f"Fig. {figure} {name} over {axis}: {len(pairs)} comparable points")
                continue
            _, m, s = zip(*pairs, strict=True)
            if np.ptp(m) == 0 and np.ptp(s) == 0:  # no trend on either side: trivial
                flat += 1
                parts.append(f"Fig. {figure} {name} over {axis}: constant on both sides "
                             f"({len(pairs)} points), not evaluable")  # fmt: skip
                continue
            rho = spearman(m, s)
            evaluable += 1
            follows += math.isfinite(rho) and rho >= TREND_RHO
            parts.append(f"Fig. {figure} {name} over {axis}: rho = {_fmt(rho, 2)} "
                         f"({len(pairs)} points)")  # fmt: skip
    if not evaluable:
        if flat:
            return NOT_EVALUABLE, "every comparable series is constant: " + "; ".join(parts)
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
    at_stake = [(p, m, s) for p, m, s in pairs
                if not trivial(m, s, rows[p.key, "simulator"].collisions_ci95)]  # fmt: skip
    match = sum(round(m) == round(s) for _, m, s in at_stake)
    n = len(at_stake)
    verdict = HOLDS if match == n else PARTLY if match >= n / 2 else NOT
    detail = "; ".join(
        f"Fig. {p.figure} {p.x_label} = {p.x_value:g}: model {m:.2f}, simulator {s:.2f}"
        for p, m, s in pairs
    )
    censored = _censored(points, ("5", "6"), rows)
    summary = (
        f"{len(pairs) - n} of {len(pairs)} comparable points trivial (model and simulator CI "
        f"round to zero), {censored} left out (timeouts > 5 %)"
    )
    if not at_stake:
        return NOT_EVALUABLE, f"{summary}: nothing left to compare. {detail}"
    return (
        verdict,
        f"rounded counts equal at {match} of {n} non-trivial points; {summary}. " + detail,
    )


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
        test = RULES.get(number, test)
        if rule is None:
            verdict, numbers, plain, extra = (_claim_5 if number == 5 else _claim_6)(points, rows)
            out.append(Claim(number, text, where, test, verdict, verdict, numbers, plain, extra))
            continue
        verdict, numbers = rule(points, rows, "corrected")
        verdict_paper, numbers_paper = rule(points, rows, "paper")
        numbers = f"corrected: {numbers}. paper variant: {numbers_paper}"
        out.append(Claim(number, text, where, test, verdict, verdict_paper, numbers))
    return tuple(out)
