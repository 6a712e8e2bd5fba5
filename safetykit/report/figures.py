"""The report's figures: the only module of safetykit's report that uses matplotlib.

Each figure is drawn from frozen results with the Agg backend, saved as SVG with its text kept
as text (``svg.fonttype: none``) and returned as a ``data:`` URI for an ``<img>``. Nothing is
computed here beyond the geometry of the drawing; spec strings are passed to matplotlib with
``$`` escaped so that they are never read as mathtext. Figures stay light: a few thousand
points at most (trajectories are downsampled by the simulator's recording and again here).

:func:`draw_figures` draws every figure a report lists: the robot's top view and the
correlation heatmap, the fused-sigma curves and the model margins, sample episodes in the
walled arena or on the site map (docs/sites.md), the traversal times, the Sobol indices and
the Morris screening; :func:`rare_figure` draws the rare-event levels. The paper's figures use
the same setup (:data:`RC`, :class:`Figures`, :func:`finish`).

A spec with a site (``spec.site``: a ROS map_server map, polygons or both) gets
:func:`site_figure` in place of the walled arena: the map image (:func:`map_image`), the racks
and walls filled, the keep-out areas hatched, the named stations, and per shown episode its
obstacles, route, path, red-zone entries and the robot's footprint at the start pose (turned
to the heading of the path's first move) so its size shows against the aisles.
"""

from __future__ import annotations

import base64
import io
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from safetykit.report.gsn import gsn_svg
from safetykit.report.text import morris_results, output_label, sobol_results
from safetykit.spec.footprint import outline_of, placed, zone_outline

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
CENTRED = {"ha": "center", "va": "center"}
OFFSET = {"textcoords": "offset points"}  # annotations placed xytext points from their anchor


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


def _criticality_colours(ranking):
    """Sensor name -> colour by ranking score (blue low, red high), and the scale's pieces."""
    from matplotlib import colors

    entries = () if ranking is None else ranking.headline
    scores = {r.sensor: float(r.score) for r in entries}
    top = max(scores.values(), default=0.0)
    norm = colors.Normalize(0.0, top if top > 0 else 1.0)
    cmap = colors.LinearSegmentedColormap.from_list("crit", ["#4c78a8", "#f2a541", "#c62828"])
    return {n: cmap(norm(v)) for n, v in scores.items()}, norm, cmap


def _beam(ax, sensor, length: float, colour) -> None:
    """One sensor's rays (at most 7 drawn per beam) and, for a field of view, its wedge."""
    from matplotlib.patches import Wedge

    mount, heading = (sensor.x, sensor.y), sensor.heading_deg
    angles = [heading]
    if sensor.fov_deg > 0:
        half = sensor.fov_deg / 2
        ax.add_patch(
            Wedge(mount, length, heading - half, heading + half, fc=colour, alpha=0.15, ec="none")
        )
        n = min(sensor.rays, 7)
        angles = [heading - half + sensor.fov_deg * k / max(n - 1, 1) for k in range(n)]
    for angle in angles:
        rad = math.radians(angle)
        end = (mount[0] + length * math.cos(rad), mount[1] + length * math.sin(rad))
        ax.plot([mount[0], end[0]], [mount[1], end[1]], color=colour, lw=1.1)
    ax.plot(*mount, "o", color=colour, ms=4, mec="#222", mew=0.5)


def robot_figure(spec: Any, ranking: Any) -> str:
    """Top view of the robot: body (its footprint), zones, sensor mounts and rays, by
    criticality."""
    from matplotlib import cm

    radius, red, yellow = spec.body.radius, spec.zones.red, spec.zones.yellow
    fig, ax = Figures.subplots(figsize=(4.6, 4.0))
    view, forward = _body_and_zones(ax, spec)
    ax.annotate("", (forward * 0.9, 0), (0, 0), arrowprops={"arrowstyle": "->", "lw": 1.2})
    colours, norm, cmap = _criticality_colours(ranking)
    cut = False
    placed: list[tuple[float, float]] = []
    label_r = radius + yellow + 0.3 * max(view - radius - yellow, 0.0)  # outside the yellow zone
    for sensor in spec.sensors:
        colour = colours.get(sensor.name, "tab:blue")
        reach = max(0.0, view - math.hypot(sensor.x, sensor.y))
        cut = cut or sensor.range > reach
        _beam(ax, sensor, min(sensor.range, reach), colour)
        rad = math.radians(sensor.heading_deg)
        x, y = label_r * math.cos(rad), label_r * math.sin(rad)
        while any(abs(x - px) < 0.3 * view and abs(y - py) < 0.07 * view for px, py in placed):
            y -= 0.08 * view  # sensors sharing a heading: stack their labels
        placed.append((x, y))
        box = {"boxstyle": "round,pad=0.15", "fc": "white", "ec": colour, "lw": 0.6}
        ax.annotate(_safe(sensor.name), (x, y), ha="center", va="center", fontsize=6.5, bbox=box)
    if colours:
        bar = fig.colorbar(cm.ScalarMappable(norm=norm, cmap=cmap), ax=ax, shrink=0.8)
        bar.set_label("criticality score (ranking)")
    title = "rays cut at the frame edge" if cut else "rays to full range"
    ax.set(
        xlim=(-view, view),
        ylim=(-view, view),
        aspect="equal",
        xlabel="x forward [m]",
        ylabel="y left [m]",
        title=f"red zone {red:g} m, yellow zone {yellow:g} m; {title}",
    )
    return finish(fig)


