"""Write the warehouse robot's floor plan: robots/maps/warehouse_map.{pgm,yaml}.

A 30 x 20 m hall at 0.05 m per cell (600 x 400 pixels, ROS map_server conventions: 254 free,
0 occupied, 205 unknown), drawn from rectangles so the map is reproducible:

- outer walls 0.2 m thick;
- four rows of racks 1.2 m deep along x, from x = 6 to 24 m with a 2 m cross aisle at
  x = 14-16 m, leaving three 3 m aisles (centre lines y = 6.1, 10.3 and 14.5 m), a 3.2 m
  lane along the south wall (y = 1.8 m) and 5.8 m staging areas at both ends;
- an office in the north-west corner behind a wall, not mapped (unknown).

Run ``.venv/bin/python scripts/warehouse_map.py`` (``--check`` compares with the committed
files instead, exit 1 if they differ). docs/sites.md describes the example.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from map_tools import (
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
WIDTH, HEIGHT, RESOLUTION = 30.0, 20.0, 0.05

WALL = 0.2
RACK_ROWS = ((3.4, 4.6), (7.6, 8.8), (11.8, 13.0), (16.0, 17.2))
"""(y_min, y_max) of each rack row [m]."""
RACK_SPANS = ((6.0, 14.0), (16.0, 24.0))
"""(x_min, x_max) of the racks of each row, either side of the cross aisle [m]."""
OFFICE = (0.0, 17.5, 5.0, 20.0)
"""The unmapped office: x_min, y_min, x_max, y_max [m], walled on its open sides."""


def floor_plan() -> np.ndarray:
    """The map as image rows (row 0 at the top, the north wall), uint8."""
    grid = walled_grid(WIDTH, HEIGHT, WALL, RESOLUTION)  # row 0 = south, flipped at the end
    for y0, y1 in RACK_ROWS:
        for x0, x1 in RACK_SPANS:
            fill(grid, (x0, y0, x1, y1), OCCUPIED, RESOLUTION)
    ox0, oy0, ox1, oy1 = OFFICE
    fill(grid, (ox0, oy0, ox1, oy1), OCCUPIED, RESOLUTION)
    fill(grid, (ox0 + WALL, oy0 + WALL, ox1 - WALL, oy1 - WALL), UNKNOWN, RESOLUTION)
    return np.flipud(grid)


def main(argv: list[str] | None = None) -> int:
    files = {
        TARGET / "warehouse_map.pgm": pgm_bytes(floor_plan()),
        TARGET / "warehouse_map.yaml": map_yaml(
            "warehouse_map.pgm", "the safetykit warehouse example", RESOLUTION
        ),
    }
    return write_or_check(files, "scripts/warehouse_map.py", argv)


if __name__ == "__main__":
    sys.exit(main())
