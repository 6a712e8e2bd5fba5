"""Closed-form ray casting, ground-truth clearance and error injection (numpy reference).

Rays start at a sensor's mount point and end at the nearest surface: arena walls
(analytically), cylinders (ray-circle) and axis-aligned boxes (slab test), capped at the
sensor's range. Everything is batched over episodes: obstacles are padded to a fixed count
(see :mod:`safetykit.sim.world`), so the minimum over obstacles is one array reduction.
The numba kernels in :mod:`safetykit.sim.kernels_numba` compute the same numbers scalar by
scalar; the tests hold the two to 1e-12 m.
"""

from __future__ import annotations

import numpy as np

from safetykit.model.fusion import sample_errors

#: Direction components smaller than this are replaced by +-TINY, so that the slab test never
#: divides by zero (a direction error of 1e-12 rad, i.e. 1e-12 m per metre of range).
TINY = 1e-12


def safe_component(u: np.ndarray) -> np.ndarray:
    """``u`` with entries of magnitude below :data:`TINY` replaced by ``+-TINY``."""
    return np.where(np.abs(u) < TINY, np.where(u < 0.0, -TINY, TINY), u)


def wall_distance(ox, oy, ux, uy, arena_w: float, arena_h: float) -> np.ndarray:
    """Distance along rays from inside the walled rectangle ``[0, w] x [0, h]`` to a wall [m].

    ``ux``, ``uy`` must already have passed :func:`safe_component`. Shapes broadcast.
    """
    tx = np.where(ux > 0.0, (arena_w - ox) / ux, -ox / ux)
    ty = np.where(uy > 0.0, (arena_h - oy) / uy, -oy / uy)
    return np.minimum(tx, ty)


def circle_distance(ox, oy, ux, uy, circles: np.ndarray) -> np.ndarray:
    """Nearest ray-circle hit over all circles [m]; ``inf`` where none is hit.

    Parameters
    ----------
    ox, oy, ux, uy
        ``(episodes, rays)`` ray origins [m] and unit directions.
    circles
        ``(episodes, c, 3)`` centre x, centre y, radius [m].

    Notes
    -----
    With ``b = u . (c - o)`` and ``q = |c - o|^2 - r^2`` the entry distance is
    ``b - sqrt(b^2 - q) = q / (b + sqrt(b^2 - q))``; the second form has no cancellation for
    grazing or distant hits. An origin on or inside a circle gives 0.
    """
    dx = circles[:, None, :, 0] - ox[:, :, None]
    dy = circles[:, None, :, 1] - oy[:, :, None]
    b = ux[:, :, None] * dx + uy[:, :, None] * dy
    q = dx * dx + dy * dy - circles[:, None, :, 2] ** 2
    disc = b * b - q
    hit = (disc >= 0.0) & (b >= 0.0)
    root = np.sqrt(np.where(hit, disc, 0.0))
    t = np.where(q > 0.0, q / np.where(hit, b + root, 1.0), 0.0)
    return np.where(hit, t, np.inf).min(axis=2)


def box_distance(ox, oy, ux, uy, boxes: np.ndarray) -> np.ndarray:
    """Nearest ray-box hit over all axis-aligned boxes (slab test) [m]; ``inf`` if none.

    ``boxes`` is ``(episodes, b, 4)``: x_min, y_min, x_max, y_max [m]; the other arguments are
    ``(episodes, rays)`` with directions already through :func:`safe_component`.
    """
    ix, iy = (1.0 / ux)[:, :, None], (1.0 / uy)[:, :, None]
    x0 = (boxes[:, None, :, 0] - ox[:, :, None]) * ix
    x1 = (boxes[:, None, :, 2] - ox[:, :, None]) * ix
    y0 = (boxes[:, None, :, 1] - oy[:, :, None]) * iy
    y1 = (boxes[:, None, :, 3] - oy[:, :, None]) * iy
    t_near = np.maximum(np.minimum(x0, x1), np.minimum(y0, y1))
    t_far = np.minimum(np.maximum(x0, x1), np.maximum(y0, y1))
    t_hit = np.maximum(t_near, 0.0)
    return np.where(t_far >= t_hit, t_hit, np.inf).min(axis=2)


