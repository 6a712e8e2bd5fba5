"""The verdict words, the rules and the records of the paper's claims, and the comparisons
every claim shares (docs/paper-validation.md).

:class:`Claim` and :class:`ExtraRow` hold what a run found; :func:`trivial` decides when a
count comparison has nothing at stake (:data:`GENERAL_RULES`). The claims themselves are
judged in :mod:`safetykit.paper.claims` (1-4 and all six) and
:mod:`safetykit.paper.claims_simulated` (5 and 6).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

from safetykit.paper.results import SourceRow

HOLDS, PARTLY, NOT, UNKNOWN = "holds", "partly holds", "does not hold", "not evaluated"
NOT_EVALUABLE = "not evaluable"
VERDICTS = (HOLDS, PARTLY, NOT, NOT_EVALUABLE, UNKNOWN)
GENERAL_RULES = (
    "A claim whose comparisons are all trivial (model and the simulator's whole 95 % CI round "
    "to zero: nothing at stake) is not evaluable; trivial comparisons never count as matches. A "
    "direction-dependent claim earns 'partly holds' only with the direction right at least at "
    "half its points; the wrong direction at most points does not hold, whatever else agrees."
)
RULES = {
    1: "holds: the model is below the simulator's 95 % CI at every point and |error| shrinks "
    "with d (Spearman < 0, longest < shortest) for every robot; partly: below at least at half "
    "the points (the direction right); otherwise (e.g. above the CI at most points) does not "
    "hold",
    3: "holds: Spearman rho(model, simulator) >= 0.8 for E[T] and E[CC] in Fig. 5 (over d) "
    "and Fig. 6 (over sigma); partly: for some; a series constant on both sides (no trend) is "
    "left out, all left out: not evaluable",
    4: "holds: round(model) = round(simulator) at every non-trivial Fig. 5 and 6 point; "
    "partly: at least half; trivial points (both round to zero within the CI) left out, all "
    "trivial: not evaluable",
    5: "holds: the two largest simulated extra times (paired, episodes that arrived in both "
    "runs) are ds3 and ds4 and their CIs lie above the third's; partly: one of them, or both "
    "without separation (simulator only; again under Algorithm 1 without add-ons)",
    6: "holds (scaling injection): ds3 has the largest paired extra time, separated from the "
    "runner-up, and rho(correlated, independent extra times) >= 0.6; partly: one of the two "
    "(simulator only; again under Algorithm 1 without add-ons)",
}
CONTROLLERS = {"addons": "the robot's controller (add-ons on)",
               "algorithm1": "Algorithm 1 without add-ons"}  # fmt: skip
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


def _points(points, figure, reported=True):
    return [p for p in points if p.figure == figure and (p.reported or not reported)]


def _fmt(x: float | None, digits: int = 3) -> str:
    return "n/a" if x is None or not math.isfinite(x) else f"{x:.{digits}g}"


def trivial(model: float, sim: float, ci: tuple[float, float] | None = None) -> bool:
    """A count comparison with nothing at stake: the model's value and the simulator's whole
    95 % CI (its mean without one) round to zero, ``|x| < 0.5`` (:data:`GENERAL_RULES`)."""
    lo, hi = ci if ci is not None else (sim, sim)
    return abs(model) < 0.5 and abs(sim) < 0.5 and lo > -0.5 and hi < 0.5
