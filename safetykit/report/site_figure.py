"""The report's site figure: sample episodes drawn on the robot's site map (docs/sites.md).

A spec with a site (``spec.site``: a ROS map_server map, polygons or both) gets this picture
in place of the walled arena of :func:`safetykit.report.figures.walled_arena_figure`: the
map's solid cells (occupied dark, unknown mid grey) as one small image in the map frame
(row 0 at the bottom, so ``origin="lower"``), max-pooled to at most :data:`MAX_MAP_PIXELS` on
its long side so that a one-cell wall survives; the racks and walls as filled polygons, the
keep-out areas hatched; the named stations; and per shown episode its random obstacles, the
planned route, the driven path, the red-zone entries and the robot's footprint at the start
pose (turned to the heading of the path's first move) so its size shows against the aisles.
Nothing is computed beyond the drawing's geometry.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from safetykit.report.figures import Figures, _downsample, _safe, finish

MAX_MAP_PIXELS = 400
"""Largest side, in pixels, of the map image drawn (the grid is max-pooled down to it)."""
FREE, UNKNOWN, OCCUPIED = 0, 1, 2
"""Cell codes of the drawn map image; max-pooling keeps the highest code of a block."""
MAP_COLOURS = ((1.0, 1.0, 1.0, 0.0), (0.62, 0.62, 0.62, 1.0), (0.16, 0.16, 0.16, 1.0))
"""Free (transparent), unknown (mid grey), occupied (dark), indexed by the codes above."""
PANEL_WIDTH = 7.0
"""Width of the figure [in]; the panels share it and take the map's aspect."""
MAX_PANEL_HEIGHT = 4.5
"""Tallest map drawn in one panel [in] (a tall site gets a narrower panel)."""
LEGEND_HEIGHT = 0.45
"""Room below the panels for the legend's two rows [in]."""
OBSTACLE: dict[str, Any] = {"fc": "#e8a33d", "ec": "#8a5a00", "lw": 0.5}
"""The episode's random obstacles, apart from the site's own solids."""


