"""Results of the paired-world simulator sensitivity (docs/sensitivity-paired.md).

:mod:`safetykit.sensitivity.paired` simulates the same worlds at every point of a scrambled
Sobol design over the fault severities and fits a surrogate to the per-point means;
:mod:`safetykit.sensitivity.dose` runs one sensor's fault at a ladder of severities (the
dose-response) and brackets the simulator margins from it. The per-point and per-episode
arrays are attributes (for the report and tests), not part of the file.

This module holds the design's outputs and factors, the dose-response results
(:class:`Estimate`, :class:`DoseLevel`, :class:`DoseCurve`, :class:`MarginBracket`,
:class:`DoseResponse`) and the stage result (:class:`PairedSensitivity`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Annotated, Any, ClassVar, Literal, get_args

import numpy as np
from pydantic import Field

from safetykit.results.criteria import CriterionResult
from safetykit.results.record import Array, Measured, MeasuredArray, Record
from safetykit.spec.sensors import Fault

#: The outputs of a design point, in the order they are reported: name -> (unit, group,
#: what it is). ``timeout_rate`` is ``1 - success_rate`` (an episode ends at its goal or at
#: its timeout), so it is reported but not fitted a second time.
OUTPUTS: dict[str, tuple[str, str, str]] = {
    "min_clearance_m": ("m", "safety", "mean over episodes of the smallest clearance"),
    "collisions": ("-", "safety", "mean red-zone entries per episode"),
    "success_rate": ("-", "availability", "share of episodes reaching the goal"),
    "timeout_rate": ("-", "availability", "share of episodes timing out (1 - success)"),
    "time_s": ("s", "efficiency", "mean episode time, timeouts at the timeout"),
}
#: The output each ranking group reads by default (``collisions`` on request).
PRIMARY = {"safety": "min_clearance_m", "availability": "success_rate", "efficiency": "time_s"}
GROUPS = tuple(PRIMARY)
SHARE_MOVE_ABS = 0.01
"""A share move between N/2 and N below this never counts as unconverged [-]."""
SHARE_TOLERANCE = 1.0
"""A share may move by this many times its full-budget CI half-width between a half of the
design (points or worlds) and the whole [-]."""


# ----------------------------------------------------------------------------- design
@dataclass(frozen=True)
class PairedFactor(Record):
    """One input of the paired design.

    Attributes
    ----------
    name : ``"<sensor>.<mode>"`` for a fault, the spec path for an extra factor.
    kind : ``"fault"`` (a severity in [0, 1]) or ``"path"`` (a spec field on its bounds).
    sensor, sensor_index, mode : the fault's sensor and mode (``None`` for a path).
    reference : the fault at severity 1 (:func:`safetykit.spec.sensors.fault_label`), or
        the path and its bounds.
    scaling : how the severity acts (docs/sensitivity-paired.md, "Factors").
    bounds : ``(0, 1)`` for a fault; the path's bounds.
    source : ``"declared"`` (the spec's ``faults``) or ``"default"`` (a sensor listing no
        fault: its kind's envelope, docs/sensors.md), ``"extra"`` for a path.
    fault : the spec fault model at severity 1 (not in :meth:`to_dict`).
    path : the spec path of an extra factor.
    """

    name: str
    kind: str
    sensor: str | None
    sensor_index: Annotated[int | None, Field(exclude=True)]
    mode: str | None
    reference: str
    scaling: str
    bounds: tuple[float, float]
    source: str
    fault: Annotated[Fault | None, Field(exclude=True)] = None  # the spec's fault at severity 1
    path: str | None = None


# ----------------------------------------------------------------------------- surrogates
@dataclass(frozen=True)
class LackOfFit(Record):
    """Test of the polynomial surrogate's residuals against the known noise of the per-point
    means (docs/sensitivity-paired.md, "Surrogate")."""

    statistic: Measured  # chi^2 = sum(r_i^2 / noise_var_i), or that / dof for the F test
    dof: int
    p_value: Measured
    rejected: bool  # p_value < ALPHA
    test: str


@dataclass(frozen=True, eq=False)
class SurrogateIndices(Record):
    """Sobol indices of the noiseless response, read from a surrogate, with bootstrap CIs
    (:func:`safetykit.sensitivity.surrogate.fit_indices`)."""

    names: tuple[str, ...]
    first: MeasuredArray  # (d,) first-order indices
    total: MeasuredArray  # (d,) total indices
    first_ci: MeasuredArray  # (d, 2) percentile bootstrap CI at conf_level, within [0, 1]
    total_ci: MeasuredArray  # (d, 2)
    method: str  # "pce" | "additive" (a PCE without cross terms) | "gp"
    degree: int | None  # total degree of the polynomial used; None for "gp" or constant
    lack_of_fit: LackOfFit  # of the polynomial surrogate (the one tried first)
    r2: Measured  # coefficient of determination of the surrogate at the design points
    n_points: int
    conf_level: float
    explained_variance: Measured  # variance of the noiseless surrogate over the box [y^2]
    noise_variance: Measured  # mean per-point noise variance given [y units^2]
    note: str  # "" or why the indices are not informative
    basis_size: int = 0  # number of polynomial terms (of the polynomial tried first)
    truncation: float | None = None  # hyperbolic exponent q of that basis
    resamples_used: int = 0  # bootstrap resamples that gave indices
    # What the bootstrap resamples: "points" (design points alone) or "points+worlds" (design
    # points and the episodes' worlds together, the same worlds at every point).
    interval: str = "points"
    worlds: int = 0  # episodes per point resampled as worlds (0 for "points")
    # (R, d) the bootstrap replicates of the total indices (not in the file).
    total_replicates: Annotated[Array | None, Field(exclude=True)] = None


@dataclass(frozen=True, eq=False)
class Convergence(Record):
    """Total indices refitted on the first half of the design against the whole design
    (:func:`safetykit.sensitivity.surrogate.halving_check`); a fit that could not run has
    ``converged`` false, NaN moves and ``half`` ``None``, and ``note`` says why."""

    converged: bool  # every |move| <= max(its full-budget CI half-width, CONVERGENCE_ABS)
    max_move: Measured  # largest |total_half - total_full| [-], of either half
    max_ratio: Measured  # largest move / max(CI half-width, CONVERGENCE_ABS) [-], either half
    moves: MeasuredArray  # (d,) |total_half - total_full|, the first half of the points
    half: SurrogateIndices | None  # None when the half design is too small to fit
    note: str = ""
    # The refit on the first half of the worlds (episodes) at every point; None when the
    # per-episode outputs were not given or fewer than 4 episodes per point were run.
    half_worlds: SurrogateIndices | None = None
    # (d,) |total_half_worlds - total_full| (empty without the worlds' half).
    world_moves: MeasuredArray = field(default_factory=lambda: np.empty(0))


@dataclass(frozen=True, eq=False)
class PairedOutput(Record):
    """One output over the design: per-point means, their noise, and its indices.

    Attributes
    ----------
    name, unit, group : see :data:`OUTPUTS`.
    means : ``(points,)`` per-point means over the paired episodes.
    noise_var : ``(points,)`` per-episode variance / episodes: the noise of each mean alone.
    paired_noise_var : ``(points,)`` the same after removing each episode's mean over the
        points (the world's common effect, which every point shares and which therefore
        adds no variance between points): the noise the surrogate is fitted against.
    informative : false for a constant output or one with fewer than 10 (and 1 %) points
        off its most common value; ``indices`` is then ``None`` and ``note`` says why.
    indices : the surrogate's :class:`SurrogateIndices`.
    convergence : the halving check's result (the first half of the Sobol points, and of
        the worlds).
    share_ci : per sensor, the interval of its share (the sum of its factors' total
        indices) read from the bootstrap replicates of the sums (design points and worlds
        resampled together, docs/sensitivity-paired.md, "Intervals"); empty when the
        output was not fitted.
    """

    name: str
    unit: str
    group: str
    means: Annotated[Array, Field(exclude=True)]
    noise_var: Annotated[Array, Field(exclude=True)]
    paired_noise_var: Annotated[Array, Field(exclude=True)]
    informative: bool
    indices: SurrogateIndices | None = None
    convergence: Convergence | None = None
    note: str = ""
    share_ci: Mapping[str, tuple[float, float]] = field(default_factory=dict)

    @property
    def converged(self) -> bool:
        """The halving check passed (true for an output that was not fitted)."""
        return self.convergence is None or self.convergence.converged

    JSON_ADDS_KEYS: ClassVar[bool] = True

    def json_out(self, data: dict[str, Any]) -> dict[str, Any]:
        head = {k: data.pop(k) for k in ("name", "unit", "group", "informative")}
        return head | {
            "design_mean": float(np.mean(self.means)),
            "design_variance": float(np.var(self.means)),
            "noise_variance": float(np.mean(self.noise_var)),
            "paired_noise_variance": float(np.mean(self.paired_noise_var)),
            **data,
            "converged": self.converged,
        }


# ----------------------------------------------------------------------------- dose-response
#: Statuses of a dose-response level: every mission-0 simulator criterion passes, one
#: fails, neither, or the spec has no simulator criterion.
LevelStatus = Literal["pass", "fail", "inconclusive", "none"]
LEVEL_STATUSES: tuple[LevelStatus, ...] = get_args(LevelStatus)


@dataclass(frozen=True)
class Estimate(Record):
    """A mean and its 95 % interval (Student t over the episodes)."""

    mean: float
    lo: float
    hi: float

    def json_out(self, data: dict[str, Any]) -> dict[str, Any]:
        return {"mean": self.mean, "ci95": [self.lo, self.hi]}


@dataclass(frozen=True)
class DoseLevel(Record):
    """One severity of one dose-response curve.

    Attributes
    ----------
    severity : the multiple of the reference fault [-] (0 = nominal).
    magnitude : the fault's size at this severity in the curve's ``unit``.
    outputs : per output of :data:`OUTPUTS`, and ``impact_speed_mps`` (each episode's
        largest impact speed [m/s], 0 without a collision), the mean and its interval.
    differences : the paired difference from severity 0 (same episodes) and its interval.
    status : every simulator criterion of the first mission passes (``pass``), one fails,
        neither (``inconclusive``), or ``none`` (no such criterion), by
        :func:`safetykit.judge.criteria.simulation_rows`.
    criteria : those rows (:meth:`to_dict` keeps their metric, status, bounds and
        ``episodes_needed``).
    """

    severity: float
    magnitude: float
    outputs: Mapping[str, Estimate]
    differences: Mapping[str, Estimate]
    status: LevelStatus
    criteria: tuple[CriterionResult, ...] = ()

    def json_out(self, data: dict[str, Any]) -> dict[str, Any]:
        keep = ("metric", "status", "value", "bound", "opposite_bound", "episodes_needed")
        return data | {"criteria": [{k: row[k] for k in keep} for row in data["criteria"]]}


@dataclass(frozen=True)
class DoseCurve(Record):
    """One sensor's fault at a ladder of severities, the other sensors nominal.

    ``role`` is ``factor`` (a design factor's fault), ``margin`` (the metre noise or bias
    the margins need, when the spec declares none in metres) or ``factor+margin``.
    """

    sensor: str
    mode: str
    reference: str
    unit: str
    reference_magnitude: float
    role: str
    episodes: int
    levels: tuple[DoseLevel, ...]


@dataclass(frozen=True)
class MarginBracket(Record):
    """A simulator margin of one sensor, bracketed from a dose-response curve.

    Attributes
    ----------
    sensor : the sensor's name.
    quantity : ``sigma_max_m`` (noise) or ``bias_max_m`` (bias, positive = reads long).
    lo : the largest searched magnitude [m] below ``hi`` at which every criterion passes;
        ``None`` when no searched level passes (``note``).
    hi : the smallest searched magnitude [m] at which a criterion fails; ``None`` when none
        fails up to ``searched_to_m`` (the margin lies beyond the searched range).
    limiting_criterion : the metric that fails at ``hi``.
    searched_to_m : the largest magnitude searched [m].
    magnitudes, statuses : every searched level [m] and its status.
    note : why an end is ``None``; non-monotone findings.
    """

    sensor: str
    quantity: str
    lo: float | None
    hi: float | None
    limiting_criterion: str | None
    searched_to_m: float
    magnitudes: tuple[float, ...]
    statuses: tuple[str, ...]
    note: str = ""

    @property
    def bracket(self) -> list[float | None]:
        """``[lo, hi]``, as ``margins.simulation`` holds it."""
        return [self.lo, self.hi]

    def json_out(self, data: dict[str, Any]) -> dict[str, Any]:
        data["bracket"] = [data.pop("lo"), data.pop("hi")]
        return data


@dataclass(frozen=True)
class DoseResponse(Record):
    """Every dose-response curve and the margin brackets read from them."""

    mission: int
    seed: int
    episodes: int
    severities: tuple[float, ...]
    curves: tuple[DoseCurve, ...]
    margins: tuple[MarginBracket, ...]
    robot_steps: int
    wall_s: float
    notes: tuple[str, ...] = ()

    def curve(self, sensor: str, mode: str) -> DoseCurve:
        """The curve of ``sensor``'s fault ``mode`` (``KeyError`` if absent)."""
        for c in self.curves:
            if c.sensor == sensor and c.mode == mode:
                return c
        raise KeyError((sensor, mode))

    def simulation_margins(self) -> dict[str, dict[str, Any]]:
        """``margins.simulation`` (docs/results.md): per sensor ``{"sigma_max_m": [lo, hi],
        "bias_max_m": [lo, hi]}``, with the limiting criteria, searched ranges and notes."""
        found: dict[str, dict[str, Any]] = {}
        for m in self.margins:
            entry = found.setdefault(m.sensor, {"notes": []})
            entry[m.quantity] = m.bracket
            prefix = m.quantity.split("_", 1)[0]
            entry[f"{prefix}_limiting_criterion"] = m.limiting_criterion
            entry[f"{prefix}_searched_to_m"] = m.searched_to_m
            if m.note:
                entry["notes"].append(f"{m.quantity}: {m.note}")
        return found

    def json_out(self, data: dict[str, Any]) -> dict[str, Any]:
        return data | {"margins": self.simulation_margins()}