def ray_origins(x, y, theta, params) -> tuple[np.ndarray, ...]:
    """World-frame ray origins and directions for robots at ``(x, y, theta)``.

    Returns ``ox, oy, ux, uy``, each ``(episodes, rays)``; ``ux, uy`` are safe components.
    """
    c, s = np.cos(theta)[:, None], np.sin(theta)[:, None]
    ox = x[:, None] + c * params.ray_x - s * params.ray_y
    oy = y[:, None] + s * params.ray_x + c * params.ray_y
    rc, rs = np.cos(params.ray_angle), np.sin(params.ray_angle)
    return ox, oy, safe_component(c * rc - s * rs), safe_component(s * rc + c * rs)


def true_ranges(x, y, theta, params, circles, boxes) -> np.ndarray:
    """Exact distance from each ray's mount to the nearest surface, capped at its range [m].

    Parameters
    ----------
    x, y, theta
        ``(episodes,)`` robot poses [m, m, rad].
    params
        :class:`~safetykit.sim.params.SimParams`.
    circles, boxes
        ``(episodes, c, 3)`` and ``(episodes, b, 4)`` padded obstacles.

    Returns
    -------
    numpy.ndarray
        ``(episodes, rays)`` [m].
    """
    ox, oy, ux, uy = ray_origins(x, y, theta, params)
    return ranges_from(ox, oy, ux, uy, params, circles, boxes)


def ranges_from(ox, oy, ux, uy, params, circles, boxes) -> np.ndarray:
    """:func:`true_ranges` from given ray origins and safe directions ``(episodes, rays)``."""
    d = wall_distance(ox, oy, ux, uy, params.arena_w, params.arena_h)
    d = np.minimum(d, circle_distance(ox, oy, ux, uy, circles))
    d = np.minimum(d, box_distance(ox, oy, ux, uy, boxes))
    d = np.minimum(d, params.ray_range)
    site = getattr(params, "site", None)
    if site is not None:  # rays marched on the site's solid cells (the compiled helper)
        from safetykit.sim.grid import march_many

        d = march_many(site.grid, site.resolution, ox, oy, ux, uy, np.ascontiguousarray(d))
    return d


def clearance(x, y, radius: float, circles, boxes, arena_w: float, arena_h: float) -> np.ndarray:
    """Ground-truth clearance: distance from the body outline to the nearest surface [m].

    Negative means the body overlaps an obstacle or a wall. Shapes: ``x, y`` ``(episodes,)``,
    obstacles as in :func:`true_ranges`; returns ``(episodes,)``.
    """
    walls = np.minimum(np.minimum(x, arena_w - x), np.minimum(y, arena_h - y))
    cdx = circles[:, :, 0] - x[:, None]
    cdy = circles[:, :, 1] - y[:, None]
    to_circles = (np.sqrt(cdx * cdx + cdy * cdy) - circles[:, :, 2]).min(axis=1)
    bdx = np.maximum(np.maximum(boxes[:, :, 0] - x[:, None], x[:, None] - boxes[:, :, 2]), 0.0)
    bdy = np.maximum(np.maximum(boxes[:, :, 1] - y[:, None], y[:, None] - boxes[:, :, 3]), 0.0)
    to_boxes = np.sqrt(bdx * bdx + bdy * bdy).min(axis=1)
    return np.minimum(np.minimum(walls, to_circles), to_boxes) - radius


def body_clearance(x, y, theta, params, circles, boxes) -> np.ndarray:
    """Ground-truth clearance of the body at ``(x, y, theta)`` ``(episodes,)`` [m]: the
    disc's :func:`clearance` on a plain arena; with a site or a polygon footprint, the
    compiled :func:`safetykit.sim.kernels_sensing.body_clearance` per episode (exact
    distances from the outline, docs/simulator.md "Sites and footprints")."""
    if params.site is None and params.footprint is None:
        return clearance(x, y, params.radius, circles, boxes, params.arena_w, params.arena_h)
    from safetykit.sim.compiled import pack_params, site_array
    from safetykit.sim.kernels_sensing import body_clearance as compiled_clearance

    p, _ = pack_params(params, 0, noisy=False)
    grid = site_array(params)
    cand_c = np.empty(max(circles.shape[1], 1), np.int64)
    cand_b = np.empty(max(boxes.shape[1], 1), np.int64)
    counts = np.zeros(2, np.int64)
    out = np.empty(np.shape(x))
    for e in range(out.shape[0]):
        out[e] = compiled_clearance(float(x[e]), float(y[e]), float(theta[e]), p, circles[e],
                                    circles.shape[1], boxes[e], boxes.shape[1], grid, cand_c,
                                    cand_b, counts)  # fmt: skip
    return out


