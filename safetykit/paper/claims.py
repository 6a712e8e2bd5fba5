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
(:attr:`Claim.extra`). :func:`safetykit.paper.outputs.validation_markdown` writes
``paper-validation.md``.

"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from safetykit.paper.grid import PERSISTENCE_S
from safetykit.paper.results import SourceRow

# ----------------------------------------------------------------------------- claims
TREND_RHO = 0.8
"""Claim 3: a model series follows the simulator's when their Spearman rho is at least this."""
RANKING_RHO = 0.6
"""Claim 6: correlated errors rank the sensors like independent ones at this Spearman rho."""
CLAIM_TEXTS = (
    # (number, claim, where in the paper, the verdict rule), in judge_claims' order
    (
        1,
        "The model underestimates the traversal time, less so on longer paths.",
        "Sec. IV-C.1, Fig. 4a",
        "holds: the model is below the simulator's 95 % CI at every point and |error| shrinks "
        "with d (Spearman < 0, longest < shortest) for every robot; partly: below at least at half "
        "the points (the direction right); otherwise (e.g. above the CI at most points) does not "
        "hold",
    ),
    (
        2,
        "The traversal time grows with the obstacle size.",
        "Sec. IV-C.1, Fig. 4b",
        "holds: the per-size mean time (over the counts) increases with the box side in both the "
        "simulator and the model; partly: in one of them",
    ),
    (
        3,
        "Under single-sensor errors E[T] and E[CC] follow the simulator's trend.",
        "Sec. IV-C.2, Fig. 5, 6",
        f"holds: Spearman rho(model, simulator) >= {TREND_RHO} for E[T] and E[CC] in Fig. 5 "
        "(over d) and Fig. 6 (over sigma); partly: for some; a series constant on both sides (no "
        "trend) is left out, all left out: not evaluable",
    ),
    (
        4,
        "E[CC] matches the simulated collision count after rounding.",
        "Sec. IV-C.2, Fig. 5b",
        "holds: round(model) = round(simulator) at every non-trivial Fig. 5 and 6 point; "
        "partly: at least half; trivial points (both round to zero within the CI) left out, all "
        "trivial: not evaluable",
    ),
    (
        5,
        "A faulty ds3 or ds4 (front, highest weights) costs the most extra time.",
        "Sec. IV-C.3, Fig. 7c",
        "holds: the two largest simulated extra times (paired, episodes that arrived in both "
        "runs) are ds3 and ds4 and their CIs lie above the third's; partly: one of them, or both "
        "without separation (simulator only; again under Algorithm 1 without add-ons)",
    ),
    (
        6,
        "Correlated errors behave like independent ones, ds3 the most influential.",
        "Sec. IV-C.4, Fig. 7a, b",
        "holds (scaling injection): ds3 has the largest paired extra time, separated from the "
        f"runner-up, and rho(correlated, independent extra times) >= {RANKING_RHO}; partly: one "
        "of the two (simulator only; again under Algorithm 1 without add-ons)",
    ),
)


HOLDS, PARTLY, NOT, UNKNOWN = "holds", "partly holds", "does not hold", "not evaluated"
NOT_EVALUABLE = "not evaluable"
VERDICTS = (HOLDS, PARTLY, NOT, NOT_EVALUABLE, UNKNOWN)
GENERAL_RULES = (
    "A claim whose comparisons are all trivial (model and the simulator's whole 95 % CI round "
    "to zero: nothing at stake) is not evaluable; trivial comparisons never count as matches. A "
    "direction-dependent claim earns 'partly holds' only with the direction right at least at "
    "half its points; the wrong direction at most points does not hold, whatever else agrees."
)
CONTROLLERS = {
    "addons": "the robot's controller (add-ons on)",
    "algorithm1": "Algorithm 1 without add-ons",
}
PERSISTENT = (
    f"Persistent errors (correlation_time {PERSISTENCE_S:g} s, side by side, not the reported "
    "reading)"
)
"""How claims 5 and 6 name the persistent reading (:data:`~safetykit.paper.grid.DECISIONS`)."""
ROBOT_NAMES = {
    "khepera3": "Khepera III",
    "pioneer3dx": "Pioneer 3-DX",
    "pioneer3at": "Pioneer 3-AT",
}