# ----------------------------------------------------------------------------- the stage
@dataclass(frozen=True, eq=False)
class PairedSensitivity(Record):
    """The paired-world simulator sensitivity of one spec (docs/sensitivity-paired.md).

    Attributes
    ----------
    factors : the design's inputs, in column order of ``design``.
    design : ``(points, factors)`` the simulated design in the unit cube (severities; an
        extra factor's value rescaled from its bounds, after rounding an integer field).
    episodes : paired episodes per point (episode ``i`` is ``SeedSequence([seed, mission,
        i])`` at every point).
    outputs : per name of :data:`OUTPUTS`.
    dose : the dose-response curves and margins (``None`` when not run).
    robot_steps, wall_s : duty cycles simulated and wall time of the design's runs and fits
        (the dose-response has its own).
    """

    factors: tuple[PairedFactor, ...]
    design: Annotated[Array, Field(exclude=True)]
    episodes: Annotated[int, Field(alias="episodes_per_point")]
    mission: int
    seed: int
    outputs: Mapping[str, PairedOutput]
    dose: Annotated[DoseResponse | None, Field(alias="dose_response")]
    robot_steps: int
    wall_s: float
    workers: int
    engine: str
    conf_level: float
    notes: tuple[str, ...] = ()

    @property
    def points(self) -> int:
        return int(self.design.shape[0])

    @property
    def sensors(self) -> tuple[str, ...]:
        """Sensors with at least one factor, in spec order."""
        seen: dict[str, None] = {}
        for f in self.factors:
            if f.sensor is not None:
                seen.setdefault(f.sensor, None)
        return tuple(seen)

    def group_output(self, group: str) -> str:
        """The output the ``group`` ranking reads (:data:`PRIMARY`)."""
        if group not in PRIMARY:
            raise KeyError(f"unknown group {group!r}; use one of {GROUPS}")
        return PRIMARY[group]

    def ranked_outputs(self) -> tuple[str, ...]:
        """The outputs the rankings use: each group's primary output, and ``collisions``
        when it is informative."""
        used = list(PRIMARY.values())
        if self.outputs["collisions"].informative:
            used.insert(1, "collisions")
        return tuple(used)

    def informative(self, group: str) -> bool:
        """Whether the group's output varies over the design (else no ranking)."""
        return self.outputs[self.group_output(group)].informative

    def sensor_shares(
        self, group: str, output: str | None = None
    ) -> dict[str, tuple[float, float, float]]:
        """Per sensor ``(score, lo, hi)``: its share of the ``group`` output's variance.

        The score is the sum of the total Sobol indices of the sensor's factors, clipped to
        [0, 1]. The interval is the output's ``share_ci`` (the percentile interval of that sum
        over the bootstrap replicates, design points and worlds resampled together:
        docs/sensitivity-paired.md, "Intervals"), widened to hold the score; an output without
        it (a record built by hand) sums its factors' interval ends. For an additive
        surrogate the sum is the sensor's group index exactly; with interactions it bounds it
        from above (an interaction between two of the sensor's factors is counted in both
        totals). An output that is not informative gives ``(0, 0, 0)`` for every sensor (see
        :meth:`informative`). ``output`` picks another output of the group (``collisions``).
        """
        out = self.outputs[output or self.group_output(group)]
        if not out.informative or out.indices is None:
            return {s: (0.0, 0.0, 0.0) for s in self.sensors}
        return self._shares(out.indices, out.share_ci)

    def _shares(
        self, indices: SurrogateIndices, share_ci: Mapping[str, tuple[float, float]] | None = None
    ) -> dict[str, tuple[float, float, float]]:
        total = dict(zip(indices.names, indices.total, strict=True))
        ci = dict(zip(indices.names, indices.total_ci, strict=True))
        shares = {}
        for sensor in self.sensors:
            mine = [f.name for f in self.factors if f.sensor == sensor]
            score = float(np.clip(sum(float(total[n]) for n in mine), 0.0, 1.0))
            if share_ci and sensor in share_ci:
                lo, hi = share_ci[sensor]
                lo, hi = min(lo, score), max(hi, score)
            else:
                lo = sum(float(ci[n][0]) for n in mine)
                hi = sum(float(ci[n][1]) for n in mine)
            shares[sensor] = (
                score,
                float(np.clip(lo, 0.0, 1.0)),
                float(np.clip(hi, 0.0, 1.0)),
            )
        return shares

    def share_convergence(self, name: str) -> tuple[bool, str]:
        """The halving check on the sensor shares the rankings read (docs/sensitivity-paired.md,
        "Convergence"): converged when no sensor's share, refitted on the first half of the
        design or (when the check ran one) on the first half of the worlds, moves by more than
        :data:`SHARE_TOLERANCE` times its full-budget CI half-width (or :data:`SHARE_MOVE_ABS`).
        An output that was not fitted passes; one whose half could not be fitted fails."""
        out = self.outputs[name]
        if not out.informative or out.convergence is None:
            return True, ""
        check = out.convergence
        if out.indices is None or check.half is None:
            return False, f"{name}: the half design could not be fitted"
        halves = {"N/2 to N (points)": check.half}
        if getattr(out.indices, "worlds", 0):  # the worlds were resampled: check them too
            if check.half_worlds is None:
                return False, f"{name}: no half of the worlds could be fitted ({check.note})"
            halves["E/2 to E (worlds)"] = check.half_worlds
        full = self._shares(out.indices, out.share_ci)
        worst, text = 0.0, ""
        for label, half in halves.items():
            halved = self._shares(half)
            for sensor, (score, lo, hi) in full.items():
                move = abs(halved[sensor][0] - score)
                allowed = max(SHARE_TOLERANCE * (hi - lo) / 2, SHARE_MOVE_ABS)
                if move / allowed > worst:
                    worst = move / allowed
                    text = (
                        f"{name}: the share of {sensor} moved {move:.3f} from {label} "
                        f"(CI half-width {(hi - lo) / 2:.3f})"
                    )
        return worst <= 1.0, text

    @property
    def converged(self) -> bool:
        """Every output the rankings use passed the halving check on its sensor shares."""
        return all(self.share_convergence(name)[0] for name in self.ranked_outputs())

    JSON_ADDS_KEYS: ClassVar[bool] = True

    def json_out(self, data: dict[str, Any]) -> dict[str, Any]:
        ranked = self.ranked_outputs()
        shares = {
            g: {s: {"score": v[0], "ci95": [v[1], v[2]]} for s, v in self.sensor_shares(g).items()}
            for g in GROUPS
        }
        checks = {
            n: dict(zip(("converged", "note"), self.share_convergence(n), strict=True))
            for n in ranked
        }
        return {
            "method": "paired-world Sobol design, surrogate indices",
            "points": self.points,
            **data,
            "shares": shares,
            "ranked_outputs": list(ranked),
            "converged": self.converged,
            "share_convergence": checks,
        }
