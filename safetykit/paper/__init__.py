"""The paper study (``safetykit reproduce``): the paper's experiments, model against simulator.

Built on safetykit's public API only; nothing in safetykit imports it. Its modules, each
importing only those above it in this list:

- :mod:`~safetykit.paper.grid`: the experiment grid as data, with the readings of the paper's
  ambiguities (:data:`~safetykit.paper.grid.DECISIONS`).
- :mod:`~safetykit.paper.results`: the frozen result types.
- :mod:`~safetykit.paper.claims`: the claims' wording, rules and verdicts.
- :mod:`~safetykit.paper.calibration`: every variant's rows, the sweep-constant fit, the
  variants' errors (:func:`~safetykit.paper.calibration.analyse`).
- :mod:`~safetykit.paper.run`: the run itself (:func:`run_validation`) and its CSV.
- :mod:`~safetykit.paper.modelgrid`: the model-validation grid, its fit and error tables.
- :mod:`~safetykit.paper.figures`: the validation PDF (the paper's figures redrawn).
- :mod:`~safetykit.paper.outputs`: the files a run writes (:func:`write_outputs`).
"""

from __future__ import annotations

from safetykit.paper.grid import paper_grid
from safetykit.paper.outputs import write_outputs
from safetykit.paper.run import FULL_EPISODES, QUICK_EPISODES, run_validation

__all__ = ["FULL_EPISODES", "QUICK_EPISODES", "paper_grid", "run_validation", "write_outputs"]