@dataclass(frozen=True)
class ExtraRow:
    """One faulty sensor's simulated extra time in one setting (claims 5 and 6).

    ``extra_time_s`` and ``ci95``: the mean paired difference over the ``pairs`` episodes
    that reached the goal in both runs [s]; ``added_timeouts``: episodes that arrived in the
    baseline but timed out with the fault; ``restricted_s``: the restricted-time difference
    over every episode (a timeout at the timeout) [s], for comparison.
    """

    setting: str
    sensor: str
    extra_time_s: float
    ci95: tuple[float, float] | None
    pairs: int | None
    added_timeouts: int | None
    restricted_s: float | None


@dataclass(frozen=True)
class Claim:
    """One claim of the paper and what this run found.

    Attributes
    ----------
    number : 1 to 6. text : the claim. where : its place in the paper.
    test : the rule that decides the verdict.
    verdict : on the ``corrected`` variant. verdict_paper : on the ``paper`` variant.
    numbers : the evidence, in words and numbers.
    verdict_algorithm1 : claims 5 and 6, the same rule under Algorithm 1 without add-ons
        (``None`` for the model claims 1-4). extra : claims 5 and 6, the extra times.
    """

    number: int
    text: str
    where: str
    test: str
    verdict: str
    verdict_paper: str
    numbers: str
    verdict_algorithm1: str | None = None
    extra: tuple[ExtraRow, ...] = ()


Rows = Mapping[tuple[str, str], SourceRow]


def spearman(a: Sequence[float], b: Sequence[float]) -> float:
    """Spearman rank correlation; NaN for fewer than 3 pairs or a constant series."""
    x, y = np.asarray(a, float), np.asarray(b, float)
    if x.size < 3 or np.ptp(x) == 0 or np.ptp(y) == 0:
        return math.nan
    return float(stats.spearmanr(x, y).statistic)


def _points(points, figure):
    return [p for p in points if p.figure == figure and p.reported]


def _fmt(x: float | None, digits: int = 3) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.{digits}g}"


def trivial(model: float, sim: float, ci: tuple[float, float] | None = None) -> bool:
    """A count comparison with nothing at stake: the model's value and the simulator's whole
    95 % CI (its mean without one) round to zero, ``|x| < 0.5`` (:data:`GENERAL_RULES`)."""
    lo, hi = ci if ci is not None else (sim, sim)
    return abs(model) < 0.5 and abs(sim) < 0.5 and lo > -0.5 and hi < 0.5


# ----------------------------------------------------------------------------- claims 5-6
def _extra(points, rows: Rows, source="simulator"):
    """``{sensor: (extra time, ci or None, row)}`` of the points, in sensor order."""
    out = {}
    for p in sorted(points, key=lambda p: p.x_value):
        row = rows[p.key, source]
        if row.extra_time_s is not None:
            out[p.faulty] = (row.extra_time_s, row.extra_time_ci95, row)
    return out


def _ranking(extra) -> list[str]:
    return sorted(extra, key=lambda s: -extra[s][0])


def _listing(extra) -> str:
    def timeouts(row) -> str:
        return f" (+{row.extra_timeouts} timeouts)" if row.extra_timeouts else ""

    return ", ".join(f"{s} {extra[s][0]:+.3g} s{timeouts(extra[s][2])}" for s in _ranking(extra))


def _faults(points, figure, reading="band", injection=None, persistence="white", ctrl="addons"):
    """The faulty-sensor points of one figure and reading (5x5 arena, half-side radius)."""
    return [
        p
        for p in points
        if p.figure == figure
        and p.faulty
        and (p.sigma_reading, p.arena, p.radius) == (reading, "5x5", "half-side")
        and (injection is None or p.injection == injection)
        and (p.persistence, p.controller) == (persistence, ctrl)
    ]


