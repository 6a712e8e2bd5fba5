"""The paired design's factors and points (docs/sensitivity-paired.md, "Factors").

The factors (:func:`paired_factors`: a severity per listed fault mode, a default noise for a
sensor listing none, the ``sensitivity.extra_factors`` that keep the worlds), the scrambled
Sobol points (:func:`sobol_design`) and the simulator parameters of one design row
(:func:`point_params`). :mod:`safetykit.sensitivity.paired` runs the design.
"""

from __future__ import annotations

import math
import pickle

import numpy as np
from scipy.stats import qmc

from safetykit.errors import OptionError
from safetykit.results.paired import PairedFactor
from safetykit.sensitivity.dose import SCALING, default_noise, scaled_fault, traversal_time
from safetykit.sensitivity.factors import _typed, check_samples
from safetykit.sensitivity.faults import mission_subset
from safetykit.sim.params import SimParams, params_from_spec
from safetykit.spec import RobotSpec

# ----------------------------------------------------------------------------- factors
#: SimParams fields a world is drawn from (safetykit.sim.world): a factor changing one of
#: them draws other worlds from the same seeds, which unpairs the design.
WORLD_FIELDS = (
    "arena_w", "arena_h", "obstacle_count", "count_fixed", "cylinders", "mean_radius",
    "size_spread", "clustering_k", "missions", "wall_margin", "site", "footprint", "r_red",
    "movers",
)  # fmt: skip
EXTRA = ("paired", "all", "none")
"""Which ``extra_factors`` enter the design: those that keep the worlds (default), all, none."""


def _simulator_changes(spec: RobotSpec, path: str, bounds, mission: int) -> tuple[bool, bool]:
    """Whether ``path`` at its two bounds gives the simulator different parameters, and
    whether it changes what the worlds are drawn from (:data:`WORLD_FIELDS`)."""
    ends = []
    for bound in bounds:
        changed = spec.with_values({path: _typed(spec, path, bound)})
        ends.append(params_from_spec(mission_subset(changed, [mission])))
    world = any(pickle.dumps(getattr(ends[0], f)) != pickle.dumps(getattr(ends[1], f))
                for f in WORLD_FIELDS)  # fmt: skip
    return pickle.dumps(ends[0]) != pickle.dumps(ends[1]), world


def paired_factors(
    spec: RobotSpec, *, mission: int = 0, extra: str = "paired"
) -> tuple[tuple[PairedFactor, ...], tuple[str, ...]]:
    """The design's factors and notes about them.

    One factor per sensor and fault mode the sensor lists (``<sensor>.<mode>``, the first
    fault of a mode listed twice: two faults of one mode cannot be on together, see
    docs/sensors.md); a sensor listing none gets :func:`default_noise`. ``extra``
    (:data:`EXTRA`): every ``sensitivity.extra_factors`` path whose bounds change the
    simulator's parameters but not its worlds (``paired``), also those changing the worlds
    (``all``: an obstacle count draws other worlds at every point, so the points no longer
    share their worlds' effect), or none.
    """
    if extra not in EXTRA:
        raise OptionError(f"extra must be one of {EXTRA}, got {extra!r}")
    from safetykit.spec.sensors import fault_label

    factors, notes = [], []
    for i, sensor in enumerate(spec.sensors):
        listed = list(sensor.faults) or [default_noise(spec, i)]
        source = "declared" if sensor.faults else "default"
        seen: set[str] = set()
        for fault in listed:
            if fault.mode in seen:
                notes.append(
                    f"{sensor.name}: {fault_label(fault)} is left out of the design (a second "
                    f"{fault.mode} fault; the design scales the first one listed)"
                )
                continue
            seen.add(fault.mode)
            name, label, how = (
                f"{sensor.name}.{fault.mode}",
                fault_label(fault),
                SCALING[fault.mode],
            )
            factors.append(PairedFactor(name, "fault", sensor.name, i, fault.mode, label, how,
                                        (0.0, 1.0), source, fault))  # fmt: skip
        if source == "default":
            notes.append(f"{sensor.name} lists no faults: default factor {fault_label(listed[0])}")
    for item in spec.sensitivity.extra_factors if extra != "none" else ():
        bounds = (float(item.bounds[0]), float(item.bounds[1]))
        changes, world = _simulator_changes(spec, item.path, bounds, mission)
        if not changes:
            notes.append(f"{item.path} does not change the simulator: left out of the design")
            continue
        if world and extra == "paired":
            notes.append(
                f"{item.path} changes the worlds the episodes are drawn from: left out of the "
                "paired design (it would unpair the points; extra='all' includes it)"
            )
            continue
        label, how = f"{item.path} on {list(bounds)}", "the field's value, uniform on its bounds"
        factors.append(PairedFactor(item.path, "path", None, None, None, label, how, bounds,
                                    "extra", path=item.path))  # fmt: skip
    return tuple(factors), tuple(notes)


# ----------------------------------------------------------------------------- design
def sobol_design(dimensions: int, points: int, seed: np.random.SeedSequence) -> np.ndarray:
    """``(points, dimensions)`` scrambled Sobol points in the unit cube (its first half is
    itself balanced: the halving check refits on it)."""
    check_samples(points, "points")
    sampler = qmc.Sobol(d=dimensions, scramble=True, seed=np.random.default_rng(seed))
    return sampler.random_base2(int(math.log2(points)))


def _base_params(spec, factors, values, mission, cache) -> SimParams:
    """The nominal parameters with the extra factors at ``values`` (cached per value)."""
    updates = {
        f.path: _typed(spec, f.path, v)
        for f, v in zip(factors, values, strict=True)
        if f.kind == "path" and f.path is not None
    }
    key = tuple(sorted(updates.items()))
    if key not in cache:
        changed = spec.with_values(updates) if updates else spec
        cache[key] = params_from_spec(changed)
    return cache[key]


def point_params(spec, factors, row, mission: int = 0, cache=None) -> tuple[SimParams, np.ndarray]:
    """The parameters of one design ``row`` (unit cube) and the row as simulated (an extra
    factor's value rounded for an integer field, rescaled to the unit cube)."""
    cache = {} if cache is None else cache
    values, used = [], np.array(row, dtype=float)
    for j, f in enumerate(factors):
        if f.kind == "path" and f.path is not None:
            low, high = f.bounds
            value = _typed(spec, f.path, low + row[j] * (high - low))
            values.append(value)
            used[j] = (value - low) / (high - low) if high > low else 0.0
        else:
            values.append(row[j])
    params = _base_params(spec, factors, values, mission, cache)
    traversal = traversal_time(params, mission)
    faults = [
        (f.sensor_index, scaled)
        for f, s in zip(factors, row, strict=True)
        if f.kind == "fault" and (scaled := scaled_fault(f.fault, s, traversal)) is not None
    ]
    return (params.with_faults(faults) if faults else params), used
