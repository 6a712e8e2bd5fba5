"""Site maps, polygons, polygon footprints, braking and route checks (docs/sites.md)."""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely
import yaml
from PIL import Image

from safetykit.cli import main
from safetykit.errors import SpecError
from safetykit.spec import builtin_robots, load_spec, mapfile
from safetykit.spec import site as sites
from safetykit.spec.footprint import (
    Outline,
    braking_distance,
    footprint_clearance,
    outline_of,
    protective_band,
    reaction_cycles,
)
from safetykit.spec.sensors import ADDONS

ROOT = Path(__file__).resolve().parents[2]
WAREHOUSE = ROOT / "robots" / "warehouse_amr.yaml"

# A 4 x 3 test image (image row 0 is the top): 0 = black (p = 1, occupied), 254 = white
# (p = 0.004, free), 100 (p = 0.608: between the thresholds, unknown).
PIXELS = np.array([[254, 254, 254, 0], [254, 100, 254, 254], [0, 254, 254, 254]], dtype=np.uint8)
MAP = {
    "image": "test.pgm",
    "resolution": 0.5,
    "origin": [1.0, 2.0, 0.0],
    "negate": 0,
    "occupied_thresh": 0.65,
    "free_thresh": 0.196,
}


def write_map(folder: Path, pixels=PIXELS, name="test", **changes) -> Path:
    Image.fromarray(pixels, mode="L").save(folder / f"{name}.pgm")
    fields = {**MAP, "image": f"{name}.pgm", **changes}
    path = folder / f"{name}.yaml"
    path.write_text(yaml.safe_dump({k: v for k, v in fields.items() if v is not None}))
    return path


# ----------------------------------------------------------------------------- map_server
def test_trinary_map_puts_known_pixels_at_known_world_points(tmp_path):
    grid = sites.load_map(write_map(tmp_path))
    assert grid.shape == (3, 4) and grid.extent == (1.0, 2.0, 3.0, 3.5)
    # Image row 0 is the top of the map: its pixel (0, 3) is grid row 2, the cell
    # [2.5, 3.0] x [3.0, 3.5]; the black pixel (2, 0) is the bottom-left cell at the origin.
    assert np.argwhere(grid.occupied).tolist() == [[0, 0], [2, 3]]
    assert np.argwhere(grid.unknown).tolist() == [[1, 1]]
    centres = [[2.75, 3.25], [1.25, 2.25], [1.75, 2.75], [2.25, 2.75]]
    assert grid.is_free(centres).tolist() == [False, False, False, True]
    rows, cols = grid.cell_of([[2.75, 3.25]])
    assert (rows[0], cols[0]) == (2, 3)


def test_negate_inverts_the_occupancy(tmp_path):
    grid = sites.load_map(write_map(tmp_path, negate=1))
    # p = pixel / 255: white (254) is occupied, black (0) free, 100 (p = 0.39) unknown.
    assert np.count_nonzero(grid.occupied) == 9 and not grid.occupied[0, 0]
    assert grid.unknown[1, 1]


def test_raw_mode_reads_percent_and_beyond_100_is_unknown(tmp_path):
    pixels = np.array([[0, 100], [50, 255]], dtype=np.uint8)  # top row: free, occupied
    grid = sites.load_map(write_map(tmp_path, pixels, mode="raw"))
    assert grid.occupied.tolist() == [[False, False], [False, True]]
    # 50 % is between the thresholds, 255 is beyond 100 %: both unknown.
    assert grid.unknown.tolist() == [[True, True], [False, False]]


def test_colour_png_is_averaged_and_transparent_pixels_are_unknown(tmp_path):
    rgba = np.full((2, 2, 4), 254, dtype=np.uint8)
    rgba[..., 3] = 255
    rgba[0, 0, 3] = 0  # transparent, top left
    rgba[1, 1, :3] = (0, 0, 60)  # mean 20: p = 0.92, occupied (bottom right)
    rgba[0, 1, :3] = (254, 254, 0)  # mean 169: p = 0.34, unknown (top right)
    Image.fromarray(rgba, mode="RGBA").save(tmp_path / "c.png")
    grid = sites.load_map(write_map(tmp_path, name="c", image="c.png"))
    assert grid.occupied.tolist() == [[False, True], [False, False]]
    assert grid.unknown.tolist() == [[False, False], [True, True]]


def test_thresholds_are_strict_as_map_server(tmp_path):
    # p = (255 - 89) / 255 = 0.651 > 0.65: occupied; 90 gives p = 0.647: unknown.
    pixels = np.array([[89, 90]], dtype=np.uint8)
    grid = sites.load_map(write_map(tmp_path, pixels))
    assert grid.occupied.tolist() == [[True, False]] and grid.unknown.tolist() == [[False, True]]


