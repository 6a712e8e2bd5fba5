"""Reading a ROS map_server map: the YAML (resolution, origin, thresholds, negate, mode) and
its PGM/PNG image (Pillow), into bottom-up occupied / unknown grids (docs/sites.md).

Map format: occupancy p = (255 - pixel) / 255, or pixel / 255 with ``negate: 1``; occupied
when p > occupied_thresh, free when p < free_thresh, unknown between (``mode: trinary``, the
default, and ``scale``; ``raw`` reads p = pixel / 100). Colour pixels are averaged; a fully
transparent pixel is unknown. Row 0 of the grids is the image's *last* row (the map frame's
y grows with the row). :class:`safetykit.spec.site.SiteMap` wraps the result.
"""

from __future__ import annotations

import hashlib
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import Any

import numpy as np

from safetykit.errors import SpecError
from safetykit.files import FileRefused, read_capped
from safetykit.spec.fields import MAX_LENGTH, MIN_LENGTH
from safetykit.spec.yamlsafe import YamlError, parse_yaml

MAX_MAP_CELLS = 4096 * 4096
"""Largest map image [pixels]: 16.8 million cells (205 x 205 m at 5 cm); checked from the
image header before the pixels are decoded."""
MAX_MAP_BYTES = 64 << 20
"""Largest map image file [bytes] (64 MiB); the YAML is held to the spec's 1 MiB."""
MAP_DEFAULTS = {"negate": 0, "occupied_thresh": 0.65, "free_thresh": 0.196, "mode": "trinary"}
"""Values of the optional map YAML keys (those of ROS 2 nav2's map_server)."""
MAP_KEYS = ("image", "resolution", "origin", *MAP_DEFAULTS)
_FORMATS = ("PPM", "PNG")  # Pillow's names: PPM reads PGM too


@dataclass(frozen=True, eq=False)
class MapGrids:
    """A map as read: bool grids ``[row, column]`` with row 0 at the bottom, the cell size [m],
    the lower-left corner's position [m], the YAML's path and a digest of YAML and image."""

    occupied: np.ndarray
    unknown: np.ndarray
    resolution: float
    origin: tuple[float, float]
    source: str
    sha256: str


def _read_file(path: Path, cap: int, what: str) -> bytes:
    """The bytes of a regular file of at most ``cap`` bytes, or a :class:`SpecError`."""
    try:
        return read_capped(path, cap, what)
    except FileRefused as exc:
        raise SpecError(exc.reason, file=str(path)) from None