def measured(true: np.ndarray, errors: np.ndarray | None, params) -> np.ndarray:
    """Readings: true range plus the owning sensor's error, clipped to ``[0, range]`` [m].

    ``true`` is ``(episodes, rays)``; ``errors`` is ``(episodes, sensors)`` (every beam of a
    sensor shares that sensor's error for the duty cycle) or ``None`` for perfect sensing.
    """
    if errors is None:
        return true
    return np.clip(true + errors[:, params.ray_sensor], 0.0, params.ray_range)


class ErrorStream:
    """One episode's sensor-error process: its noise generator and its AR(1) state.

    ``state`` is ``None`` before the first draw, then the ``(sensors,)`` zero-mean error
    ``x_t`` of the episode's last duty cycle [m] (entries of white-noise sensors unused), so
    that a persistent error continues across blocks exactly as if drawn in one go.
    """

    __slots__ = ("rng", "state")

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.state: np.ndarray | None = None


def error_block(
    streams: list[ErrorStream | np.random.Generator], sigma: np.ndarray, params, steps: int
) -> np.ndarray:
    """The next ``steps`` duty cycles of sensor errors for each episode [m].

    Each episode draws from its own stream through :func:`safetykit.model.fusion.sample_errors`
    with the spec's bias, correlation and injection, so episode ``i``'s errors at step ``t``
    do not depend on the batch.

    White noise (``correlation_time`` 0) uses the draws as they are. A sensor with
    ``correlation_time`` T > 0 gets a first-order autoregressive (Ornstein-Uhlenbeck) error
    ``e_t = bias + x_t``, ``x_t = a x_{t-1} + sqrt(1 - a^2) w_t``, ``a = exp(-tau / T)``,
    driven by the same draws ``w_t ~ N(0, Sigma)`` (cross-sensor correlated, spec injection)
    and started at the stationary ``x_0 = w_0``. Every cycle's error is then N(bias, Sigma)
    marginally and only the persistence changes: the lag-k autocorrelation is ``a^k``. With
    one time constant shared by the correlated sensors the cross-covariance stays ``Sigma``
    exactly; with different ones, ``Cov(x_i, x_j)`` relaxes from ``Sigma_ij`` toward
    ``Sigma_ij sqrt((1 - a_i^2)(1 - a_j^2)) / (1 - a_i a_j)`` (at most ``Sigma_ij``: mixed
    time constants weaken the cross-sensor correlation; the variances stay exact).

    Parameters
    ----------
    streams
        One per episode, advanced in place: an :class:`ErrorStream` (keeps the AR state
        between calls) or a bare generator (a persistent error then restarts stationary).
    sigma
        ``(episodes, sensors)`` standard deviations [m].

    Returns
    -------
    numpy.ndarray
        ``(episodes, steps, sensors)`` [m].
    """
    n = params.n_sensors
    a = params.ar_coefficient
    if steps == 0 or not np.any(a > 0.0):
        out = np.empty((len(streams), steps, n))
        for i, stream in enumerate(streams):
            rng = stream.rng if isinstance(stream, ErrorStream) else stream
            out[i] = sample_errors(
                rng, params.bias, sigma[i], params.correlation, params.injection, steps
            )
        return out
    # Persistent errors: filter the same draws w_t, time-major so each step is contiguous.
    # White sensors in the mix get a = 0, gain 1: x_t = 0 x_{t-1} + w_t = w_t exactly.
    zero, gain = np.zeros(n), np.sqrt(1.0 - a * a)
    w = np.empty((steps, len(streams), n))
    prev = np.zeros((len(streams), n))
    fresh = np.zeros(len(streams), dtype=bool)
    for i, stream in enumerate(streams):
        rng = stream.rng if isinstance(stream, ErrorStream) else stream
        w[:, i] = sample_errors(rng, zero, sigma[i], params.correlation, params.injection, steps)
        state = stream.state if isinstance(stream, ErrorStream) else None
        if state is None:
            fresh[i] = True
        else:
            prev[i] = state
    # x_0 = w_0 ~ N(0, Sigma), the stationary start; later blocks continue from the state.
    x = np.where(fresh[:, None], w[0], a * prev + gain * w[0])
    w[0] = x
    for t in range(1, steps):  # the AR(1) recursion, vectorised over episodes and sensors
        x = a * x + gain * w[t]
        w[t] = x
    for i, stream in enumerate(streams):
        if isinstance(stream, ErrorStream):
            stream.state = x[i].copy()
    w += params.bias
    return w.transpose(1, 0, 2)
