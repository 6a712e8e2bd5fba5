"""Ray casting, clearance and error injection of the simulator (safetykit.sim.sensing).

Sources of truth: a brute-force sphere-traced ray march on the exact signed distance of the
scene (walls, boxes, cylinders); the spec's correlation matrix (docs/model.md, fusion); the
numpy reference implementation for the compiled kernel.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from safetykit.sim import reference, sensing
from safetykit.sim.params import params_from_spec
from safetykit.sim.world import FAR, generate_world, stack_worlds
from safetykit.spec import load_spec

W, H = 5.0, 4.0


def scene_distance(px: float, py: float, circles: np.ndarray, boxes: np.ndarray) -> float:
    """Exact Euclidean distance from a point inside the arena to the nearest surface."""
    d = min(px, W - px, py, H - py)
    for cx, cy, r in circles:
        d = min(d, math.hypot(px - cx, py - cy) - r)
    for x0, y0, x1, y1 in boxes:
        qx, qy = max(x0 - px, 0.0, px - x1), max(y0 - py, 0.0, py - y1)
        inside = max(x0 - px, px - x1, y0 - py, py - y1)
        d = min(d, math.hypot(qx, qy) if inside > 0 else inside)
    return d


def marched(ox, oy, ux, uy, circles, boxes, max_range) -> float | None:
    """Sphere tracing: step by the distance to the nearest surface, which can never cross one.

    Returns the hit distance (to 1e-12 m), ``max_range`` if nothing is hit within range, or
    ``None`` for a ray that grazes a surface too long to converge (left out of the test).
    """
    t = 0.0
    for _ in range(200_000):
        d = scene_distance(ox + t * ux, oy + t * uy, circles, boxes)
        if d < 1e-12:
            return t
        t += d
        if t >= max_range:
            return max_range
    return None


def random_scene(rng, n_circles=6, n_boxes=6):
    circles = np.column_stack(
        [
            rng.uniform(0.5, W - 0.5, n_circles),
            rng.uniform(0.5, H - 0.5, n_circles),
            rng.uniform(0.05, 0.4, n_circles),
        ]
    )
    centre = np.column_stack(
        [rng.uniform(0.5, W - 0.5, n_boxes), rng.uniform(0.5, H - 0.5, n_boxes)]
    )
    half = rng.uniform(0.05, 0.4, (n_boxes, 2))
    boxes = np.column_stack([centre - half, centre + half])
    return circles, boxes


def free_origins(rng, circles, boxes, n):
    points = []
    while len(points) < n:
        px, py = rng.uniform(0, W), rng.uniform(0, H)
        if scene_distance(px, py, circles, boxes) > 1e-3:
            points.append((px, py))
    return np.array(points)


@pytest.mark.parametrize("which", ["walls", "boxes", "cylinders", "both"])
def test_ray_casting_matches_a_brute_force_ray_march(which):
    """Closed-form ranges equal the sphere-traced march within 1e-9 m (any seed)."""
    rng = np.random.default_rng(20261213)
    circles, boxes = random_scene(rng)
    if which in ("walls", "boxes"):
        circles = np.zeros((0, 3))
    if which in ("walls", "cylinders"):
        boxes = np.zeros((0, 4))
    origins = free_origins(rng, circles, boxes, 400)
    angles = rng.uniform(-math.pi, math.pi, 400)
    ox, oy = origins[:, 0][:, None], origins[:, 1][:, None]
    ux = reference.safe_component(np.cos(angles))[:, None]
    uy = reference.safe_component(np.sin(angles))[:, None]
    pad_c = np.concatenate([circles, [[FAR, FAR, 0.0]]])[None].repeat(400, axis=0)
    pad_b = np.concatenate([boxes, [[FAR, FAR, FAR, FAR]]])[None].repeat(400, axis=0)
    got = np.minimum(
        reference.wall_distance(ox, oy, ux, uy, W, H),
        reference.circle_distance(ox, oy, ux, uy, pad_c),
    )
    got = np.minimum(got, reference.box_distance(ox, oy, ux, uy, pad_b))[:, 0]
    checked = 0
    for i in range(400):
        ref = marched(ox[i, 0], oy[i, 0], ux[i, 0], uy[i, 0], circles, boxes, 50.0)
        if ref is None:
            continue
        checked += 1
        assert got[i] == pytest.approx(ref, abs=1e-9), f"ray {i}"
    assert checked >= 390  # grazing rays are rare


def test_padding_obstacles_change_nothing():
    """Zero-size padding far away (the mask of docs/simulator.md) leaves every range unchanged."""
    rng = np.random.default_rng(1)
    circles, boxes = random_scene(rng)
    ox, oy = np.full((1, 50), 2.5), np.full((1, 50), 2.0)
    a = np.linspace(-3, 3, 50)[None]
    ux, uy = reference.safe_component(np.cos(a)), reference.safe_component(np.sin(a))
    plain = reference.box_distance(ox, oy, ux, uy, boxes[None])
    padded = reference.box_distance(
        ox, oy, ux, uy, np.concatenate([boxes, np.full((5, 4), FAR)])[None]
    )
    np.testing.assert_array_equal(plain, padded)
    plain = reference.circle_distance(ox, oy, ux, uy, circles[None])
    pad = np.concatenate([circles, [[FAR, FAR, 0.0]] * 5])[None]
    np.testing.assert_array_equal(plain, reference.circle_distance(ox, oy, ux, uy, pad))


def test_clearance_is_the_scene_distance_minus_the_radius():
    """Ground-truth clearance equals the exact distance to the nearest surface minus R."""
    rng = np.random.default_rng(2)
    circles, boxes = random_scene(rng)
    pts = free_origins(rng, circles, boxes, 200)
    got = sensing.clearance(
        pts[:, 0], pts[:, 1], 0.1, circles[None].repeat(200, 0), boxes[None].repeat(200, 0), W, H
    )
    ref = [scene_distance(px, py, circles, boxes) - 0.1 for px, py in pts]
    np.testing.assert_allclose(got, ref, atol=1e-12)


@pytest.mark.slow
def test_compiled_readings_equal_the_reference_casting():
    """The compiled kernel's readings equal the numpy reference to 1e-12 m: the true ranges,
    and what the sensors deliver through their measurement models (the Khepera III's
    lookup table with its noise; metres for the others), with errors in metres and raw units,
    a stuck sensor and, for ``perception: fused``, the fused distances."""
    pytest.importorskip("numba")
    from safetykit.sim import instruments
    from safetykit.sim import kernels as kn
    from safetykit.sim import kernels as ks
    from safetykit.sim.compiled import pack_params, pack_rays, pack_sensors, pack_tables

    for robot in ("khepera3", "pioneer3at", "double3"):
        params = params_from_spec(load_spec(robot))
        rng = np.random.default_rng(3)
        worlds = [generate_world(params, 0, rng) for _ in range(20)]
        batch = stack_worlds(worlds)
        x = rng.uniform(0.3, params.arena_w - 0.3, 20)
        y = rng.uniform(0.3, params.arena_h - 0.3, 20)
        th = rng.uniform(-math.pi, math.pi, 20)
        ref = reference.true_ranges(x, y, th, params, batch.circles, batch.boxes)
        n, r = params.n_sensors, params.n_rays
        lookup = bool(np.any(params.instruments.lookup))
        err_m = rng.normal(0.0, 0.01, (20, n))
        err_raw = rng.normal(0.0, 20.0, (20, n)) if lookup else np.zeros((20, n))
        z = rng.standard_normal((20, r))
        override = np.full((20, n), np.nan)
        override[::3, 0] = params.sensor_far_value[0]
        p, _ = pack_params(params, 0, noisy=False)
        rays, sens = pack_rays(params), pack_sensors(params)
        lut, ilut = pack_tables(params)
        buf = np.empty((r, ks.N_BUF))
        cand_c, cand_b = np.empty(64, np.int64), np.empty(64, np.int64)
        counts = np.zeros(2, np.int64)
        hints = np.zeros((r, 2), np.int64)
        value, estimate = instruments.deliver(ref, err_m, err_raw, z, None, override, params)
        _, at_yellow = instruments.deliver(
            instruments.decision_distance(ref, params), err_m, err_raw, z, None, override, params
        )
        fused = instruments.fused_estimate(ref, at_yellow, params)
        for e in range(20):
            kn._clearance(
                x[e],
                y[e],
                p,
                batch.circles[e],
                batch.n_circles[e],
                batch.boxes[e],
                batch.n_boxes[e],
                cand_c,
                cand_b,
                counts,
            )
            for flags, read in (
                ([0] * 7, ref[e]),
                ([1, 1, 1, 1, 1, 0, 0], estimate[e]),
                ([1, 1, 1, 1, 1, 0, 1], fused[e]),
            ):
                ks.sense(
                    x[e],
                    y[e],
                    th[e],
                    0,
                    p,
                    rays,
                    sens,
                    lut,
                    ilut,
                    batch.circles[e],
                    batch.n_circles[e],
                    batch.boxes[e],
                    batch.n_boxes[e],
                    err_m[e],
                    err_raw[e],
                    z[e],
                    override[e],
                    np.array(flags, np.int64),
                    buf,
                    cand_c,
                    cand_b,
                    counts,
                    hints,
                )
                np.testing.assert_allclose(
                    buf[:, ks.B_TRUE], ref[e], rtol=0, atol=1e-12, err_msg=robot
                )
                np.testing.assert_allclose(
                    buf[:, ks.B_READ], read, rtol=0, atol=1e-12, err_msg=robot
                )
                if flags[1]:
                    np.testing.assert_allclose(buf[:, ks.B_VALUE], value[e], rtol=0, atol=1e-9)


def test_injected_errors_have_the_spec_correlation():
    """Sample correlation of injected errors matches the spec's circulant matrix.

    Bound: the standard error of a sample correlation is (1 - rho^2) / sqrt(n); 6 standard
    errors per entry fails with probability below 1e-7 over all 36 entries, for any seed.
    """
    spec = load_spec("khepera3")
    params = params_from_spec(spec)
    n = 20_000
    sigma = np.full((1, params.n_sensors), 0.03)
    rng = np.random.default_rng()
    errors = sensing.error_block([rng], sigma, params, n)[0]
    sample = np.corrcoef(errors, rowvar=False)
    rho = params.correlation
    bound = 6 * (1 - rho**2) / math.sqrt(n) + 1e-12
    assert np.all(np.abs(sample - rho) <= bound)
    assert np.allclose(errors.std(axis=0), 0.03, rtol=6 / math.sqrt(2 * n))


def test_readings_are_clipped_to_the_sensor_range():
    """Measured readings stay within [0, range] (docs/simulator.md, Robot and sensing)."""
    params = params_from_spec(load_spec("khepera3"))
    true = np.full((3, params.n_rays), 0.02)
    true[1] = params.ray_range
    errors = np.array([[-1.0] * 9, [1.0] * 9, [0.0] * 9])
    got = reference.measured(true, errors, params)
    assert np.all(got[0] == 0.0) and np.all(got[1] == params.ray_range)
    np.testing.assert_array_equal(got[2], true[2])
