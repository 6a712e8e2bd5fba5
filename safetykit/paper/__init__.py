"""The paper study (``safetykit reproduce``): the paper's experiments, model against simulator.

- :mod:`~safetykit.paper.grid`: the experiment grid as data.
- :mod:`~safetykit.paper.texts`: the claims' wording and the reading decisions.
- :mod:`~safetykit.paper.results`: the frozen result types.
- :mod:`~safetykit.paper.calibration`: the variants' errors, over
  :mod:`~safetykit.paper.calibration_fit` (the sweep-constant fit) and
  :mod:`~safetykit.paper.calibration_rows` (every variant's row at every grid point).
- :mod:`~safetykit.paper.claims`: the claims' verdicts and the Markdown summary, over
  :mod:`~safetykit.paper.claims_rules` (verdict words, rules) and
  :mod:`~safetykit.paper.claims_simulated` (the claims on simulated runs).
- :mod:`~safetykit.paper.run`: the run itself, its CSV and its output files.
- :mod:`~safetykit.paper.figures`: the validation PDF, over :mod:`~safetykit.paper.figures_plots`
  (the paper's figures redrawn).
"""
