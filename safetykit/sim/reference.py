"""The slow reference of the simulator: plain numpy stepping, for the tests only.

The product is the compiled engine (:mod:`safetykit.sim.compiled`); this module steps the same
dynamics with plain numpy arrays, clear rather than fast, so that the tests can check the
engine on a handful of episodes (tests/sim/test_sim_engine.py) and probe single mechanisms
(one duty cycle of :func:`step`, one controller rule). It reads the same prepared chunk
(:func:`safetykit.sim.batch.prepare`: worlds, error, response, fault and control streams) as
the engine, so the two see the same random numbers; nothing in the package imports it.

What is stepped (docs/simulator.md): ray casting against the walls, cylinders and boxes
(closed form) and the site grid; the measurement models (:mod:`safetykit.sim.instruments`);
the zone controller of Algorithm 1 with its add-ons (``turn_commit``, ``speed_cap``, the
obstacle ``memory``, ``progress_escape``), the reaction delay, the deceleration limit and the
speed-dependent field; differential or holonomic drive with the midpoint-heading step; the
red-zone entries with and without a mover. Per duty cycle, from the controller's distance
estimates relative to the body outline (``rel = reading - exit distance of the beam``): red if
any ``rel < r_R``, yellow if any ``rel < r_Y``, else green; green aligns with the waypoint
(``omega = k_h sin alpha``) and drives at the cruise speed scaled by ``max(cos alpha, 0)``;
yellow is the Braitenberg vehicle; red backs up straight. The controller's gains are in
:class:`~safetykit.sim.params.ControllerGains`.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from safetykit.errors import DomainError
from safetykit.sim import instruments, movers
from safetykit.sim.batch import ChunkOutput, ChunkTask, prepare, sensing_block
from safetykit.sim.compiled import (
    backtrack_steps,
    body_clearance,
    empty_memory,
    escape_steps,
    progress_steps,
    signature_steps,
    start_poses,
)
from safetykit.sim.grid import march_many
from safetykit.sim.kernels import GREEN, RED, TINY, YELLOW
from safetykit.sim.params import BLOCK_STEPS, SimParams, noise_needed
from safetykit.sim.world import FAR, WorldBatch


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
    """Nearest ray-circle hit over all circles ``(episodes, c, 3)`` (centre x, y, radius) of
    the rays ``(episodes, rays)`` [m]; ``inf`` where none is hit.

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
    """Exact distance ``(episodes, rays)`` from each ray's mount to the nearest surface, capped
    at its range [m], from the poses ``(episodes,)`` among the padded obstacles."""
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
        d = march_many(site.grid, site.resolution, ox, oy, ux, uy, np.ascontiguousarray(d))
    return d


def measured(true: np.ndarray, errors: np.ndarray | None, params) -> np.ndarray:
    """Readings: true range plus the owning sensor's error, clipped to ``[0, range]`` [m].

    ``true`` is ``(episodes, rays)``; ``errors`` is ``(episodes, sensors)`` (every beam of a
    sensor shares that sensor's error for the duty cycle) or ``None`` for perfect readings.
    """
    if errors is None:
        return true
    return np.clip(true + errors[:, params.ray_sensor], 0.0, params.ray_range)


def zone_of(rel: np.ndarray, rel_act: np.ndarray, params, field=None) -> np.ndarray:
    """Zone per episode: red if any ``rel < r_R``, else yellow if any ``rel_act < r_Y``.

    ``rel`` and ``rel_act`` are ``(episodes, beams)`` outline-relative readings [m]; they
    differ only for the memory beam (its distance, and its projected passing clearance).
    ``field`` is :func:`protective_field` (the yellow radius at the present speed) or None
    (the declared r_Y). Returns ``(episodes,)`` codes GREEN, YELLOW, RED.
    """
    r_yellow = params.r_yellow if field is None else field[0]
    red = rel.min(axis=1) < params.r_red
    return np.where(red, RED, np.where(rel_act.min(axis=1) < r_yellow, YELLOW, GREEN))


def protective_field(speed: np.ndarray, params) -> tuple[np.ndarray, np.ndarray] | None:
    """The speed-dependent protective field: ``(r_Y(v), b_Y(v))`` per episode [m], or None.

    ``b_Y(v) = |v| t_r + v^2 / (2 a) + margin``
    (:func:`safetykit.spec.footprint.protective_band`) at the speed of the last cycle, capped
    by the declared band ``r_Y - r_R`` (a scanner switches among its fields up to the
    largest), and ``r_Y(v) = r_R + b_Y(v)`` (exactly the declared r_Y at the cap). None for a
    fixed field (docs/simulator.md, "Braking and reaction").
    """
    if not params.speed_field:
        return None
    band = params.r_yellow - params.r_red
    v = np.abs(speed)
    need = v * params.reaction_time + v * v / (2.0 * params.max_deceleration) + params.field_margin
    below = need < band
    return np.where(below, params.r_red + need, params.r_yellow), np.where(below, need, band)


