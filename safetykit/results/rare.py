"""Results of the rare-event estimators (:mod:`safetykit.rare`, docs/rare-events.md).

The field names follow the results file's ``rare_event`` entry where they apply (``cov``,
``ci95``, ``evaluations``, ``levels``, ``method``); the caller that runs the estimator on a
mission adds ``mission``, ``p_collision_per_episode`` (this result's ``probability``) and
``collisions_per_km``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: ``method`` of :func:`safetykit.rare.subset_simulation`.
SUBSET_SIMULATION = "subset_simulation"
#: ``method`` of :func:`safetykit.rare.crude_monte_carlo`.
CRUDE_MONTE_CARLO = "crude_monte_carlo"


@dataclass(frozen=True)
class LevelRecord:
    """One level of a subset simulation (level 0 is the crude Monte Carlo stage).

    Attributes
    ----------
    level
        0-based index; level 0 samples the standard-normal latent space directly, level
        ``j > 0`` runs Markov chains conditional on the previous level's threshold.
    threshold
        Threshold ``b_j`` this level's population set: the intermediate event is
        ``g(u) <= b_j``; ``0.0`` at the final level (the failure event itself).
    conditional_probability
        Estimated ``P(g <= b_j | g <= b_{j-1})`` (unconditional at level 0).
    probability
        Estimated ``P(g <= b_j)``, the running product (what the progress plot shows).
    cov
        Coefficient of variation of ``conditional_probability``, chain correlation included.
    gamma
        Au & Beck's (2001) correlation factor of the level's chains, ``0.0`` at level 0.
    acceptance_rate
        Fraction of accepted Markov chain moves; ``None`` at level 0 (no chains).
    scale
        Mean proposal standard deviation of the conditional sampler over the level (a
        ``sigma`` in ``(0, 1]``); ``None`` at level 0.
    samples
        Population size ``N`` of the level (seeds included).
    evaluations
        Calls of the performance function spent on the level (``N`` minus the seeds reused).
    """

    level: int
    threshold: float
    conditional_probability: float
    probability: float
    cov: float
    gamma: float
    acceptance_rate: float | None
    scale: float | None
    samples: int
    evaluations: int

    def to_dict(self) -> dict[str, Any]:
        return {
            "level": self.level,
            "threshold": self.threshold,
            "conditional_probability": self.conditional_probability,
            "probability": self.probability,
            "cov": self.cov,
            "gamma": self.gamma,
            "acceptance_rate": self.acceptance_rate,
            "scale": self.scale,
            "samples": self.samples,
            "evaluations": self.evaluations,
        }


@dataclass(frozen=True)
class RareEventResult:
    """A failure probability ``P(g(U) <= 0)``, ``U`` standard normal, with its uncertainty.

    Attributes
    ----------
    method
        :data:`SUBSET_SIMULATION` or :data:`CRUDE_MONTE_CARLO`.
    probability
        The estimate (for a robot: the probability of at least one collision per episode).
    cov
        Coefficient of variation of the estimate; ``inf`` when the estimate is 0.
    ci95
        95 % confidence interval (lower, upper) for the probability.
    ci_method
        How ``ci95`` was made (``lognormal`` from ``cov``, or ``clopper-pearson``).
    evaluations
        Calls of the performance function (for a robot: simulated episodes).
    levels
        The level-by-level records, level 0 first (one record for crude Monte Carlo).
    converged
        The last level reached the failure event (threshold 0). If not (``max_levels`` hit,
        or the thresholds stopped decreasing on a plateau of ``g``), ``probability`` is a
        poor estimate and ``ci95`` is ``(0, upper bound of P(g <= last threshold))``.
    dim
        Dimension of the latent space.
    samples_per_level
        Population size ``N`` per level (``evaluations`` for crude Monte Carlo).
    p0
        Target conditional probability of the intermediate levels; ``None`` for crude MC.
    failure_samples
        ``(k, dim)`` latent points of the last level with ``g <= 0``, distributed as ``U``
        given failure (a Markov chain sample for subset simulation, repeats included): the
        caller can re-run them for conditional quantities such as the number of collisions
        given one (for ``collisions_per_km``). Not in :meth:`to_dict` or comparisons.
    """

    method: str
    probability: float
    cov: float
    ci95: tuple[float, float]
    ci_method: str
    evaluations: int
    levels: tuple[LevelRecord, ...]
    converged: bool
    dim: int
    samples_per_level: int
    p0: float | None
    failure_samples: np.ndarray | None = field(default=None, compare=False, repr=False)

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": self.method,
            "probability": self.probability,
            "cov": self.cov,
            "ci95": list(self.ci95),
            "ci_method": self.ci_method,
            "evaluations": self.evaluations,
            "levels": [record.to_dict() for record in self.levels],
            "converged": self.converged,
            "dim": self.dim,
            "samples_per_level": self.samples_per_level,
            "p0": self.p0,
        }


#: Keys of one mission's entry in the results file's ``rare_event`` list (CONTRACTS).
NOT_CONVERGED_NOTE = (
    "not converged: the last level's clearance threshold is still above 0, so there is no "
    "estimate; the bound that level implies is not reported (stalled chains can make it false); "
    "judge on the crude rows, or rerun with more samples per level"
)
RARE_EVENT_KEYS = ("mission", "p_collision_per_episode", "collisions_per_km", "cov", "ci95",
                   "evaluations", "levels", "method")  # fmt: skip


@dataclass(frozen=True)
class MissionRareEvent:
    """One mission's collision probability by subset simulation on the simulator
    (:func:`safetykit.rare.simulator.collision_rate`, docs/rare-events.md).

    Attributes
    ----------
    mission, length_m
        Mission index and its length ``d`` [m].
    p_collision_per_episode
        Probability of at least one collision (red-zone entry) per episode.
    collisions_per_km
        ``p * E[collisions | collision] / (d / 1000)`` [1/km].
    collisions_per_km_ci95
        The probability's interval scaled by the same factor [1/km].
    collisions_given_collision, collisions_given_collision_sd
        Mean and sd of the collision count over the failure samples (``None`` if none).
    rerun_evaluations
        Episodes re-run for the conditional count (distinct failure samples).
    seed, wall_s
        The run's seed and wall time [s].
    result
        The estimator's :class:`RareEventResult` (levels, CoV, CI, convergence).
    """

    mission: int
    length_m: float
    p_collision_per_episode: float
    collisions_per_km: float
    collisions_per_km_ci95: tuple[float, float]
    collisions_given_collision: float | None
    collisions_given_collision_sd: float | None
    rerun_evaluations: int
    seed: int
    wall_s: float
    result: RareEventResult

    @property
    def cov(self) -> float:
        return self.result.cov

    @property
    def ci95(self) -> tuple[float, float]:
        return self.result.ci95

    @property
    def converged(self) -> bool:
        return self.result.converged

    def per_km_factor(self) -> float:
        """Collisions per km per unit of probability, ``E[collisions | collision] / km``."""
        return (self.collisions_given_collision or 0.0) / (self.length_m / 1000.0)

    def to_dict(self) -> dict[str, Any]:
        """The JSON block. An unconverged run (the last level's threshold still above 0) has
        no estimate: its probability, rate and intervals are null and ``note`` says why. The
        bound its last level implies is not reported: where chains stall on a plateau of near
        misses, that level's own estimate is biased low and the bound can be false
        (docs/rare-events.md; measured once in five seeds at p ~ 6e-6)."""
        r = self.result
        if not r.converged:
            return {**self._dict(), "p_collision_per_episode": None, "collisions_per_km": None,
                    "cov": None, "ci95": None, "collisions_per_km_ci95": None,
                    "note": NOT_CONVERGED_NOTE}  # fmt: skip
        return self._dict()

    def _dict(self) -> dict[str, Any]:
        r = self.result
        return {
            "mission": self.mission,
            "p_collision_per_episode": self.p_collision_per_episode,
            "collisions_per_km": self.collisions_per_km,
            "cov": r.cov,
            "ci95": list(r.ci95),
            "evaluations": r.evaluations + self.rerun_evaluations,
            "levels": [record.to_dict() for record in r.levels],
            "method": r.method,
            "collisions_per_km_ci95": list(self.collisions_per_km_ci95),
            "ci_method": r.ci_method,
            "converged": r.converged,
            "length_m": self.length_m,
            "collisions_given_collision": self.collisions_given_collision,
            "collisions_given_collision_sd": self.collisions_given_collision_sd,
            "subset_evaluations": r.evaluations,
            "rerun_evaluations": self.rerun_evaluations,
            "dim": r.dim,
            "samples_per_level": r.samples_per_level,
            "p0": r.p0,
            "seed": self.seed,
            "wall_s": self.wall_s,
            "note": "",
        }
