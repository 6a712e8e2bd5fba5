"""The robot's site as the simulator sees it: one grid of solid cells, and the footprint.

:func:`sim_site` turns a spec's :class:`~safetykit.spec.site.Site` (the map's occupied and
unknown cells with the racks and walls drawn in, docs/sites.md) into a frozen
:class:`SimSite`. The simulator works in the *site frame*: the map frame shifted by the
map's origin, so the arena is ``[0, w] x [0, h]`` and the walled-rectangle code applies
unchanged (docs/simulator.md, "Sites"); :meth:`SimSite.to_map` shifts results back, and
every ``Trajectory`` of a result is in the map frame.

The kernels read one array, :attr:`SimSite.grid` (float, ``[row, column]``, row 0 at the
bottom): ``1.0`` for a solid cell, and for a free cell ``-lb``, where ``lb`` >= 0 is a lower
bound [m] of the distance from any point of the cell to the nearest solid cell:
``(edt - sqrt 2) res`` from scipy's Euclidean distance transform of the cell centres. Rays
march on it (:func:`safetykit.sim.grid.march_grid` stops at a value above 0); the clearance
uses ``lb`` to skip the exact scan of the solid squares when the robot is far from them
(:func:`safetykit.sim.kernels.body_clearance`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from safetykit.spec.footprint import outline_of
from safetykit.spec.site import Site, SiteMap


@dataclass(frozen=True, eq=False)
class SimSite:
    """The site in the site frame (the map frame less :attr:`origin`).

    Attributes
    ----------
    grid
        ``(rows, cols)`` float64: 1.0 solid (occupied, unknown, racks, walls), else minus a
        lower bound of the distance [m] from the cell to the nearest solid cell.
    resolution
        Cell side [m].
    origin
        Map-frame coordinates of the site frame's (0, 0) [m] (the map's origin).
    placement
        The blocked cells (solid or keep-out) in the site frame, for placing random
        obstacles (:meth:`~safetykit.spec.site.SiteMap.is_free`).
    """

    grid: np.ndarray
    resolution: float
    origin: tuple[float, float]
    placement: SiteMap

    @property
    def solid(self) -> np.ndarray:
        """Bool ``(rows, cols)``: the cells the sensors see and the robot can hit."""
        return self.grid > 0.0

    def to_map(self, xy: Any) -> np.ndarray:
        """Site-frame points ``(n, 2)`` in the map frame [m]."""
        return np.asarray(xy, dtype=float) + np.asarray(self.origin)

    def from_map(self, xy: Any) -> np.ndarray:
        """Map-frame points ``(n, 2)`` in the site frame [m]."""
        return np.asarray(xy, dtype=float) - np.asarray(self.origin)

    def is_free(self, x: np.ndarray, y: np.ndarray, clearance: np.ndarray) -> np.ndarray:
        """Whether the discs of radius ``clearance`` about site-frame points (x, y) lie in
        known free space, off keep-out areas (exact for discs against the cells)."""
        xy = np.column_stack([np.ravel(x), np.ravel(y)])
        radii = np.broadcast_to(np.asarray(clearance, dtype=float), xy.shape[:1])
        out = np.zeros(xy.shape[0], dtype=bool)
        for r in np.unique(radii):
            some = radii == r
            out[some] = self.placement.is_free(xy[some], float(r))
        return out


def sim_site(site: Site | None) -> SimSite | None:
    """The :class:`SimSite` of a spec's site (``spec.site``), None for a plain arena."""
    if site is None:
        return None
    grid_map = site.grid
    solid = grid_map.solid
    res = grid_map.resolution
    grid = solid_grid(solid, res)
    blank = np.zeros_like(solid)
    blank.flags.writeable = False
    blocked = np.ascontiguousarray(grid_map.blocked)
    blocked.flags.writeable = False
    placement = SiteMap(blocked, blank, blank, res, (0.0, 0.0), grid_map.source, grid_map.sha256)
    return SimSite(grid, res, grid_map.origin, placement)


def solid_grid(solid: np.ndarray, resolution: float) -> np.ndarray:
    """The kernels' grid (:attr:`SimSite.grid`) of a bool grid of solid cells: 1.0 where
    solid, else minus ``(edt - sqrt 2) resolution`` (at least 0), where ``edt`` is the
    distance in cells from the cell's centre to the nearest solid cell's centre (scipy's
    Euclidean distance transform): no point of the cell is nearer a solid cell than that."""
    from scipy.ndimage import distance_transform_edt

    if not np.any(solid):
        return np.full(solid.shape, -math.inf)
    centres = np.asarray(distance_transform_edt(~solid), dtype=float)
    grid = np.where(solid, 1.0, -np.maximum(centres - math.sqrt(2.0), 0.0) * resolution)
    return np.ascontiguousarray(grid, dtype=float)  # writeable: the kernel's one array type


def footprint_vertices(spec) -> np.ndarray | None:
    """``(n, 2)`` counter-clockwise vertices of a rectangle or polygon footprint in the robot
    frame [m] (no repeated first vertex); None for a disc."""
    from shapely.geometry.polygon import orient

    outline = outline_of(spec.body)
    if outline.polygon is None:
        return None
    ring = np.asarray(orient(outline.polygon, 1.0).exterior.coords, dtype=float)[:-1]
    return np.ascontiguousarray(ring)


def polygon_exit(vertices: np.ndarray, mx: float, my: float, angle: float) -> float:
    """Distance [m] from a mount along a beam to where it leaves the footprint polygon (0 for
    a beam leaving outward from a mount on the outline): readings less this are distances
    from the outline (the polygon's counterpart of :func:`safetykit.sim.params.exit_distance`).
    """
    import shapely

    polygon = shapely.Polygon(vertices)
    span = 4.0 * float(np.max(np.hypot(vertices[:, 0], vertices[:, 1]))) + 1.0
    end = (mx + span * math.cos(angle), my + span * math.sin(angle))
    beam = shapely.LineString([(mx, my), end])
    inside = beam.intersection(polygon)
    if inside.is_empty:
        return 0.0
    xy = shapely.get_coordinates(inside)
    return float(np.max(np.hypot(xy[:, 0] - mx, xy[:, 1] - my)))
