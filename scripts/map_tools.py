"""What the map scripts share (scripts/warehouse_map.py, crossdock_map.py, unseen_map.py):
the ROS map_server cell values, the walled empty grid, filling world boxes into it, the PGM
bytes, the map YAML, and the write-or-check command line. Imported as a sibling module: the
scripts run from this folder.
"""

from __future__ import annotations

import argparse
import sys
from io import BytesIO
from pathlib import Path

import numpy as np
from PIL import Image

#: map_server's trinary pixel values: free, occupied, unknown.
FREE, OCCUPIED, UNKNOWN = 254, 0, 205


def fill(grid: np.ndarray, box: tuple[float, float, float, float], value: int, res: float) -> None:
    """Set the cells of a world box (x0, y0, x1, y1) [m] at ``res`` m per cell; grid row 0 is
    y = 0 (bottom)."""
    x0, y0, x1, y1 = (round(v / res) for v in box)
    grid[y0:y1, x0:x1] = value


def walled_grid(width: float, height: float, wall: float, res: float) -> np.ndarray:
    """A free ``width`` x ``height`` [m] floor at ``res`` m per cell inside walls ``wall`` m
    thick, uint8; grid row 0 is y = 0 (the south wall: flip it for image rows)."""
    grid = np.full((round(height / res), round(width / res)), FREE, dtype=np.uint8)
    for box in ((0, 0, width, wall), (0, height - wall, width, height)):
        fill(grid, box, OCCUPIED, res)
    for box in ((0, 0, wall, height), (width - wall, 0, width, height)):
        fill(grid, box, OCCUPIED, res)
    return grid


def map_yaml(image: str, what: str, res: float) -> bytes:
    """The map_server YAML of ``image`` (a trinary PGM beside it, origin at the map's lower
    left corner), headed by what the map is and the script that writes it."""
    script = Path(image).stem
    return (
        f"# ROS map_server map of {what} (scripts/{script}.py).\n"
        f"image: {image}\n"
        f"resolution: {res}\n"
        "origin: [0.0, 0.0, 0.0]\n"
        "negate: 0\n"
        "occupied_thresh: 0.65\n"
        "free_thresh: 0.196\n"
        "mode: trinary\n"
    ).encode()


def pgm_bytes(image: np.ndarray) -> bytes:
    """The binary PGM (P5) of uint8 image rows (row 0 at the top), as Pillow writes it."""
    out = BytesIO()
    Image.fromarray(image, mode="L").save(out, format="PPM")
    return out.getvalue()


def write_or_check(files: dict[Path, bytes], script: str, argv: list[str] | None) -> int:
    """Write ``files``, or with ``--check`` compare them only (exit 1 naming each stale one)."""
    parser = argparse.ArgumentParser(description=f"write the map files of {script}")
    parser.add_argument("--check", action="store_true", help="compare only; exit 1 if stale")
    args = parser.parse_args(argv)
    if args.check:
        stale = [p for p, data in files.items() if not p.exists() or p.read_bytes() != data]
        for path in stale:
            print(f"{path} is out of date: run {script}", file=sys.stderr)
        return 1 if stale else 0
    for path, data in files.items():
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data)
        print(f"wrote {path}")
    return 0