def green_command(err, cos_a, hold, params) -> tuple[np.ndarray, np.ndarray]:
    """Green zone: align with the waypoint and move forward (v [m/s], omega [rad/s]).

    ``hold`` ``(episodes,)`` is +1 (-1) when a remembered obstacle within ``r_Y + b_Y`` is
    abeam on the left (right), else 0: the robot does not turn toward it, and holds its
    heading at the yellow speed until it has passed (it cannot see what it would turn into).
    """
    omega = np.clip(params.gains.heading_gain * err, -params.max_turn_rate, params.max_turn_rate)
    v = params.cruise_speed * np.maximum(cos_a, 0.0)
    held = hold * omega > 0.0
    v = np.where(held, params.cruise_speed * params.gains.yellow_speed_frac, v)
    return v, np.where(held, 0.0, omega)


def activation(rel_act, params, field=None) -> np.ndarray:
    """Metric Braitenberg activation ``clip((r_Y - rel) / b_Y, 0, 1)`` per beam [-] (with
    ``field``, :func:`protective_field`, the present r_Y and b_Y)."""
    if field is not None:
        return np.clip((field[0][:, None] - rel_act) / field[1][:, None], 0.0, 1.0)
    band = params.r_yellow - params.r_red
    return np.clip((params.r_yellow - rel_act) / band, 0.0, 1.0)


def webots_wheels(value: np.ndarray, params) -> tuple[np.ndarray, np.ndarray]:
    """Webots' Braitenberg wheel speeds from the delivered raw values [rad/s].

    ``speed_i = sum_j speed_unit M[j][i] (1 - value_j / value_range)`` over the steered
    lookup-table rays (Webots braitenberg.c; values unclipped), summed ray by ray.
    ``value`` is ``(episodes, rays)``; returns the left and right ``(episodes,)``.
    """
    ins = params.instruments
    scaled = 1.0 - value / params.value_range
    left = np.cumsum((params.speed_unit * ins.webots_l) * scaled, axis=1)[:, -1]
    right = np.cumsum((params.speed_unit * ins.webots_r) * scaled, axis=1)[:, -1]
    return left, right


def braitenberg_motion(wheels, params) -> tuple[np.ndarray | float, np.ndarray | float]:
    """Forward speed [m/s] and turn rate [rad/s] of the Webots wheel speeds ``(left, right)``
    [rad/s], or the metric form's cruise speed and no turn when ``wheels`` is None."""
    if wheels is None:
        return params.cruise_speed * params.gains.yellow_speed_frac, 0.0
    left, right = wheels[0] * params.wheel_radius, wheels[1] * params.wheel_radius
    return 0.5 * (left + right), (right - left) / params.axle_track


def committed_turn(act, signal, path, err, turn_dir, hold, params):
    """The ``turn_commit`` add-on's turn rate [rad/s] and committed direction.

    With something ahead (an activated beam in the path corridor) the turn's size is
    ``max(|S|, frontal)`` and its direction the sign of ``S`` (the goal's side on a tie) when
    the obstacle first appears ahead, then kept while anything is ahead: the commitment stops
    the left-right dithering of a Braitenberg vehicle between two obstacles, where ``S``
    changes sign from one cycle to the next. With nothing ahead the turn is the Braitenberg
    ``S`` plus the green zone's turn toward the waypoint, unless that turn is toward the
    obstacle (against ``S``, or toward a remembered obstacle abeam): the robot slides along an
    obstacle toward its goal instead of following it away.
    """
    frontal = (act * path).max(axis=1)
    tie = np.where(err < 0.0, -1.0, 1.0)
    side = np.where(signal > 0.0, 1.0, np.where(signal < 0.0, -1.0, tie))
    ahead = frontal > 0.0
    turn_dir = np.where(ahead, np.where(turn_dir == 0, side, turn_dir), 0.0)
    size = np.maximum(np.abs(signal), frontal)
    w = params.max_turn_rate
    homing = params.gains.yellow_homing * np.clip(params.gains.heading_gain * err, -w, w)
    homing = np.where((homing * signal < 0.0) | (homing * hold > 0.0), 0.0, homing)
    omega = np.where(ahead, w * np.clip(turn_dir * size, -1.0, 1.0), w * signal + homing)
    return np.clip(omega, -w, w), turn_dir


