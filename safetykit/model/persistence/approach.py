"""One approach of the persistent variant: beams, coverage, misses, false alarms (docs/model.md)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import special

from safetykit.model.persistence.window import (
    CERTAIN_Z,
    CHANNEL_EXACT_CYCLES,
    channel_recursion,
    orthant_gradient,
    orthant_probability,
    space_time_correlation,
)
from safetykit.spec.sensors import exit_distance

MAX_DIM = 48
"""Largest orthant dimension (sensors x cycles) given to scipy; beyond it the window is thinned."""
FALSE_ALARM_NODES = 64
"""Gauss-Legendre nodes of the false-alarm exposure integral."""


@dataclass(frozen=True)
class Geometry:
    """The spec's beams (robot frame: x forward, y left) and what the approach needs [m, rad]."""

    ray_x: np.ndarray
    ray_y: np.ndarray
    ray_angle: np.ndarray
    ray_reach: np.ndarray  # range minus the mount's distance to the outline [m]
    ray_exit: np.ndarray
    ray_sensor: np.ndarray
    fan: np.ndarray  # (sensors,) field of view [rad]
    reach: np.ndarray  # (sensors,) mean ray reach from the outline [m]
    body_radius: float


def geometry_for_spec(spec) -> Geometry:
    """Beams as the simulator casts them (docs/simulator.md, "Rays")."""
    rays = []  # (x, y, angle, reach, exit, sensor) of every ray
    for i, s in enumerate(spec.sensors):
        if s.rays == 1 or s.fov_deg == 0:
            a = np.array([math.radians(s.heading_deg)])
        else:
            offsets = np.linspace(-s.fov_deg / 2, s.fov_deg / 2, s.rays, endpoint=s.fov_deg < 360)
            a = np.radians(s.heading_deg + offsets)
        for angle in a:
            e = exit_distance(s.x, s.y, float(angle), spec.body.radius)
            rays.append((s.x, s.y, float(angle), s.range - e, e, i))
    xs, ys, angles, reach, exits, owner = (np.array(column) for column in zip(*rays, strict=True))
    return Geometry(
        ray_x=xs,
        ray_y=ys,
        ray_angle=angles,
        ray_reach=reach,
        ray_exit=exits,
        ray_sensor=owner,
        fan=np.radians([min(s.fov_deg, 360.0) if s.rays > 1 else 0.0 for s in spec.sensors]),
        reach=np.array([reach[owner == i].mean() for i in range(len(spec.sensors))]),
        body_radius=spec.body.radius,
    )


def approach_readings(geom: Geometry, y0: float, rho: float, r_R, r_Y, v, tau) -> np.ndarray:
    """True readings ``(sensors, m)`` from the outline during the approach window [m].

    A disc of radius rho at lateral offset y0 comes straight at the robot at speed v; the
    window is the m cycles with clearance in ``[r_R, r_Y]``, the last at the red edge
    (``m = floor(b_Y / (v tau)) + 1`` head-on). A sensor's reading is the nearest of its rays
    (inf where none hits within range).
    """
    r = geom.body_radius + rho
    x_red = math.sqrt(max((r + r_R) ** 2 - y0 * y0, 0.0))
    x_yellow = math.sqrt(max((r + r_Y) ** 2 - y0 * y0, 0.0))
    m = int(math.floor((x_yellow - x_red) / (v * tau) + 1e-12)) + 1
    cx = x_red + v * tau * np.arange(m - 1, -1, -1)  # earliest cycle first
    ux, uy = np.cos(geom.ray_angle), np.sin(geom.ray_angle)
    dx, dy = cx[None, :] - geom.ray_x[:, None], y0 - geom.ray_y[:, None]
    along = ux[:, None] * dx + uy[:, None] * dy
    disc = along**2 - (dx * dx + dy * dy - rho * rho)
    with np.errstate(invalid="ignore"):
        t = along - np.sqrt(disc) - geom.ray_exit[:, None]
    ok = (disc >= 0) & (along > 0) & (t <= geom.ray_reach[:, None])
    t = np.where(ok, np.maximum(t, 0.0), np.inf)
    out = np.full((geom.fan.size, m), np.inf)
    np.minimum.at(out, geom.ray_sensor, t)
    return out


# ----------------------------------------------------------------------------- one approach
@dataclass(frozen=True)
class Errors:
    """Sensor errors as the persistent variant sees them (metres; faults applied).

    ``sigma``, ``mean``, ``phi`` and ``loss`` (dropout probability) are ``(n,)``; ``corr`` the
    ``(n, n)`` correlation of the innovations; ``stuck`` the frozen reading (nan: none);
    ``weights`` the normalised fusion weights; ``perception`` ``nearest`` or ``fused``.
    """

    sigma: np.ndarray
    mean: np.ndarray
    corr: np.ndarray
    phi: np.ndarray
    loss: np.ndarray
    stuck: np.ndarray
    weights: np.ndarray
    perception: str


