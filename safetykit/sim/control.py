"""The zone controller of Algorithm 1 and the drive kinematics (numpy reference).

Per duty cycle, from the *measured* readings relative to the body outline
(``rel = reading - exit distance of the beam``):

- zone: red if any ``rel < r_R``, yellow if any ``rel < r_Y``, else green (Alg. 1, SENSE);
- green: turn toward the next waypoint, ``omega = k_h * err`` with the heading error
  ``err = sin alpha`` (alpha the angle to the waypoint; +-1 when it is behind), and move
  forward at cruise speed, scaled by ``max(cos alpha, 0)`` so the robot turns on the spot
  toward a waypoint behind it (Alg. 1, line 3). The sine form needs no arctangent, so the
  numpy and compiled engines compute it bit for bit alike;
- yellow: Braitenberg avoidance (Alg. 1, line 4). Each beam has an activation
  ``a = clip((r_Y - rel) / b_Y, 0, 1)``, 0 at the yellow edge and 1 at the red edge (the metric
  analogue of Webots' ``value / 2000``, which grows as the obstacle nears). The turn signal is
  ``S = sum_j turn_j a_j`` with ``turn_j`` from the steering weights (``M_left - M_right``,
  normalised) or, for lidar and depth beams, a Gaussian over the beam angle pointing away from
  the beam's side. With an obstacle in the path ahead the robot turns by at least that
  beam's activation, in a direction committed when the obstacle appeared (the goal's side on
  a tie, as for a head-on obstacle where ``S ~ 0``); with nothing ahead it turns by ``S``
  plus the green turn toward the waypoint where that does not turn it toward the obstacle.
  Speeds are capped so that nothing seen is approached faster than the robot can turn away:
  forward motion stops ``brake_margin * b_Y`` above r_R (:func:`avoidance`). The yellow
  speed is otherwise the cruise speed, like Webots' Braitenberg vehicle.
- red: back up (Alg. 1, "Move backward"), still turning away, no faster than the rear
  readings allow; the signature (Alg. 1 line 5) and trap logic live in
  :mod:`safetykit.sim.batch`.

Decisions where Algorithm 1 is silent (all documented in :class:`~safetykit.sim.params.
ControllerGains`): single-ray infrared sensors leave blind sectors of 27-52 deg between beams,
where a box corner reads up to 40 % farther than it is, and a 57 deg depth camera cannot see
an obstacle it is passing. The controller therefore keeps a short memory of *measured* hit
points (:mod:`safetykit.sim.memory`), offered as one more beam; in green it does not turn
toward a remembered obstacle abeam (``hold``). A robot that makes no progress toward its
waypoint for a while counts as barricaded (Sec. IV-B) and takes a random heading, as
Algorithm 1 does on a recurring red zone, held longer on each further trap until it gets
closer (``escape_cap``). An obstacle counts as in the path only within ``r_R`` plus a share
of the band of the swept corridor (``corridor_frac``), so a gap the body passes without
entering the red zone does not make it turn away.

Differential drive: wheel speeds ``v -+ omega b / 2`` clipped to +-max_speed, then back to
``(v, omega)``. Holonomic: speed and turn rate limited independently (no wheel coupling).
Integration: the exact midpoint-heading step ``x += v tau cos(theta + omega tau / 2)``.
"""

from __future__ import annotations

import numpy as np

GREEN, YELLOW, RED = 0, 1, 2


def zone_of(rel: np.ndarray, rel_act: np.ndarray, params) -> np.ndarray:
    """Zone per episode: red if any ``rel < r_R``, else yellow if any ``rel_act < r_Y``.

    ``rel`` and ``rel_act`` are ``(episodes, beams)`` outline-relative readings [m]; they
    differ only for the memory beam (its distance, and its projected passing clearance).
    Returns ``(episodes,)`` codes GREEN, YELLOW, RED.
    """
    red = rel.min(axis=1) < params.r_red
    return np.where(red, RED, np.where(rel_act.min(axis=1) < params.r_yellow, YELLOW, GREEN))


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