def _extra_rows(setting: str, extra) -> list[ExtraRow]:
    out = []
    for sensor, (value, ci, row) in extra.items():
        columns = (row.extra_pairs, row.extra_timeouts, row.extra_time_restricted_s)
        out.append(ExtraRow(setting, sensor, value, ci, *columns))
    return out


def _rule_5(extra) -> tuple[str, list[str], bool]:
    """Claim 5's rule on one reading's extra times: ``(verdict, ranking, separated)``."""
    top, front = _ranking(extra), {"ds3", "ds4"}
    separated = False
    if set(top[:2]) == front and all(extra[s][1] is not None for s in top[:3]):
        separated = min(extra[s][1][0] for s in top[:2]) > extra[top[2]][1][1]
    verdict = HOLDS if separated else PARTLY if front & set(top[:2]) else NOT
    return verdict, top, separated


def _claim_5(points, rows: Rows):
    """ds3 and ds4 cost the most extra time when faulty (Fig. 7c), as their weights predict.

    Returns ``(verdict, numbers, verdict under Algorithm 1, extra rows)``."""
    extra = _extra(_faults(points, "7c"), rows)
    if len(extra) < 3:
        return UNKNOWN, "fewer than three Fig. 7c sensors simulated", None, ()
    verdict, _, separated = _rule_5(extra)
    model = _ranking(_extra(_faults(points, "7c"), rows, "corrected"))
    others = []
    for reading in ("metres", "raw"):
        chosen = _faults(points, "7c", reading)
        alt = _extra(chosen, rows)
        if alt:
            others.append(f"{reading} reading: top {', '.join(_ranking(alt)[:2])}")
        elif any(rows[p.key, "simulator"].valid for p in chosen):
            others.append(f"{reading} reading: no episode arrived in both runs")
    text = (
        f"simulated extra time (band reading, white errors, paired over the episodes that "
        f"arrived in both runs): {_listing(extra)}; top two "
        f"{'separated from the rest by their CIs' if separated else 'not separated by the CIs'}"
        f"; model (corrected) ranks {', '.join(model[:3])} first"
    )
    text += "; " + "; ".join(others) if others else ""
    persistent = _extra(_faults(points, "7c", persistence="persistent"), rows)
    if len(persistent) >= 3:
        text += _rule_5_text(persistent, PERSISTENT, "; the same rule gives")
    table = _extra_rows(CONTROLLERS["addons"], extra)
    plain = _extra(_faults(points, "7c", ctrl="algorithm1"), rows)
    verdict_a1 = UNKNOWN
    if len(plain) >= 3:
        verdict_a1 = _rule_5(plain)[0]
        setting = f"{CONTROLLERS['algorithm1']} (Webots sensor model, band reading, white errors)"
        text += _rule_5_text(plain, setting, ":")
        table += _extra_rows(CONTROLLERS["algorithm1"], plain)
    return verdict, text, verdict_a1, tuple(table)


def _rule_5_text(extra, setting: str, gives: str) -> str:
    """Claim 5's rule in words on another setting's extra times."""
    verdict, top, separated = _rule_5(extra)
    state = "separated" if separated else "not separated"
    return (
        f". {setting}: {_listing(extra)}; top two {', '.join(top[:2])} ({state}){gives} '{verdict}'"
    )


def _rule_6(extra, independent) -> tuple[str, list[str], bool, float]:
    """Claim 6's rule on one injection: ``(verdict, ranking, separated, rho)``."""
    top = _ranking(extra)
    common = [s for s in extra if s in independent]
    rho = spearman([extra[s][0] for s in common], [independent[s][0] for s in common])
    first = top[0] == "ds3"
    separated = (
        first
        and extra["ds3"][1] is not None
        and extra[top[1]][1] is not None
        and extra["ds3"][1][0] > extra[top[1]][1][1]
    )
    like = math.isfinite(rho) and rho >= RANKING_RHO
    return HOLDS if separated and like else PARTLY if first or like else NOT, top, separated, rho


