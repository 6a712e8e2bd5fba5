"""The matplotlib setup every report figure shares: the rc settings, an Agg canvas without
pyplot, spec strings safe from mathtext, and the SVG ``data:`` URI a figure ends as.

Used by every ``figures_*`` module, by :mod:`safetykit.report.site_figure`, the rare-event
section and the paper's figures (all through :mod:`safetykit.report.figures`).
"""

from __future__ import annotations

import base64
import io
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from matplotlib.typing import RcKeyType


RC: dict[RcKeyType, Any] = {
    "svg.fonttype": "none",  # text stays text in the SVG
    "svg.hashsalt": "safetykit",  # stable element ids: the same report twice is identical
    "font.family": "DejaVu Sans",
    "font.size": 8,
    "axes.titlesize": 9,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "text.usetex": False,
}
"""matplotlib settings of every figure, applied in a ``rc_context`` (never globally)."""


class Figures:
    """pyplot's ``figure`` and ``subplots`` without pyplot: the Agg canvas, no global state."""

    @staticmethod
    def figure(figsize):
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=figsize)
        FigureCanvasAgg(fig)
        return fig

    @staticmethod
    def subplots(nrows: int = 1, ncols: int = 1, *, figsize, **kwargs):
        fig = Figures.figure(figsize)
        return fig, fig.subplots(nrows, ncols, **kwargs)


def _safe(text: str) -> str:
    """A spec string for matplotlib: ``$`` would start mathtext."""
    return str(text).replace("$", r"\$")


def svg_uri(svg: str | bytes) -> str:
    data = svg.encode("utf-8") if isinstance(svg, str) else svg
    return "data:image/svg+xml;base64," + base64.b64encode(data).decode("ascii")


def finish(fig) -> str:
    """A figure as an SVG ``data:`` URI (no creation date, so the same figure is identical)."""
    buffer = io.BytesIO()
    fig.savefig(buffer, format="svg", bbox_inches="tight", metadata={"Date": None})
    return svg_uri(buffer.getvalue())
