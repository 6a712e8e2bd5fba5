"""The simulator on a site: the solid grid, exact clearances of discs and polygon footprints
against shapely, rays marched on the map, worlds on the free space, both engines alike, and
results in the map frame (docs/simulator.md, "Sites and footprints"; docs/sites.md)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import shapely
from PIL import Image

from safetykit.sim import compiled, reference, simulate
from safetykit.sim.batch import ChunkTask
from safetykit.sim.params import params_from_spec
from safetykit.sim.world import FAR, generate_world
from safetykit.spec import load_spec
from safetykit.spec.footprint import footprint_clearance, outline_of
from safetykit.spec.sensors import ADDONS

pytest.importorskip("numba")

from safetykit.sim import kernels as kn  # noqa: E402
from safetykit.sim import kernels as ks  # noqa: E402
from safetykit.sim.compiled import pack_params, pack_rays  # noqa: E402


@pytest.fixture(scope="module")
def warehouse():
    return load_spec("warehouse_amr")


@pytest.fixture(scope="module")
def params(warehouse):
    return params_from_spec(warehouse)


def _cells(params, x, y, reach):
    """Shapely boxes of the solid cells within ``reach`` of (x, y) (site frame)."""
    site = params.site
    res = site.resolution
    rows, cols = np.nonzero(site.solid)
    near = (np.abs((cols + 0.5) * res - x) < reach) & (np.abs((rows + 0.5) * res - y) < reach)
    left, bottom = cols[near] * res, rows[near] * res
    return list(shapely.box(left, bottom, left + res, bottom + res))


def _scene(rng, x, y):
    """Two circles and two boxes 0.6-2 m from (x, y) (or none, one pose in three), padded
    like a world batch."""
    circles, boxes = np.zeros((3, 3)), np.full((3, 4), FAR)
    circles[:, :2] = FAR
    if rng.random() < 1 / 3:
        return circles, boxes
    a, d = rng.uniform(-math.pi, math.pi, 4), rng.uniform(0.6, 2.0, 4)
    circles[:2] = np.c_[x + d[:2] * np.cos(a[:2]), y + d[:2] * np.sin(a[:2]), [0.1, 0.3]]
    lo = np.c_[x + d[2:] * np.cos(a[2:]), y + d[2:] * np.sin(a[2:])]
    boxes[:2] = np.c_[lo, lo + rng.uniform(0.2, 0.5, (2, 2))]
    return circles, boxes


def _shapely_clearance(spec, params, pose, circles, boxes, footprint: bool):
    """The reference: shapely's distance from the outline (or the disc's centre less the
    radius) to the circles, boxes, walls and solid cells near the pose."""
    x, y, _ = pose
    outline = outline_of(spec.body)
    if not footprint:
        outline = dataclasses.replace(outline, polygon=None)
    w, h = params.arena_w, params.arena_h
    walls = shapely.box(-1, -1, w + 1, h + 1).difference(shapely.box(0, 0, w, h))
    solids = [walls] + _cells(params, x, y, 3.0)
    solids += [shapely.box(*b) for b in boxes[:2]]
    d = footprint_clearance(outline, pose, solids)
    for cx, cy, r in circles[:2]:  # exact circles: the centre's distance less the radius
        if footprint:
            placed = shapely.affinity.translate(
                shapely.affinity.rotate(outline.polygon, pose[2], (0, 0), use_radians=True), x, y
            )
            gap = placed.distance(shapely.Point(cx, cy)) - r
        else:
            gap = math.hypot(cx - x, cy - y) - r - outline.radius
        d = min(d, max(gap, 0.0) if footprint else gap)
    return d


@pytest.mark.parametrize("footprint", [False, True], ids=["disc", "rectangle"])
def test_clearance_equals_shapely_near_racks_and_obstacles(warehouse, params, footprint):
    """At poses along the rack faces (site frame = map frame here, origin 0), with circles and
    boxes about, the compiled clearance of the disc and of the 0.89 x 0.58 m rectangle equals
    shapely's distance (1e-9 m) wherever it is below the cap r_Y, and is a lower bound at
    least the cap beyond it (docs/simulator.md, "Sites and footprints")."""
    chosen = params if footprint else dataclasses.replace(params, footprint=None)
    p, _ = pack_params(chosen, 0, noisy=False)
    rng = np.random.default_rng(7)
    cand = np.empty(3, np.int64), np.empty(3, np.int64), np.zeros(2, np.int64)
    near = far = 0
    for _ in range(60):
        x, y = rng.uniform(5.0, 25.0), rng.choice([2.5, 5.3, 6.1, 6.9, 10.3]) + rng.normal(0, 0.3)
        pose = (x, y, rng.uniform(-math.pi, math.pi))
        circles, boxes = _scene(rng, x, y)
        got = ks.body_clearance(*pose, p, circles, 3, boxes, 3, chosen.site.grid, *cand)
        exact = _shapely_clearance(warehouse, chosen, pose, circles, boxes, footprint)
        if exact <= 0.0:
            assert got < 0.0  # an overlap is a contact
        elif exact < chosen.r_yellow:
            assert got == pytest.approx(exact, abs=1e-9)
            near += 1
        else:
            assert chosen.r_yellow - 1e-12 <= got <= exact + 1e-9
            far += 1
    assert near >= 10 and far >= 5  # both regimes were exercised


def test_a_nonconvex_footprint_is_exact_against_boxes_and_circles():
    """An L-shaped footprint (a notch at its front left): the clearance of a box in the notch
    is shapely's, not the convex hull's (which would report an overlap)."""
    from safetykit.sim.kernels import P_FOOTAT, P_NFOOT, outline_clearance

    ell = np.array([[0.5, -0.3], [0.5, 0.0], [0.0, 0.0], [0.0, 0.3], [-0.5, 0.3], [-0.5, -0.3]])
    p = np.zeros(kn.N_PARAMS)
    p[kn.P_RADIUS], p[kn.P_W], p[kn.P_H] = float(np.max(np.hypot(*ell.T))), 10.0, 10.0
    p[P_NFOOT], p[P_FOOTAT] = len(ell), kn.N_PARAMS
    p = np.concatenate([p, ell.ravel()])
    polygon = shapely.Polygon(ell)
    rng = np.random.default_rng(3)
    for _ in range(40):
        pose = (5.0, 5.0, rng.uniform(-math.pi, math.pi))
        placed = shapely.affinity.translate(
            shapely.affinity.rotate(polygon, pose[2], (0, 0), use_radians=True), 5.0, 5.0
        )
        c = math.cos(pose[2]), math.sin(pose[2])
        notch = (5.0 + 0.3 * c[0] - 0.15 * c[1], 5.0 + 0.3 * c[1] + 0.15 * c[0])
        box = np.array([[notch[0] - 0.05, notch[1] - 0.05, notch[0] + 0.05, notch[1] + 0.05]])
        circle = np.array([[5.0 + rng.uniform(-1, 1), 5.0 + rng.uniform(-1, 1), 0.1]])
        exact_box = placed.distance(shapely.box(*box[0]))
        got = outline_clearance(*pose, p, np.zeros((0, 3)), 0, box, 1)
        assert got == pytest.approx(exact_box, abs=1e-9) and got > 0.0
        exact_circle = placed.distance(shapely.Point(circle[0, :2])) - 0.1
        got = outline_clearance(*pose, p, circle, 1, np.zeros((0, 4)), 0)
        if exact_circle <= 0:  # overlapping (or the centre inside): a contact
            assert got < 0.0
        else:  # the walls are more than 4 m away
            assert got == pytest.approx(exact_circle, abs=1e-9)


@pytest.mark.slow
def test_rays_on_the_map_stop_at_the_racks_as_shapely_casts(warehouse, params):
    """Every ray of both scanners from poses in the aisles: the compiled casting (march on the
    site grid) equals shapely's cast against the solid cells and the walls (exact marching:
    1e-7 m), and the numpy reference gives the same numbers (1e-12 m)."""
    p, _ = pack_params(params, 0, noisy=False)
    rays = pack_rays(params)
    out = np.zeros((params.n_rays, ks.N_BUF))
    cand = np.empty(1, np.int64), np.empty(1, np.int64), np.zeros(2, np.int64)
    empty_c, empty_b = np.zeros((1, 3)), np.full((1, 4), FAR)
    empty_c[:, :2] = FAR
    solid = shapely.union_all(_cells(params, 15.0, 10.0, 40.0))
    rng = np.random.default_rng(2)
    for y in (1.8, 6.1, 10.3):
        pose = (rng.uniform(4.0, 26.0), y, rng.uniform(-math.pi, math.pi))
        ks.ranges(
            *pose,
            p,
            rays,
            empty_c,
            empty_b,
            cand[0],
            cand[1],
            np.zeros(2, np.int64),
            out,
            params.site.grid,
        )
        xs, ys, ths = (np.array([v]) for v in pose)
        ref = reference.true_ranges(xs, ys, ths, params, empty_c[None], empty_b[None])[0]
        np.testing.assert_allclose(out[:, ks.B_TRUE], ref, atol=1e-12)
        for j in range(0, params.n_rays, 7):
            ox, oy, ux, uy = out[j, ks.B_OX], out[j, ks.B_OY], out[j, ks.B_UX], out[j, ks.B_UY]
            r = params.ray_range[j]
            beam = shapely.LineString([(ox, oy), (ox + r * ux, oy + r * uy)])
            hit = beam.intersection(solid)
            exact = r if hit.is_empty else shapely.Point(ox, oy).distance(hit)
            walls = min(
                (30.0 - ox) / ux if ux > 0 else -ox / ux, (20.0 - oy) / uy if uy > 0 else -oy / uy
            )
            assert out[j, ks.B_TRUE] == pytest.approx(min(exact, walls, r), abs=1e-7)


def test_pallets_stand_on_free_space_off_the_route_legs(warehouse, params):
    """Worlds of 30 episodes per mission: every pallet (a 0.8 m box) lies wholly on known free
    space off the keep-out area, and keeps the footprint's half-width + r_R off every leg."""
    grid = warehouse.site.grid
    lane = 0.29 + warehouse.zones.red
    placed = 0
    for mission in range(len(params.missions)):
        route = shapely.LineString(params.missions[mission].waypoints)
        for seed in range(30):
            world = generate_world(params, mission, np.random.default_rng([seed, mission]))
            for box in world.boxes:
                shape = shapely.box(*box)
                d, _ = grid.nearest_blocked(shape, 0.0)
                assert d > 0.0  # no solid, unknown or keep-out cell under it
                assert route.distance(shape) >= lane - 1e-9
                placed += 1
    assert placed >= 0.9 * 4 * 30 * len(params.missions)  # few are dropped


