"""Results of the rare-event estimators (:mod:`safetykit.rare`, docs/rare-events.md).

The field names follow the results file's ``rare_event`` entry where they apply (``cov``,
``ci95``, ``evaluations``, ``levels``, ``method``); the caller that runs the estimator on a
mission adds ``mission``, ``p_collision_per_episode`` (this result's ``probability``) and
``collisions_per_km``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Annotated, Any

from pydantic import Field

from safetykit.results.record import Array, Record

#: ``method`` of :func:`safetykit.rare.subset_simulation`.
SUBSET_SIMULATION = "subset_simulation"
#: ``method`` of :func:`safetykit.rare.importance_sampling`.
IMPORTANCE_SAMPLING = "importance_sampling"
#: ``method`` of :func:`safetykit.rare.crude_monte_carlo`.
CRUDE_MONTE_CARLO = "crude_monte_carlo"


@dataclass(frozen=True)
class LevelRecord(Record):
    """One level of a subset simulation (level 0 is the crude Monte Carlo stage).

    Attributes
    ----------
    level
        0-based index; level 0 samples the standard-normal latent space directly, level
        ``j > 0`` runs Markov chains conditional on the previous level's threshold.
    threshold
        Threshold ``b_j`` this level's population set: the intermediate event is
        ``g(u) <= b_j``; ``0.0`` at the final level of a converged run (the failure event
        itself); a run stopped as not converged keeps its last level's own threshold.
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
    moved
        Fraction of the level's chains that accepted at least one move; ``None`` at level 0.
    distinct
        Distinct states in the population over ``N`` (a stuck chain repeats its state);
        ``None`` for crude Monte Carlo.
    ancestors
        Distinct level-0 draws the samples below ``threshold`` descend from (how many
        independent starts the level rests on); ``None`` for crude Monte Carlo.
    block_acceptance
        Acceptance rate of each block of coordinates moved in turn; ``None`` at level 0.
    shift
        Importance sampling: norm of the mean shift the level drew from (0 at level 0);
        ``None`` for the other estimators.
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
    moved: float | None = None
    distinct: float | None = None
    ancestors: int | None = None
    block_acceptance: tuple[float, ...] | None = None
    shift: float | None = None


