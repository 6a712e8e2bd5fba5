"""Sensitivity analysis: which sensors' errors matter, and how much.

- :mod:`~safetykit.sensitivity.factors`: the factors, their bounds and the evaluators that
  map a design onto the model or the simulator; design sizes.
- :mod:`~safetykit.sensitivity.analysis`: Sobol and Morris indices, computed in
  :mod:`~safetykit.sensitivity.analysis_indices` (the only SALib user).
- :mod:`~safetykit.sensitivity.faults`: single-fault campaigns on the simulator.
- :mod:`~safetykit.sensitivity.ranking`: local derivatives, agreement, the sensor ranking.
- :mod:`~safetykit.sensitivity.sweep`: the fused-sigma sweep drawn in the report.
"""
