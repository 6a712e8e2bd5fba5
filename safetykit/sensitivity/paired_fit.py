"""The paired design's outputs: per-point means, their noise and the surrogate's indices
(docs/sensitivity-paired.md).

:func:`point_noise` gives each per-point mean's noise alone and after removing the worlds'
common effect; :func:`fit_output` fits the surrogate (with its halving check) to an output
that varies (:func:`not_informative`). :mod:`safetykit.sensitivity.paired` runs the design.
"""

from __future__ import annotations

import inspect
from types import SimpleNamespace

import numpy as np

from safetykit.results.paired import OUTPUTS, PairedOutput

MIN_DIFFERING = 10
"""An output needs this many (and 1 %) points off its most common value to be fitted."""
FITTED = ("min_clearance_m", "collisions", "success_rate", "time_s")
"""Outputs the surrogate is fitted to (``timeout_rate`` is ``1 - success_rate``)."""


def point_noise(per_episode: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(noise_var, paired_noise_var)``, each ``(points,)``, of per-point means of
    ``per_episode`` ``(points, episodes)``.

    ``noise_var`` is each point's per-episode variance over the episodes; ``paired`` first
    subtracts each episode's mean over the points (a world's effect common to every point,
    which adds no variance between points), scaled by ``P / (P - 1)`` for that mean.
    """
    points, episodes = per_episode.shape
    if episodes < 2:
        nan = np.full(points, np.nan)
        return nan, nan
    naive = per_episode.var(axis=1, ddof=1) / episodes
    centred = per_episode - per_episode.mean(axis=0, keepdims=True)
    scale = points / (points - 1) if points > 1 else 1.0
    return naive, centred.var(axis=1, ddof=1) * scale / episodes


def not_informative(y: np.ndarray) -> str:
    """Why the per-point means ``y`` cannot give indices, or ``""``."""
    if np.ptp(y) <= 1e-9 * max(float(np.max(np.abs(y))), 1e-300):
        return f"constant ({float(y[0]):.4g}) over the design: no indices"
    values, counts = np.unique(y, return_counts=True)
    differ = y.size - int(counts.max())
    if differ < max(MIN_DIFFERING, 0.01 * y.size):
        return (
            f"only {differ} of {y.size} points differ from the most common value "
            f"{values[np.argmax(counts)]:.4g} (rare events): no indices"
        )
    return ""


def fit_output(name, X, per_episode, names, *, seed, resamples, conf_level) -> PairedOutput:
    """One output: per-point means and noise, and (if it varies) the surrogate's indices
    and the halving check, fitted against the paired noise."""
    unit, group, _ = OUTPUTS[name]
    means = per_episode.mean(axis=1)
    naive, paired = point_noise(per_episode)
    if name not in FITTED:
        return PairedOutput(name, unit, group, means, naive, paired, False, note="1 - success_rate")
    if reason := not_informative(means):
        return PairedOutput(name, unit, group, means, naive, paired, False, note=reason)
    from safetykit.sensitivity.surrogate import fit_indices, halving_check

    fit_seed, half_seed = (int(s) for s in seed.generate_state(2))
    # The surrogate is fitted against the pooled paired noise: per-point variances from a
    # few dozen episodes are too noisy to weight by (and 0 for an all-success point).
    points, episodes = per_episode.shape
    pooled = np.full(points, float(np.mean(paired)))
    options: dict = {"resamples": resamples, "conf_level": conf_level}
    if "noise_dof" in inspect.signature(fit_indices).parameters:
        options["noise_dof"] = (points - 1) * (episodes - 1)
    try:
        indices = fit_indices(X, means, pooled, list(names), seed=fit_seed, **options)
    except ValueError as exc:  # too few points for the factors: no indices, never converged
        reason = f"surrogate not fitted: {exc}"
        failed = SimpleNamespace(converged=False, note=reason)
        return PairedOutput(name, unit, group, means, naive, paired, True, None, failed, reason)
    check = halving_check(X, means, pooled, list(names), seed=half_seed, full=indices, **options)
    # The rankings' convergence is the check on the sensor shares (PairedSensitivity.
    # share_convergence); a single factor's move is a diagnostic.
    note = "" if check.converged else f"per-factor halving check: {check.note}"
    return PairedOutput(name, unit, group, means, naive, paired, True, indices, check, note)