def read_map(path: str | os.PathLike[str]) -> MapGrids:
    """Read a ROS map_server YAML and its image into :class:`MapGrids`.

    Every problem is one :class:`SpecError` naming the map YAML (or the image), the key and
    the line: a missing or unreadable file, non-UTF-8 or hostile YAML, an unknown key, a
    resolution <= 0, thresholds outside [0, 1] or out of order, a rotated origin, a missing,
    unreadable or too large image (over :data:`MAX_MAP_CELLS` pixels).
    """
    path = Path(path)
    file = str(path)
    raw = _read_file(path, 1 << 20, "map file")
    try:
        parsed = parse_yaml(raw.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise SpecError(f"the map file is not UTF-8 text (byte {exc.start})", file=file) from None
    except YamlError as exc:
        raise SpecError(exc.message, file=file, key=exc.key or None, line=exc.line) from None
    fields = _map_fields(parsed.data, file, parsed.lines)
    image_path = Path(fields["image"])
    if not image_path.is_absolute():
        image_path = path.parent / image_path

    def error(message: str) -> SpecError:
        return SpecError(message, file=file, key="image", line=parsed.lines.get("image"))

    try:
        image_raw = _read_file(image_path, MAX_MAP_BYTES, "map image")
    except SpecError as exc:
        raise error(f"{exc.message}: {image_path}") from None
    pixels, alpha = _decode_image(image_raw, image_path.name, error)
    digest = hashlib.sha256(hashlib.sha256(raw).digest() + image_raw).hexdigest()
    occupied, unknown = occupancy(pixels, alpha, fields)
    rows, cols = occupied.shape
    x0, y0 = fields["origin"][:2]
    sides = (min(rows, cols) * fields["resolution"], max(rows, cols) * fields["resolution"])
    if not MIN_LENGTH <= sides[0] <= sides[1] <= MAX_LENGTH:
        raise SpecError(
            f"the map is {cols} x {rows} cells of {fields['resolution']:g} m: each side must "
            f"be from {MIN_LENGTH:g} m to {MAX_LENGTH:g} m",
            file=file,
            key="resolution",
            line=parsed.lines.get("resolution"),
        )
    origin = (float(x0), float(y0))
    return MapGrids(
        np.flipud(occupied), np.flipud(unknown), fields["resolution"], origin, file, digest
    )


def _map_fields(data: Any, file: str, lines: Mapping[str, int]) -> dict[str, Any]:
    """The map YAML's keys, checked, with the defaults filled in."""
    if not isinstance(data, Mapping):
        raise SpecError("the map file must be a mapping of keys to values", file=file, line=1)

    def fail(key: str, message: str) -> SpecError:
        return SpecError(message, file=file, key=key, line=lines.get(key))

    for key in data:
        if key not in MAP_KEYS:
            raise fail(key, f"unknown key (a map_server YAML has {', '.join(MAP_KEYS)})")
    for key in ("image", "resolution", "origin"):
        if key not in data:
            raise SpecError(f"the map file has no {key!r}", file=file, key=key, line=1)
    fields = {**MAP_DEFAULTS, **data}
    if not isinstance(fields["image"], str) or not fields["image"]:
        raise fail("image", "must be the image file's name")
    resolution = _number(fields, "resolution", fail)
    if not 0 < resolution <= 100:
        raise fail(
            "resolution",
            f"must be a cell size in metres, above 0 and at most 100 (got {resolution:g})",
        )
    origin = fields["origin"]
    if not isinstance(origin, list) or len(origin) not in (2, 3):
        raise fail("origin", "must be [x, y, yaw]: the pose of the lower-left pixel")
    origin = [_number({"origin": v}, "origin", fail) for v in origin]
    if any(abs(v) > MAX_LENGTH for v in origin[:2]):
        raise fail("origin", f"must be within {MAX_LENGTH:g} m of the map frame's origin")
    if len(origin) == 3 and origin[2] != 0:
        raise fail("origin", "a rotated map (yaw not 0) is not supported: rotate the image")
    if fields["negate"] not in (0, 1):  # True and False are 1 and 0
        raise fail("negate", "must be 0 or 1")
    occ, free = (_number(fields, k, fail) for k in ("occupied_thresh", "free_thresh"))
    for key, value in (("occupied_thresh", occ), ("free_thresh", free)):
        if not 0 <= value <= 1:
            raise fail(key, f"must be a probability in [0, 1] (got {value:g})")
    if not free < occ:
        raise fail("free_thresh", f"free_thresh {free:g} must be below occupied_thresh {occ:g}")
    if fields["mode"] not in ("trinary", "scale", "raw"):
        raise fail("mode", "must be trinary, scale or raw")
    return {
        **fields,
        "resolution": resolution,
        "origin": origin,
        "occupied_thresh": occ,
        "free_thresh": free,
        "negate": int(fields["negate"]),
    }


def _number(fields: Mapping[str, Any], key: str, fail: Any) -> float:
    value = fields[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise fail(key, f"must be a finite number (got {value!r})")
    return float(value)


def _decode_image(raw: bytes, name: str, error: Any) -> tuple[np.ndarray, np.ndarray | None]:
    """Grey levels (rows, columns) as floats in [0, 255] and the alpha channel, if any."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(BytesIO(raw), formats=_FORMATS) as image:
            cols, rows = image.size
            if cols * rows > MAX_MAP_CELLS:
                raise error(
                    f"the image {name} has {cols} x {rows} pixels, more than the "
                    f"{MAX_MAP_CELLS:,} a map may have"
                )
            grey: Image.Image = image
            if image.mode in ("1", "P"):
                grey = image.convert("RGBA" if "transparency" in image.info else "L")
            if grey.mode not in ("L", "LA", "RGB", "RGBA"):
                raise error(f"the image {name} has mode {grey.mode}: use 8-bit grey or colour")
            data = np.asarray(grey, dtype=float)
    except (UnidentifiedImageError, OSError, ValueError, Image.DecompressionBombError):
        raise error(f"cannot read {name} as a PGM or PNG image") from None
    if data.ndim == 2:
        return data, None
    alpha = data[..., -1] if data.shape[-1] in (2, 4) else None
    colours = data[..., :-1] if alpha is not None else data
    return colours.mean(axis=-1), alpha


def occupancy(
    pixels: np.ndarray, alpha: np.ndarray | None, fields: Mapping[str, Any]
) -> tuple[np.ndarray, np.ndarray]:
    """(occupied, unknown) bool grids of map_server pixels, in the image's row order."""
    if fields["mode"] == "raw":
        p = pixels / 100.0
        valid = pixels <= 100
    else:
        p = pixels / 255.0 if fields["negate"] else (255.0 - pixels) / 255.0
        valid = np.ones(pixels.shape, dtype=bool)
    if alpha is not None:
        valid &= alpha > 0
    occupied = valid & (p > fields["occupied_thresh"])
    free = valid & (p < fields["free_thresh"])
    return occupied, ~(occupied | free)
