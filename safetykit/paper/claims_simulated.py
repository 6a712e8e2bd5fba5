"""Claims 5 and 6 of the paper: which sensor's fault costs most in the simulated experiment
(docs/paper-validation.md).

Judged on the simulator's paired extra times under the robot's controller (reported) and
again under Algorithm 1 without add-ons; :func:`safetykit.paper.claims.judge_claims` calls
:func:`_claim_5` and :func:`_claim_6`.
"""

from __future__ import annotations

import math

from safetykit.paper.claims_rules import (
    CONTROLLERS,
    HOLDS,
    NOT,
    PARTLY,
    UNKNOWN,
    ExtraRow,
    Rows,
    _fmt,
    spearman,
)
from safetykit.paper.texts import PERSISTENCE_S, RANKING_RHO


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
        added = getattr(row, "extra_timeouts", None)
        return f" (+{added} timeouts)" if added else ""

    return ", ".join(f"{s} {extra[s][0]:+.3g} s{timeouts(extra[s][2])}" for s in _ranking(extra))


def _faults(points, figure, reading="band", injection=None, arena="5x5", persistence="white",
            controller="addons"):  # fmt: skip
    return [
        p for p in points
        if p.figure == figure and p.faulty and p.sigma_reading == reading and p.arena == arena
        and p.radius == "half-side" and (injection is None or p.injection == injection)
        and p.persistence == persistence and getattr(p, "controller", "addons") == controller
    ]  # fmt: skip


def _extra_rows(setting: str, extra) -> list[ExtraRow]:
    return [
        ExtraRow(setting, sensor, value, ci, getattr(row, "extra_pairs", None),
                 getattr(row, "extra_timeouts", None),
                 getattr(row, "extra_time_restricted_s", None))
        for sensor, (value, ci, row) in extra.items()
    ]  # fmt: skip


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
        alt_verdict, top, alt_separated = _rule_5(persistent)
        text += (
            f". Persistent errors (correlation_time {PERSISTENCE_S:g} s, side by side, not "
            f"the reported reading): {_listing(persistent)}; top two {', '.join(top[:2])} "
            f"({'separated' if alt_separated else 'not separated'}); the same rule gives "
            f"'{alt_verdict}'"
        )
    table = _extra_rows(CONTROLLERS["addons"], extra)
    plain = _extra(_faults(points, "7c", controller="algorithm1"), rows)
    verdict_a1 = UNKNOWN
    if len(plain) >= 3:
        verdict_a1, top, sep = _rule_5(plain)
        text += (
            f". {CONTROLLERS['algorithm1']} (Webots sensor model, band reading, white errors): "
            f"{_listing(plain)}; top two {', '.join(top[:2])} "
            f"({'separated' if sep else 'not separated'}): '{verdict_a1}'"
        )
        table += _extra_rows(CONTROLLERS["algorithm1"], plain)
    return verdict, text, verdict_a1, tuple(table)


def _rule_6(extra, independent) -> tuple[str, list[str], bool, float]:
    """Claim 6's rule on one injection: ``(verdict, ranking, separated, rho)``."""
    top = _ranking(extra)
    common = [s for s in extra if s in independent]
    rho = spearman([extra[s][0] for s in common], [independent[s][0] for s in common])
    first = top[0] == "ds3"
    separated = (first and extra["ds3"][1] is not None and extra[top[1]][1] is not None
                 and extra["ds3"][1][0] > extra[top[1]][1][1])  # fmt: skip
    like = math.isfinite(rho) and rho >= RANKING_RHO
    return HOLDS if separated and like else PARTLY if first or like else NOT, top, separated, rho


def _claim_6_reading(points, rows: Rows, persistence: str, controller: str = "addons"):
    """Claim 6's verdict (scaling injection), text per injection and the scaling extra times
    for one persistence and controller."""
    independent = _extra(_faults(points, "7c", persistence=persistence, controller=controller),
                         rows)  # fmt: skip
    parts, verdict, scaling = [], UNKNOWN, {}
    for injection in ("scaling", "cholesky"):
        chosen = _faults(points, "7ab", injection=injection, persistence=persistence,
                         controller=controller)  # fmt: skip
        extra = _extra(chosen, rows)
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
        text += (
            f". Persistent errors (correlation_time {PERSISTENCE_S:g} s, side by side, not the "
            f"reported reading): " + "; ".join(alt) + f"; the same rule gives '{alt_verdict}'"
        )
    table = _extra_rows(f"scaling, {CONTROLLERS['addons']}", scaling)
    verdict_a1, plain, plain_scaling = _claim_6_reading(points, rows, "white", "algorithm1")
    if plain:
        text += (
            f". {CONTROLLERS['algorithm1']} (Webots sensor model, white errors): "
            + "; ".join(plain)
            + f": '{verdict_a1}'"
        )
        table += _extra_rows(f"scaling, {CONTROLLERS['algorithm1']}", plain_scaling)
    return verdict, text, verdict_a1, tuple(table)
