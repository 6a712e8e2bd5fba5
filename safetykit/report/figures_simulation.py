"""The figures of the simulation section: sample episodes in the arena, traversal times."""

from __future__ import annotations

import math
from typing import Any

from safetykit.report.figures_canvas import Figures, finish

MAX_PATH_POINTS = 400
"""Largest number of points drawn per trajectory."""


def _downsample(xy, limit: int = MAX_PATH_POINTS):
    import numpy as np

    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(xy) <= limit:
        return xy
    keep = np.unique(np.linspace(0, len(xy) - 1, limit).round().astype(int))
    return xy[keep]


def arena_figure(spec: Any, sim: Any) -> str:
    """Sample episodes of mission 0: on the site map when the spec has one
    (:func:`safetykit.report.site_figure.site_figure`), else in the walled arena."""
    if getattr(spec, "site", None) is not None:
        from safetykit.report.site_figure import site_figure

        return site_figure(spec, sim)
    return walled_arena_figure(spec, sim)


def walled_arena_figure(spec: Any, sim: Any) -> str:
    """Sample episodes of mission 0, one panel each (every episode draws its own world)."""
    from matplotlib.patches import Circle, Rectangle

    shown = [t for t in sim.trajectories if t.mission == 0][:4]
    width, height = spec.environment.arena.width, spec.environment.arena.height
    columns = 2 if len(shown) > 1 else 1
    rows = math.ceil(len(shown) / columns)
    fig, axes = Figures.subplots(rows, columns, figsize=(7.0, 3.3 * rows), squeeze=False)
    for ax in axes.flat[len(shown) :]:
        ax.set_visible(False)
    for ax, t in zip(axes.flat, shown, strict=False):
        ax.add_patch(Rectangle((0, 0), width, height, fill=False, ec="#333", lw=1.5))
        for x, y, r in t.circles:
            if 0 <= x <= width and 0 <= y <= height and r > 0:
                ax.add_patch(Circle((x, y), r, fc="#9e9e9e", ec="#555", lw=0.5))
        for x0, y0, x1, y1 in t.boxes:
            if 0 <= x0 < x1 <= width and 0 <= y0 < y1 <= height:
                ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fc="#9e9e9e", ec="#555", lw=0.5))
        path = _downsample(t.xy)
        ax.plot(path[:, 0], path[:, 1], color="tab:blue", lw=1.0, label="path")
        ax.plot(*t.waypoints.T, color="0.5", ls=":", lw=0.8, label="planned")
        ax.plot(*t.start, "o", color="tab:green", ms=5, label="start")
        ax.plot(*t.goal, "*", color="tab:orange", ms=9, label="goal")
        hits = _downsample(t.collision_points, 200)
        if len(hits):
            ax.plot(hits[:, 0], hits[:, 1], "x", color="tab:red", ms=6, mew=1.5, label="collision")
        outcome = "reached the goal" if t.success else "timed out"
        ax.set_title(f"episode {t.episode}: {outcome}, {len(t.collision_points)} collisions")
        ax.set(xlim=(-0.02 * width, 1.02 * width), ylim=(-0.02 * height, 1.02 * height))
        ax.set(aspect="equal", xlabel="x [m]", ylabel="y [m]")
    handles: dict[str, Any] = {}
    for ax in axes.flat[: len(shown)]:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, handle)
    fig.legend(
        handles.values(), handles.keys(), loc="lower center", ncol=5, fontsize=7, frameon=False
    )
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return finish(fig)


def times_figure(sim: Any) -> str:
    """Histogram of the traversal times of mission 0 (successful and timed-out episodes)."""
    import numpy as np

    mission = sim.missions[0]
    times = np.asarray(mission.times_s, dtype=float)
    success = np.asarray(mission.success, dtype=bool)
    fig, ax = Figures.subplots(figsize=(5.6, 2.6))
    bins = np.histogram_bin_edges(times[np.isfinite(times)], bins=40)
    ax.hist(times[success], bins=bins, color="tab:blue", label="reached the goal")
    if (~success).any():
        ax.hist(times[~success], bins=bins, color="tab:red", label="timed out")
    if mission.time_mean_s is not None:
        ax.axvline(mission.time_mean_s, color="k", ls="--", lw=1, label="mean (successful)")
    ax.set_xlabel("traversal time [s]")
    ax.set_ylabel("episodes")
    ax.legend(fontsize=7)
    return finish(fig)