_ZONE_STYLE = (
    ("yellow", {"fc": "#fff4c2", "ec": "#d4a600", "ls": "--", "lw": 1}),
    ("red", {"fc": "#ffd0d0", "ec": "#c62828", "ls": "--", "lw": 1}),
)
_BODY_STYLE = {"fc": "#d9d9d9", "ec": "#333", "lw": 1.2}


def _body_and_zones(ax: Any, spec: Any) -> tuple[float, float]:
    """Draw the body and its zones (offsets of the outline: discs for a disc body, the
    outline buffered by r_Y and r_R for a rectangle or polygon, docs/sites.md); return the
    half-width of the view and how far the body reaches along +x (the heading arrow)."""
    from matplotlib.patches import Circle
    from matplotlib.patches import Polygon as Patch

    radius, zones = spec.body.radius, {"red": spec.zones.red, "yellow": spec.zones.yellow}
    outline = outline_of(spec.body)
    if outline.is_disc:
        for name, style in _ZONE_STYLE:
            ax.add_patch(Circle((0, 0), radius + zones[name], **style))
        ax.add_patch(Circle((0, 0), radius, **_BODY_STYLE))
        return 1.7 * (radius + zones["yellow"]), radius
    shapes = {name: zone_outline(outline, zones[name]) for name, _ in _ZONE_STYLE}
    for name, style in _ZONE_STYLE:
        ax.add_patch(Patch(list(shapes[name].exterior.coords), closed=True, **style))
    body = outline.shape()
    ax.add_patch(Patch(list(body.exterior.coords), closed=True, **_BODY_STYLE))
    x0, y0, x1, y1 = shapes["yellow"].bounds
    return 1.7 * max(abs(x0), abs(y0), abs(x1), abs(y1)), float(body.bounds[2])


def correlation_figure(sweep: Any) -> str:
    """Heatmap of the sensor-error correlation matrix (as used by the pipeline)."""
    matrix = [list(row) for row in sweep.correlation]
    names = [_safe(n) for n in sweep.sensor_names]
    n = len(names)
    size = min(4.2, 1.4 + 0.3 * n)
    fig, ax = Figures.subplots(figsize=(size + 0.8, size))
    image = ax.imshow(matrix, cmap="RdBu_r", vmin=-1, vmax=1)
    ax.set_xticks(range(n), names, rotation=90 if n > 4 else 0, fontsize=7)
    ax.set_yticks(range(n), names, fontsize=7)
    ax.grid(False)
    if n <= 12:
        for i in range(n):
            for j in range(n):
                colour = "white" if abs(matrix[i][j]) > 0.6 else "black"
                ax.text(j, i, f"{matrix[i][j]:.2g}", **CENTRED, fontsize=6, color=colour)
    fig.colorbar(image, ax=ax, shrink=0.8, label="correlation")
    ax.set_title(f"smallest eigenvalue {sweep.correlation_min_eigenvalue:.3g}")
    return finish(fig)


SIM_STYLE = {"fmt": "o", "ms": 4, "color": "tab:red", "capsize": 3}


def _nan(values) -> list[float]:
    return [math.nan if v is None else float(v) for v in values]


