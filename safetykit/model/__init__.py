"""The closed-form traversal model (docs/model.md; paper Sec. III and IV-A), array in, array out.

Two variants from the paper: ``corrected`` (the default, errata E1-E9 fixed) and ``paper``
(the equations as printed); two beyond it: ``calibrated`` (the sweep constant fitted to the
simulator) and ``persistent`` (AR(1) sensor errors over the approach window,
:mod:`safetykit.model.persistence`). :func:`evaluate` broadcasts every input together and
never loops in Python, so the sensitivity analysis can evaluate ~1e6 points in one call.

Modules: :mod:`~safetykit.model.equations` (the equations, :func:`evaluate`, the validity
domain), :mod:`~safetykit.model.variants` (the variants, the calibrated sweep constant),
:mod:`~safetykit.model.derivatives` (local sensitivities, Eq. 7),
:mod:`~safetykit.model.fusion` (the fused sensor error, correlation matrices),
:mod:`~safetykit.model.persistence` (the persistent variant) and
:mod:`~safetykit.model.spec_level` (a spec's model).
"""

from safetykit.model.derivatives import local_sensitivities
from safetykit.model.equations import (
    ModelInputs,
    ModelOutputs,
    evaluate,
    p_miss_corrected,
    validity_reasons,
)
from safetykit.model.spec_level import (
    model_for_spec,
    model_inputs_for_spec,
    model_outputs_for_sigmas,
    simulator_only_warnings,
)
from safetykit.model.variants import (
    ALL_VARIANTS,
    CALIBRATED_SWEEP_CONSTANT,
    CALIBRATED_SWEEP_CONSTANT_SE,
    CALIBRATION_SIMULATOR_DIGEST,
    VARIANTS,
    sweep_constant,
)

__all__ = [
    "ALL_VARIANTS",
    "CALIBRATED_SWEEP_CONSTANT",
    "CALIBRATED_SWEEP_CONSTANT_SE",
    "CALIBRATION_SIMULATOR_DIGEST",
    "VARIANTS",
    "ModelInputs",
    "ModelOutputs",
    "evaluate",
    "local_sensitivities",
    "model_for_spec",
    "model_inputs_for_spec",
    "model_outputs_for_sigmas",
    "p_miss_corrected",
    "simulator_only_warnings",
    "sweep_constant",
    "validity_reasons",
]