def speed_caps(rel, front, rear, params) -> tuple[np.ndarray, np.ndarray]:
    """The ``speed_cap`` add-on: largest safe forward and backward speeds [m/s].

    For every beam at most ``gap / (factor * T_turn)`` with ``gap = rel - r_R - brake_margin
    * b_Y`` and ``T_turn`` the time to turn a quarter circle, so the robot never closes on
    what it sees faster than it can turn away (forward motion stops ``brake_margin * b_Y``
    above r_R).
    """
    band = params.r_yellow - params.r_red
    gap = np.maximum(rel - params.r_red - params.gains.brake_margin * band, 0.0)
    return _speed_cap(gap, front, params), _speed_cap(gap, rear, params)


def _speed_cap(gap, factor, params) -> np.ndarray:
    """``min over beams of gap / (factor * T_turn)`` [m/s]; beams with factor 0 do not limit."""
    closing = factor * params.turn_time
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(closing > 0.0, gap / closing, np.inf).min(axis=1)


def limit(v: np.ndarray, omega: np.ndarray, params) -> tuple[np.ndarray, np.ndarray]:
    """Apply the drive's limits: wheel-speed clipping (differential) or independent limits."""
    if params.holonomic:
        w = params.max_turn_rate
        return np.clip(v, -params.max_speed, params.max_speed), np.clip(omega, -w, w)
    half = 0.5 * params.axle_track
    left = np.clip(v - omega * half, -params.max_speed, params.max_speed)
    right = np.clip(v + omega * half, -params.max_speed, params.max_speed)
    return 0.5 * (left + right), (right - left) / params.axle_track


def command(beams, zone, err, cos_a, backing, turn_dir, hold, params, wheels=None, field=None):
    """Commanded and limited ``(v, omega)`` and the committed turn direction, per episode.

    Algorithm 1 (no add-ons): green aligns with the waypoint and drives
    (:func:`green_command`); yellow applies the Braitenberg vehicle: the Webots wheel speeds
    ``wheels`` (:func:`webots_wheels`, raw-valued sensors, or None) plus the metric turn
    ``w_max S`` at the cruise speed; red moves straight backward at ``backup_speed_frac`` of
    the cruise speed. The add-ons: ``turn_commit`` replaces the yellow turn by
    :func:`committed_turn` (on ``S + omega_webots / w_max``) and keeps turning while backing
    out of red; ``speed_cap`` caps both speeds by :func:`speed_caps`. ``backing``
    ``(episodes,)`` marks a ``progress_escape`` backtrack (straight back, whatever the zone);
    ``hold`` as in :func:`green_command`; ``field`` is :func:`protective_field` or None.
    Green clears the commitment.

    ``beams`` is ``(rel, rel_act, turn, front, rear, path)``, each ``(episodes, beams)`` (the
    rays, then the memory beam) or ``(beams,)``: the outline-relative distances [m], which cap
    the speeds, and the readings that drive the activation; the metric Braitenberg turn weight
    (positive = left), the frontal factor ``max(cos phi, 0)`` and the rear factor ``max(-cos
    phi, 0)`` [-]; 1 where the beam's hit point lies ahead inside the corridor the body sweeps
    (widened by r_R and a share of the band), else 0. ``err``, ``cos_a`` ``(episodes,)``: the
    heading error to the target (``sin alpha`` ahead, ``+-1`` behind) and the cosine of the
    angle to it; ``turn_dir`` the committed turn direction (+1 left, -1 right, 0 none yet).
    """
    rel, rel_act, turn, front, rear, path = beams
    gv, gw = green_command(err, cos_a, hold, params)
    act = activation(rel_act, params, field)
    signal = np.cumsum(act * turn, axis=1)[:, -1]  # sequential, as the compiled loop
    yellow_v, webots_w = braitenberg_motion(wheels, params)
    w = params.max_turn_rate
    if params.has("turn_commit"):
        aw, turn_dir = committed_turn(act, signal + webots_w / w, path, err, turn_dir, hold, params)
        red_w = aw
    else:
        aw, turn_dir, red_w = np.clip(w * signal, -w, w) + webots_w, np.zeros_like(err), 0.0
    back_speed = params.gains.backup_speed_frac * params.cruise_speed
    if params.has("speed_cap"):
        ahead, behind = speed_caps(rel, front, rear, params)
        yv, back = np.minimum(yellow_v, ahead), -np.minimum(back_speed, behind)
    else:
        yv, back = yellow_v + np.zeros_like(err), -back_speed + np.zeros_like(err)
    turn_dir = np.where(zone == GREEN, 0, turn_dir)
    v = np.where(zone == GREEN, gv, np.where(zone == YELLOW, yv, back))
    omega = np.where(zone == GREEN, gw, np.where(zone == YELLOW, aw, red_w))
    v, omega = np.where(backing, back, v), np.where(backing, 0.0, omega)
    return (*limit(v, omega, params), turn_dir)


