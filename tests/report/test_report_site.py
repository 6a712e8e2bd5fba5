"""The report on a site (docs/sites.md, "The site in the report and the results file"): the
map drawn under the sampled trajectories, the site's provenance in the results file and on
the cover, and the JSON Schema of a footprint without a radius.

Sources of truth: the map's own cells (every solid cell stays solid in the drawn image,
whatever the pooling), :attr:`SiteMap.sha256` read again from the files, the byte-identical
output of the walled-arena drawing for a spec without a site.
"""

from __future__ import annotations

import base64
import json
import math
import re
import shutil
import struct
from pathlib import Path

import matplotlib
import numpy as np
import pytest
import yaml

from safetykit.pipeline import Options, run
from safetykit.report import render_html
from safetykit.report.context import arena_caption, build_context
from safetykit.report.figures import (
    MAX_MAP_PIXELS,
    OCCUPIED,
    RC,
    UNKNOWN,
    arena_figure,
    map_image,
    pooled,
    start_heading,
    walled_arena_figure,
)
from safetykit.results.assessment import site_provenance
from safetykit.results.io import assessment_json
from safetykit.results.simulated import SimulationResult, Trajectory
from safetykit.spec import load_spec, spec_json_schema
from safetykit.spec.site import load_map

ROOT = Path(__file__).resolve().parents[2]
WAREHOUSE = ROOT / "robots" / "warehouse_amr.yaml"


@pytest.fixture(scope="module")
def warehouse():
    return load_spec(WAREHOUSE)


def route_path(waypoints, step: float = 0.05) -> np.ndarray:
    """Points every ``step`` m along the planned polyline (the path of a perfect episode)."""
    points = [np.asarray(waypoints[0], float)]
    for a, b in zip(waypoints[:-1], waypoints[1:], strict=True):
        a, b = np.asarray(a, float), np.asarray(b, float)
        n = max(int(np.hypot(*(b - a)) / step), 1)
        points += [a + (b - a) * k / n for k in range(1, n + 1)]
    return np.asarray(points)


