"""Sensitivity analysis: which sensors' errors matter, and how much.

- :mod:`~safetykit.sensitivity.factors`: the factors, their bounds, the model's evaluator,
  the design sizes and seed streams.
- :mod:`~safetykit.sensitivity.analysis`: the stage (:func:`analyse`); Sobol and Morris
  indices (the SALib user).
- :mod:`~safetykit.sensitivity.paired`: the paired-world simulator design and its surrogate
  indices (:mod:`~safetykit.sensitivity.surrogate`); :mod:`~safetykit.sensitivity.dose`: the
  dose-response curves and simulator margins.
- :mod:`~safetykit.sensitivity.faults`: single-fault campaigns on the simulator.
- :mod:`~safetykit.sensitivity.ranking`: local derivatives, agreement, the sensor ranking.
- :mod:`~safetykit.sensitivity.margins`: the model's margins per sensor.
- :mod:`~safetykit.sensitivity.sweep`: the fused-sigma sweep drawn in the report.
- :mod:`~safetykit.sensitivity.work`: the work each of these stages states.
"""

from safetykit.sensitivity.analysis import analyse
from safetykit.sensitivity.paired import paired_sensitivity
from safetykit.sensitivity.sweep import sigma_sweep

__all__ = ["analyse", "paired_sensitivity", "sigma_sweep"]
