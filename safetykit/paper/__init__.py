"""The paper study (``safetykit reproduce``): the paper's experiments, model against simulator.

- :mod:`~safetykit.paper.grid`: the experiment grid as data.
- :mod:`~safetykit.paper.texts`: the claims' wording and the reading decisions.
- :mod:`~safetykit.paper.results`: the frozen result types.
- :mod:`~safetykit.paper.calibration`: the sweep-constant fit and the variants' errors.
- :mod:`~safetykit.paper.claims`: the claims' verdicts and the Markdown summary.
- :mod:`~safetykit.paper.run`: the run itself, its CSV and its output files.
- :mod:`~safetykit.paper.figures`: the paper's figures redrawn, the validation PDF.
"""
