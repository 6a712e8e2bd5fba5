"""The model's variants and the ``calibrated`` variant's fitted sweep constant (docs/model.md).

The names of the variants an assessment compares, every variant, the sweep constant ``c`` of
each (:func:`sweep_constant`) and the calibration record: the fitted constant, its standard
error and the digest of the simulator it was fitted on. Re-fit and edit the constants here
when the simulator changes (docs/paper-validation.md); :mod:`safetykit.model` re-exports them.
"""

from __future__ import annotations

import numpy as np

VARIANTS = ("corrected", "paper")
"""The two variants of docs/model.md, the pair an assessment compares."""
CALIBRATED_SWEEP_CONSTANT = 0.967
"""Sweep constant c of the ``calibrated`` variant [-]: ``corrected`` with c in place of pi in
Eq. 3, 5 and 6, ``D = 1 - c mu_O R (R + b_Y Pr(miss))`` (docs/model.md E2). Fitted to safetykit's
simulator (source digest :data:`CALIBRATION_SIMULATOR_DIGEST`) over the paper's whole experiment
grid by the full run of ``safetykit reproduce`` (docs/paper-validation.md). One constant is an
average there (chi^2/dof about 200; Exp. I alone gives 0.84, Exp. II 0.87, Exp. III 7.1), so
the study reports the one-constant family as rejected; the variant stays for comparison. It
moves with the simulator (earlier simulator versions gave 0.615, 1.07 and 1.45): re-fit it when
the simulator changes."""
CALIBRATED_SWEEP_CONSTANT_SE = 0.28
"""Standard error of :data:`CALIBRATED_SWEEP_CONSTANT` (inflated by sqrt(chi^2/dof)) [-]."""
CALIBRATION_SIMULATOR_DIGEST = "93c1a03ebed1"
""":func:`safetykit.sim.behaviour_digest` (the outcomes of a fixed reference batch) of the
simulator that :data:`CALIBRATED_SWEEP_CONSTANT` was fitted on; a test fails when today's simulator
differs. The fit was made when the digest hashed the simulator's source (``eea4fba9b5db``);
the episodes have stayed bit-identical since, so this is the same simulator's new digest."""
ALL_VARIANTS = (*VARIANTS, "calibrated", "persistent")
"""Every variant; ``persistent`` (:mod:`safetykit.model.persistence`) is the fourth."""


def check_variant(variant: str) -> None:
    if variant not in ALL_VARIANTS:
        raise ValueError(f"unknown model variant {variant!r}; use one of {ALL_VARIANTS}")


def sweep_constant(variant: str) -> float:
    """The constant c of ``D = 1 - c mu_O R (R + b_Y Pr(miss))`` [-] (docs/model.md E1, E2).

    pi for ``corrected``, 1 for ``paper`` (Eq. 5 as printed), the fitted
    :data:`CALIBRATED_SWEEP_CONSTANT` for ``calibrated``.
    """
    check_variant(variant)
    constants = {"corrected": np.pi, "paper": 1.0, "persistent": np.pi}
    return constants.get(variant, CALIBRATED_SWEEP_CONSTANT)