def curves_figure(sweep: Any) -> str:
    """E[T] and E[CC] against the fused sigma: model curves, simulator means with 95 % CIs."""
    fig, axes = Figures.subplots(1, 2, figsize=(7.2, 3.1))
    grid = list(sweep.fused_sigma_m)
    panels = (
        ("expected_time_s", "sim_time_mean_s", "sim_time_ci95", "E[T] [s]"),
        ("expected_collisions", "sim_collisions_mean", "sim_collisions_ci95", "E[CC] [-]"),
    )
    for ax, (model_key, sim_key, ci_key, label) in zip(axes, panels, strict=True):
        # One mission (the simulated one): other missions' E[T] would only rescale the axis.
        index = sweep.sim_mission or 0
        mission = sweep.missions[index]
        model = getattr(mission, model_key)
        legend = f"model ({sweep.variant}), mission {index} ({mission.length_m:g} m)"
        ax.plot(grid, _nan(model), lw=1.8, color="tab:blue", label=legend)
        if all(v is None for v in model):
            note = "outside the model's\nvalidity domain"
            ax.text(0.5, 0.5, note, **CENTRED, color="#c62828", transform=ax.transAxes)
        means, cis = getattr(mission, sim_key), getattr(mission, ci_key)
        if means is not None:  # a point where no episode succeeded has no mean time
            shown = [j for j, m in enumerate(means) if m is not None and cis[j] is not None]
            low = [means[j] - cis[j][0] for j in shown]
            high = [cis[j][1] - means[j] for j in shown]
            xs, ys = [sweep.sim_fused_sigma_m[j] for j in shown], [means[j] for j in shown]
            ax.errorbar(xs, ys, yerr=[low, high], **SIM_STYLE, label="simulator mean, 95 % CI")
        ax.axvline(sweep.yellow_band_m, color="#d4a600", ls="--", lw=1, label="yellow band b_Y")
        ax.axvline(sweep.spec_fused_sigma_m, color="k", ls=":", lw=1, label="this spec")
        ax.set(xlabel="fused sigma [m]", ylabel=label)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return finish(fig)


def margins_figure(margins: Any) -> str:
    """Per sensor, the model margin of sigma and of bias against the nominal (docs/margins.md).

    A bar is the margin; a margin beyond the searched range is a hatched bar to that range
    marked ">"; the black tick is the sensor's nominal value.
    """
    names = [_safe(m.sensor) for m in margins.model]
    n = len(names)
    fig, axes = Figures.subplots(1, 2, figsize=(7.2, 0.9 + 0.28 * n), sharey=True)
    panels = (("sigma_max_m", "sigma_nominal_m", "sigma"), ("bias_max_m", "bias_nominal_m", "bias"))
    for ax, (key, nominal_key, label) in zip(axes, panels, strict=True):
        for y, m in enumerate(margins.model):
            value = getattr(m, key)
            if value is None and margins.criteria:
                ax.barh(y, m.searched_to_m, color="none", edgecolor="tab:green", hatch="//", lw=0.8)
                ax.text(m.searched_to_m, y, " >", va="center", fontsize=7, color="tab:green")
            elif value is not None:
                ax.barh(y, value, color="tab:blue", alpha=0.8)
            ax.plot([getattr(m, nominal_key)] * 2, [y - 0.4, y + 0.4], color="k", lw=1.5)
        ax.set_yticks(range(n), names, fontsize=7)
        ax.set_xlabel(f"{label} [m]")
        ax.set_title(f"largest {label} at which every model criterion passes")
        ax.set_xlim(left=0)
    axes[0].invert_yaxis()  # shared: once for both panels, the first sensor on top
    fig.tight_layout()
    return finish(fig)


MAX_PATH_POINTS = 400
"""Largest number of points drawn per trajectory."""


def _downsample(xy, limit: int = MAX_PATH_POINTS):
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    if len(xy) <= limit:
        return xy
    keep = np.unique(np.linspace(0, len(xy) - 1, limit).round().astype(int))
    return xy[keep]


def _episode_title(ax, t: Any) -> None:
    outcome = "reached the goal" if t.success else "timed out"
    ax.set_title(f"episode {t.episode}: {outcome}, {len(t.collision_points)} collisions")


def _shared_handles(axes, count: int) -> dict[str, Any]:
    """The legend of the first ``count`` panels: each label once, with its first handle."""
    handles: dict[str, Any] = {}
    for ax in axes.flat[:count]:
        for handle, label in zip(*ax.get_legend_handles_labels(), strict=True):
            handles.setdefault(label, handle)
    return handles


def arena_figure(spec: Any, sim: Any) -> str:
    """Sample episodes of mission 0: on the site map when the spec has one
    (:func:`site_figure`), else in the walled arena."""
    if getattr(spec, "site", None) is not None:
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
        _episode_title(ax, t)
        ax.set(xlim=(-0.02 * width, 1.02 * width), ylim=(-0.02 * height, 1.02 * height))
        ax.set(aspect="equal", xlabel="x [m]", ylabel="y [m]")
    handles = _shared_handles(axes, len(shown))
    fig.legend(
        handles.values(), handles.keys(), loc="lower center", ncol=5, fontsize=7, frameon=False
    )
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return finish(fig)