def hand_simulation(spec, episodes: int = 4) -> SimulationResult:
    """Episodes of mission 0 made by hand in the spec's (map) frame: the route's polyline,
    a box obstacle beside it, one collision in episode 1, episode 2 timed out."""
    waypoints = np.asarray(spec.missions[0].waypoints, float)
    xy = route_path(waypoints)
    x, y = xy[len(xy) // 3]
    box = np.array([[x + 0.6, y + 0.6, x + 1.4, y + 1.4]])
    trajectories = tuple(
        Trajectory(
            mission=0,
            episode=e,
            xy=xy,
            collision_points=xy[[len(xy) // 3]] if e == 1 else np.zeros((0, 2)),
            circles=np.zeros((0, 3)),
            boxes=box,
            waypoints=waypoints,
            success=e != 2,
        )
        for e in range(episodes)
    )
    return SimulationResult(episodes, 1, 0.0, 0, 1, "numpy", "hand-made", (), trajectories)


def svg_of(uri: str) -> str:
    return base64.b64decode(uri.split(",", 1)[1]).decode("utf-8")


def embedded_png_sizes(svg: str) -> list[tuple[int, int]]:
    """(width, height) of every PNG image embedded in an SVG, from the PNG header."""
    sizes = []
    for data in re.findall(r'data:image/png;base64,([^"]+)"', svg):
        png = base64.b64decode(data.replace("\n", ""))
        sizes.append(struct.unpack(">II", png[16:24]))
    return sizes


def draw(spec, sim) -> str:
    with matplotlib.rc_context(RC):
        return arena_figure(spec, sim)


@pytest.fixture(scope="module")
def assessed(warehouse):
    """The warehouse assessed by the model only (the report only reads the results)."""
    return run(warehouse, Options(simulate=False, sensitivity=False))


# ----------------------------------------------------------------------------- the map image
def test_pooling_keeps_a_one_cell_wall():
    # A 10 x 1000 grid with a wall one cell thick at column 538: pooled to at most 400 px,
    # blocks of k = ceil(1000 / 400) = 3; the wall falls in block 538 // 3 = 179 of every
    # block row. Plain decimation (every 3rd column) would lose it: 538 is not a multiple of 3.
    grid = np.zeros((10, 1000), dtype=np.uint8)
    grid[:, 538] = OCCUPIED
    small, k = pooled(grid, 400)
    assert k == 3 and small.shape == (4, 334)
    assert np.array_equal(np.flatnonzero(small.max(axis=0)), [179])
    assert np.all(small[:, 179] == OCCUPIED)
    assert not grid[:, ::3].any()  # what decimation would draw: no wall
    # A block with an unknown and an occupied cell shows occupied (the higher code).
    grid[0, 0], grid[1, 1] = UNKNOWN, OCCUPIED
    assert pooled(grid, 400)[0][0, 0] == OCCUPIED
    # Small grids are drawn as they are.
    same, one = pooled(grid[:, :400], 400)
    assert one == 1 and np.array_equal(same, grid[:, :400])


def test_warehouse_map_image_keeps_every_solid_cell(warehouse):
    site_map = warehouse.site.map
    image, extent = map_image(site_map)
    rows, cols = site_map.shape
    k = math.ceil(max(rows, cols) / MAX_MAP_PIXELS)
    assert max(image.shape) <= MAX_MAP_PIXELS
    assert image.shape == (math.ceil(rows / k), math.ceil(cols / k))
    # Each pooled pixel is k x k cells from the map's origin: the image covers the map.
    x0, y0, x1, y1 = site_map.extent
    assert extent[0] == x0 and extent[2] == y0
    assert extent[1] >= x1 - 1e-9 and extent[3] >= y1 - 1e-9
    assert extent[1] - x1 < k * site_map.resolution and extent[3] - y1 < k * site_map.resolution
    # Every occupied cell's block is drawn occupied; every unknown cell's block is not free.
    r, c = np.nonzero(site_map.occupied)
    assert r.size > 0 and np.all(image[r // k, c // k] == OCCUPIED)
    r, c = np.nonzero(site_map.unknown)
    assert np.all(image[r // k, c // k] >= UNKNOWN)


# ----------------------------------------------------------------------------- the figure
@pytest.mark.slow
def test_site_figure_draws_the_map_stations_and_each_episode(warehouse):
    sim = hand_simulation(warehouse)
    svg = svg_of(draw(warehouse, sim))
    # One panel per shown episode, each over the pooled map image (raw, not resampled).
    image, _ = map_image(warehouse.site.map)
    assert embedded_png_sizes(svg) == [(image.shape[1], image.shape[0])] * 4
    for e in range(4):
        assert f"episode {e}:" in svg
    assert "timed out, 0 collisions" in svg and "reached the goal, 1 collisions" in svg
    for name in warehouse.environment.stations:
        assert svg.count(f">{name}<") == 4
    for name, kind, _ in warehouse.site.shapes:
        assert (f">{name}<" in svg) == (kind == "keep_out")  # keep-out areas are named
    assert "footprint at start" in svg and "keep-out" in svg


def test_start_heading_is_the_first_move():
    # The robot turns in place first (three equal points), then drives north: pi / 2.
    xy = np.array([[1.0, 1.0], [1.0, 1.0], [1.0, 1.0], [1.0, 1.1], [1.05, 1.2]])
    t = Trajectory(
        0,
        0,
        xy,
        np.zeros((0, 2)),
        np.zeros((0, 3)),
        np.zeros((0, 4)),
        np.array([[1.0, 1.0], [3.0, 1.0]]),
        True,
    )
    assert start_heading(t) == pytest.approx(math.pi / 2)
    # Never moved: the heading of the first planned leg (east, 0).
    still = Trajectory(0, 0, xy[:2], t.collision_points, t.circles, t.boxes, t.waypoints, False)
    assert start_heading(still) == 0.0


def test_a_tall_polygon_site_gets_a_tall_panel_and_no_map_image():
    spec = load_spec("khepera3").with_values(
        {
            "environment.arena.width": 2.0,
            "environment.arena.height": 4.0,
            "missions": [{"waypoints": [[0.5, 0.5], [1.5, 3.5]]}],
            "environment.polygons": [
                {
                    "name": "shelf",
                    "kind": "rack",
                    "points": [[0.2, 2.0], [0.7, 2.0], [0.7, 2.05], [0.2, 2.05]],
                },
                {
                    "name": "no_go",
                    "kind": "keep_out",
                    "points": [[1.2, 0.5], [1.8, 0.5], [1.8, 1.0], [1.2, 1.0]],
                },
            ],
        }
    )
    svg = svg_of(draw(spec, hand_simulation(spec, episodes=1)))
    width, height = (
        float(v) for v in re.search(r'width="([\d.]+)pt" height="([\d.]+)pt"', svg).groups()
    )
    assert height > width  # a 2 m x 4 m arena: the panel follows its aspect
    # A free grid (no map) is drawn transparent: the image has no solid cell.
    image, _ = map_image(spec.site.map)
    assert not image.any()
    assert ">no_go<" in svg and "wall, rack" in svg and "occupied" not in svg
    info = site_provenance(spec)
    assert info is not None and info["map"] is None and info["map_sha256"] is None
    assert (info["polygons"], info["keep_out"], info["stations"]) == (2, 1, 0)


@pytest.mark.slow
def test_a_plain_arena_renders_exactly_as_before():
    # No site: the walled arena's drawing, byte for byte, no map image, the old caption.
    spec = load_spec("khepera3")
    assert spec.site is None
    w, h = spec.environment.arena.width, spec.environment.arena.height
    xy = np.column_stack([np.linspace(0.2 * w, 0.8 * w, 50), np.linspace(0.3 * h, 0.6 * h, 50)])
    sim = SimulationResult(
        1,
        1,
        0.0,
        0,
        1,
        "numpy",
        "hand-made",
        (),
        (
            Trajectory(
                0,
                0,
                xy,
                xy[[5]],
                np.array([[0.5 * w, 0.5 * h, 0.1]]),
                np.zeros((0, 4)),
                xy[[0, -1]],
                True,
            ),
        ),
    )
    with matplotlib.rc_context(RC):
        new, old = arena_figure(spec, sim), walled_arena_figure(spec, sim)
    assert new == old and "<image" not in svg_of(new)
    before = (
        "Sample simulated episodes of mission 0 (1 shown, each in its own random world): "
        "obstacles, planned and driven paths, start, goal and red-zone entries (collisions)."
    )
    assert arena_caption(sim, spec) == arena_caption(sim) == before
    assert site_provenance(spec) is None


# ----------------------------------------------------------------------------- provenance
def test_results_json_records_the_site_and_its_digest(warehouse, assessed):
    data = json.loads(assessment_json(assessed))
    site = data["spec"]["site"]
    site_map = warehouse.site.map
    again = load_map(Path(site_map.source))  # the files read afresh
    assert site["map_sha256"] == site_map.sha256 == again.sha256
    assert re.fullmatch(r"[0-9a-f]{64}", site["map_sha256"])
    assert site["map"] == warehouse.environment.map
    assert site["shape"] == list(site_map.shape) and site["origin"] == list(site_map.origin)
    assert site["resolution_m"] == site_map.resolution
    kinds = [p.kind for p in warehouse.environment.polygons]
    assert (site["polygons"], site["keep_out"]) == (len(kinds), kinds.count("keep_out"))
    assert site["stations"] == len(warehouse.environment.stations)


def test_a_changed_map_image_changes_the_recorded_digest(warehouse, tmp_path):
    # The same spec text beside a copy of its map with one corner pixel changed.
    source = Path(warehouse.site.map.source)
    image_name = yaml.safe_load(source.read_text())["image"]
    target = tmp_path / warehouse.environment.map
    target.parent.mkdir(parents=True, exist_ok=True)
    shutil.copy(source, target)
    from PIL import Image

    with Image.open(source.parent / image_name) as picture:
        picture.load()
        fmt = picture.format
        corner = picture.getpixel((0, 0))
        picture.putpixel((0, 0), 0 if corner != 0 else 254)
        picture.save(target.parent / image_name, format=fmt)
    spec_file = tmp_path / "spec.yaml"
    spec_file.write_text(warehouse.source_text)
    changed = load_spec(spec_file)
    before, after = site_provenance(warehouse), site_provenance(changed)
    assert before is not None and after is not None
    assert after["map_sha256"] == changed.site.map.sha256 != before["map_sha256"]
    assert after["map"] == before["map"] and after["shape"] == before["shape"]


@pytest.mark.slow
def test_cover_caption_and_argument_name_the_map_and_its_digest(warehouse, assessed):
    digest, name = warehouse.site.map.sha256, warehouse.environment.map
    context = build_context(assessed)
    assert context["cover"]["site_map"] == (name, digest)
    domain = dict(context["domain"]["environment"])
    assert name in domain["site"] and digest[:12] in domain["site"]
    assert f"{name} (sha256 {digest[:12]}…)" in context["argument"]["contexts"][0]["text"]
    caption = arena_caption(hand_simulation(warehouse), warehouse)
    assert f"site map {name} (sha256 {digest[:12]}…)" in caption
    html = render_html(assessed)
    assert f'<td>map sha256</td><td class="name">{digest}</td>' in html
    assert f'<td>site map</td><td class="name">{name}</td>' in html


# ----------------------------------------------------------------------------- JSON Schema
def test_json_schema_takes_a_footprint_without_a_radius(warehouse):
    jsonschema = pytest.importorskip("jsonschema")
    validator = jsonschema.Draft202012Validator(spec_json_schema())
    data = yaml.safe_load(warehouse.source_text)
    assert "radius" not in data["body"] and data["body"]["footprint"]["kind"] == "rectangle"
    assert list(validator.iter_errors(data)) == []
    # A disc (given, or by default) still needs its radius; with one it validates.
    for footprint in ({"kind": "disc"}, None):
        body = {k: v for k, v in data["body"].items() if k != "footprint"}
        if footprint is not None:
            body["footprint"] = footprint
        assert not validator.is_valid({**data, "body": body})
        assert validator.is_valid({**data, "body": {**body, "radius": 0.3}})
    for name in ("khepera3", "pioneer3at"):
        assert validator.is_valid(yaml.safe_load(load_spec(name).source_text))
