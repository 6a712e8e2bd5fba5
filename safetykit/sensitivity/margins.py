"""Model margins: how bad can one sensor's error get before a model criterion fails?

docs/margins.md. For each sensor (the others at their nominal errors) and each of the two
error terms the closed-form model has (noise sigma, bias), the largest severity at which every
model-source acceptance criterion (``p_miss``, ``time_overhead``, ``collisions_per_km``, every
mission) still passes; and the all-sensor margin, every sensor's sigma scaled together,
expressed as the fused sigma.

Pure functions over :mod:`safetykit.model`: the model depends on the sensors only through the
fused error ``(mu_f, sigma_f)`` (:mod:`safetykit.model.fusion`), so a severity ``s`` maps to
``(mu_f(s), sigma_f(s))`` and then to every criterion's *slack* (limit minus value for a
``max`` criterion, value minus limit for a ``min`` one; a row
:func:`safetykit.judge.criteria.model_rows` would not evaluate, outside the validity domain,
has slack -1). The search:

1. the slacks on a grid of :data:`GRID_POINTS` severities over ``[0, upper]``;
2. the first grid point where some slack is negative brackets the margin with the point
   before it, where all pass; :func:`scipy.optimize.brentq` then finds each failing
   criterion's root in that bracket to :data:`XTOL`, and the smallest root is the margin;
3. the root is stepped down by ulps until it passes, so the margin itself passes.

What this relies on (stated in every result's ``notes``): the first failure is the margin,
i.e. the criteria do not pass again at larger severity. Every model metric is increasing in
``Pr(miss)`` (Eq. 5 and 6: ``D`` falls as ``Pr(miss)`` rises), and
``Pr(miss) = Phi((mu_f - b_Y) / sigma_f)`` is increasing in ``mu_f`` always, and in
``sigma_f`` while ``mu_f < b_Y``; ``sigma_f`` is increasing in ``sigma_i`` for independent or
non-negatively correlated errors. The grid checks this: criteria passing again after the
first failure is reported as non-monotone. Bias is searched over ``[0, upper]`` only, positive
bias meaning readings too long: in the model a negative bias only lowers ``Pr(miss)``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np
from scipy import optimize

from safetykit.model import ModelOutputs, evaluate, fusion, model_inputs_for_spec
from safetykit.results.criteria import MODEL_METRICS
from safetykit.results.margins import FusedMargin, MarginsResult, SensorMargin
from safetykit.spec import Criterion, RobotSpec

GRID_POINTS = 513
"""Severities on the bracketing grid over ``[0, upper]`` [-]."""
XTOL = 1e-15
"""Absolute tolerance of the root find [m]."""
FUSED_RANGE_IN_B_Y = 10.0
"""The fused search runs over ``[0, FUSED_RANGE_IN_B_Y * b_Y]`` [-]."""
INVALID_SLACK = -1.0
"""Slack of a row the model cannot evaluate (outside its validity domain) [-]."""
MODEL_FAULT_MODES = ("noise", "bias")
"""Fault modes the closed-form model represents (sigma and mu of the error)."""
SIMULATION_NOTE = (
    "simulation margins are bracketed from the simulator's dose-response curves "
    "(docs/sensitivity-paired.md) when the sensitivity stage ran with the simulator; "
    "otherwise 'simulation' is empty"
)
MONOTONE_NOTE = (
    "relies on the first failure being the margin: every model metric increases with "
    "Pr(miss), Pr(miss) = Phi((mu_f - b_Y) / sigma_f) increases with mu_f, and with sigma_f "
    "while mu_f < b_Y; a grid of the severity checks that no criterion passes again"
)
BIAS_NOTE = (
    "bias searched over [0, range]: positive bias = readings too long; a negative bias only "
    "lowers the model's Pr(miss), so the model has no margin in that direction"
)


@dataclass(frozen=True)
class _Row:
    """One criterion on one mission: what the slack is computed from."""

    criterion: Criterion
    mission: int


@dataclass(frozen=True)
class _Found:
    """One margin search: the margin (``None``) with what limits it, or why there is none."""

    value: float | None
    metric: str | None
    mission: int | None
    notes: tuple[str, ...]


Slacks = Callable[[np.ndarray], np.ndarray]
"""Severities ``(m,)`` -> slacks ``(m, rows)``."""


# ----------------------------------------------------------------------------- slack
def model_criteria(spec: RobotSpec) -> tuple[Criterion, ...]:
    """The spec's acceptance criteria the model judges (``source: model`` rows)."""
    return tuple(c for c in spec.acceptance if c.metric in MODEL_METRICS)