def times_figure(sim: Any) -> str:
    """Histogram of the traversal times of mission 0 (successful and timed-out episodes)."""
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
    ax.set(xlabel="traversal time [s]", ylabel="episodes")
    ax.legend(fontsize=7)
    return finish(fig)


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
STATION_LABEL: dict[str, Any] = {"fontsize": 4.5, "color": "tab:purple", "zorder": 3}
SOLID: dict[str, Any] = {"fc": "#424242", "ec": "#222", "lw": 0.5}
"""The site's walls and racks; keep-out areas are hatched outlines."""
KEEP_OUT: dict[str, Any] = {"fill": False, "ec": "#c62828", "hatch": "////", "lw": 0.6}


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

    image_style = {"vmin": 0, "vmax": 2, "origin": "lower", "interpolation": "none", "zorder": 0}
    ax.imshow(image, cmap=ListedColormap(MAP_COLOURS), extent=extent, **image_style)
    for name, kind, polygon in site.shapes:
        if kind == "keep_out":
            _outline(ax, polygon, **KEEP_OUT, zorder=1)
            x, y = polygon.representative_point().coords[0]
            ax.text(x, y, _safe(name), fontsize=4.5, color="#c62828", ha="center", va="center")
        else:
            _outline(ax, polygon, **SOLID, zorder=1)
    for name, (x, y) in stations.items():
        ax.plot(x, y, "s", color="tab:purple", ms=2.0, zorder=3)
        ax.annotate(_safe(name), (x, y), xytext=(2, 2), **OFFSET, **STATION_LABEL)
    x0, y0, x1, y1 = site.grid.extent
    ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, ec="#333", lw=1.2))


def _draw_episode(ax, t: Any, outline: Any, extent: tuple[float, ...]) -> None:
    """One episode on the site: its obstacles, route, path, footprint at the start, hits."""
    from matplotlib.patches import Circle, Rectangle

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
        ax.plot(
            hits[:, 0], hits[:, 1], "x", color="tab:red", ms=5, mew=1.3, label="collision", zorder=6
        )


def _legend_proxies(site: Any, image: np.ndarray, stations: dict, shown: list) -> dict:
    """Legend entries of the site's parts, only those the picture has."""
    from matplotlib.patches import Patch

    kinds = {kind for _, kind, _ in site.shapes}
    entries = (
        ("occupied", np.any(image == OCCUPIED), {"fc": MAP_COLOURS[OCCUPIED], "ec": "none"}),
        ("unknown", np.any(image == UNKNOWN), {"fc": MAP_COLOURS[UNKNOWN], "ec": "none"}),
        ("wall, rack", kinds - {"keep_out"}, SOLID),
        ("keep-out", "keep_out" in kinds, KEEP_OUT),
        ("station", stations, {"fc": "tab:purple", "ec": "none"}),
        ("obstacle", any(len(t.circles) or len(t.boxes) for t in shown), OBSTACLE),
    )
    return {label: Patch(**style) for label, present, style in entries if present}


def site_figure(spec: Any, sim: Any) -> str:
    """Sample episodes of mission 0 on the spec's site, one panel each (sized to the map)."""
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
        _episode_title(ax, t)
        ax.set(xlim=(x0 - mx, x1 + mx), ylim=(y0 - my, y1 + my), aspect="equal")
        ax.set(xlabel="x [m] (map frame)" if spec.environment.map else "x [m]", ylabel="y [m]")
        ax.grid(False)
    handles = _shared_handles(axes, len(shown))
    handles.update(_legend_proxies(site, image, stations, shown))
    fig.legend(
        handles.values(), handles.keys(), loc="lower center", ncol=6, fontsize=6.5, frameon=False
    )
    fig.tight_layout(rect=(0, LEGEND_HEIGHT / size[1], 1, 1))
    return finish(fig)


def _panels(count: int, height_each: float, width: float = 7.2, sharey: bool = False):
    columns = min(3, count)
    rows = math.ceil(count / columns)
    fig, axes = Figures.subplots(
        rows, columns, figsize=(width, height_each * rows), squeeze=False, sharey=sharey
    )
    for ax in axes.flat[count:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:count])


def _none0(value) -> float:
    return 0.0 if value is None else float(value)


