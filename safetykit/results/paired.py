"""Results of the paired-world simulator sensitivity (docs/sensitivity-paired.md).

:mod:`safetykit.sensitivity.paired` simulates the same worlds at every point of a scrambled
Sobol design over the fault severities and fits a surrogate to the per-point means;
:mod:`safetykit.sensitivity.dose` runs one sensor's fault at a ladder of severities (the
dose-response) and brackets the simulator margins from it. The per-point and per-episode
arrays are attributes (for the report and tests), not part of :meth:`to_dict`.

This module holds the design's outputs, factors and the stage result
(:class:`PairedSensitivity`); the dose-response results (:class:`Estimate`,
:class:`DoseLevel`, :class:`DoseCurve`, :class:`MarginBracket`, :class:`DoseResponse`,
:data:`LEVEL_STATUSES`) live in :mod:`safetykit.results.paired_dose` and are re-exported here.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np

from safetykit.results.paired_dose import LEVEL_STATUSES as LEVEL_STATUSES
from safetykit.results.paired_dose import DoseCurve as DoseCurve
from safetykit.results.paired_dose import DoseLevel as DoseLevel
from safetykit.results.paired_dose import DoseResponse as DoseResponse
from safetykit.results.paired_dose import Estimate as Estimate
from safetykit.results.paired_dose import MarginBracket as MarginBracket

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


def _plain(value: Any) -> Any:
    """``value.to_dict()``, a dataclass as a dict, or ``value`` itself."""
    if value is None or isinstance(value, (str, int, float, bool)):
        return value
    if hasattr(value, "to_dict"):
        return value.to_dict()
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, SimpleNamespace):  # a stand-in result (a fit that could not run)
        return {k: _plain(v) for k, v in vars(value).items()}
    return value


# ----------------------------------------------------------------------------- design
@dataclass(frozen=True)
class PairedFactor:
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
        fault: white noise at the top of ``sensitivity.sigma_bounds``), ``"extra"`` for a path.
    fault : the spec fault model at severity 1 (not in :meth:`to_dict`).
    path : the spec path of an extra factor.
    """

    name: str
    kind: str
    sensor: str | None
    sensor_index: int | None
    mode: str | None
    reference: str
    scaling: str
    bounds: tuple[float, float]
    source: str
    fault: Any = None
    path: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "kind": self.kind,
            "sensor": self.sensor,
            "mode": self.mode,
            "reference": self.reference,
            "scaling": self.scaling,
            "bounds": list(self.bounds),
            "source": self.source,
            "path": self.path,
        }


@dataclass(frozen=True, eq=False)
class PairedOutput:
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
    indices : the surrogate's :class:`~safetykit.sensitivity.surrogate.SurrogateIndices`.
    convergence : the halving check's result (the first half of the Sobol points).
    """

    name: str
    unit: str
    group: str
    means: np.ndarray
    noise_var: np.ndarray
    paired_noise_var: np.ndarray
    informative: bool
    indices: Any = None
    convergence: Any = None
    note: str = ""

    @property
    def converged(self) -> bool:
        """The halving check passed (true for an output that was not fitted)."""
        return self.convergence is None or bool(self.convergence.converged)

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "unit": self.unit,
            "group": self.group,
            "informative": self.informative,
            "design_mean": float(np.mean(self.means)),
            "design_variance": float(np.var(self.means)),
            "noise_variance": float(np.mean(self.noise_var)),
            "paired_noise_variance": float(np.mean(self.paired_noise_var)),
            "indices": _plain(self.indices),
            "convergence": _plain(self.convergence),
            "converged": self.converged,
            "note": self.note,
        }


# ----------------------------------------------------------------------------- the stage
@dataclass(frozen=True, eq=False)
class PairedSensitivity:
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
    design: np.ndarray
    episodes: int
    mission: int
    seed: int
    outputs: Mapping[str, PairedOutput]
    dose: DoseResponse | None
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

        The score is the sum of the total Sobol indices of the sensor's factors; the
        interval sums their interval ends, clipped to [0, 1]. For an additive surrogate the
        sum is the sensor's group index exactly; with interactions it bounds it from above
        (an interaction between two of the sensor's factors is counted in both totals). An
        output that is not informative gives ``(0, 0, 0)`` for every sensor (see
        :meth:`informative`). ``output`` picks another output of the group (``collisions``).
        """
        out = self.outputs[output or self.group_output(group)]
        if not out.informative or out.indices is None:
            return {s: (0.0, 0.0, 0.0) for s in self.sensors}
        return self._shares(out.indices)

    def _shares(self, indices: Any) -> dict[str, tuple[float, float, float]]:
        total = dict(zip(indices.names, indices.total, strict=True))
        ci = dict(zip(indices.names, indices.total_ci, strict=True))
        shares = {}
        for sensor in self.sensors:
            mine = [f.name for f in self.factors if f.sensor == sensor]
            score = sum(float(total[n]) for n in mine)
            lo = sum(float(ci[n][0]) for n in mine)
            hi = sum(float(ci[n][1]) for n in mine)
            shares[sensor] = (
                float(np.clip(score, 0.0, 1.0)),
                float(np.clip(lo, 0.0, 1.0)),
                float(np.clip(hi, 0.0, 1.0)),
            )
        return shares

    def share_convergence(self, name: str) -> tuple[bool, str]:
        """The halving check on the sensor shares the rankings read (docs/sensitivity-paired.md,
        "Convergence"): converged when no sensor's share, refitted on the first half of the
        design, moves by more than its full-budget CI half-width (or :data:`SHARE_MOVE_ABS`).
        An output that was not fitted passes; one whose half could not be fitted fails."""
        out = self.outputs[name]
        if not out.informative or out.convergence is None:
            return True, ""
        half = getattr(out.convergence, "half", None)
        if out.indices is None or half is None:
            return False, f"{name}: the half design could not be fitted"
        full, halved = self._shares(out.indices), self._shares(half)
        worst, text = 0.0, ""
        for sensor, (score, lo, hi) in full.items():
            move = abs(halved[sensor][0] - score)
            allowed = max((hi - lo) / 2, SHARE_MOVE_ABS)
            if move / allowed > worst:
                worst = move / allowed
                text = (
                    f"{name}: the share of {sensor} moved {move:.3f} from N/2 to N "
                    f"(CI half-width {(hi - lo) / 2:.3f})"
                )
        return worst <= 1.0, text

    @property
    def converged(self) -> bool:
        """Every output the rankings use passed the halving check on its sensor shares."""
        return all(self.share_convergence(name)[0] for name in self.ranked_outputs())

    def to_dict(self) -> dict[str, Any]:
        return {
            "method": "paired-world Sobol design, surrogate indices",
            "points": self.points,
            "episodes_per_point": self.episodes,
            "mission": self.mission,
            "seed": self.seed,
            "factors": [f.to_dict() for f in self.factors],
            "outputs": {k: v.to_dict() for k, v in self.outputs.items()},
            "shares": {
                g: {
                    s: {"score": v[0], "ci95": [v[1], v[2]]}
                    for s, v in self.sensor_shares(g).items()
                }
                for g in GROUPS
            },
            "ranked_outputs": list(self.ranked_outputs()),
            "converged": self.converged,
            "share_convergence": {
                name: dict(zip(("converged", "note"), self.share_convergence(name), strict=True))
                for name in self.ranked_outputs()
            },
            "conf_level": self.conf_level,
            "robot_steps": self.robot_steps,
            "wall_s": self.wall_s,
            "workers": self.workers,
            "engine": self.engine,
            "dose_response": None if self.dose is None else self.dose.to_dict(),
            "notes": list(self.notes),
        }
