"""The disc's ground-truth clearance at the start and the sensor-error streams.

The error streams (:class:`ErrorStream`, :func:`error_block`) draw each episode's sensor
errors block by block, with the persistence (AR(1)) state carried across blocks; the compiled
kernels (:mod:`safetykit.sim.kernels`) add them to the cast ranges.
"""

from __future__ import annotations

import numpy as np

from safetykit.model.fusion import sample_errors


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