def _bad_maps(folder: Path):
    yield "resolution 0", write_map(folder, resolution=0), "resolution"
    yield "resolution < 0", write_map(folder, resolution=-0.05), "resolution"
    yield "thresholds", write_map(folder, free_thresh=0.7), "free_thresh"
    yield "threshold > 1", write_map(folder, occupied_thresh=1.5), "occupied_thresh"
    yield "rotated", write_map(folder, origin=[0, 0, 0.5]), "origin"
    yield "unknown key", write_map(folder, occupied_tresh=0.6), "occupied_tresh"
    yield "no image key", write_map(folder, image=None), "image"
    missing = write_map(folder, name="gone")
    (folder / "gone.pgm").unlink()
    yield "missing image", missing, "image"
    broken = write_map(folder, name="broken")
    (folder / "broken.pgm").write_text("not an image")
    yield "unreadable image", broken, "image"
    yield "special image", write_map(folder, image="/dev/null"), "image"
    latin = folder / "latin.yaml"
    latin.write_bytes(b"image: caf\xe9.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    yield "non-UTF-8", latin, None


@pytest.mark.parametrize(
    "case",
    [
        "resolution 0",
        "resolution < 0",
        "thresholds",
        "threshold > 1",
        "rotated",
        "unknown key",
        "no image key",
        "missing image",
        "unreadable image",
        "special image",
        "non-UTF-8",
    ],
)
def test_each_bad_map_is_one_spec_error_with_file_and_key(tmp_path, case):
    path, key = next((p, k) for name, p, k in _bad_maps(tmp_path) if name == case)
    with pytest.raises(SpecError) as caught:
        sites.load_map(path)
    assert caught.value.file == str(path) and caught.value.key == key
    if key is not None:
        assert caught.value.line is not None


def test_the_map_digest_covers_the_image(tmp_path):
    first = sites.load_map(write_map(tmp_path))
    assert first.sha256 == sites.load_map(write_map(tmp_path)).sha256
    changed = PIXELS.copy()
    changed[0, 0] = 0  # one pixel: the YAML is the same, the digest is not
    assert sites.load_map(write_map(tmp_path, changed)).sha256 != first.sha256


def test_an_image_over_the_size_cap_is_refused_before_decoding(tmp_path, monkeypatch):
    monkeypatch.setattr(mapfile, "MAX_MAP_CELLS", 11)  # the test image has 12 pixels
    with pytest.raises(SpecError, match="more than the 11") as caught:
        sites.load_map(write_map(tmp_path))
    assert caught.value.key == "image"


def test_a_missing_map_file_names_the_spec_key(tmp_path):
    data = yaml.safe_load(WAREHOUSE.read_text())
    data["environment"]["map"] = "nowhere.yaml"
    spec_file = tmp_path / "robot.yaml"
    spec_file.write_text(yaml.safe_dump(data))
    with pytest.raises(SpecError, match="no such map file") as caught:
        load_spec(spec_file)
    assert caught.value.file == str(spec_file) and caught.value.key == "environment.map"
    assert caught.value.line is not None


# ----------------------------------------------------------------------------- grid queries
def test_is_free_is_exact_for_a_disc_against_a_cell(tmp_path):
    pixels = np.full((5, 5), 254, dtype=np.uint8)
    pixels[2, 2] = 0  # the centre cell [2, 2.5] x [2, 2.5] of a 2.5 m square at origin 1, 1
    grid = sites.load_map(write_map(tmp_path, pixels, origin=[1.0, 1.0, 0.0]))
    # The cell's nearest point to (1.5, 2.25) is (2, 2.25): 0.5 m away.
    assert grid.is_free([[1.5, 2.25]], 0.49).tolist() == [True]
    assert grid.is_free([[1.5, 2.25]], 0.51).tolist() == [False]
    # And the map's edge (x = 1) is 0.5 m away too: a 0.5 m disc touches both, still free.
    assert grid.nearest_blocked(shapely.Point(1.5, 2.25), 1.0)[0] == pytest.approx(0.5)
    assert grid.segment_is_free([1.6, 1.25], [3.2, 1.25], 0.2)
    assert not grid.segment_is_free([1.6, 1.25], [3.2, 1.25], 0.3)  # the edge y = 1
    assert not grid.segment_is_free([1.6, 2.25], [3.4, 2.25], 0.0)


@pytest.mark.parametrize("clearance", [0.0, 0.07, 0.3, 0.8])
def test_is_free_agrees_with_shapely_distances_on_a_random_map(tmp_path, clearance):
    rng = np.random.default_rng(11)
    pixels = np.where(rng.random((30, 40)) < 0.08, 0, 254).astype(np.uint8)
    grid = sites.load_map(write_map(tmp_path, pixels, resolution=0.1))
    x0, y0, x1, y1 = grid.extent
    points = rng.uniform([x0 - 0.2, y0 - 0.2], [x1 + 0.2, y1 + 0.2], size=(400, 2))
    rows, cols = np.nonzero(grid.blocked)
    left, bottom = x0 + cols * 0.1, y0 + rows * 0.1
    cells = shapely.box(left, bottom, left + 0.1, bottom + 0.1)
    frame = shapely.box(x0, y0, x1, y1)
    expected = []
    for x, y in points:
        point = shapely.Point(x, y)
        own = cells[shapely.covers(cells, point)]
        inside = frame.contains(point) and not any(c.contains(point) for c in own)
        gap = min(shapely.distance(cells, point).min(), frame.exterior.distance(point))
        expected.append(inside and (gap >= clearance if clearance else not len(own)))
    assert grid.is_free(points, clearance).tolist() == expected


def test_polygons_rasterise_onto_the_cells_they_overlap():
    grid = sites.empty_map(4.0, 3.0, 0.5)
    rack = shapely.box(1.0, 0.5, 2.5, 1.5)  # on cell edges: exactly 3 x 2 cells
    triangle = shapely.Polygon([(0.1, 2.1), (1.9, 2.1), (0.1, 2.9)])
    drawn = grid.with_polygons((("rack", "rack", rack), ("zone", "keep_out", triangle)))
    assert np.argwhere(drawn.occupied).tolist() == [[r, c] for r in (1, 2) for c in (2, 3, 4)]
    # A cell is taken if the triangle overlaps it at all: never less than the polygon.
    cells = np.argwhere(drawn.keep_out)
    assert len(cells) * 0.25 >= triangle.area and len(cells) == 6
    assert not drawn.solid[drawn.keep_out].any()  # keep-out is not sensed
    occ, resolution, x0, y0 = drawn.march_arrays()
    assert occ.dtype == np.uint8 and occ.flags.c_contiguous and occ.sum() == 6
    assert (resolution, x0, y0) == (0.5, 0.0, 0.0)


# ----------------------------------------------------------------------------- footprints
def test_polygon_footprint_clearance_equals_shapelys_distance():
    rng = np.random.default_rng(7)
    rectangle = shapely.box(-0.445, -0.29, 0.445, 0.29)
    outline = Outline(radius=math.hypot(0.445, 0.29), polygon=rectangle)
    obstacles = [shapely.box(2.0, -1.0, 2.8, -0.2), shapely.Point(-1.5, 1.0).buffer(0.25)]
    corners = np.array(rectangle.exterior.coords)
    for x, y, theta in rng.uniform([-1, -1, -np.pi], [1, 1, np.pi], size=(50, 3)):
        # The footprint placed by hand (rotation matrix), independently of shapely.affinity.
        c, s = math.cos(theta), math.sin(theta)
        world = shapely.Polygon(corners @ np.array([[c, s], [-s, c]]) + [x, y])
        expected = min(world.distance(o) for o in obstacles)
        got = footprint_clearance(outline, (x, y, theta), obstacles)
        assert got == pytest.approx(expected, abs=1e-12)


def test_disc_footprint_clearance_is_the_centre_distance_less_the_radius():
    outline = Outline(radius=0.3)
    wall = shapely.LineString([(1.0, -5.0), (1.0, 5.0)])
    assert footprint_clearance(outline, (0.2, 0.0, 1.0), wall) == pytest.approx(0.5)
    assert footprint_clearance(outline, (0.9, 0.0, 0.0), wall) == 0.0  # overlapping
    assert footprint_clearance(outline, (0.0, 0.0, 0.0), []) == math.inf


def test_a_rectangle_footprint_takes_its_circumscribed_radius():
    spec = load_spec(WAREHOUSE)
    assert spec.body.radius == pytest.approx(math.hypot(0.445, 0.29), rel=1e-12)
    assert outline_of(spec.body).polygon.area == pytest.approx(0.89 * 0.58)
    with pytest.raises(SpecError, match="does not enclose") as caught:
        spec.with_values({"body.radius": 0.5})
    assert caught.value.key == "body"
    with pytest.raises(SpecError, match="outside the rectangle footprint") as caught:
        # 0.45 m from the centre (inside the radius) but 0.16 m off the 0.58 m wide body.
        spec.with_values({"sensors[2].x": 0.0, "sensors[2].y": 0.45})
    assert caught.value.key == "sensors[2].x"


# ----------------------------------------------------------------------------- braking
def test_braking_distance_is_reaction_plus_constant_deceleration():
    v, a, t_r = 0.8, 1.0, 0.12
    assert braking_distance(v, a, t_r) == pytest.approx(v * t_r + v**2 / (2 * a), rel=1e-15)
    # The same by integrating the motion: speed v for t_r, then decelerating at a to 0.
    dt = 1e-5
    t = np.arange(0.0, t_r + v / a + dt, dt)
    speed = np.clip(np.where(t < t_r, v, v - a * (t - t_r)), 0.0, None)
    assert np.trapezoid(speed, dx=dt) == pytest.approx(0.416, abs=1e-4)
    speeds = np.array([0.0, 0.5, 1.5])
    assert np.allclose(braking_distance(speeds, 2.0, None), speeds**2 / 4)
    assert braking_distance(1.0, None, 0.2) == pytest.approx(0.2)  # instant stop
    assert protective_band(0.8, 1.0, 0.12, 0.1) == pytest.approx(0.516)
    assert reaction_cycles(0.12, 0.04) == 3 and reaction_cycles(0.13, 0.04) == 4
    assert reaction_cycles(None, 0.04) == 0


def test_validate_warns_when_the_yellow_band_does_not_cover_braking():
    spec = load_spec(WAREHOUSE)
    assert spec.warnings == ()  # 0.516 m needed, 0.55 m band
    slow_brakes = spec.with_values({"body.max_deceleration": 0.5})  # 0.096 + 0.64 + 0.1
    assert "(0.836 m)" in slow_brakes.warnings[0]
    with pytest.raises(SpecError, match="needs body.max_deceleration"):
        spec.with_values({"body.max_deceleration": None})


# ----------------------------------------------------------------------------- missions
def test_the_warehouse_example_validates_on_its_map(capsys):
    spec = load_spec(WAREHOUSE)
    assert (spec.environment.arena.width, spec.environment.arena.height) == (30.0, 20.0)
    assert spec.missions[1].waypoints[1] == (4.0, 6.1)  # station a1_west
    grid = spec.site.grid
    assert not grid.is_free([[10.0, 4.0]])[0]  # a rack (3.4 <= y <= 4.6)
    assert grid.is_free([[10.0, 6.1]], 1.4)[0]  # the middle of the 3 m aisle
    assert not grid.solid[grid.cell_of([[28.0, 18.5]])].any()  # the charging bay: keep-out
    assert main(["validate", str(WAREHOUSE)]) == 0
    assert "Warehouse AMR is a valid spec" in capsys.readouterr().out


@pytest.mark.parametrize("script", ["warehouse_map.py", "crossdock_map.py"])
def test_the_committed_map_is_what_the_script_writes(script):
    path = ROOT / "scripts" / script
    result = subprocess.run([sys.executable, str(path), "--check"], capture_output=True)
    assert result.returncode == 0, result.stderr


def test_the_crossdock_example_validates_on_its_map(capsys):
    """robots/crossdock_amr.yaml on its 24 x 16 m map (scripts/crossdock_map.py): the racks,
    the partition and its 2.4 m doorway, the picker's gap and the 3 m aisle where the script
    draws them."""
    spec = load_spec(ROOT / "robots" / "crossdock_amr.yaml")
    assert (spec.environment.arena.width, spec.environment.arena.height) == (24.0, 16.0)
    grid = spec.site.grid
    assert not grid.is_free([[10.0, 3.0]])[0]  # rack row A (2.6 <= y <= 3.6)
    assert grid.is_free([[12.0, 3.1]], 0.45)[0]  # the 1.0 m picker's gap through it
    assert grid.is_free([[12.0, 5.1]], 1.45)[0]  # the middle of the 3 m aisle
    assert not grid.is_free([[9.0, 9.9]])[0]  # the partition wall
    assert grid.is_free([[12.0, 9.9]], 1.15)[0]  # its 2.4 m doorway
    assert main(["validate", str(ROOT / "robots" / "crossdock_amr.yaml")]) == 0
    assert "Cross-dock AMR is a valid spec" in capsys.readouterr().out


def test_a_route_through_a_rack_is_rejected_naming_the_leg():
    """The reactive controller drives the straight legs, so they are checked (path_follow
    plans its own route: tests/sim/test_path_follow.py)."""
    spec = load_spec(WAREHOUSE).with_values(
        {"controller.kind": "reactive", "controller.addons": list(ADDONS)}
    )
    with pytest.raises(SpecError) as caught:  # a1_west -> a2_cross cuts rack row 2
        spec.with_values({"missions[1].route": ["a3_west", "a1_west", "a2_cross"]})
    error = caught.value
    assert error.key == "missions[1].route[2]" and error.line is not None
    assert "leg 1 (station 'a1_west' (4, 6.1) -> station 'a2_cross' (15, 10.3))" in error.message
    assert "map cell" in error.message


def test_mission_points_need_free_space_for_the_footprint_and_yellow_zone():
    spec = load_spec(WAREHOUSE)
    # 0.3 m from the charging bay: the 0.6 m yellow zone reaches into the keep-out area.
    with pytest.raises(SpecError, match="keep-out area 'charging_bay'") as caught:
        spec.with_values({"environment.stations.a1_east": [27.0, 16.6]})
    assert caught.value.key == "missions[0].route[2]"
    with pytest.raises(SpecError, match=r"unknown station 'a1_est' \(did you mean"):
        spec.with_values({"missions[2].route": ["dock", "a1_est"]})
    with pytest.raises(SpecError, match="needs waypoints or a route"):
        spec.with_values({"missions": [{"length": 5.0}]})


def test_polygons_must_be_valid_and_inside_the_map():
    spec = load_spec(WAREHOUSE)
    bow_tie = [[1.0, 1.0], [2.0, 2.0], [2.0, 1.0], [1.0, 2.0]]
    with pytest.raises(SpecError, match="not a valid polygon"):
        spec.with_values({"environment.polygons[0].points": bow_tie})
    with pytest.raises(SpecError, match="reaches outside the map") as caught:
        spec.with_values({"environment.polygons[0].points": [[29, 19], [31, 19], [31, 21]]})
    assert caught.value.key == "environment.polygons[0].points"


def test_polygons_on_a_plain_arena_block_waypoints():
    spec = load_spec("khepera3")
    assert spec.site is None and spec.body.footprint.kind == "disc"
    data = spec.model_dump(mode="json", by_alias=True, exclude_none=True)
    data["environment"]["polygons"] = [
        {"name": "box", "kind": "rack", "points": [[2.0, 0.0], [2.5, 0.0], [2.5, 1.5], [2.0, 1.5]]}
    ]
    data["missions"] = [{"waypoints": [[1.0, 0.5], [4.0, 0.5]]}]
    with pytest.raises(SpecError, match="passes through rack 'box'") as caught:
        load_spec(data)
    assert caught.value.key == "missions[0].waypoints[1]"
    data["missions"] = [{"waypoints": [[1.0, 2.5], [4.0, 2.5]]}]  # above the box
    assert load_spec(data).site.grid.occupied.sum() == 10 * 30  # 0.5 x 1.5 m at 5 cm


def test_existing_specs_keep_their_behaviour():
    for name in builtin_robots():
        spec = load_spec(name)
        if name in ("warehouse_amr", "crossdock_amr"):  # the built-ins on a site
            continue
        assert spec.site is None and spec.body.footprint.kind == "disc"
        assert spec.zones.protective_field.kind == "fixed" and spec.warnings == ()
        assert spec.body.reaction_time is None and spec.body.max_deceleration is None


def test_a_site_and_its_footprint_are_outside_the_model_and_say_so():
    # docs/sites.md "What the simulator supports": the simulator drives the rectangle on the
    # map; the model keeps the random obstacles and the circumscribed disc, and warns.
    from safetykit.model import model_for_spec

    warnings = model_for_spec(load_spec(WAREHOUSE)).warnings
    for key in ("environment.map", "body.footprint"):
        assert any(w.startswith(key) for w in warnings), key


def test_a_bad_crossing_point_is_one_error_line_at_its_key(tmp_path, capsys):
    # docs/cli.md: bad input is one `error:` line with file, key path and line, exit 2, and
    # nothing written; a plain union's member label (`constrained-float`) is not part of the
    # key path the user reads.
    shutil.copytree(WAREHOUSE.parent / "maps", tmp_path / "maps")
    text = WAREHOUSE.read_text().replace("kind: crossing, at: 0.3", "kind: crossing, at: 1.7")
    bad = tmp_path / "w.yaml"
    bad.write_text(text)
    line = next(i for i, t in enumerate(text.splitlines(), 1) if "at: 1.7" in t)
    out = tmp_path / "out"
    assert main(["assess", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"error: {bad}:{line}: ")
    assert "environment.moving_obstacles[0].motion.crossing.at: " in err[0]
    assert "constrained-float" not in err[0] and not out.exists()