def pooled(grid: np.ndarray, limit: int = MAX_MAP_PIXELS) -> tuple[np.ndarray, int]:
    """``grid`` max-pooled in square blocks so that its long side is at most ``limit``.

    Returns the pooled array and the block side ``k`` (1: unchanged). A block takes the
    largest value of its cells, so a solid cell anywhere in a block keeps the block solid:
    a wall one cell thick stays visible however far the map is shrunk. The grid is padded
    with zeros (free) to whole blocks at its high-index edges.
    """
    grid = np.asarray(grid)
    k = max(1, math.ceil(max(grid.shape) / limit))
    if k == 1:
        return grid, 1
    rows, cols = (-(-n // k) * k for n in grid.shape)
    padded = np.zeros((rows, cols), dtype=grid.dtype)
    padded[: grid.shape[0], : grid.shape[1]] = grid
    return padded.reshape(rows // k, k, cols // k, k).max(axis=(1, 3)), k


def map_image(site_map: Any, limit: int = MAX_MAP_PIXELS) -> tuple[np.ndarray, tuple]:
    """The map's cell codes, pooled (:func:`pooled`), and their imshow ``extent``
    (left, right, bottom, top) [m] in the map frame, row 0 at the bottom."""
    codes = np.where(site_map.occupied, OCCUPIED, np.where(site_map.unknown, UNKNOWN, FREE))
    image, k = pooled(codes.astype(np.uint8), limit)
    x0, y0 = site_map.origin
    size = k * site_map.resolution
    return image, (x0, x0 + image.shape[1] * size, y0, y0 + image.shape[0] * size)


def start_heading(t: Any) -> float:
    """Heading [rad] of the path's first move (the first point apart from the start); of the
    first planned leg when the robot never moved."""
    xy = np.asarray(t.xy, dtype=float).reshape(-1, 2)
    moved = np.flatnonzero(np.hypot(*(xy - xy[0]).T) > 1e-9)
    if moved.size:
        dx, dy = xy[moved[0]] - xy[0]
    else:
        dx, dy = np.asarray(t.waypoints[1], float) - np.asarray(t.waypoints[0], float)
    return math.atan2(dy, dx)


def _outline(ax, geometry: Any, **style: Any) -> None:
    from matplotlib.patches import Polygon as Patch

    for part in getattr(geometry, "geoms", [geometry]):
        ax.add_patch(Patch(np.asarray(part.exterior.coords), closed=True, **style))


def _draw_site(ax, site: Any, stations: dict, image: np.ndarray, extent: tuple) -> None:
    """The parts of the picture every panel shares: map image, polygons, stations, edge."""
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Rectangle

    cmap = ListedColormap(MAP_COLOURS)
    ax.imshow(image, cmap=cmap, vmin=0, vmax=2, origin="lower", extent=extent,
              interpolation="none", zorder=0)  # fmt: skip
    for name, kind, polygon in site.shapes:
        if kind == "keep_out":
            _outline(ax, polygon, fill=False, ec="#c62828", hatch="////", lw=0.6, zorder=1)
            x, y = polygon.representative_point().coords[0]
            ax.text(x, y, _safe(name), fontsize=4.5, color="#c62828", ha="center", va="center")
        else:
            _outline(ax, polygon, fc="#424242", ec="#222", lw=0.5, zorder=1)
    for name, (x, y) in stations.items():
        ax.plot(x, y, "s", color="tab:purple", ms=2.0, zorder=3)
        ax.annotate(_safe(name), (x, y), xytext=(2, 2), textcoords="offset points",
                    fontsize=4.5, color="tab:purple", zorder=3)  # fmt: skip
    x0, y0, x1, y1 = site.grid.extent
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="#333", lw=1.2))


def _draw_episode(ax, t: Any, outline: Any, extent: tuple[float, ...]) -> None:
    """One episode on the site: its obstacles, route, path, footprint at the start, hits."""
    from matplotlib.patches import Circle, Rectangle

    from safetykit.spec.footprint import placed

    x0, y0, x1, y1 = extent
    for x, y, r in t.circles:
        if x0 <= x <= x1 and y0 <= y <= y1 and r > 0:
            ax.add_patch(Circle((x, y), r, **OBSTACLE, zorder=2))
    for bx0, by0, bx1, by1 in t.boxes:
        if x0 <= bx0 < bx1 <= x1 and y0 <= by0 < by1 <= y1:
            ax.add_patch(Rectangle((bx0, by0), bx1 - bx0, by1 - by0, **OBSTACLE, zorder=2))
    path = _downsample(t.xy)
    ax.plot(*t.waypoints.T, color="0.35", ls=":", lw=0.8, label="planned", zorder=3)
    ax.plot(path[:, 0], path[:, 1], color="tab:blue", lw=0.9, label="path", zorder=4)
    start = (float(t.start[0]), float(t.start[1]), start_heading(t))
    body = placed(outline, start)
    ax.plot(*t.goal, "*", color="tab:orange", ms=7, label="goal", zorder=5)
    _outline(ax, body, fc="#7fd17f", ec="tab:green", lw=0.8, zorder=6, label="footprint at start")
    hits = _downsample(t.collision_points, 200)
    if len(hits):
        ax.plot(hits[:, 0], hits[:, 1], "x", color="tab:red", ms=5, mew=1.3, label="collision",
                zorder=6)  # fmt: skip


def _legend_proxies(site: Any, image: np.ndarray, stations: dict, shown: list) -> dict:
    """Legend entries of the site's parts, only those the picture has."""
    from matplotlib.patches import Patch

    kinds = {kind for _, kind, _ in site.shapes}
    has = {
        "occupied": bool(np.any(image == OCCUPIED)),
        "unknown": bool(np.any(image == UNKNOWN)),
        "wall, rack": bool(kinds - {"keep_out"}),
        "keep-out": "keep_out" in kinds,
        "station": bool(stations),
        "obstacle": any(len(t.circles) or len(t.boxes) for t in shown),
    }
    proxies = {
        "occupied": Patch(fc=MAP_COLOURS[OCCUPIED], ec="none"),
        "unknown": Patch(fc=MAP_COLOURS[UNKNOWN], ec="none"),
        "wall, rack": Patch(fc="#424242", ec="#222", lw=0.5),
        "keep-out": Patch(fill=False, ec="#c62828", hatch="////", lw=0.6),
        "station": Patch(fc="tab:purple", ec="none"),
        "obstacle": Patch(**OBSTACLE),
    }
    return {label: proxy for label, proxy in proxies.items() if has[label]}


def site_figure(spec: Any, sim: Any) -> str:
    """Sample episodes of mission 0 on the spec's site, one panel each (sized to the map)."""
    from safetykit.spec.footprint import outline_of

    site = spec.site
    shown = [t for t in sim.trajectories if t.mission == 0][:4]
    image, extent = map_image(site.map)
    x0, y0, x1, y1 = site.grid.extent
    columns = 2 if len(shown) > 1 else 1
    rows = math.ceil(len(shown) / columns)
    aspect = min(max((y1 - y0) / (x1 - x0), 0.25), 2.0)
    panel = PANEL_WIDTH / columns
    height = min(0.85 * panel * aspect, MAX_PANEL_HEIGHT) + 0.7  # + title and axis labels
    size = (PANEL_WIDTH, rows * height + LEGEND_HEIGHT)
    fig, axes = Figures.subplots(rows, columns, figsize=size, squeeze=False)
    for ax in axes.flat[len(shown) :]:
        ax.set_visible(False)
    outline = outline_of(spec.body)
    stations = dict(spec.environment.stations)
    mx, my = 0.02 * (x1 - x0), 0.02 * (y1 - y0)
    for ax, t in zip(axes.flat, shown, strict=False):
        _draw_site(ax, site, stations, image, extent)
        _draw_episode(ax, t, outline, (x0, y0, x1, y1))
        outcome = "reached the goal" if t.success else "timed out"
        ax.set_title(f"episode {t.episode}: {outcome}, {len(t.collision_points)} collisions")
        ax.set(xlim=(x0 - mx, x1 + mx), ylim=(y0 - my, y1 + my), aspect="equal")
        ax.set(xlabel="x [m] (map frame)" if spec.environment.map else "x [m]", ylabel="y [m]")
        ax.grid(False)
    handles: dict[str, Any] = {}
    for ax in axes.flat[: len(shown)]:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, handle)
    handles.update(_legend_proxies(site, image, stations, shown))
    fig.legend(
        handles.values(), handles.keys(), loc="lower center", ncol=6, fontsize=6.5, frameon=False
    )
    fig.tight_layout(rect=(0, LEGEND_HEIGHT / size[1], 1, 1))
    return finish(fig)
