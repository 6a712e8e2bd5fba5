"""The report's figures: the only module of safetykit that uses matplotlib.

Each figure is drawn from frozen results with the Agg backend, saved as SVG with its text kept
as text (``svg.fonttype: none``) and returned as a ``data:`` URI for an ``<img>``. Nothing is
computed here beyond the geometry of the drawing; spec strings are passed to matplotlib with
``$`` escaped so that they are never read as mathtext. Figures stay light: a few thousand
points at most (trajectories are downsampled by the simulator's recording and again here).

This module holds :func:`draw_figures`, which draws every figure a report lists; the drawing
is split by report section, and every name is importable from here as before:

- :mod:`~safetykit.report.figures_canvas`: the shared setup (:data:`RC`, :class:`Figures`,
  :func:`finish`, :func:`svg_uri`, ``_safe``);
- :mod:`~safetykit.report.figures_system`: the robot's top view and the correlation heatmap;
- :mod:`~safetykit.report.figures_analytic`: the fused-sigma curves and the model margins;
- :mod:`~safetykit.report.figures_simulation`: sample episodes in the arena, traversal times;
- :mod:`~safetykit.report.figures_sensitivity`: Sobol indices and Morris screening.
"""

from __future__ import annotations

from typing import Any

from safetykit.report.figures_analytic import CENTRED, SIM_STYLE, curves_figure, margins_figure
from safetykit.report.figures_canvas import RC, Figures, finish, svg_uri
from safetykit.report.figures_canvas import _safe as _safe
from safetykit.report.figures_sensitivity import morris_figure, sobol_figure
from safetykit.report.figures_simulation import (
    MAX_PATH_POINTS,
    arena_figure,
    times_figure,
    walled_arena_figure,
)
from safetykit.report.figures_simulation import _downsample as _downsample
from safetykit.report.figures_system import _body_and_zones as _body_and_zones
from safetykit.report.figures_system import correlation_figure, robot_figure

__all__ = [
    "CENTRED",
    "MAX_PATH_POINTS",
    "RC",
    "SIM_STYLE",
    "Figures",
    "arena_figure",
    "correlation_figure",
    "curves_figure",
    "draw_figures",
    "finish",
    "margins_figure",
    "morris_figure",
    "robot_figure",
    "sobol_figure",
    "svg_uri",
    "times_figure",
    "walled_arena_figure",
]


def draw_figures(assessment: Any, figures: dict[str, Any], argument: dict[str, Any]) -> dict:
    """Every figure listed in ``figures`` (the context's), as ``data:`` URIs keyed alike."""
    from safetykit.report.gsn import gsn_svg

    sweep = getattr(assessment, "sweep", None)
    drawers = {
        "gsn": lambda: svg_uri(gsn_svg(argument)),
        "robot": lambda: robot_figure(assessment.spec, assessment.ranking),
        "correlation": lambda: correlation_figure(sweep),
        "curves": lambda: curves_figure(sweep),
        "margins": lambda: margins_figure(assessment.margins),
        "arena": lambda: arena_figure(assessment.spec, assessment.simulation),
        "times": lambda: times_figure(assessment.simulation),
        "sobol": lambda: sobol_figure(assessment.sensitivity),
        "morris": lambda: morris_figure(assessment.sensitivity),
    }
    import matplotlib

    with matplotlib.rc_context(RC):
        return {key: drawers[key]() for key in figures}
