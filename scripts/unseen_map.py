"""Write the unseen warehouse map: tests/data/unseen/unseen_map.{pgm,yaml}.

A second warehouse floor plan, not the one the shipped warehouse_amr was tuned on, for the
path-following controller's test on a map it has not seen (docs/simulator.md, "Route
planning"). A 20 x 12 m hall at 0.05 m per cell (400 x 240 pixels, ROS map_server
conventions: 254 free, 0 occupied), drawn from rectangles so the map is reproducible:

- outer walls 0.2 m thick;
- three racks 1.2 m deep along x, from x = 4 to 16 m, with 2.4 m aisles between them (centre
  lines y = 4.2 and 7.8 m), 1.6 m lanes along the south and north walls and 3.8 m staging
  areas at both ends;
- one wall stub (a building column's fire wall) 0.4 m wide at x = 9.8-10.2 m, standing 0.6 m
  out of the south rack's face into the first aisle (to y = 3.6 m): a robot of 0.58 m
  width on the aisle's centre line (its side at y = 4.2 - 0.29 = 3.91 m) passes it with
  0.31 m between its side and the stub.

Every edge lies on a multiple of 0.1 m, so the planner's 2 x 2 merged cells
(:func:`safetykit.sim.planner.grid_for`) show the racks and the stub where they are.
tests/data/unseen/unseen_amr.yaml drives warehouse_amr's body and sensors on it.

Run ``.venv/bin/python scripts/unseen_map.py`` (``--check`` compares with the committed
files instead, exit 1 if they differ).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from map_tools import OCCUPIED, fill, map_yaml, pgm_bytes, walled_grid, write_or_check

TARGET = Path(__file__).resolve().parent.parent / "tests" / "data" / "unseen"
WIDTH, HEIGHT, RESOLUTION = 20.0, 12.0, 0.05

WALL = 0.2
RACKS = ((4.0, 1.8, 16.0, 3.0), (4.0, 5.4, 16.0, 6.6), (4.0, 9.0, 16.0, 10.2))
"""x_min, y_min, x_max, y_max of each rack [m]: aisles 3.0-5.4 and 6.6-9.0 m (2.4 m)."""
STUB = (9.8, 3.0, 10.2, 3.6)
"""The wall stub on the first aisle's south side [m]: 0.6 m into the aisle, 0.6 m from its
centre line (y = 4.2 m)."""


def floor_plan() -> np.ndarray:
    """The map as image rows (row 0 at the top, the north wall), uint8."""
    grid = walled_grid(WIDTH, HEIGHT, WALL, RESOLUTION)  # row 0 = south, flipped at the end
    for box in (*RACKS, STUB):
        fill(grid, box, OCCUPIED, RESOLUTION)
    return np.flipud(grid)


def main(argv: list[str] | None = None) -> int:
    files = {
        TARGET / "unseen_map.pgm": pgm_bytes(floor_plan()),
        TARGET / "unseen_map.yaml": map_yaml(
            "unseen_map.pgm", "an unseen warehouse for the path_follow test", RESOLUTION
        ),
    }
    return write_or_check(files, "scripts/unseen_map.py", argv)


if __name__ == "__main__":
    sys.exit(main())