def avoidance(rel, rel_act, turn, front, rear, path, err, turn_dir, hold, params):
    """Braitenberg avoidance shared by the yellow and red zones.

    Parameters
    ----------
    rel, rel_act
        ``(episodes, beams)`` outline-relative readings [m] (the rays, then the memory beam):
        distances, which cap the speeds, and the readings that drive the activation.
    turn, front, rear
        ``(episodes, beams)`` or ``(beams,)``: Braitenberg turn weight (positive = left),
        frontal factor ``max(cos phi, 0)`` and rear factor ``max(-cos phi, 0)`` [-].
    path
        ``(episodes, beams)``: 1 where the beam's hit point lies ahead inside the corridor the
        body sweeps, widened by r_R and a share of the band (lateral offset below
        :attr:`~safetykit.sim.params.SimParams.corridor`), else 0.
    err
        ``(episodes,)`` heading error to the waypoint (:func:`heading_error`); breaks
        head-on ties and steers toward the waypoint when nothing is ahead.
    turn_dir
        ``(episodes,)`` committed turn direction (+1 left, -1 right, 0 none yet).
    hold
        ``(episodes,)`` side of a remembered obstacle abeam (see :func:`green_command`).

    Returns
    -------
    omega, v_ahead, v_back, turn_dir
        ``(episodes,)``: Braitenberg turn rate [rad/s]; the largest safe forward and backward
        speeds [m/s]: for every beam at most ``gap / (factor * T_turn)`` with
        ``gap = rel - r_R - brake_margin * b_Y`` and ``T_turn`` the time to turn a quarter
        circle, so the robot never closes on what it sees faster than it can turn away;
        the (possibly new) committed direction.

    Notes
    -----
    With something ahead (an activated beam in the path corridor) the turn's size is
    ``max(|S|, frontal)``
    and its direction the sign of ``S`` (the goal's side on a tie) when the obstacle first
    appears ahead, then kept while anything is ahead: the commitment stops the left-right
    dithering of a Braitenberg vehicle between two obstacles, where ``S`` changes sign from
    one cycle to the next. With nothing ahead the turn is the Braitenberg ``S`` plus the
    green zone's turn toward the waypoint, unless that turn is toward the obstacle (against
    ``S``, or toward a remembered obstacle abeam): the robot slides along an obstacle toward
    its goal instead of following it away.
    """
    band = params.r_yellow - params.r_red
    act = np.clip((params.r_yellow - rel_act) / band, 0.0, 1.0)
    signal = np.cumsum(act * turn, axis=1)[:, -1]  # sequential, as the compiled loop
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
    omega = np.clip(omega, -w, w)
    gap = np.maximum(rel - params.r_red - params.gains.brake_margin * band, 0.0)
    return omega, _speed_cap(gap, front, params), _speed_cap(gap, rear, params), turn_dir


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
    rel, rel_act, turn, front, rear, path, zone, err, cos_a, backing, turn_dir, hold, params
):
    """Commanded and limited ``(v, omega)`` and the committed turn direction, per episode.

    ``backing`` ``(episodes,)`` marks a trap escape's backtrack (straight back, whatever the
    zone); ``hold`` as in :func:`green_command`; the other arguments are as in
    :func:`avoidance`. Green clears the commitment.
    """
    gv, gw = green_command(err, cos_a, hold, params)
    aw, ahead, behind, turn_dir = avoidance(
        rel, rel_act, turn, front, rear, path, err, turn_dir, hold, params
    )
    turn_dir = np.where(zone == GREEN, 0, turn_dir)
    yv = np.minimum(params.cruise_speed * params.gains.yellow_speed_frac, ahead)
    back = -np.minimum(params.gains.backup_speed_frac * params.cruise_speed, behind)
    v = np.where(zone == GREEN, gv, np.where(zone == YELLOW, yv, back))
    omega = np.where(zone == GREEN, gw, aw)
    v, omega = np.where(backing, back, v), np.where(backing, 0.0, omega)
    return (*limit(v, omega, params), turn_dir)


def integrate(x, y, theta, v, omega, tau: float):
    """One duty cycle of unicycle motion with the midpoint heading; returns new x, y, theta."""
    mid = theta + 0.5 * omega * tau
    return x + v * tau * np.cos(mid), y + v * tau * np.sin(mid), theta + omega * tau
