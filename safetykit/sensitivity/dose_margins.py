"""A dose-response level's statistics and verdict, and the margin bracket from a curve's
verdicts (docs/sensitivity-paired.md, "Dose-response" and "Margins").

:func:`estimate` is a mean with its Student-t interval; :func:`judge_level` judges a level by
the first mission's simulator criteria (:func:`safetykit.judge.criteria.simulation_rows`);
:func:`bracket` brackets a metre noise or bias margin from a curve's judged levels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy import stats

from safetykit.judge.criteria import simulation_rows
from safetykit.results.paired import DoseCurve, Estimate, MarginBracket
from safetykit.sensitivity.dose_variants import Episodes
from safetykit.sim.engine import summarise as _summarise

_CRITERIA_KEY = 2**31 - 2  # the criteria bootstraps' seed key (no episode uses it)


# ----------------------------------------------------------------------------- statistics
def estimate(values: np.ndarray) -> Estimate:
    """The mean of ``values`` and its 95 % Student-t interval (a point for one value or
    no spread)."""
    mean = float(np.mean(values))
    sd = float(np.std(values, ddof=1)) if values.size > 1 else 0.0
    if sd == 0.0:
        return Estimate(mean, mean, mean)
    half = float(stats.t.ppf(0.975, values.size - 1)) * sd / math.sqrt(values.size)
    return Estimate(mean, mean - half, mean + half)


@dataclass(frozen=True)
class _Missions:
    """What :func:`safetykit.judge.criteria.simulation_rows` reads of a simulation."""

    missions: tuple


def judge_level(spec_one, run: Episodes, mission: int, seed: int, key: int):
    """The first-mission simulator criteria rows of one level, and the level's status."""
    summary = _summarise(run.params, mission, list(run.chunks), seed)
    rng = np.random.default_rng(np.random.SeedSequence([seed, mission, _CRITERIA_KEY, key]))
    rows = tuple(
        replace(r, mission=mission) for r in simulation_rows(spec_one, _Missions((summary,)), rng)
    )
    statuses = {r.status for r in rows}
    status = (
        "none"
        if not rows
        else "fail"
        if "fail" in statuses
        else "pass"
        if statuses == {"pass"}
        else "inconclusive"
    )
    return rows, status


# ----------------------------------------------------------------------------- margins
def bracket(curve: DoseCurve, quantity: str) -> MarginBracket:
    """The margin bracket ``[lo, hi]`` [m] of a metre noise or bias curve.

    ``hi``: the smallest magnitude whose level fails; ``lo``: the largest below ``hi``
    whose level passes. Levels between are inconclusive at the curve's episodes.
    """
    mags = tuple(level.magnitude for level in curve.levels)
    statuses = tuple(level.status for level in curve.levels)
    searched = float(max(mags))
    if all(s == "none" for s in statuses):
        note = "the spec has no simulator criterion: no margin to bracket"
        return MarginBracket(
            curve.sensor, quantity, None, None, None, searched, mags, statuses, note
        )
    fails = [k for k, s in enumerate(statuses) if s == "fail"]
    first = fails[0] if fails else None
    passing = [k for k in range(len(mags) if first is None else first) if statuses[k] == "pass"]
    lo = mags[passing[-1]] if passing else None
    hi, limiting, notes = None, None, []
    if first is not None:
        hi = mags[first]
        limiting = next(r.metric for r in curve.levels[first].criteria if r.status == "fail")
        if any(s == "pass" for s in statuses[first + 1 :]):
            notes.append(
                "non-monotone: a larger level passes again (episode noise or a real effect)"
            )
    else:
        notes.append(
            f"no level up to {searched:g} m fails: the margin lies beyond the searched range"
        )
    if lo is None:
        base = curve.levels[0]
        if base.status == "fail":
            notes.append("the nominal robot already fails a criterion")
        else:
            needed = [r.episodes_needed for r in base.criteria if r.status == "inconclusive"]
            known = [n for n in needed if n is not None]
            more = f" (the nominal rows decide at about {max(known)} episodes)" if known else ""
            notes.append(
                f"no level passes every criterion at {curve.episodes} episodes per level{more}"
            )
    return MarginBracket(
        curve.sensor, quantity, lo, hi, limiting, searched, mags, statuses, "; ".join(notes)
    )
