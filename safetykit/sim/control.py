"""The zone controller of Algorithm 1, its add-ons, and the drive kinematics (numpy reference).

What the spec declares (``controller``, docs/sensors.md): the perception rule and the
add-ons beyond Algorithm 1, each a switch (``SimParams.has``). Per duty cycle, from the
controller's distance estimates relative to the body outline
(``rel = reading - exit distance of the beam``):

- zone: red if any ``rel < r_R``, yellow if any ``rel < r_Y``, else green (Alg. 1, SENSE);
  under ``perception: fused`` the readings carry the weighted fused error
  (:func:`safetykit.sim.instruments.fused_estimate`);
- green: turn toward the next waypoint, ``omega = k_h * err`` with the heading error
  ``err = sin alpha`` (alpha the angle to the waypoint; +-1 when it is behind), and move
  forward at cruise speed, scaled by ``max(cos alpha, 0)`` so the robot turns on the spot
  toward a waypoint behind it (Alg. 1, line 3). The sine form needs no arctangent, so the
  numpy and compiled engines compute it bit for bit alike;
- yellow: the Braitenberg vehicle (Alg. 1, line 4) on what the sensors deliver: for
  lookup-table sensors with steering weights, Webots' wheel speeds on the raw values
  (:func:`webots_wheels`); for metre-valued beams the activation
  ``a = clip((r_Y - rel) / b_Y, 0, 1)`` (0 at the yellow edge, 1 at the red edge) and the turn
  ``w_max S``, ``S = sum_j turn_j a_j`` with ``turn_j`` from the steering weights
  (``M_left - M_right``, normalised) or, for lidar and depth beams, a Gaussian over the beam
  angle pointing away from the beam's side, at the cruise speed;
- red: move straight backward (Alg. 1, "Move backward"); the signature (Alg. 1 line 5) lives
  in :mod:`safetykit.sim.batch`.

The add-ons (all on by default, the controller the built-in robots were tuned with):
``turn_commit`` (:func:`committed_turn`: with an obstacle in the path ahead the robot turns
by at least that beam's activation, in a direction committed when the obstacle appeared;
with nothing ahead it adds the green turn toward the waypoint where that does not turn it
toward the obstacle; it keeps turning while backing out of red), ``speed_cap``
(:func:`speed_caps`: nothing seen is approached faster than the robot can turn away), and
in :mod:`safetykit.sim.batch` ``memory`` (:mod:`safetykit.sim.memory`: measured hit points
offered as one more beam, for the blind sectors between single-ray sensors and beside a
forward camera; in green the robot does not turn toward a remembered obstacle abeam,
``hold``) and ``progress_escape`` (a robot without progress toward its waypoint counts as
barricaded, Sec. IV-B, and takes a random heading, held longer on each further trap). An
obstacle counts as in the path only within ``r_R`` plus a share of the band of the swept
corridor (``corridor_frac``), so a gap the body passes without entering the red zone does not
make it turn away. The gains are in :class:`~safetykit.sim.params.ControllerGains`.

Differential drive: wheel speeds ``v -+ omega b / 2`` clipped to +-max_speed, then back to
``(v, omega)``. Holonomic: speed and turn rate limited independently (no wheel coupling).
Integration: the exact midpoint-heading step ``x += v tau cos(theta + omega tau / 2)``.
"""

from __future__ import annotations

import numpy as np

GREEN, YELLOW, RED = 0, 1, 2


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


def heading_error(sin_a: np.ndarray, cos_a: np.ndarray) -> np.ndarray:
    """``sin alpha`` ahead, ``+-1`` behind: the green zone's steering error [-]."""
    return np.where(cos_a >= 0.0, sin_a, np.where(sin_a >= 0.0, 1.0, -1.0))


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


def command(
    rel, rel_act, turn, front, rear, path, zone, err, cos_a, backing, turn_dir, hold, params,
    wheels=None, field=None,
):  # fmt: skip
    """Commanded and limited ``(v, omega)`` and the committed turn direction, per episode.

    Algorithm 1 (no add-ons): green aligns with the waypoint and drives
    (:func:`green_command`); yellow applies the Braitenberg vehicle: the Webots wheel speeds
    ``wheels`` (raw-valued sensors) plus the metric turn ``w_max S`` at the cruise speed;
    red moves straight backward at ``backup_speed_frac`` of the cruise speed. The add-ons:
    ``turn_commit`` replaces the yellow turn by :func:`committed_turn` (on
    ``S + omega_webots / w_max``) and keeps turning while backing out of red; ``speed_cap``
    caps both speeds by :func:`speed_caps`. ``backing`` ``(episodes,)`` marks a
    ``progress_escape`` backtrack (straight back, whatever the zone); ``hold`` as in
    :func:`green_command`. Green clears the commitment.

    Parameters
    ----------
    rel, rel_act
        ``(episodes, beams)`` outline-relative readings [m] (the rays, then the memory beam):
        distances, which cap the speeds, and the readings that drive the activation.
    turn, front, rear
        ``(episodes, beams)`` or ``(beams,)``: metric Braitenberg turn weight (positive =
        left), frontal factor ``max(cos phi, 0)`` and rear factor ``max(-cos phi, 0)`` [-].
    path
        ``(episodes, beams)``: 1 where the beam's hit point lies ahead inside the corridor the
        body sweeps, widened by r_R and a share of the band, else 0.
    err, cos_a
        ``(episodes,)`` heading error to the target (:func:`heading_error`) and the cosine of
        the angle to it.
    turn_dir
        ``(episodes,)`` committed turn direction (+1 left, -1 right, 0 none yet).
    wheels
        Webots wheel speeds ``(left, right)`` [rad/s] (:func:`webots_wheels`) or None.
    field
        The speed-dependent field (:func:`protective_field`) or None.
    """
    gv, gw = green_command(err, cos_a, hold, params)
    act = activation(rel_act, params, field)
    signal = np.cumsum(act * turn, axis=1)[:, -1]  # sequential, as the compiled loop
    yellow_v, webots_w = braitenberg_motion(wheels, params)
    w = params.max_turn_rate
    if params.has("turn_commit"):
        aw, turn_dir = committed_turn(act, signal + webots_w / w, path, err, turn_dir, hold,
                                      params)  # fmt: skip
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