def _claim_6_reading(points, rows: Rows, persistence: str, controller: str = "addons"):
    """Claim 6's verdict (scaling injection), text per injection and the scaling extra times
    for one persistence and controller."""
    reading = {"persistence": persistence, "ctrl": controller}
    independent = _extra(_faults(points, "7c", **reading), rows)
    parts, verdict, scaling = [], UNKNOWN, {}
    for injection in ("scaling", "cholesky"):
        extra = _extra(_faults(points, "7ab", injection=injection, **reading), rows)
        if len(extra) < 3:
            continue
        rule, top, separated, rho = _rule_6(extra, independent)
        if injection == "scaling":  # the reported injection decides the verdict
            verdict, scaling = rule, extra
        parts.append(
            f"{injection}: {_listing(extra)}; most influential {top[0]}"
            f"{' (separated)' if separated else ''}; rho with independent errors {_fmt(rho, 2)}"
        )
    return verdict, parts, scaling


def _claim_6(points, rows: Rows):
    """Correlated errors rank the sensors as independent ones do, ds3 most influential.

    Returns ``(verdict, numbers, verdict under Algorithm 1, extra rows)``."""
    verdict, parts, scaling = _claim_6_reading(points, rows, "white")
    if verdict == UNKNOWN:
        return UNKNOWN, "fewer than three Fig. 7a/b sensors simulated", None, ()
    text = "white errors (paired extra times): " + "; ".join(parts)
    alt_verdict, alt, _ = _claim_6_reading(points, rows, "persistent")
    if alt:
        text += f". {PERSISTENT}: " + "; ".join(alt) + f"; the same rule gives '{alt_verdict}'"
    table = _extra_rows(f"scaling, {CONTROLLERS['addons']}", scaling)
    verdict_a1, plain, plain_scaling = _claim_6_reading(points, rows, "white", "algorithm1")
    if plain:
        setting = f"{CONTROLLERS['algorithm1']} (Webots sensor model, white errors)"
        text += f". {setting}: " + "; ".join(plain) + f": '{verdict_a1}'"
        table += _extra_rows(f"scaling, {CONTROLLERS['algorithm1']}", plain_scaling)
    return verdict, text, verdict_a1, tuple(table)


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
            values.append(float(np.mean(t)) if len(t) == len(times) else math.nan)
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
    return sum(
        not rows[p.key, "simulator"].valid or rows[p.key, "simulator"].censored for p in chosen
    )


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
                parts.append(
                    f"Fig. {figure} {name} over {axis}: constant on both sides "
                    f"({len(pairs)} points), not evaluable"
                )
                continue
            rho = spearman(m, s)
            evaluable += 1
            follows += math.isfinite(rho) and rho >= TREND_RHO
            parts.append(
                f"Fig. {figure} {name} over {axis}: rho = {_fmt(rho, 2)} ({len(pairs)} points)"
            )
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
    at_stake = [
        (p, m, s)
        for p, m, s in pairs
        if not trivial(m, s, rows[p.key, "simulator"].collisions_ci95)
    ]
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
    for texts, rule in zip(
        CLAIM_TEXTS, (_claim_1, _claim_2, _claim_3, _claim_4, None, None), strict=True
    )
)


def judge_claims(points, rows: Rows) -> tuple[Claim, ...]:
    """Judge the six claims on the reported readings (``rows`` keyed (point key, source))."""
    out = []
    for number, text, where, test, rule in CLAIMS:
        if rule is None:
            verdict, numbers, plain, extra = (_claim_5 if number == 5 else _claim_6)(points, rows)
            out.append(Claim(number, text, where, test, verdict, verdict, numbers, plain, extra))
            continue
        verdict, numbers = rule(points, rows, "corrected")
        verdict_paper, numbers_paper = rule(points, rows, "paper")
        numbers = f"corrected: {numbers}. paper variant: {numbers_paper}"
        out.append(Claim(number, text, where, test, verdict, verdict_paper, numbers))
    return tuple(out)
