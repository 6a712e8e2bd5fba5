"""Ray casting of the compiled engine: the angular culling against every-ray-every-obstacle
casting and the numpy reference, the fans it relies on, and occupancy-grid marching against
exact polygon casting (docs/simulator.md, "Speed")."""

from __future__ import annotations

import dataclasses
import math
from types import SimpleNamespace

import numpy as np
import pytest

from safetykit.sim import compiled, reference
from safetykit.sim.batch import ChunkTask
from safetykit.sim.params import params_from_spec
from safetykit.sim.world import FAR
from safetykit.spec import load_spec
from safetykit.spec.sensors import BlindFault, DropoutFault

pytest.importorskip("numba")

from safetykit.sim import kernels as kn  # noqa: E402
from safetykit.sim import kernels as ks  # noqa: E402
from safetykit.sim.compiled import fans, pack_params  # noqa: E402
from safetykit.sim.grid import march_grid, march_site  # noqa: E402
from safetykit.sim.site import solid_grid  # noqa: E402


def _lidar(fov_deg: float, rays: int, reach=80.0):
    """Ray geometry of one lidar of ``rays`` beams over ``fov_deg``, mounted off-centre, in a
    25 m square arena: what the casting reads of :class:`SimParams`."""
    angle = np.deg2rad(np.linspace(-fov_deg / 2, fov_deg / 2, rays, endpoint=fov_deg < 360))
    one = np.ones(rays)
    return SimpleNamespace(
        n_rays=rays,
        ray_x=0.1 * one,
        ray_y=0.05 * one,
        ray_angle=angle,
        ray_range=reach * one,
        arena_w=25.0,
        arena_h=25.0,
    )


def _pack(geometry):
    """The kernel's parameter vector and ray table for :func:`_lidar` geometry."""
    p, _ = pack_params(params_from_spec(load_spec("pioneer3at")), 0, noisy=False)
    p[kn.P_W], p[kn.P_H] = geometry.arena_w, geometry.arena_h
    p[kn.P_REACH] = float(np.max(np.hypot(geometry.ray_x, geometry.ray_y) + geometry.ray_range))
    rays = np.zeros((geometry.n_rays, ks.N_RAY_COLS))
    rays[:, ks.R_X], rays[:, ks.R_Y] = geometry.ray_x, geometry.ray_y
    rays[:, ks.R_ANGLE], rays[:, ks.R_RANGE] = geometry.ray_angle, geometry.ray_range
    rays[:, ks.R_COS], rays[:, ks.R_SIN] = np.cos(geometry.ray_angle), np.sin(geometry.ray_angle)
    rays[:, ks.R_FANN], rays[:, ks.R_FANSTEP], rays[:, ks.R_FANRANGE] = fans(geometry)
    return p, rays


def _random_scene(rng, w, h, n_circles, n_boxes, pad=4):
    """Random circles and boxes (padded like a world batch) over a ``w x h`` arena."""
    circles = np.zeros((n_circles + pad, 3))
    circles[:, :2], circles[n_circles:, :2] = FAR, FAR
    circles[:n_circles] = np.c_[
        rng.uniform(0, w, n_circles),
        rng.uniform(0, h, n_circles),
        rng.uniform(0.05, 1.0, n_circles),
    ]
    boxes = np.full((n_boxes + pad, 4), FAR)
    lo = np.c_[rng.uniform(0, w, n_boxes), rng.uniform(0, h, n_boxes)]
    boxes[:n_boxes] = np.c_[lo, lo + rng.uniform(0.05, 1.5, (n_boxes, 2))]
    return circles, boxes


def _cast_both(params, circles, boxes, poses):
    """(culled, every-ray) true ranges ``(poses, rays)`` of the compiled casting."""
    p, rays = _pack(params)
    out_a, out_b = np.zeros((params.n_rays, ks.N_BUF)), np.zeros((params.n_rays, ks.N_BUF))
    cand_c = np.empty(len(circles), np.int64)
    cand_b = np.empty(len(boxes), np.int64)
    counts = np.zeros(2, np.int64)
    nc, nb = int(np.sum(circles[:, 0] < FAR)), int(np.sum(boxes[:, 0] < FAR))
    culled, brute = [], []
    for x, y, th in poses:
        kn._clearance(x, y, p, circles, nc, boxes, nb, cand_c, cand_b, counts)
        ks.ranges(x, y, th, p, rays, circles, boxes, cand_c, cand_b, counts, out_a)
        ks.ranges_bruteforce(x, y, th, p, rays, circles, boxes, cand_c, cand_b, counts, out_b)
        culled.append(out_a[:, ks.B_TRUE].copy())
        brute.append(out_b[:, ks.B_TRUE].copy())
    return np.array(culled), np.array(brute)


