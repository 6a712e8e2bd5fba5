"""The tuning of the built-in controller (Algorithm 1 with its add-ons, docs/simulator.md).

The simulator drives with these gains, and the closed-form model's persistent variant reads
the two that set how fast a robot may approach an obstacle (the brake margin and the turn
rate), so both take them from here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ControllerGains:
    """Tuning of the Algorithm 1 controller (dimensionless unless stated).

    The defaults were tuned so that every built-in robot with perfect sensors reaches its goal
    without red-zone entries (``tests/sim/test_sim_safety.py``); change them through
    :meth:`SimParams.with_gains` and ``simulate(..., params=...)``.

    Attributes
    ----------
    heading_gain
        Green zone: turn rate per heading error toward the waypoint [1/s].
    turn_rate_frac
        Largest commanded turn rate as a fraction of the drive's limit 2 v_max / axle [-].
    yellow_speed_frac
        Forward speed in the yellow zone with nothing ahead, fraction of cruise speed [-].
    brake_margin
        Fraction of the yellow band, above r_R, at which a reading straight ahead stops the
        forward motion [-]; the robot then only turns (a disc turning in place cannot collide).
    backup_speed_frac
        Red zone: backing-up speed as a fraction of cruise speed [-].
    signature_radius_frac
        A red-zone entry within this many (body radius + r_Y) of the stored signature is a
        recurrence [-]: the robot re-aligns to a random heading (Algorithm 1, line 5).
    signature_time_frac
        Only a recurrence at least the time to travel this many (body radius + r_Y) after
        the signature was stored counts [-] (0: any recurrence, as in Algorithm 1).
    progress_frac, progress_time_frac
        A robot that has not come closer to its waypoint by ``progress_frac`` (body radius +
        r_Y) during the time to travel ``progress_time_frac`` (body radius + r_Y) is trapped
        (the barricade of Sec. IV-B): it backtracks, then takes a random heading [-].
    escape_cap
        Each further trap before the robot gets closer to its waypoint than at the last one
        holds the random heading one ``escape_length_frac`` longer, up to ``1 + escape_cap``
        times as long (0: always the same length) [-]. A robot that finds itself back in the
        same pocket of obstacles so explores farther before it homes in again.
    backtrack_length_frac
        Backtracking distance, in (body radius + r_Y) [-]; 0 by default (backing up blind
        cost red-zone entries on the robots without rear sensors).
    escape_length_frac
        After a random re-alignment the robot holds the random heading (instead of the
        waypoint) for this many (body radius + r_Y) of travel [-].
    memory_slots
        Windows of the obstacle memory, each of ``memory_stride`` duty cycles and holding
        four measured hit points (world frame): the nearest and the outermost beam's, left
        and right (the simulator's obstacle memory, docs/simulator.md).
    memory_horizon_frac
        The memory spans this many times the time to travel body radius + r_Y at cruise
        speed; it sets ``memory_stride``. 0 switches the memory off.
    carve_frac
        A remembered point is forgotten when a current ray passes within this many yellow
        bands of it and reads beyond it (free-space carving) [-].
    yellow_homing
        Weight of the turn toward the waypoint in the yellow zone when nothing is ahead
        (0: pure Braitenberg, as Algorithm 1 reads; 1: the green zone's turn, where it does
        not turn toward the obstacle) [-].
    corridor_frac
        Half-width of the path corridor ahead, in which an activated beam counts as an
        obstacle in the path (the committed turn away): body radius + r_R + this many yellow
        bands [-]. 1 (the whole yellow zone) made the Pioneer 3-AT, with a 1.5 m yellow zone,
        turn away from every gap between boxes ~2.8 m apart; a gap the body passes with more
        than r_R + ``corridor_frac`` b_Y to spare on each side is left to the Braitenberg
        signal and the turn toward the waypoint, which centre the robot in it.
    gaussian_beam_frac
        Gaussian beam weighting for sensors without steering weights: sigma as a fraction of
        the field of view (the Webots Pioneer 3-AT controller: 36 of 180 beams = 0.2) [-].
    goal_tolerance_frac
        A waypoint is reached within this many body radii of the centre [-].
    """

    heading_gain: float = 3.0
    turn_rate_frac: float = 0.5
    yellow_speed_frac: float = 1.0
    brake_margin: float = 0.35
    backup_speed_frac: float = 0.5
    signature_radius_frac: float = 1.0
    signature_time_frac: float = 0.0
    progress_frac: float = 0.5
    progress_time_frac: float = 12.0
    backtrack_length_frac: float = 0.0
    escape_length_frac: float = 3.0
    memory_slots: int = 16
    memory_horizon_frac: float = 2.0
    carve_frac: float = 0.25
    gaussian_beam_frac: float = 0.2
    yellow_homing: float = 1.0
    corridor_frac: float = 0.35
    escape_cap: int = 5
    goal_tolerance_frac: float = 0.5


def max_turn_rate(gains: ControllerGains, max_speed: float, axle_track: float) -> float:
    """Largest commanded turn rate [rad/s]: ``turn_rate_frac`` of the drive's 2 v_max / axle."""
    return gains.turn_rate_frac * 2.0 * max_speed / axle_track


def quarter_turn_time(gains: ControllerGains, max_speed: float, axle_track: float) -> float:
    """Time to turn a quarter circle at :func:`max_turn_rate` [s] (the yellow brake)."""
    return 0.5 * math.pi / max_turn_rate(gains, max_speed, axle_track)