def _thin(keep: np.ndarray, n_active: int) -> np.ndarray:
    """Keep every s-th cycle counted back from the red edge so that at most MAX_DIM remain."""
    m = keep.shape[1]
    step = max(1, math.ceil(n_active * m / MAX_DIM))
    mask = np.zeros(m, dtype=bool)
    mask[m - 1 :: -step] = True
    return keep & mask[None, :]


def approach_miss(readings: np.ndarray, r_Y: float, err: Errors, gradient: bool = False):
    """``Pr(miss)`` of one approach and, if asked, its gradient over the sensors' sigmas.

    Nearest: every covering sensor misses at every cycle (``e_ik > r_Y - reading_ik``);
    fused: the weighted error on the nearest beam. Returns ``(p, dp_dsigma (n,))`` (zeros
    unless ``gradient``).
    """
    n = err.sigma.size
    grad = np.zeros(n)
    if err.perception == "fused":
        return _fused_miss(r_Y - readings.min(axis=0), err, gradient)
    a = r_Y - readings - err.mean[:, None]  # miss iff the zero-mean error x_ik > a_ik
    stuck = ~np.isnan(err.stuck)
    if np.any(stuck & (err.stuck < r_Y)):
        return 0.0, grad  # a reading frozen inside the yellow zone always "detects"
    a[stuck] = -np.inf  # frozen beyond the band: that sensor never detects
    factor = 1.0
    for i in np.flatnonzero(err.sigma == 0):  # error-free: detects where it sees (a >= 0)
        seen = int(np.sum(np.isfinite(a[i]) & (a[i] >= 0)))
        factor *= err.loss[i] ** seen  # missed only if each such cycle is lost (0**0 = 1)
        a[i] = -np.inf
    if factor == 0.0:
        return 0.0, grad
    b = a / np.where(err.sigma > 0, err.sigma, 1.0)[:, None]
    keep = np.isfinite(b) & (b > -CERTAIN_Z)
    for i in np.flatnonzero((err.loss > 0) & (err.sigma > 0) & keep.any(axis=1)):
        if gradient:
            raise ValueError("local sensitivities under a dropout fault are not supported")
        bi = np.where(keep[i], b[i], -np.inf)
        lost, kept = channel_recursion(np.stack([bi, bi]), float(err.phi[i]), [err.loss[i], 0.0])
        factor *= min(lost / max(kept, 1e-300), 1e12)
    active = np.flatnonzero(keep.any(axis=1))
    if active.size == 0:
        return min(factor, 1.0), grad
    if keep.sum() > MAX_DIM:
        keep = _thin(keep, active.size)
    big = space_time_correlation(err.corr, err.phi, b.shape[1])
    flat = keep.ravel()
    c = big[np.ix_(flat, flat)]
    p = orthant_probability(b.ravel()[flat], c)
    if gradient:
        g = orthant_gradient(b.ravel()[flat], c) * (-b.ravel()[flat])
        owner = np.repeat(np.arange(n), b.shape[1])[flat]
        np.add.at(grad, owner, g / err.sigma[owner])
    return min(p * factor, 1.0), grad


def _fused_miss(a: np.ndarray, err: Errors, gradient: bool):
    """Fused perception: one channel, ``e_f = sum_i w_i e_i`` on the nearest beam."""
    n, m = err.sigma.size, a.size
    grad = np.zeros(n)
    if np.any(~np.isnan(err.stuck)) or np.any(err.loss > 0):
        raise ValueError("stuck and dropout faults are modelled for nearest perception only")
    w, ws = err.weights, err.weights * err.sigma
    big = space_time_correlation(err.corr, err.phi, m).reshape(n, m, n, m)
    cov = np.einsum("i,ikjl,j->kl", ws, big, ws)
    var = float(cov[0, 0])
    mu_f = float(w @ err.mean)
    if var <= 0.0:
        return float(np.all(mu_f > a)), grad
    sd = math.sqrt(var)
    b = (a - mu_f) / sd
    if np.any(b == np.inf):
        return 0.0, grad
    finite = np.isfinite(b) & (b > -CERTAIN_Z)
    if gradient and np.ptp(err.phi) > 0:
        raise ValueError("fused sensitivities need one correlation time for every sensor")
    if finite.sum() > CHANNEL_EXACT_CYCLES:  # long window: the grid, forward-mode derivative
        phi = float(cov[0, 1] / var) if m > 1 else 0.0
        bb = np.where(finite, b, -np.inf)
        p, dp = channel_recursion(bb, phi, db=np.where(finite, -b / sd, 0.0))
        return float(p[0]), float(dp[0]) * w * (err.corr @ ws) / sd
    c = cov[np.ix_(finite, finite)] / var
    p = orthant_probability(b[finite], c)
    if gradient:
        dp_dsd = float(orthant_gradient(b[finite], c) @ (-b[finite] / sd))
        grad = dp_dsd * w * (err.corr @ ws) / sd
    return p, grad