@dataclass(frozen=True)
class RareEventResult(Record):
    """A failure probability ``P(g(U) <= 0)``, ``U`` standard normal, with its uncertainty.

    Attributes
    ----------
    method
        :data:`SUBSET_SIMULATION`, :data:`IMPORTANCE_SAMPLING` or :data:`CRUDE_MONTE_CARLO`.
    probability
        The estimate (for a robot: the probability of at least one collision per episode).
    cov
        Coefficient of variation of the estimate; ``inf`` when the estimate is 0. For subset
        simulation the larger of ``cov_levels`` and ``cov_ancestral``.
    ci95
        95 % confidence interval (lower, upper) for the probability.
    ci_method
        How ``ci95`` was made (``lognormal`` from ``cov``, or ``clopper-pearson``).
    evaluations
        Calls of the performance function (for a robot: simulated episodes).
    levels
        The level-by-level records, level 0 first (one record for crude Monte Carlo).
    converged
        The last level reached the failure event (threshold 0) with chains that moved. If
        not (no chain moved, too few distinct states, a threshold that did not decrease,
        ``max_levels`` reached), ``reason`` says why, ``probability`` is no estimate and
        ``ci95`` is ``(0, 1)``: the bound ``P(g <= last threshold)`` holds only as far as the
        chains mixed, and chains trapped in one lineage have made it false.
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
    failure_weights
        Importance sampling: the weights of ``failure_samples`` (a weighted sample of ``U``
        given failure); ``None`` (equal weights) for the other estimators.
    reason
        ``""`` when converged, else why not (docs/rare-events.md, "Not converged").
    tail_index
        Importance sampling: the Pareto shape of the final stage's largest weights
        (:func:`safetykit.rare.importance.pareto_tail`); ``None`` for the other estimators
        and for a run whose levels stopped before a final stage.
    cov_levels, cov_ancestral
        Subset simulation's two CoV estimates: the levels' Au & Beck CoVs in quadrature, and
        the genealogical one (:func:`safetykit.rare.subset.ancestral_cov`); ``None`` for
        crude Monte Carlo.
    cov_dof
        Effective degrees of freedom of the CoV estimate (:func:`safetykit.rare.subset.cov_dof`
        over the estimator's independent terms: the lineages' failure counts of a subset
        simulation, the final stage's weighted indicators of importance sampling, the
        indicators of crude Monte Carlo, about twice the failures): the lognormal bounds use
        Student t quantiles with this many degrees of freedom (the CoV is estimated, not
        known); ``None`` in older files: normal quantiles.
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
    failure_samples: Annotated[Array | None, Field(exclude=True)] = field(
        default=None, compare=False, repr=False
    )
    failure_weights: Annotated[Array | None, Field(exclude=True)] = field(
        default=None, compare=False, repr=False
    )
    reason: str = ""
    cov_levels: float | None = None
    cov_ancestral: float | None = None
    tail_index: float | None = None
    cov_dof: float | None = None


#: Keys of one mission's entry in the results file's ``rare_event`` list (CONTRACTS).
NOT_CONVERGED_NOTE = (
    "not converged: the chains stalled or the last level's clearance threshold is still above "
    "0, so there is no estimate; the bound that level implies is not reported (stalled chains "
    "can make it false); judge on the crude rows. More samples per level cost in proportion and "
    "rarely pass where the closed loop turns small sensing changes into other paths "
    '(docs/rare-events.md, "The world is not the cause")'
)
IS_NOT_CONVERGED_NOTE = (
    "not converged: importance sampling of the persistent sensor errors gave no estimate it "
    "could stand behind, so there is none; judge on the crude rows"
)
RARE_EVENT_KEYS = (
    *("mission", "p_collision_per_episode", "collisions_per_km", "cov", "ci95"),
    *("evaluations", "levels", "method"),
)


@dataclass(frozen=True)
class MissionRareEvent(Record):
    """One mission's collision probability by subset simulation or importance sampling on
    the simulator (:func:`safetykit.rare.simulator.collision_rate`, docs/rare-events.md).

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
    fallback
        Why importance sampling gave way to subset simulation (``method: auto``), or ``""``;
        ``result.evaluations`` then includes both runs' episodes.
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
    fallback: str = ""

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

    def json_out(self, data: dict[str, Any]) -> dict[str, Any]:
        """The file's entry: the estimator's record flattened into the mission's.

        An unconverged run (the last level's threshold still above 0) has no estimate: its
        probability, rate and intervals are null and ``note`` says why. The bound its last
        level implies is not reported: where chains stall on a plateau of near misses, that
        level's own estimate is biased low and the bound can be false (docs/rare-events.md;
        measured once in five seeds at p ~ 6e-6)."""
        r = data.pop("result")
        entry = {
            **data,
            **{k: r[k] for k in ("cov", "ci95", "levels", "method", "ci_method", "converged")},
            **{k: r[k] for k in ("dim", "samples_per_level", "p0", "cov_levels")},
            **{k: r[k] for k in ("cov_ancestral", "tail_index", "reason", "cov_dof")},
            "evaluations": r["evaluations"] + self.rerun_evaluations,
            "subset_evaluations": r["evaluations"],
            "note": "",
        }
        if self.result.converged:
            return entry
        note = IS_NOT_CONVERGED_NOTE if r["method"] == IMPORTANCE_SAMPLING else NOT_CONVERGED_NOTE
        unknown = ["p_collision_per_episode", "collisions_per_km", "cov", "ci95"]
        unknown += ["collisions_per_km_ci95", "cov_levels", "cov_ancestral", "cov_dof"]
        reason = r["reason"]
        return entry | dict.fromkeys(unknown) | {"note": f"{note} ({reason})" if reason else note}

    @classmethod
    def json_in(cls, data: Any) -> Any:
        if not isinstance(data, dict) or "result" in data:
            return data
        # An unconverged entry keeps no estimate: it reads back as no estimate, ci95 (0, 1).
        keys = [f.name for f in fields(RareEventResult)]
        result = {k: data[k] for k in keys if data.get(k) is not None}
        result["evaluations"] = data.get("subset_evaluations")
        result["probability"] = data.get("p_collision_per_episode")
        if not data.get("converged"):
            result |= {"probability": math.nan, "cov": math.nan, "ci95": (0.0, 1.0)}
            data = {**data, "p_collision_per_episode": math.nan, "collisions_per_km": math.nan}
            data["collisions_per_km_ci95"] = (math.nan, math.nan)
        return {**data, "result": result}