@pytest.mark.slow
@pytest.mark.parametrize(("fov", "rays"), [(180.0, 91), (270.0, 541), (360.0, 360), (40.0, 5)])
def test_culled_casting_equals_every_ray_every_obstacle(fov, rays):
    """On random crowded worlds (circles and boxes, poses anywhere, inside obstacles too,
    headings over many turns) the angular culling finds the same nearest hit as testing
    every ray against every obstacle, to the bit (the same minimum over a subset that keeps
    every hit), and both equal the numpy reference (1e-12 m). The 360-degree fan wraps
    around; the 5-ray fan is below FAN_MIN and tests every obstacle."""
    params = _lidar(fov, rays)
    rng = np.random.default_rng(7)
    for _ in range(4):
        circles, boxes = _random_scene(rng, params.arena_w, params.arena_h, 40, 40)
        poses = np.c_[
            rng.uniform(0.2, params.arena_w - 0.2, 30),
            rng.uniform(0.2, params.arena_h - 0.2, 30),
            rng.uniform(-40, 40, 30),
        ]
        culled, brute = _cast_both(params, circles, boxes, poses)
        np.testing.assert_array_equal(culled, brute)
        ref = reference.true_ranges(
            poses[:, 0],
            poses[:, 1],
            poses[:, 2],
            params,
            np.repeat(circles[None], 30, 0),
            np.repeat(boxes[None], 30, 0),
        )
        np.testing.assert_allclose(culled, ref, rtol=0, atol=1e-12)
        assert np.mean(culled < params.ray_range[0]) > 0.99  # the rays do hit things


def test_grazing_rays_are_not_culled():
    """A circle overlapping beam 30 by 1 nm (its centre exactly at the edge of the angular
    window), near and far, and a box clipped by beam 60: the culled casting still reports
    them where the every-ray casting does (the window is widened, never narrowed)."""
    params = _lidar(180.0, 91)
    x, y = 10.0, 10.0
    ox, oy = x + 0.1, y + 0.05  # the mount, heading 0; beam k points at -90 + 2 k degrees
    for dist in (0.6, 3.0, 12.0):
        beam, normal = math.radians(-30.0), math.radians(60.0)
        cx = ox + dist * math.cos(beam) + 0.2 * math.cos(normal)
        cy = oy + dist * math.sin(beam) + 0.2 * math.sin(normal)
        circles = np.array([[cx, cy, 0.2 + 1e-9]])
        px, py = ox + dist * math.cos(math.radians(30.0)), oy + dist * math.sin(math.radians(30.0))
        boxes = np.array([[px - 0.01, py - 0.01, px + 0.4, py + 0.4], [FAR] * 4])
        culled, brute = _cast_both(params, circles, boxes, [(x, y, 0.0)])
        np.testing.assert_array_equal(culled, brute)
        assert culled[0, 30] == pytest.approx(dist, abs=1e-4)  # enters 2e-5 m before
        assert culled[0, 60] == pytest.approx(dist - 0.01 / math.cos(math.radians(30)), abs=1e-9)


def test_fans_group_each_sensors_beams():
    """A lidar is one fan; single-ray sensors are fans of one; a beam off the spacing or
    from another mount starts a new fan."""
    counts = {r: fans(params_from_spec(load_spec(r)))[0] for r in ("pioneer3at", "khepera3")}
    assert counts["pioneer3at"][0] == 91 and counts["pioneer3at"][1:].sum() == 0
    np.testing.assert_array_equal(counts["khepera3"], np.ones(9))
    params = params_from_spec(load_spec("pioneer3at"))
    angle = params.ray_angle.copy()
    angle[50] += 1e-6
    count, step, _ = fans(dataclasses.replace(params, ray_angle=angle))
    assert count[0] == 50 and count[50] == 2 and count[52] == 39  # 50-51 set their own step
    assert step[0] == pytest.approx(math.radians(2.0), abs=1e-12)


