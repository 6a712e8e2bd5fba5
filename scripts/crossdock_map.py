"""Write the cross-dock robot's floor plan: robots/maps/crossdock_map.{pgm,yaml}.

A 24 x 16 m cross-dock hall at 0.05 m per cell (480 x 320 pixels, ROS map_server conventions:
254 free, 0 occupied, 205 unknown), drawn from rectangles so the map is reproducible, and
different from the warehouse example's (scripts/warehouse_map.py):

- outer walls 0.2 m thick;
- four loading docks along the north wall: door recesses 4.6 m wide (centres x = 5.5, 10.5,
  15.5 and 20.5 m) between 0.4 m dock bumpers (wall stubs) standing 1.0 m out of the north
  wall at x = 3, 8, 13, 18 and 23 m, with a staging area in front of them (y 10.0-14.8 m);
- a partition wall along y = 9.8-10.0 m between the staging area and the picking area, with
  one 2.4 m doorway at x = 10.8-13.2 m, and a dispatch office in its east corner behind the
  wall (x 20-23.8 m, y 10-13 m), not mapped (unknown);
- the picking area: two rack rows 1.0 m deep from x = 4 to 20 m, at y 2.6-3.6 m (row A) and
  y 6.6-7.6 m (row B), leaving a 2.4 m lane along the south wall (centre line y = 1.4 m), a
  3 m picking aisle between the rows (centre line y = 5.1 m) and a 2.2 m lane under the
  partition (centre line y = 8.7 m); row A has a 1.0 m picker's gap at x = 11.5-12.5 m, from
  the south lane into the aisle.

Every edge lies on a multiple of 0.1 m, so the planner's merged 2 x 2 cells (the map has more
than 150 000 cells, :func:`safetykit.sim.planner.grid_for`) show the walls where they are.

Run ``.venv/bin/python scripts/crossdock_map.py`` (``--check`` compares with the committed
files instead, exit 1 if they differ). docs/sites.md describes the example.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from map_tools import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    fill,
    map_yaml,
    pgm_bytes,
    walled_grid,
    write_or_check,
)

TARGET = Path(__file__).resolve().parent.parent / "robots" / "maps"
"""In a folder of its own: robots/*.yaml are robot specs, and a map YAML beside them would be
taken for one."""
WIDTH, HEIGHT, RESOLUTION = 24.0, 16.0, 0.05

WALL = 0.2
BUMPERS = (3.0, 8.0, 13.0, 18.0, 23.0)
"""Centre x of the dock bumpers either side of the door recesses [m]."""
BUMPER_WIDTH, BUMPER_DEPTH = 0.4, 1.0
PARTITION = (0.0, 9.8, WIDTH, 10.0)
"""The wall between the staging and picking areas: x_min, y_min, x_max, y_max [m]."""
DOORWAY = (10.8, 13.2)
"""x_min, x_max of the doorway in the partition [m]."""
OFFICE = (20.0, 10.0, WIDTH, 13.0)
"""The unmapped dispatch office: x_min, y_min, x_max, y_max [m], walled on its open sides."""
RACKS = ((4.0, 2.6, 20.0, 3.6), (4.0, 6.6, 20.0, 7.6))
"""Rack rows A and B: x_min, y_min, x_max, y_max [m]."""
PICKERS_GAP = (11.5, 12.5)
"""x_min, x_max of the picker's gap in rack row A [m]."""


def floor_plan() -> np.ndarray:
    """The map as image rows (row 0 at the top, the north wall), uint8."""
    grid = walled_grid(WIDTH, HEIGHT, WALL, RESOLUTION)  # row 0 = south, flipped at the end
    top = HEIGHT - WALL
    half = 0.5 * BUMPER_WIDTH
    for x in BUMPERS:
        fill(grid, (x - half, top - BUMPER_DEPTH, x + half, top), OCCUPIED, RESOLUTION)
    x0, y0, x1, y1 = PARTITION
    fill(grid, (x0, y0, DOORWAY[0], y1), OCCUPIED, RESOLUTION)
    fill(grid, (DOORWAY[1], y0, x1, y1), OCCUPIED, RESOLUTION)
    ox0, oy0, ox1, oy1 = OFFICE
    fill(grid, (ox0, oy0, ox1, oy1), OCCUPIED, RESOLUTION)
    fill(grid, (ox0 + WALL, oy0 + WALL, ox1 - WALL, oy1 - WALL), UNKNOWN, RESOLUTION)
    for x0, y0, x1, y1 in RACKS:
        fill(grid, (x0, y0, x1, y1), OCCUPIED, RESOLUTION)
    gx0, gx1 = PICKERS_GAP
    fill(grid, (gx0, RACKS[0][1], gx1, RACKS[0][3]), FREE, RESOLUTION)
    return np.flipud(grid)


def main(argv: list[str] | None = None) -> int:
    files = {
        TARGET / "crossdock_map.pgm": pgm_bytes(floor_plan()),
        TARGET / "crossdock_map.yaml": map_yaml(
            "crossdock_map.pgm", "the safetykit cross-dock example", RESOLUTION
        ),
    }
    return write_or_check(files, "scripts/crossdock_map.py", argv)


if __name__ == "__main__":
    sys.exit(main())
