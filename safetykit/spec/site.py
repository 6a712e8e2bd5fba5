"""The robot's site: a ROS map_server occupancy grid, polygons on it, and the route checks.

A site is ``environment.map`` (a map_server YAML and its PGM/PNG image, read with Pillow),
``environment.polygons`` (racks, walls, keep-out areas; shapely) or both (docs/sites.md).
:func:`load_map` reads a map into a frozen :class:`SiteMap`: boolean grids indexed
``[row, column]`` with row 0 at the *bottom* (the image's last row; the map frame's y grows
with the row), cell ``(i, j)`` covering ``[x0 + j res, x0 + (j + 1) res] x [y0 + i res, ...]``
where ``(x0, y0)`` is the map's origin. :class:`Site` joins the map (or an empty grid over the
arena) and the polygons; its ``grid`` is the one occupancy grid the simulator marches rays on
(:meth:`SiteMap.march_arrays`). The missions are checked on the site at ``validate`` by
:func:`safetykit.spec.footprint.problems`; the map format is :mod:`safetykit.spec.mapfile`'s.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
import shapely
from shapely.geometry.base import BaseGeometry

from safetykit.errors import SpecError
from safetykit.spec.mapfile import MAX_MAP_CELLS, read_map

DEFAULT_RESOLUTION = 0.05
"""Cell size of the grid drawn over an arena for its polygons when there is no map [m]."""


@dataclass(frozen=True)
class SiteMap:
    """An occupancy grid in the map frame; row 0 is the bottom row (see the module docs).

    The three layers are made C-contiguous bool arrays and read-only on construction.
    """

    occupied: np.ndarray
    unknown: np.ndarray
    keep_out: np.ndarray
    resolution: float
    origin: tuple[float, float]
    source: str = "<grid>"
    sha256: str = ""
    """Digest of the map YAML and image bytes read (provenance; empty for a drawn grid)."""

    def __post_init__(self) -> None:
        for name in ("occupied", "unknown", "keep_out"):
            layer = np.ascontiguousarray(getattr(self, name), dtype=bool)
            layer.flags.writeable = False
            object.__setattr__(self, name, layer)
        object.__setattr__(self, "resolution", float(self.resolution))
        object.__setattr__(self, "origin", (float(self.origin[0]), float(self.origin[1])))

    @property
    def shape(self) -> tuple[int, int]:
        """(rows, columns)."""
        return self.occupied.shape  # type: ignore[return-value]

    @property
    def extent(self) -> tuple[float, float, float, float]:
        """(x_min, y_min, x_max, y_max) of the map [m]."""
        rows, cols = self.shape
        x0, y0 = self.origin
        return x0, y0, x0 + cols * self.resolution, y0 + rows * self.resolution

    @property
    def width_m(self) -> float:
        return self.shape[1] * self.resolution

    @property
    def height_m(self) -> float:
        return self.shape[0] * self.resolution

    @property
    def solid(self) -> np.ndarray:
        """Cells the sensors see and the robot can hit: occupied or unknown."""
        return self.occupied | self.unknown

    @property
    def blocked(self) -> np.ndarray:
        """Cells a route must avoid: solid or keep-out."""
        return self.solid | self.keep_out

    def cell_of(self, points: Any) -> tuple[np.ndarray, np.ndarray]:
        """(row, column) indices of the cells holding ``points`` (n, 2); may be out of range."""
        xy = np.atleast_2d(np.asarray(points, dtype=float))
        cols = np.floor((xy[:, 0] - self.origin[0]) / self.resolution).astype(np.int64)
        rows = np.floor((xy[:, 1] - self.origin[1]) / self.resolution).astype(np.int64)
        return rows, cols

    def is_free(self, points: Any, clearance: float = 0.0, chunk: int = 4096) -> np.ndarray:
        """Whether the disc of radius ``clearance`` [m] about each point lies in known free space.

        Exact for discs against the square cells: a point is free when no blocked cell (nor
        the outside of the map) is nearer than ``clearance``; with 0, when its own cell is
        free. Vectorised over points (n, 2); returns a bool array (n,).
        """
        xy = np.atleast_2d(np.asarray(points, dtype=float))
        # The distance transform settles most points: a point's distance to the nearest
        # blocked cell is within sqrt(2) cells of its cell's centre-to-centre distance. Only
        # the points in that band go through the exact stencil below.
        rows, cols = self.cell_of(xy)
        n_rows, n_cols = self.shape
        inside = (rows >= 0) & (rows < n_rows) & (cols >= 0) & (cols < n_cols)
        centres = self._centre_distance[rows.clip(-1, n_rows) + 1, cols.clip(-1, n_cols) + 1]
        res = self.resolution
        out = inside & ((centres - math.sqrt(2.0)) * res >= clearance)
        unsure = np.flatnonzero(inside & ~out & ((centres + math.sqrt(0.5)) * res >= clearance))
        reach = int(math.ceil(clearance / res)) + 1
        for first in range(0, len(unsure), chunk):
            some = unsure[first : first + chunk]
            out[some] = self._free_exact(xy[some], rows[some], cols[some], clearance, reach)
        return out

    @cached_property
    def _centre_distance(self) -> np.ndarray:
        """Distance [cells] from each cell's centre to the nearest blocked cell's centre, with
        a ring of blocked cells around the map (the outside); shape (rows + 2, cols + 2)."""
        from scipy.ndimage import distance_transform_edt

        padded = np.pad(self.blocked, 1, constant_values=True)
        return np.asarray(distance_transform_edt(~padded), dtype=float)

    def _free_exact(
        self, xy: np.ndarray, rows: np.ndarray, cols: np.ndarray, clearance: float, reach: int
    ) -> np.ndarray:
        """The exact disc test of points inside the map against the cells within ``reach``.

        Separable: a cell's nearest point to p is ``(dx, dy)`` away, dx from the column
        offset alone and dy from the row offset alone; the blocked window around each point
        comes from a view of the grid padded with blocked cells (the outside).
        """
        res, (x0, y0) = self.resolution, self.origin
        offsets = np.arange(-reach, reach + 1)
        left = x0 + (cols[:, None] + offsets[None, :]) * res
        bottom = y0 + (rows[:, None] + offsets[None, :]) * res
        dx = np.maximum(np.maximum(left - xy[:, :1], xy[:, :1] - (left + res)), 0.0)
        dy = np.maximum(np.maximum(bottom - xy[:, 1:], xy[:, 1:] - (bottom + res)), 0.0)
        near = dy[:, :, None] ** 2 + dx[:, None, :] ** 2 < clearance * clearance
        near[:, reach, reach] = True  # a point's own cell, even at clearance 0
        padded = np.pad(self.blocked, reach, constant_values=True)
        windows = np.lib.stride_tricks.sliding_window_view(padded, (2 * reach + 1,) * 2)
        return ~np.any(windows[rows, cols] & near, axis=(1, 2))

    def segment_is_free(self, a: Any, b: Any, clearance: float = 0.0) -> bool:
        """Whether no blocked cell (nor the map's edge) is nearer than ``clearance`` [m] to the
        segment a-b; with 0, whether the segment touches no blocked cell."""
        segment = shapely.LineString([tuple(map(float, a)), tuple(map(float, b))])
        distance = self.nearest_blocked(segment, clearance)[0]
        return distance > 0 if clearance == 0 else distance >= clearance

    def nearest_blocked(
        self, geometry: BaseGeometry, limit: float
    ) -> tuple[float, tuple[float, float] | None]:
        """Distance [m] from ``geometry`` to the nearest blocked cell or the map's edge, and
        where (a cell centre or a point of the edge); ``(inf, None)`` if nothing is within
        ``limit``."""
        x0, y0, x1, y1 = self.extent
        frame = shapely.box(x0, y0, x1, y1)
        if not frame.contains(geometry):
            outside = geometry.difference(frame).representative_point()
            return 0.0, (outside.x, outside.y)
        best, where = math.inf, None
        edge = shapely.distance(frame.exterior, geometry)
        if edge <= limit:
            nearest = shapely.shortest_line(frame.exterior, geometry).coords[0]
            best, where = float(edge), (nearest[0], nearest[1])
        rows, cols = self._window(geometry.bounds, limit)
        if rows.size:
            res = self.resolution
            left, bottom = x0 + cols * res, y0 + rows * res
            boxes = shapely.box(left, bottom, left + res, bottom + res)
            distances = shapely.distance(boxes, geometry)
            k = int(np.argmin(distances))
            if distances[k] < best and distances[k] <= limit:
                best, where = float(distances[k]), (left[k] + res / 2, bottom[k] + res / 2)
        return best, where

    def _window(self, bounds: tuple[float, ...], pad: float) -> tuple[np.ndarray, np.ndarray]:
        """Indices of the blocked cells within ``pad`` of a bounding box."""
        rows, cols = _cell_range(bounds, pad, self.shape, self.resolution, self.origin)
        found_rows, found_cols = np.nonzero(self.blocked[rows, cols])
        return found_rows + rows.start, found_cols + cols.start

    def march_arrays(self) -> tuple[np.ndarray, float, float, float]:
        """``(occ, resolution, origin_x, origin_y)`` for the simulator's ``march_grid``: occ is
        a C-contiguous uint8 (rows, columns) array, 1 where the cell is solid, row 0 at y0."""
        occ = np.ascontiguousarray(self.solid, dtype=np.uint8)
        return occ, self.resolution, self.origin[0], self.origin[1]

    def with_polygons(self, shapes: tuple[tuple[str, str, BaseGeometry], ...]) -> SiteMap:
        """This grid with polygons drawn in: racks and walls occupied, keep-out areas keep-out.

        A cell takes a polygon when they overlap with positive area (touching edges do not
        count), so the grid never shows less of an obstacle than the polygon is.
        """
        occupied, keep_out = self.occupied.copy(), self.keep_out.copy()
        for _, kind, polygon in shapes:
            layer = keep_out if kind == "keep_out" else occupied
            layer |= rasterise(polygon, self.shape, self.resolution, self.origin)
        return dataclasses.replace(self, occupied=occupied, keep_out=keep_out)


def rasterise(
    polygon: BaseGeometry,
    shape: tuple[int, int],
    resolution: float,
    origin: tuple[float, float],
) -> np.ndarray:
    """Bool grid (rows, columns) of the cells that overlap ``polygon`` with positive area."""
    mask = np.zeros(shape, dtype=bool)
    rows, cols = _cell_range(polygon.bounds, 0.0, shape, resolution, origin)
    if cols.stop <= cols.start or rows.stop <= rows.start:
        return mask
    row, col = np.mgrid[rows, cols]
    left, bottom = origin[0] + col * resolution, origin[1] + row * resolution
    boxes = shapely.box(left, bottom, left + resolution, bottom + resolution)
    shapely.prepare(polygon)
    mask[rows, cols] = shapely.intersects(polygon, boxes) & ~shapely.touches(polygon, boxes)
    return mask


def _cell_range(
    bounds: tuple[float, ...], pad: float, shape: tuple[int, int], res: float, origin: Any
) -> tuple[slice, slice]:
    """Rows and columns of the cells within ``pad`` of a bounding box, clipped to the grid."""
    x0, y0 = origin
    c0 = max(int(math.floor((bounds[0] - pad - x0) / res)), 0)
    c1 = min(int(math.ceil((bounds[2] + pad - x0) / res)), shape[1])
    r0 = max(int(math.floor((bounds[1] - pad - y0) / res)), 0)
    r1 = min(int(math.ceil((bounds[3] + pad - y0) / res)), shape[0])
    return slice(r0, r1), slice(c0, c1)


def empty_map(width: float, height: float, resolution: float = DEFAULT_RESOLUTION) -> SiteMap:
    """A free grid over the arena [0, width] x [0, height] (cells of at least ``resolution``,
    coarser for a large arena so that it has at most :data:`MAX_MAP_CELLS` cells)."""
    resolution = max(resolution, math.sqrt(width * height / MAX_MAP_CELLS))
    shape = (max(math.ceil(height / resolution), 1), max(math.ceil(width / resolution), 1))
    blank = np.zeros(shape, dtype=bool)
    return SiteMap(blank, blank, blank, resolution, (0.0, 0.0), "<arena>")


# ----------------------------------------------------------------------------- reading
def load_map(path: str | os.PathLike[str]) -> SiteMap:
    """Read a ROS map_server YAML and its image into a :class:`SiteMap`
    (:func:`safetykit.spec.mapfile.read_map`: every problem one :class:`SpecError`)."""
    g = read_map(path)
    blank = np.zeros_like(g.occupied)
    return SiteMap(g.occupied, g.unknown, blank, g.resolution, g.origin, g.source, g.sha256)


# ----------------------------------------------------------------------------- the site
@dataclass(frozen=True)
class Site:
    """The map (or an empty grid over the arena), the polygons, and their one grid."""

    map: SiteMap
    shapes: tuple[tuple[str, str, BaseGeometry], ...]
    grid: SiteMap

    @property
    def solids(self) -> tuple[tuple[str, BaseGeometry], ...]:
        """The racks and walls (sensed), by name."""
        return tuple((name, g) for name, kind, g in self.shapes if kind != "keep_out")


def resolve_map_path(name: str, spec_file: str) -> Path:
    """The map file ``name``, relative to the spec file's folder (to the current folder for a
    spec built from a mapping or text)."""
    path = Path(name)
    if path.is_absolute() or spec_file.startswith("<"):
        return path
    return Path(spec_file).parent / path


def build_site(environment: Any, spec_file: str, cached: SiteMap | None = None) -> Site | None:
    """The :class:`Site` of a validated environment, None without a map and polygons.

    ``cached`` is a map already read from the same file (a spec's variations reuse it).
    """
    if environment.map is None and not environment.polygons:
        return None
    if environment.map is not None:
        base = cached or load_map(resolve_map_path(environment.map, spec_file))
    else:
        base = empty_map(environment.arena.width, environment.arena.height)
    shapes = tuple((p.name, p.kind, shapely.Polygon(p.points)) for p in environment.polygons)
    return Site(map=base, shapes=shapes, grid=base.with_polygons(shapes))


def resolve_routes(data: Any, file: str, lines: Mapping[str, int]) -> Any:
    """The spec's data with each mission's ``route`` of station names turned into waypoints.

    Runs before validation (so a route mission validates and is simulated as the waypoint
    polyline it names); an unknown station, a route without stations or a route beside
    waypoints is a :class:`SpecError` at the route's key. Malformed routes and stations are
    left for the schema to name.
    """
    if not isinstance(data, Mapping) or not isinstance(data.get("missions"), list):
        return data
    environment = data.get("environment")
    stations = environment.get("stations") if isinstance(environment, Mapping) else None
    missions = []
    for i, mission in enumerate(data["missions"]):
        route = mission.get("route") if isinstance(mission, Mapping) else None
        if isinstance(route, list) and all(isinstance(name, str) for name in route):
            mission = {**mission, "waypoints": _stations(route, stations, i, file, lines)}
            given = data["missions"][i].get("waypoints")
            # A dumped spec (model_dump) carries both: its waypoints are the route's own.
            if given is not None and not _same_points(given, mission["waypoints"]):
                key = f"missions[{i}].route"
                message = "give exactly one of length, waypoints and route"
                raise SpecError(message, file=file, key=key, line=lines.get(key))
        missions.append(mission)
    return {**data, "missions": missions}


def _same_points(given: Any, resolved: list[Any]) -> bool:
    """Whether ``given`` waypoints are the ``resolved`` route's points, number for number."""
    try:
        a = np.asarray(given, dtype=float)
        b = np.asarray(resolved, dtype=float)
    except (TypeError, ValueError):
        return False
    return a.shape == b.shape and bool(np.array_equal(a, b))


def _stations(
    route: list[str], stations: Any, i: int, file: str, lines: Mapping[str, int]
) -> list[Any]:
    known = stations if isinstance(stations, Mapping) else {}
    for j, name in enumerate(route):
        if name not in known:
            key = f"missions[{i}].route[{j}]"
            hint = difflib.get_close_matches(name, [str(k) for k in known], n=1)
            message = (
                f"unknown station {name!r}" + (f" (did you mean {hint[0]!r}?)" if hint else "")
                if known
                else "a route needs environment.stations: {name: [x, y]}"
            )
            raise SpecError(message, file=file, key=key, line=lines.get(key))
    return [known[name] for name in route]