# ----------------------------------------------------------------------------- false alarms
def false_alarm_probability(threshold, err_sigma, err_mean, fan, reach, rho, mu_O, r_Y):
    """Per cycle and sensor, ``P(G_i + e_i < threshold)`` and its sigma derivative.

    Exposure: given nothing within r_Y, the nearest surface a sensor of field of view theta
    sees lies beyond g with probability ``exp(-mu_O (A(g) - A(r_Y)))``, ``A(g) = theta g^2 / 2
    + (2 + theta) rho g`` (Poisson discs of radius rho met by the sensor's fan), up to its
    reach, where it reads its range. ``fan`` [rad] and ``reach`` [m] are per sensor (for
    lengths measured from the outline). Returns ``(q, dq_dsigma)``, each ``(n,)``.
    """
    th, reach = np.asarray(fan, dtype=float), np.asarray(reach, dtype=float)
    s, mu = np.asarray(err_sigma, dtype=float), np.asarray(err_mean, dtype=float)

    def survive(g, t):
        return np.exp(-mu_O * (t * (g * g - r_Y * r_Y) / 2 + (2 + t) * rho * (g - r_Y)))

    upper = np.clip(threshold - mu + CERTAIN_Z * s, r_Y, reach)
    x, wq = np.polynomial.legendre.leggauss(FALSE_ALARM_NODES)
    g = r_Y + (upper - r_Y)[:, None] * (x[None, :] + 1) / 2
    dens = mu_O * (th[:, None] * g + (2 + th[:, None]) * rho) * survive(g, th[:, None]) * wq / 2
    dens = dens * (upper - r_Y)[:, None]
    safe = np.where(s > 0, s, 1.0)[:, None]
    z = (threshold - g - mu[:, None]) / safe
    zr = (threshold - reach - mu) / safe[:, 0]
    q = (dens * special.ndtr(z)).sum(axis=1) + survive(reach, th) * special.ndtr(zr)
    pdf = np.exp(-0.5 * z * z) / math.sqrt(2 * math.pi)
    dq = -(dens * pdf * z).sum(axis=1) / safe[:, 0]
    dq -= survive(reach, th) * np.exp(-0.5 * zr * zr) / math.sqrt(2 * math.pi) * zr / safe[:, 0]
    edge = np.clip(threshold - mu, r_Y, reach)  # sigma 0: a step at g = threshold - mu
    q0 = 1 - survive(edge, th) + np.where(threshold - mu > reach, survive(reach, th), 0.0)
    return np.where(s > 0, q, q0), np.where(s > 0, dq, 0.0)


def false_alarms(threshold, err: Errors, geom: Geometry, rho, mu_O, r_Y):
    """Robot-level false alarm per cycle below ``threshold`` and its gradient over sigma_i.

    Nearest: any sensor (their exposures and errors taken independent); fused: the nearest
    surface of the whole robot (the fans' exposures add) read with the fused error. A stuck
    sensor alarms always or never; a dropout keeps ``1 - p`` of a sensor's alarms.
    """
    if err.perception == "fused":
        w = err.weights
        sd = math.sqrt(max(float((w * err.sigma) @ err.corr @ (w * err.sigma)), 0.0))
        fan, reach = [geom.fan.sum()], [geom.reach.mean()]
        q, dq = false_alarm_probability(threshold, [sd], [w @ err.mean], fan, reach, rho, mu_O, r_Y)
        dsd = w * (err.corr @ (w * err.sigma)) / sd if sd > 0 else np.zeros_like(w)
        return float(q[0]), dq[0] * dsd
    args = (geom.fan, geom.reach, rho, mu_O, r_Y)
    q, dq = false_alarm_probability(threshold, err.sigma, err.mean, *args)
    stuck = ~np.isnan(err.stuck)
    q = np.where(stuck, (err.stuck < threshold) * 1.0, q * (1 - err.loss))
    dq = np.where(stuck, 0.0, dq * (1 - err.loss))
    others = np.array([np.prod(np.delete(1 - q, i)) for i in range(q.size)])
    return float(1 - np.prod(1 - q)), others * dq