@pytest.mark.slow
@pytest.mark.parametrize("case", ["spec", "noisy", "fused dropout", "blind"])
def test_pioneer_episodes_equal_the_reference_stepping(case):
    """Whole episodes of the 91-beam Pioneer 3-AT (one 180-degree fan) with the culled
    casting: the same times, collisions, contacts, outcomes and path lengths as the slow
    reference stepping, with the spec's sensing, with 5 cm sensor errors on top, with fused
    perception and scans dropped in bursts (overrides), and with a blind sector."""
    spec = load_spec("pioneer3at")
    params = params_from_spec(spec)
    if case == "fused dropout":
        fault = DropoutFault(mode="dropout", p=0.4, correlation_time=0.2)
        params = params.with_controller(perception="fused").with_faults([(0, fault)])
    elif case == "blind":
        params = params.with_faults([(0, BlindFault(mode="blind", fraction=0.3))])
    sigmas = np.full((3, 1), 0.05) if case == "noisy" else None
    task = ChunkTask(params, 0, 11, np.arange(3), sigmas)
    a, b = reference.run_chunk(task), compiled.run_chunk(task)
    for name in ("steps", "collisions", "success", "contacts"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    np.testing.assert_allclose(a.travelled, b.travelled, rtol=0, atol=1e-9)


def _occupied(occ, res, x0, y0):
    """The union of the occupied cells as one shapely geometry."""
    shapely = pytest.importorskip("shapely")
    cells = [
        shapely.box(x0 + j * res, y0 + i * res, x0 + (j + 1) * res, y0 + (i + 1) * res)
        for i, j in zip(*np.nonzero(occ), strict=True)
    ]
    return shapely.union_all(cells)


def _polygon_distance(union, ox, oy, ux, uy, max_range):
    """Exact casting with shapely: the ray segment against the occupied polygons."""
    import shapely

    ray = shapely.LineString([(ox, oy), (ox + max_range * ux, oy + max_range * uy)])
    hit = shapely.intersection(union, ray)
    return max_range if hit.is_empty else shapely.distance(shapely.Point(ox, oy), hit)


def test_grid_marching_equals_polygon_casting():
    """On random maps (10-40 % occupied, resolutions 0.05-0.5 m, an offset origin) rays from
    inside and outside the grid, in any direction, stop where shapely's exact polygon
    casting does: within one cell always (the contract), and to 1e-7 m in fact (the
    traversal returns the entering boundary of the first occupied cell)."""
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(12):
        res = rng.uniform(0.05, 0.5)
        occ = rng.random(tuple(rng.integers(5, 30, 2))) < rng.uniform(0.1, 0.4)
        x0, y0 = rng.uniform(-3, 3, 2)
        w, h = occ.shape[1] * res, occ.shape[0] * res
        union = _occupied(occ, res, x0, y0)
        for _ in range(25):
            ox, oy = x0 + rng.uniform(-0.3, 1.3) * w, y0 + rng.uniform(-0.3, 1.3) * h
            a = rng.uniform(-math.pi, math.pi)
            ux, uy, max_range = math.cos(a), math.sin(a), rng.uniform(0.5, 2.0) * max(w, h)
            got = march_grid(occ, res, x0, y0, ox, oy, ux, uy, max_range)
            exact = _polygon_distance(union, ox, oy, ux, uy, max_range)
            assert abs(got - exact) <= res
            worst = max(worst, abs(got - exact))
    assert worst <= 1e-7


def test_site_marching_with_jumps_equals_cell_by_cell_marching():
    """:func:`march_site` skips open space by each free cell's distance bound; from inside
    random maps (10-40 % occupied, some nearly empty) it stops where :func:`march_grid`
    does, to 1e-9 m, and the bound is a true lower bound of shapely's distance from the
    cell to the occupied squares."""
    shapely = pytest.importorskip("shapely")
    rng = np.random.default_rng(8)
    for k in range(10):
        res = rng.uniform(0.05, 0.3)
        fill = 0.005 if k % 3 == 0 else rng.uniform(0.1, 0.4)
        occ = rng.random(tuple(rng.integers(10, 60, 2))) < fill
        grid = solid_grid(occ, res)
        union = _occupied(occ, res, 0.0, 0.0)
        h, w = occ.shape[0] * res, occ.shape[1] * res
        for _ in range(30):
            ox, oy = rng.uniform(0, w), rng.uniform(0, h)
            a = rng.uniform(-math.pi, math.pi)
            ux, uy, max_range = math.cos(a), math.sin(a), rng.uniform(0.2, 1.5) * max(w, h)
            got = march_site(grid, res, ox, oy, ux, uy, max_range)
            assert got == pytest.approx(
                march_grid(occ, res, 0.0, 0.0, ox, oy, ux, uy, max_range), abs=1e-9
            )
        free = np.argwhere(~occ)[:20]
        if not union.is_empty:
            for i, j in free:
                cell = shapely.box(j * res, i * res, (j + 1) * res, (i + 1) * res)
                assert -grid[i, j] <= cell.distance(union) + 1e-12


def test_grid_marching_axis_rays_and_range_cap():
    """Axis-aligned rays (a zero direction component) and the cap: a wall of cells 2 m to
    the east is met at 2 m; to the west the grid is empty, so the ray reads its range."""
    occ = np.zeros((10, 10), bool)
    occ[:, 7] = True  # x in [3.5, 4.0) at resolution 0.5 from origin (0, 0)
    assert march_grid(occ, 0.5, 0.0, 0.0, 1.5, 2.2, 1.0, 0.0, 10.0) == pytest.approx(2.0)
    assert march_grid(occ, 0.5, 0.0, 0.0, 1.5, 2.2, -1.0, 0.0, 10.0) == 10.0
    assert march_grid(occ, 0.5, 0.0, 0.0, 1.5, 2.2, 1.0, 0.0, 1.0) == 1.0
    assert march_grid(occ, 0.5, 0.0, 0.0, 3.6, 2.2, 0.0, 1.0, 10.0) == 0.0  # starts inside