def sobol_figure(sens: Any) -> str:
    """Horizontal S1 / ST bars with their bootstrap CI whiskers, one panel per output."""
    # The model's own analysis and the simulator's; the like-for-like model run is tabled.
    panels = [
        (label, result, name)
        for label, result in sobol_results(sens)
        if result is not sens.model_like_sim
        for name, out in result.outputs.items()
        if out.informative
    ][:6]
    factors = max((len(r.factors) for _, r, _ in panels), default=1)
    same = len({r.factors for _, r, _ in panels}) <= 1  # one factor list: label it once
    fig, axes = _panels(max(1, len(panels)), 0.9 + 0.2 * factors, sharey=same)
    for ax, (label, result, name) in zip(axes, panels, strict=False):
        indices = [result.outputs[name].indices[f] for f in result.factors]
        ys = list(range(len(result.factors)))
        s1 = [_none0(idx.S1) for idx in indices]
        for shift, key, colour in ((-0.2, "S1", "tab:blue"), (0.2, "ST", "tab:orange")):
            ax.barh(
                [y + shift for y in ys],
                [_none0(getattr(idx, key)) for idx in indices],
                0.4,
                xerr=[_none0(getattr(idx, f"{key}_conf")) for idx in indices],
                color=colour,
                label=key,
                error_kw={"lw": 0.8, "capsize": 2},
            )
        ax.set_yticks(ys, [_safe(f) for f in result.factors], fontsize=6.5)
        if not same or ax is axes[0]:
            ax.invert_yaxis()
        ax.set_xlim(min(0.0, min(s1) - 0.05), 1.05)
        ax.set_title(_safe(f"{output_label(name)} ({label})"), fontsize=7.5)
        ax.set_xlabel("index [-]")
    if panels:
        axes[0].legend(fontsize=6.5, loc="lower right")
    fig.tight_layout()
    return finish(fig)


def morris_figure(sens: Any) -> str:
    """Morris mu* against sigma, one panel per output, the leading factors labelled."""
    panels = [
        (label, result, name)
        for label, result in morris_results(sens)
        for name in result.outputs
        if result.informative.get(name, True)
    ][:6]
    fig, axes = _panels(max(1, len(panels)), 2.4)
    for ax, (label, result, name) in zip(axes, panels, strict=False):
        stats = result.outputs[name]
        mu = [_none0(stats[f].mu_star) for f in result.factors]
        sigma = [_none0(stats[f].sigma) for f in result.factors]
        ax.scatter(mu, sigma, s=14, color="tab:purple", zorder=3)
        top = sorted(range(len(mu)), key=lambda i: -mu[i])[:3]
        for i in top:
            ax.annotate(
                _safe(result.factors[i]), (mu[i], sigma[i]), fontsize=6, xytext=(3, 3), **OFFSET
            )
        peak = max(mu + sigma + [1e-12])
        ax.plot([0, peak], [0, peak], color="0.6", lw=0.8, ls="--", label="sigma = mu*")
        ax.set_title(_safe(f"{output_label(name)} ({label})"), fontsize=7.5)
        ax.set(xlabel="mu*", ylabel="sigma")
    if panels:
        axes[0].legend(fontsize=6.5, loc="upper left")
    fig.tight_layout()
    return finish(fig)


def rare_figure(results: Any) -> str:
    """Level by level: the threshold ``b_j`` [m of clearance above r_R] and the running
    probability ``P(g <= b_j)``, one line per mission, as an SVG ``data:`` URI."""
    import matplotlib

    with matplotlib.rc_context(RC):
        fig, (left, right) = Figures.subplots(1, 2, figsize=(7.2, 2.4))
        for r in results:
            levels = [rec.level for rec in r.result.levels]
            label = f"mission {r.mission + 1}"
            left.plot(levels, [rec.threshold for rec in r.result.levels], "o-", label=label)
            right.semilogy(levels, [rec.probability for rec in r.result.levels], "o-", label=label)
            right.semilogy(
                levels,
                [rec.conditional_probability for rec in r.result.levels],
                "x:",
                color=right.lines[-1].get_color(),
                alpha=0.6,
            )
        from matplotlib.ticker import MaxNLocator

        for ax in (left, right):
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        left.axhline(0.0, color="tab:red", lw=0.8)
        left.set(xlabel="level", ylabel="threshold b [m]")
        left.set_title("threshold on min clearance - r_R (0: collision)")
        right.set(xlabel="level", ylabel="probability")
        right.set_title("P(g <= b) (o) and conditional P per level (x)")
        left.legend(fontsize=7)
        fig.tight_layout()
        return finish(fig)


def draw_figures(assessment: Any, figures: dict[str, Any], argument: dict[str, Any]) -> dict:
    """Every figure listed in ``figures`` (the context's), as ``data:`` URIs keyed alike."""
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