@pytest.mark.slow
def test_the_engine_reproduces_the_reference_stepping_on_the_site(warehouse):
    """The slow reference stepping and the compiled kernel on the map with the rectangle
    footprint: the same episodes, with perfect and with noisy sensors (docs/simulator.md,
    "Engines"); path lengths to 1e-9 m (sums of ~1e3 steps equal to a few ulps). The
    reference steps the reactive controller, so the AMR drives it here."""
    reactive = {"controller.kind": "reactive", "controller.addons": list(ADDONS)}
    params = params_from_spec(
        warehouse.with_values({"simulation.max_time_factor": 1.3, **reactive})
    )
    for sigma in (None, np.full((2, params.n_sensors), 0.05)):
        task = ChunkTask(params, 0, 4, np.arange(2), sigma)
        a, b = reference.run_chunk(task), compiled.run_chunk(task)
        for name in ("steps", "collisions", "contacts", "success"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        np.testing.assert_allclose(a.travelled, b.travelled, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.min_clearance, b.min_clearance, rtol=0, atol=1e-12)


def _small_map(tmp_path, origin):
    """A 6 x 4 m map (5 cm cells) at ``origin``, free but for a 1 x 0.5 m block."""
    pixels = np.full((80, 120), 254, np.uint8)
    pixels[10:20, 50:70] = 0  # image rows 10-20 from the top: y in [3.0, 3.5) from the bottom
    Image.fromarray(pixels).save(tmp_path / "small.pgm")
    (tmp_path / "small.yaml").write_text(
        f"image: small.pgm\nresolution: 0.05\norigin: [{origin[0]}, {origin[1]}, 0.0]\n"
    )
    return tmp_path / "small.yaml"


def test_trajectories_are_in_the_map_frame(tmp_path, warehouse):
    """On a map whose origin is (-2, -1), the recorded path starts at the mission's first
    waypoint in map coordinates and stays inside the map's extent; its pallet too, off the
    mapped block."""
    data = warehouse.model_dump(mode="json", by_alias=True, exclude_none=True)
    env = data["environment"]
    env["map"] = str(_small_map(tmp_path, (-2.0, -1.0)))
    for key in ("arena", "polygons", "stations"):
        env.pop(key, None)
    env["obstacles"] = {"count": 1, "shape": "box", "side": 0.2}
    data["missions"] = [{"waypoints": [[-0.8, 0.3], [2.8, 0.3]]}]
    data["simulation"] = {"episodes": 2, "max_time_factor": 3.0}
    spec = load_spec(data)
    result = simulate(spec, seed=1, episodes=1, workers=1, keep_trajectories=1)
    path = result.trajectories[0]
    np.testing.assert_allclose(path.xy[0], [-0.8, 0.3], atol=1e-12)
    np.testing.assert_allclose(path.waypoints[-1], [2.8, 0.3], atol=1e-12)
    assert result.missions[0].success_rate == 1.0
    assert np.all((path.xy >= [-2.0, -1.0]) & (path.xy <= [4.0, 3.0]))
    for box in path.boxes:  # on the map, and off the block at x 0.5-1.5, y 2-2.5
        assert box[0] >= -2.0 and box[2] <= 4.0 and box[1] >= -1.0 and box[3] <= 3.0
        assert shapely.box(*box).distance(shapely.box(0.5, 2.0, 1.5, 2.5)) > 0.0