def delay(line: np.ndarray | None, v, omega, t: int):
    """The reaction delay: store this cycle's command, return the one of cycle ``t - n_r``.

    ``line`` ``(episodes, n_r, 2)`` holds the last n_r commands (slot ``t mod n_r``, zeros
    before the first: the robot stands until its first command acts); None is no delay.
    """
    if line is None:
        return v, omega
    slot = t % line.shape[1]
    late_v, late_w = line[:, slot, 0].copy(), line[:, slot, 1].copy()
    line[:, slot, 0], line[:, slot, 1] = v, omega
    return late_v, late_w


def decelerate(v, omega, speed, params):
    """The speed within ``speed -+ a tau`` of the last cycle's (``a`` = max_deceleration, for
    braking and accelerating alike); a differential drive's turn rate then within what the
    wheels have left, ``2 (v_max - |v|) / b``. ``a = 0``: unchanged."""
    a = params.max_deceleration
    if a <= 0.0:
        return v, omega
    step = a * params.tau
    v = np.minimum(np.maximum(v, speed - step), speed + step)
    if not params.holonomic:
        w = 2.0 * (params.max_speed - np.abs(v)) / params.axle_track
        omega = np.minimum(np.maximum(omega, -w), w)
    return v, omega


def integrate(x, y, theta, v, omega, tau: float):
    """One duty cycle of unicycle motion with the midpoint heading; returns new x, y, theta."""
    mid = theta + 0.5 * omega * tau
    return x + v * tau * np.cos(mid), y + v * tau * np.sin(mid), theta + omega * tau


