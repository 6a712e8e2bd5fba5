"""Monte Carlo checks of the simulated controller (Algorithm 1) on the built-in robots.

Sources of truth: the paper's Sec. IV-B ("when the sensors are non-faulty, the collision
avoidance functionality is able to correctly detect and navigate the AGV away from the
obstacles") for perfect sensing; Sec. IV-C.2 and Fig. 5/6 (imperfect sensing delays the
avoidance and costs collisions and time) for noisy sensing. Sample sizes are chosen so the
margins are several standard errors wide, i.e. the checks hold for (almost) any seed.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from safetykit.sim import simulate
from safetykit.spec import load_spec

ROBOTS = [
    "khepera3",
    "pioneer3dx",
    "pioneer3at",
    "double3",
]


@pytest.mark.slow
@pytest.mark.parametrize("robot", ROBOTS)
def test_perfect_sensing_reaches_the_goal_without_red_zone_entries(robot):
    """Default environment, first mission, perfect sensors: >= 95 % success, <= 0.05 entries."""
    spec = load_spec(robot)
    result = simulate(spec, seed=20261213, episodes=200, missions=(0,), keep_trajectories=0)
    mission = result.missions[0]
    assert mission.contacts_total == 0
    assert mission.success_rate >= 0.95, mission.success_rate
    assert mission.collisions_mean <= 0.05, mission.collisions_mean


def _mean_and_se(values: np.ndarray) -> tuple[float, float]:
    return float(values.mean()), float(values.std(ddof=1) / math.sqrt(values.size))


@pytest.mark.slow
def test_noise_on_the_kinect_costs_red_zone_entries():
    """Pioneer 3-DX, its one Kinect at sigma = 0.5 m (Fig. 6's range): more collisions.

    One-sided: the rise exceeds 3 standard errors of the difference (1000 episodes each).
    """
    spec = load_spec("pioneer3dx")
    n = 1000
    perfect = simulate(spec, seed=1, episodes=n, missions=(0,), keep_trajectories=0).missions[0]
    noisy = simulate(
        spec, seed=1, episodes=n, missions=(0,), keep_trajectories=0, sigmas=np.full((n, 1), 0.5)
    ).missions[0]
    m0, s0 = _mean_and_se(perfect.collisions.astype(float))
    m1, s1 = _mean_and_se(noisy.collisions.astype(float))
    assert m1 - m0 > 3 * math.hypot(s0, s1), (m0, m1)
    assert noisy.time_mean_s > perfect.time_mean_s


@pytest.mark.slow
def test_noise_on_every_khepera_sensor_costs_success_and_time():
    """Khepera III, sigma = 0.05 m on all nine IR sensors (correlated, robots/khepera3.yaml).

    With 0.05 m errors against a 0.06 m yellow band the readings often fall into the red
    zone, so Algorithm 1 backs up and detours: the success rate drops and traversals take
    longer. The drop is judged on paired episodes (same worlds), at 3 standard errors of the
    paired difference (600 episodes). (Before the Khepera III read through its Webots lookup
    table and steered with the Webots Braitenberg wheel speeds, the drop was above 0.1; the
    table is flat beyond about 0.15 m, so an error on a far reading now changes nothing and
    the drop is about 0.07.) These errors are white (``correlation_time`` 0, drawn afresh
    every 32 ms cycle): a low reading lasts one cycle and only triggers a back-up, so
    collisions stay at the perfect-sensing level (about 0). A persistent error of the same
    sigma does the opposite and causes collisions (tests/sim/test_sim_persistence.py).
    """
    spec = load_spec("khepera3")
    n = 600
    perfect = simulate(spec, seed=2, episodes=n, missions=(0,), keep_trajectories=0).missions[0]
    noisy = simulate(
        spec, seed=2, episodes=n, missions=(0,), keep_trajectories=0, sigmas=np.full((n, 9), 0.05)
    ).missions[0]
    drop, se = _mean_and_se(perfect.success.astype(float) - noisy.success.astype(float))
    assert drop > 3 * se, (drop, se)
    assert noisy.time_mean_s > perfect.time_mean_s
    assert noisy.collisions_mean <= 0.05, noisy.collisions_mean