def _weights(fused: fusion.FusedErrors, variant: str) -> np.ndarray:
    """The weights the variant fuses with (raw in ``paper``, normalised otherwise)."""
    return fused.weights_raw if variant == "paper" else fused.weights_normalised


def criterion_slacks(
    spec: RobotSpec,
    variant: str,
    rows: Sequence[_Row],
    sigma_f: np.ndarray,
    mu_f: np.ndarray,
    fused: fusion.FusedErrors,
) -> np.ndarray:
    """Slack ``(m, len(rows))`` of every row at fused errors ``sigma_f``, ``mu_f`` ``(m,)`` [m].

    Mirrors :func:`safetykit.judge.criteria.model_rows`: ``p_miss`` is judged everywhere, the other
    metrics only inside the validity domain (else :data:`INVALID_SLACK`). A row passes iff
    its slack is ``>= 0``.
    """
    sigma_f = np.asarray(sigma_f, dtype=float)
    out = np.empty((sigma_f.size, len(rows)))
    cache: dict[int, ModelOutputs] = {}
    for j, row in enumerate(rows):
        if row.mission not in cache:
            inputs = model_inputs_for_spec(spec, variant, row.mission, fused)
            cache[row.mission] = evaluate(replace(inputs, sigma_f=sigma_f, mu_f=mu_f), variant)
        result = cache[row.mission]
        d = spec.missions[row.mission].length_m
        metric, limit = row.criterion.metric, row.criterion.limit
        value: np.ndarray
        with np.errstate(invalid="ignore", divide="ignore"):
            if metric == "p_miss":
                value = np.asarray(result.p_miss, dtype=float)
                valid = np.ones(value.shape, dtype=bool)
            else:
                valid = np.asarray(result.valid, dtype=bool)
                if metric == "time_overhead":
                    value = result.expected_time / (d / spec.body.cruise_speed) - 1.0
                else:
                    value = result.expected_collisions / (d / 1000)
            slack = limit - value if row.criterion.kind == "max" else value - limit
            slack = np.where(valid & np.isfinite(slack), slack, INVALID_SLACK)
        out[:, j] = np.broadcast_to(slack, sigma_f.shape)
    return out


# ----------------------------------------------------------------------------- search
def _search(slacks: Slacks, rows: Sequence[_Row], upper: float, what: str) -> _Found:
    """The largest severity in ``[0, upper]`` up to which every row passes (module doc)."""
    grid = np.linspace(0.0, upper, GRID_POINTS)
    values = slacks(grid)
    passing = np.all(values >= 0, axis=1)
    if not passing[0]:
        row = rows[int(np.argmin(values[0]))]
        note = f"{what}: {row.criterion.metric} (mission {row.mission}) fails even at zero severity"
        return _Found(None, None, None, (note + "; no margin",))
    if passing.all():
        note = (
            f"{what}: beyond the searched range: every model criterion passes up to {upper:.4g} m"
        )
        return _Found(None, None, None, (note,))
    k = int(np.argmin(passing))  # the first failing grid point
    low, high = float(grid[k - 1]), float(grid[k])
    best, best_j = math.inf, -1
    for j in (int(x) for x in np.flatnonzero(values[k] < 0)):

        def column(x: float, j: int = j) -> float:
            return float(slacks(np.array([x]))[0, j])

        if values[k - 1, j] == 0:
            root = low
        else:
            root = float(
                optimize.brentq(column, low, high, xtol=XTOL, rtol=4 * np.finfo(float).eps)
            )
        if root < best:
            best, best_j = root, j
    # The margin passes: step down by ulps if the root landed on the failing side.
    for _ in range(64):
        if np.all(slacks(np.array([best]))[0] >= 0) or best <= low:
            break
        best = float(np.nextafter(best, low))
    notes: tuple[str, ...] = ()
    if passing[k:].any():
        again = float(grid[k + int(np.argmax(passing[k:]))])
        notes = (
            f"{what}: not monotone: the criteria pass again at {again:.4g} m; the margin is "
            "the first failure",
        )
    row = rows[best_j]
    return _Found(best, row.criterion.metric, row.mission, notes)


def _fault_notes(sensor) -> tuple[str, ...]:
    """Notes for the spec's fault modes the model has no term for."""
    modes = sorted({f.mode for f in sensor.faults} - set(MODEL_FAULT_MODES))
    if not modes:
        return ()
    return (
        f"fault modes {', '.join(modes)}: no closed-form counterpart; simulator only "
        "(the dose-response curves of docs/sensitivity-paired.md)",
    )


