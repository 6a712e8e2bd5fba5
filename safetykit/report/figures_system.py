"""The figures of the system section: the robot's top view and the correlation heatmap."""

from __future__ import annotations

import math
from typing import Any

from safetykit.report.figures_canvas import Figures, _safe, finish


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

    from safetykit.spec.footprint import outline_of, zone_outline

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
                ax.text(
                    j, i, f"{matrix[i][j]:.2g}", ha="center", va="center", fontsize=6, color=colour
                )
    fig.colorbar(image, ax=ax, shrink=0.8, label="correlation")
    ax.set_title(f"smallest eigenvalue {sweep.correlation_min_eigenvalue:.3g}")
    return finish(fig)
