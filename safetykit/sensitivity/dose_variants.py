"""A fault at a severity and the paired runner, shared by the dose-response curves and the
paired design (docs/sensitivity-paired.md, "Dose-response").

:func:`scaled_fault` scales a declared fault (magnitudes linearly, exposure modes by the share
of a nominal traversal, :data:`SCALING`), :func:`magnitude` gives its size at a severity,
:func:`default_noise` the noise a sensor listing no faults gets; :func:`run_variants` runs many
variants' paired episodes in one batch (:class:`Episodes`, per-episode outcomes).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from safetykit.sim.batch import ChunkOutput
from safetykit.sim.campaign import run_variant_chunks
from safetykit.sim.params import SimParams
from safetykit.spec import RobotSpec

EXPOSURE_MODES = ("stuck", "blind")
"""Modes without a magnitude to scale: their severity is the share of the time exposed."""
SCALING = {
    "noise": "sigma x severity",
    "bias": "value x severity",
    "drift": "rate x severity",
    "dropout": "p x severity (at most 1)",
    "stuck": "onset delayed by (1 - severity) d / v: on for the last share severity of a "
    "nominal traversal; as declared from severity 1",
    "blind": "onset delayed by (1 - severity) d / v: on for the last share severity of a "
    "nominal traversal; as declared from severity 1",
}


# ----------------------------------------------------------------------------- faults at a severity
def default_noise(spec: RobotSpec, sensor: int):
    """The noise fault a sensor listing no faults gets: ``sigma_bounds[1]`` metres (the
    fault campaigns' default) with the persistence of the sensor's own error model
    (``error.correlation_time``)."""
    from safetykit.spec.sensors import NoiseFault

    sigma = float(spec.sensitivity.sigma_bounds[1])
    tau = float(spec.sensors[sensor].error.correlation_time)
    return NoiseFault(mode="noise", sigma=sigma, correlation_time=tau)


def scaled_fault(fault, severity: float, traversal_s: float):
    """``fault`` at ``severity`` (1 = as declared), or ``None`` at severity 0 (nominal).

    Magnitudes scale linearly (a dropout's ``p`` at most 1). A stuck or blind fault has no
    magnitude: below severity 1 its onset is delayed by ``(1 - severity) traversal_s``
    (``traversal_s`` = d / v, the nominal traversal time), so it covers the last share
    ``severity`` of a nominal traversal; from severity 1 it is as declared.
    """
    s = float(severity)
    if s <= 0.0:
        return None
    mode = fault.mode
    if mode == "noise":
        return fault.model_copy(update={"sigma": fault.sigma * s})
    if mode == "bias":
        return fault.model_copy(update={"value": fault.value * s})
    if mode == "drift":
        return fault.model_copy(update={"rate": fault.rate * s})
    if mode == "dropout":
        return fault.model_copy(update={"p": min(1.0, fault.p * s)})
    if s >= 1.0:  # exposure modes: as declared
        return fault
    return fault.model_copy(update={"onset": fault.onset + (1.0 - s) * traversal_s})


def traversal_time(params: SimParams, mission: int) -> float:
    """The nominal traversal time d / v of ``mission`` [s]."""
    return params.missions[mission].length_m / params.cruise_speed


def magnitude(fault, severity: float) -> tuple[float, str]:
    """The fault's size at ``severity`` and its unit (exposure modes: the share of time)."""
    units = getattr(fault, "units", "m")
    if fault.mode == "noise":
        return fault.sigma * severity, units
    if fault.mode in ("bias",):
        return fault.value * severity, units
    if fault.mode == "drift":
        return fault.rate * severity, f"{units}/s"
    if fault.mode == "dropout":
        return min(1.0, fault.p * severity), "p"
    return min(1.0, severity), "share of time"


# ----------------------------------------------------------------------------- running
@dataclass(frozen=True, eq=False)
class Episodes:
    """The paired episodes of one variant, ``(episodes,)`` arrays in episode order."""

    params: SimParams
    chunks: tuple[ChunkOutput, ...]
    collisions: np.ndarray
    success: np.ndarray
    min_clearance: np.ndarray
    time_s: np.ndarray
    steps: int

    @classmethod
    def of(cls, params: SimParams, chunks: Sequence[ChunkOutput]) -> Episodes:
        order = np.argsort(np.concatenate([c.episodes for c in chunks]))

        def cat(name: str) -> np.ndarray:
            return np.concatenate([getattr(c, name) for c in chunks])[order]

        steps = cat("steps")
        return cls(
            params,
            tuple(chunks),
            cat("collisions").astype(float),
            cat("success").astype(float),
            cat("min_clearance").astype(float),
            steps * params.tau,
            int(steps.sum()),
        )

    def values(self, output: str) -> np.ndarray:
        """Per-episode values of one of :data:`~safetykit.results.paired.OUTPUTS`."""
        if output == "min_clearance_m":
            return self.min_clearance
        if output == "timeout_rate":
            return 1.0 - self.success
        if output == "success_rate":
            return self.success
        return self.time_s if output == "time_s" else self.collisions


def run_variants(
    variants: Sequence[SimParams],
    *,
    seed: int,
    episodes: int,
    mission: int = 0,
    workers: int | None = None,
    scheduler: str | None = None,
    engine: str | None = None,
    progress: Callable[[int], None] | None = None,
) -> tuple[list[Episodes], int]:
    """Every variant's episodes ``0 .. episodes - 1`` of ``mission``, as one parallel batch.

    Keyed as :func:`safetykit.sim.simulate` keys them, so variant ``k`` is what
    ``simulate(spec, params=variants[k], seed=seed, episodes=episodes)`` runs; chunked as
    :func:`safetykit.sim.campaign.simulate_variants` does, through the one executor
    (:func:`safetykit.sim.campaign.run_variant_chunks`; ``scheduler``: a Dask cluster).
    Returns the per-variant episodes and the worker count used.
    """
    chunks, count = run_variant_chunks(variants, seed=seed, episodes=episodes, mission=mission,
                                       workers=workers, scheduler=scheduler, engine=engine,
                                       progress=progress)  # fmt: skip
    return [Episodes.of(p, c) for p, c in zip(variants, chunks, strict=True)], count