def margins(
    spec: RobotSpec, variant: str | None = None, fused: fusion.FusedErrors | None = None
) -> MarginsResult:
    """Model margins of every sensor and the fused margin of a spec (docs/margins.md) against
    its acceptance criteria, in ``variant`` (default ``spec.model.variant``).

    Returns
    -------
    MarginsResult
        Per sensor ``sigma_max_m`` and ``bias_max_m`` over ``[0, sensor range]``, the fused
        ``sigma_max_m`` over ``[0, 10 b_Y]``; ``None`` with a note where there is none.
    """
    variant = variant or spec.model.variant
    fused = fused or fusion.resolve(spec)
    criteria = model_criteria(spec)
    rows = [_Row(c, i) for c in criteria for i in range(len(spec.missions))]
    w = _weights(fused, variant)
    rho, injection = fused.correlation.matrix, spec.fusion.injection
    sigmas = np.asarray(spec.sigmas, dtype=float)
    biases = np.asarray(spec.biases, dtype=float)
    sigma_nominal = float(fusion.fused_sigma(w, sigmas, rho, injection))
    mu_nominal = float(fusion.fused_bias(w, biases))
    notes = [SIMULATION_NOTE, MONOTONE_NOTE, BIAS_NOTE]
    if variant == "paper":
        notes.append("the paper variant ignores the fused bias (Eq. 8): bias margins are null")
    upper_fused = FUSED_RANGE_IN_B_Y * spec.yellow_band
    if not rows:
        none = (
            "no model-source criterion (p_miss, time_overhead, collisions_per_km) in "
            "acceptance: no margin",
        )
        # Neither margin has a value, a limiting criterion or a limiting mission.
        sensors = tuple(
            SensorMargin(
                s.name, float(sigmas[i]), float(biases[i]), *(None,) * 6, float(s.range), none
            )
            for i, s in enumerate(spec.sensors)
        )
        fused_margin = FusedMargin(None, sigma_nominal, None, None, None, upper_fused, none)
        return MarginsResult(variant, (), sensors, fused_margin, (*notes, none[0]))

    def at(sigma_f, mu_f) -> np.ndarray:
        return criterion_slacks(spec, variant, rows, sigma_f, mu_f, fused)

    results = []
    for i, sensor in enumerate(spec.sensors):
        upper = float(sensor.range)

        def by_sigma(s: np.ndarray, i: int = i) -> np.ndarray:
            trial = np.broadcast_to(sigmas, (s.size, sigmas.size)).copy()
            trial[:, i] = s
            sigma_f = fusion.fused_sigma(w, trial, rho, injection)
            return at(sigma_f, np.full(s.size, mu_nominal))

        def by_bias(b: np.ndarray, i: int = i) -> np.ndarray:
            trial = np.broadcast_to(biases, (b.size, biases.size)).copy()
            trial[:, i] = b
            return at(np.full(b.size, sigma_nominal), fusion.fused_bias(w, trial))

        sigma = _search(by_sigma, rows, upper, "sigma")
        if variant == "paper":
            bias = _Found(None, None, None, ("bias: the paper variant ignores the bias",))
        else:
            bias = _search(by_bias, rows, upper, "bias")
        results.append(
            SensorMargin(
                sensor=sensor.name,
                sigma_nominal_m=float(sigmas[i]),
                bias_nominal_m=float(biases[i]),
                sigma_max_m=sigma.value,
                bias_max_m=bias.value,
                limiting_criterion=sigma.metric,
                bias_limiting_criterion=bias.metric,
                limiting_mission=sigma.mission,
                bias_limiting_mission=bias.mission,
                searched_to_m=upper,
                notes=sigma.notes + bias.notes + _fault_notes(sensor),
            )
        )

    found = _search(lambda s: at(s, np.full(s.size, mu_nominal)), rows, upper_fused, "fused sigma")
    scale = None
    if found.value is not None and sigma_nominal > 0:
        scale = found.value / sigma_nominal
    fused_margin = FusedMargin(
        found.value, sigma_nominal, scale, found.metric, found.mission, upper_fused, found.notes
    )
    labels = tuple(f"{c.metric} {c.kind} {c.limit:g}" for c in criteria)
    return MarginsResult(variant, labels, tuple(results), fused_margin, tuple(notes))
