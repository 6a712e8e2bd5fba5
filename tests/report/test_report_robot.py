"""The robot figure draws the body as its footprint (docs/sites.md), not always as a disc."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from matplotlib.patches import Circle, Polygon  # noqa: E402

from safetykit import load_spec  # noqa: E402
from safetykit.report.figures import _body_and_zones, robot_figure  # noqa: E402


def test_a_rectangle_footprint_is_drawn_as_its_outline_with_offset_zones():
    spec = load_spec("warehouse_amr")  # 0.89 x 0.58 m, red 0.05 m, yellow 0.6 m
    fig, ax = plt.subplots()
    view, forward = _body_and_zones(ax, spec)
    patches = ax.patches
    assert all(isinstance(p, Polygon) for p in patches) and len(patches) == 3
    body = np.asarray(patches[-1].get_xy())
    assert body[:, 0].min() == pytest.approx(-0.445) and body[:, 0].max() == pytest.approx(0.445)
    assert body[:, 1].min() == pytest.approx(-0.29) and body[:, 1].max() == pytest.approx(0.29)
    # The yellow zone is the outline buffered by r_Y: it reaches 0.445 + 0.6 m ahead.
    yellow = np.asarray(patches[0].get_xy())
    assert yellow[:, 0].max() == pytest.approx(1.045, abs=1e-9)
    assert yellow[:, 1].max() == pytest.approx(0.89, abs=1e-9)
    assert view == pytest.approx(1.7 * 1.045) and forward == pytest.approx(0.445)
    plt.close(fig)


def test_a_disc_body_keeps_its_circles():
    spec = load_spec("khepera3")  # radius 0.064 m, red 0.026 m, yellow 0.086 m
    fig, ax = plt.subplots()
    view, forward = _body_and_zones(ax, spec)
    radii = sorted(p.get_radius() for p in ax.patches if isinstance(p, Circle))
    assert radii == pytest.approx([0.064, 0.090, 0.150])
    assert view == pytest.approx(1.7 * 0.150) and forward == pytest.approx(0.064)
    plt.close(fig)
    assert robot_figure(spec, None).startswith("data:image/svg+xml")