def remember(s: dict, params: SimParams, t: int, ox, oy, ux, uy, reading, rel) -> None:
    """Store this step's hits within ``r_Y + b_Y`` in the obstacle memory (in place).

    Window ``w = (t // stride) % slots`` owns four slots: ``4w + side`` (side 0: beams
    pointing left, 1: right) holds the nearest hit of that side during the window, and
    ``4w + 2 + side`` the latest hit of the outermost beam of that side that saw anything
    within reach. They are emptied when the window starts. The outermost hits keep the
    last-seen edge of an obstacle the robot is turning away from or passing.
    """
    stride = params.memory_stride
    window = (t // stride) % params.gains.memory_slots
    mem = s["mem"]
    if t % stride == 0:
        mem[:, 4 * window : 4 * window + 4, :2] = FAR
        mem[:, 4 * window : 4 * window + 4, 2] = np.inf
    rows = np.arange(rel.shape[0])
    reach = params.r_yellow + (params.r_yellow - params.r_red)

    def store(mask, slot, j, value):
        mem[mask, slot, 0] = (ox[rows, j] + reading[rows, j] * ux[rows, j])[mask]
        mem[mask, slot, 1] = (oy[rows, j] + reading[rows, j] * uy[rows, j])[mask]
        mem[mask, slot, 2] = value[mask]

    for side in (0, 1):
        on_side = params.ray_side == side
        masked = np.where(on_side, rel, np.inf)
        j = masked.argmin(axis=1)
        nearest = masked[rows, j]
        slot = 4 * window + side
        store((nearest < reach) & (nearest < mem[:, slot, 2]), slot, j, nearest)
        outer = np.where(on_side & (rel < reach), params.ray_outer, -1.0)
        j = outer.argmax(axis=1)
        store(outer[rows, j] >= 0.0, 4 * window + 2 + side, j, rel[rows, j])


def _contradicted(q, ox, oy, ux, uy, reading, eps: float) -> np.ndarray:
    """``(episodes,)``: a current ray passes within ``eps`` of point ``q`` ``(episodes, 2)``
    and reads more than ``eps`` beyond it (free-space carving)."""
    dx, dy = q[:, 0, None] - ox, q[:, 1, None] - oy
    along = dx * ux + dy * uy
    lateral = np.abs(dx * uy - dy * ux)
    return ((along > 0.0) & (lateral < eps) & (reading > along + eps)).any(axis=1)


def _memory_geometry(s: dict, params: SimParams):
    """Per remembered point: along, across [m] (robot frame), distance from the centre,
    distance from the outline and projected clearance [m], each ``(episodes, slots)``."""
    x, y, th = s["x"], s["y"], s["th"]
    mem = s["mem"]
    band = params.r_yellow - params.r_red
    dx, dy = mem[:, :, 0] - x[:, None], mem[:, :, 1] - y[:, None]
    ct, st = np.cos(th)[:, None], np.sin(th)[:, None]
    along, across = dx * ct + dy * st, dy * ct - dx * st
    dist = np.sqrt(dx * dx + dy * dy)
    rel_all = dist - params.radius
    passing = np.where(along > 0.0, np.abs(across) - params.radius, rel_all)
    act_all = np.maximum(np.minimum(rel_all, passing), rel_all - band)
    return along, across, dist, rel_all, act_all


def memory_beam(s: dict, params: SimParams, t: int, rays):
    """The most pressing remembered point as a beam: ``rel``, ``rel_act`` [m], ``turn``,
    ``front``, ``rear``, ``path`` [-], and ``hold``, each ``(episodes,)`` (factors as in
    :func:`command`).

    Each point's *projected* clearance is ``|cross| - R`` for a point ahead (its clearance
    when passed on the present heading; ``cross`` its lateral offset), floored at
    ``rel - b_Y`` so a point acts from ``r_Y + b_Y`` on. The beam is the point with the
    smallest projected clearance (``rel_act``); its ``rel`` is the smallest distance of any
    remembered point from the outline (red zone, speed caps). Both candidates are first
    checked against the current rays ``rays = (ox, oy, ux, uy, reading)``: a point that a ray
    passes within ``carve_frac * b_Y`` of and reads beyond is forgotten (free-space carving,
    so the memory only stands in for what the sensors cannot see now, and a sensor error
    that overshoots erases a remembered obstacle as it would in any occupancy map). The
    nearest point, if within reach, is copied into the current slot, so an obstacle stays
    remembered while the robot is beside it. ``hold`` (see
    :func:`green_command`) is the side (+1 left, -1 right) of the
    nearest remembered point if it is within reach and not behind (bearing within 120 deg
    of the heading), else 0.
    """
    mem = s["mem"]
    band = params.r_yellow - params.r_red
    rows = np.arange(mem.shape[0])
    along, across, dist, rel_all, act_all = _memory_geometry(s, params)
    eps = params.gains.carve_frac * band
    carved = np.zeros(rows.shape[0], dtype=bool)
    ox, oy, ux, uy, reading = rays
    for index in (act_all.argmin(axis=1), dist.argmin(axis=1)):
        bad = _contradicted(mem[rows, index, :2], ox, oy, ux, uy, reading, eps)
        mem[rows[bad], index[bad], :2] = FAR
        mem[rows[bad], index[bad], 2] = np.inf
        carved |= bad
    if carved.any():
        along, across, dist, rel_all, act_all = _memory_geometry(s, params)
    k, near = act_all.argmin(axis=1), dist.argmin(axis=1)
    rel, rel_act = rel_all[rows, near], act_all[rows, k]
    cos_phi, side = along[rows, k] / np.maximum(dist[rows, k], TINY), across[rows, k]
    front = np.maximum(cos_phi, 0.0)
    turn = np.where(side > 0.0, -front, np.where(side < 0.0, front, 0.0))
    slot = 4 * ((t // params.memory_stride) % params.gains.memory_slots) + (
        across[rows, near] < 0.0
    )
    refresh = (rel < params.r_yellow + band) & (rel < mem[rows, slot, 2])
    qx, qy = mem[rows, near, 0], mem[rows, near, 1]
    mem[rows[refresh], slot[refresh], 0] = qx[refresh]
    mem[rows[refresh], slot[refresh], 1] = qy[refresh]
    mem[rows[refresh], slot[refresh], 2] = rel[refresh]
    abeam = (rel < params.r_yellow + band) & (along[rows, near] > -0.5 * dist[rows, near])
    hold = np.where(abeam, np.sign(across[rows, near]), 0.0)
    path = (along[rows, k] > 0.0) & (np.abs(side) < params.corridor)
    return rel, rel_act, turn, front, np.maximum(-cos_phi, 0.0), path * 1.0, hold


def initial_state(params: SimParams, batch: WorldBatch) -> dict[str, Any]:
    """Chunk state at t = 0 (:func:`safetykit.sim.compiled.start_poses`)."""
    e = batch.waypoints.shape[0]
    x, y, th, clr = start_poses(params, batch)
    ints = ("steps", "coll", "cont", "esc", "zone", "sig_t", "best_t", "back", "ntrap", "coll_mv")
    s: dict[str, Any] = {name: np.zeros(e, dtype=np.int64) for name in ints}
    for name in ("dir", "travelled", "sig_x", "sig_y", "esc_head", "spd", "imp_sum", "imp_max"):
        s[name] = np.zeros(e)
    s.update(
        id=np.arange(e),
        x=x,
        y=y,
        th=th,
        wp=np.ones(e, dtype=np.int64),
        best=np.full(e, np.inf),
        clr=clr,
        min_clr=clr.copy(),
        was_red=clr < params.r_red,
        has_sig=np.zeros(e, dtype=bool),
        circles=batch.circles,
        boxes=batch.boxes,
        waypoints=batch.waypoints,
        n_wp=batch.n_waypoints,
        mem=empty_memory(e, params.gains.memory_slots),
        dline=np.zeros((e, params.reaction_cycles, 2)) if params.reaction_cycles else None,
    )
    return s


def perceive(s: dict, params: SimParams, t: int, inputs):
    """Ray origins and directions, the controller's distances and the delivered values.

    ``inputs`` is ``(err_m, err_raw, z, override)``, this cycle's rows of a
    :class:`SensingBlock` (or ``None`` for a noiseless, faultless cycle). Returns
    ``(ox, oy, ux, uy, reading, value)``, each ``(episodes, rays)``: ``reading`` is the
    distance the controller uses (the fused one under ``perception: fused``), ``value``
    what the sensors deliver (raw values for lookup-table sensors).
    """
    x, y, th = s["x"], s["y"], s["th"]
    ox, oy, ux, uy = ray_origins(x, y, th, params)
    true = ranges_from(ox, oy, ux, uy, params, s["circles"], s["boxes"])
    err_m, err_raw, z, override = inputs if inputs is not None else (None,) * 4
    no_return = no_return_mask(params, t, x.shape[0]) if params.faults else None
    value, reading = instruments.deliver(true, err_m, err_raw, z, no_return, override, params)
    if params.perception == "fused":
        near = instruments.decision_distance(true, params)
        _, at_yellow = instruments.deliver(near, err_m, err_raw, z, no_return, override, params)
        reading = instruments.fused_estimate(true, at_yellow, params)
    return ox, oy, ux, uy, reading, value


def step(s: dict, params: SimParams, t: int, inputs, uniforms, n_escape: int) -> None:
    """Advance every episode of the working state ``s`` from step ``t`` to ``t + 1`` (in place).

    ``inputs`` as in :func:`perceive`; ``uniforms`` is ``(episodes,)``. The add-ons of
    ``controller.addons`` switch parts on: ``memory`` (the remembered beam and the green
    ``hold``), ``progress_escape`` (the no-progress trap and a signature that follows the
    latest red entry); ``speed_cap`` and ``turn_commit`` act in :func:`command`.
    """
    x, y, th = s["x"], s["y"], s["th"]
    ox, oy, ux, uy, reading, value = perceive(s, params, t, inputs)
    wheels = webots_wheels(value, params) if params.instruments.webots else None
    rel = reading - params.ray_exit
    beams = [rel, rel] + [
        np.broadcast_to(a, rel.shape) for a in (params.ray_turn, params.ray_front, params.ray_rear)
    ]
    ahead = params.ray_x + reading * np.cos(params.ray_angle)
    lateral = params.ray_y + reading * np.sin(params.ray_angle)
    beams.append(((ahead > 0.0) & (np.abs(lateral) < params.corridor)) * 1.0)
    hold = np.zeros(x.shape[0])
    if params.memory_stride:
        remember(s, params, t, ox, oy, ux, uy, reading, rel)
        *extra, hold = memory_beam(s, params, t, (ox, oy, ux, uy, reading))
        beams = [np.concatenate([b, e[:, None]], axis=1) for b, e in zip(beams, extra, strict=True)]
    field = protective_field(s["spd"], params)
    zone = zone_of(beams[0], beams[1], params, field)
    # Algorithm 1, line 5: on entering red, the first signature is stored; a red entry near
    # it (and older than the signature time) is a trap: random heading, and the signature is
    # updated. With progress_escape, a red entry far from it replaces it too.
    entry = (zone == RED) & (s["zone"] != RED)
    sig_r = params.gains.signature_radius_frac * (params.radius + params.r_yellow)
    near = s["has_sig"] & (np.hypot(x - s["sig_x"], y - s["sig_y"]) < sig_r)
    trigger = entry & near & (t - s["sig_t"] >= signature_steps(params))
    escape = params.has("progress_escape")
    store = entry & ((~near if escape else ~s["has_sig"]) | trigger)
    s["esc_head"] = np.where(trigger, math.pi * (2.0 * uniforms - 1.0), s["esc_head"])
    s["esc"] = np.where(trigger, n_escape, s["esc"])
    s["sig_x"] = np.where(store, x, s["sig_x"])
    s["sig_y"] = np.where(store, y, s["sig_y"])
    s["sig_t"] = np.where(store, t, s["sig_t"])
    s["has_sig"] = s["has_sig"] | store
    s["zone"] = zone
    rows = np.arange(x.shape[0])
    gx, gy = s["waypoints"][rows, s["wp"], 0], s["waypoints"][rows, s["wp"], 1]
    escaping = s["esc"] > 0
    tx = np.where(escaping, np.cos(s["esc_head"]), gx - x)
    ty = np.where(escaping, np.sin(s["esc_head"]), gy - y)
    norm = np.maximum(np.sqrt(tx * tx + ty * ty), TINY)
    ct, st = np.cos(th), np.sin(th)
    cos_a, sin_a = (ct * tx + st * ty) / norm, (ct * ty - st * tx) / norm
    err = np.where(cos_a >= 0.0, sin_a, np.where(sin_a >= 0.0, 1.0, -1.0))  # +-1 behind
    backing = s["back"] > 0
    v, omega, s["dir"] = command(
        beams, zone, err, cos_a, backing, s["dir"], hold, params, wheels, field
    )
    # Braking (docs/simulator.md): the command acts n_r cycles late, the speed changes by at
    # most a tau per cycle.
    v, omega = delay(s["dline"], v, omega, t)
    v, omega = decelerate(v, omega, s["spd"], params)
    s["back"] = np.maximum(s["back"] - 1, 0)
    s["esc"] = np.where(backing, s["esc"], np.maximum(s["esc"] - 1, 0))
    # progress_escape: no progress toward the waypoint for a while: trapped (the barricade
    # of Sec. IV-B): backtrack, then a random heading (Algorithm 1, line 5), held longer on
    # each further trap without progress (``escape_cap``).
    dist = np.hypot(gx - x, gy - y)
    gain = dist < s["best"] - params.gains.progress_frac * (params.radius + params.r_yellow)
    s["best"] = np.where(gain, dist, s["best"])
    s["best_t"] = np.where(gain, t, s["best_t"])
    s["ntrap"] = np.where(gain, 0, s["ntrap"])
    stuck = (t - s["best_t"] >= progress_steps(params)) & escape
    s["back"] = np.where(stuck, backtrack_steps(params), s["back"])
    longer = n_escape * (1 + np.minimum(s["ntrap"], params.gains.escape_cap))
    s["esc"] = np.where(stuck, longer, s["esc"])
    s["ntrap"] = np.where(stuck, s["ntrap"] + 1, s["ntrap"])
    s["esc_head"] = np.where(stuck, math.pi * (2.0 * uniforms - 1.0), s["esc_head"])
    s["best"] = np.where(stuck, dist, s["best"])
    s["best_t"] = np.where(stuck, t, s["best_t"])
    nx, ny, nth = integrate(x, y, th, v, omega, params.tau)
    clr = body_clearance(nx, ny, nth, params, s["circles"], s["boxes"])
    contact = clr < 0.0  # the move is cancelled (the turn is kept: a disc turns freely)
    kept = s["clr"]
    if params.footprint is not None:  # a polygon keeps the turn only if the turn is clear
        turned = body_clearance(x, y, nth, params, s["circles"], s["boxes"])
        turn_ok = contact & (turned >= 0.0)
        nth = np.where(contact & ~turn_ok, th, nth)
        kept = np.where(turn_ok, turned, kept)
    s["th"] = nth
    nx, ny, clr = (
        np.where(contact, x, nx),
        np.where(contact, y, ny),
        np.where(contact, kept, clr),
    )
    s["cont"] += contact
    s["spd"] = np.where(contact, 0.0, v)  # a cancelled move: the robot stands
    s["travelled"] += np.hypot(nx - x, ny - y)
    s["x"], s["y"] = nx, ny
    red = clr < params.r_red
    entered = red & ~s["was_red"]
    s["coll"] += entered
    speed = np.where(entered, np.abs(v), 0.0)  # the move that entered, also a cancelled one
    s["imp_sum"] += speed
    s["imp_max"] = np.maximum(s["imp_max"], speed)
    s["was_red"], s["clr"] = red, clr
    s["min_clr"] = np.minimum(s["min_clr"], clr)
    s["steps"] += 1
    reached = np.hypot(nx - gx, ny - gy) < params.goal_tolerance
    s["wp"] += reached
    s["best"] = np.where(reached, np.inf, s["best"])
    s["ntrap"] = np.where(reached, 0, s["ntrap"])


def run_chunk(task: ChunkTask) -> ChunkOutput:
    """Simulate one chunk with the plain numpy stepping (the outcomes of the compiled engine).

    The reactive controller only: ``path_follow`` is held to closed forms instead
    (tests/sim/test_path_follow.py).
    """
    params = task.params
    if params.path_follow:
        raise DomainError("the reference stepping has the reactive controller only")
    worlds, batch, streams, control_rngs, sigma = prepare(task)
    crowd, batch, mbase = movers.for_chunk(task, worlds, batch)
    max_steps = params.max_steps(task.mission)
    n_escape = escape_steps(params)
    draw_noise = noise_needed(params, sigma)
    k = len(worlds)
    out: dict[str, np.ndarray] = {
        n: np.zeros(k, dtype=np.int64) for n in ("steps", "coll", "cont", "coll_mv")
    }
    out.update(success=np.zeros(k, bool), travelled=np.zeros(k), min_clr=np.zeros(k))
    out.update(imp_sum=np.zeros(k), imp_max=np.zeros(k))
    record: dict[int, list] = {j: [] for j in range(k) if int(task.episodes[j]) in task.record}
    s: dict[str, Any] = initial_state(params, batch)
    s["mbase"] = mbase
    for j in record:
        record[j].append((s["x"][j], s["y"][j], False))
    t = 0
    while s["id"].size:
        if t % BLOCK_STEPS == 0:
            ids = s["id"]
            block = sensing_block(
                params, [streams[i] for i in ids], sigma[ids], t, BLOCK_STEPS, draw_noise
            )
            s["unif"] = np.stack([control_rngs[i].random(BLOCK_STEPS) for i in ids])
            s["mpos"] = None if crowd is None else crowd.block(ids, t, BLOCK_STEPS)
        col = t % BLOCK_STEPS
        before = s["coll"].copy()
        if crowd is not None:  # the movers' positions of this cycle (docs/simulator.md)
            movers.place(s["circles"], s["mbase"], s["mpos"][:, col])
        step(s, params, t, block.at(col), s["unif"][:, col], n_escape)
        if crowd is not None:
            s["coll_mv"] += moving_entries(s, params, s["coll"] > before)
        t += 1
        for row in np.flatnonzero(np.isin(s["id"], list(record))):
            record[s["id"][row]].append((s["x"][row], s["y"][row], s["coll"][row] > before[row]))
        success = s["wp"] >= s["n_wp"]
        done = success | (s["steps"] >= max_steps)
        if done.any():
            fin, ids = np.flatnonzero(done), s["id"][done]
            out["steps"][ids], out["coll"][ids] = s["steps"][fin], s["coll"][fin]
            out["cont"][ids], out["success"][ids] = s["cont"][fin], success[fin]
            out["travelled"][ids], out["min_clr"][ids] = s["travelled"][fin], s["min_clr"][fin]
            out["coll_mv"][ids] = s["coll_mv"][fin]
            out["imp_sum"][ids], out["imp_max"][ids] = s["imp_sum"][fin], s["imp_max"][fin]
            s = {name: (v if v is None else v[~done]) for name, v in s.items()}
            block = block.keep(~done)
    return ChunkOutput(
        episodes=np.asarray(task.episodes),
        steps=out["steps"],
        collisions=out["coll"],
        contacts=out["cont"],
        success=out["success"],
        travelled=out["travelled"],
        min_clearance=out["min_clr"],
        trajectories=_trajectories(task, worlds, record),
        collisions_moving=out["coll_mv"],
        impact_speed_sum=out["imp_sum"],
        impact_speed_max=out["imp_max"],
        person_in_occupied_cells=None if crowd is None else crowd.occupied_cells(out["steps"]),
    )


def _trajectories(task: ChunkTask, worlds, record: dict) -> dict:
    """Recorded paths as ``{global episode: (xy, collision points, world)}``."""
    result = {}
    for j, rows in record.items():
        xy = np.array([(px, py) for px, py, _ in rows], dtype=float).reshape(-1, 2)
        hits = np.array([hit for _, _, hit in rows], dtype=bool)
        result[int(task.episodes[j])] = (xy, xy[hits], worlds[j])
    return result


def no_return_mask(params, t: int, episodes: int) -> np.ndarray | None:
    """``(episodes, rays)`` blind rays at step ``t`` (None when no blind fault is on)."""
    flag, start, end = params.blind
    on = (flag > 0.0) & (start <= t) & (t < end)
    if not on.any():
        return None
    return np.broadcast_to(on, (episodes, on.shape[0]))


def moving_entries(s: dict, params: SimParams, entered: np.ndarray) -> np.ndarray:
    """Which of this cycle's red-zone entries ``entered`` have a mover within r_R of the
    outline (numpy state ``s`` with ``circles`` and ``mbase``): collisions with movers (the
    arithmetic of the compiled kernel's ``_mover_gap``, operation for operation)."""
    n = sum(m.count for m in params.movers)
    circles = s["circles"]
    rows = np.arange(circles.shape[0])[:, None]
    slots = circles[rows, s["mbase"][:, None] + np.arange(n)]
    dx, dy = slots[:, :, 0] - s["x"][:, None], slots[:, :, 1] - s["y"][:, None]
    gap = (np.sqrt(dx * dx + dy * dy) - slots[:, :, 2]).min(axis=1) - params.radius
    return entered & (gap < params.r_red)
