"""Episode worlds (safetykit.sim.world): counts, placement, clear start and goal.

Sources of truth: the spec (docs/spec-reference.md), docs/simulator.md "World", and the
negative binomial count model of docs/model.md (gamma-mixed intensity with shape k).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from safetykit.errors import DomainError
from safetykit.sim import world
from safetykit.sim.batch import episode_streams
from safetykit.sim.params import params_from_spec
from safetykit.sim.world import generate_world, obstacle_count
from safetykit.spec import load_spec


@pytest.fixture(scope="module")
def khepera():
    return params_from_spec(load_spec("khepera3"))


def test_fixed_count_boxes_inside_the_arena_and_clear_of_the_waypoints(khepera):
    """15 boxes of 0.4 m (robots/khepera3.yaml), inside the walls, none near a waypoint."""
    for i in range(50):
        world = generate_world(khepera, 2, episode_streams(0, 2, i)[0])
        assert world.circles.shape == (0, 3)
        assert world.boxes.shape[0] <= 15
        sides = world.boxes[:, 2:] - world.boxes[:, :2]
        np.testing.assert_allclose(sides, 0.4)
        assert np.all(world.boxes[:, :2] >= 0) and np.all(world.boxes[:, 2] <= 5.0)
        for px, py in world.waypoints:
            dx = np.maximum(np.maximum(world.boxes[:, 0] - px, px - world.boxes[:, 2]), 0)
            dy = np.maximum(np.maximum(world.boxes[:, 1] - py, py - world.boxes[:, 3]), 0)
            assert np.all(np.hypot(dx, dy) >= khepera.wall_margin - 1e-12)


def test_random_missions_have_the_planned_length_and_margin(khepera):
    """A mission given as a length gets a start and goal exactly d apart, inside the margin."""
    for i in range(100):
        world = generate_world(khepera, 1, episode_streams(5, 1, i)[0])
        start, goal = world.start, world.goal
        assert math.dist(start, goal) == pytest.approx(4.0, abs=1e-12)
        m = khepera.wall_margin
        for point in (start, goal):
            assert m <= point[0] <= 5 - m and m <= point[1] <= 5 - m


def test_a_mission_too_long_for_the_arena_is_a_domain_error(khepera):
    long = dataclasses.replace(
        khepera, missions=(dataclasses.replace(khepera.missions[0], length_m=9.0),)
    )
    with pytest.raises(DomainError, match="does not fit"):
        generate_world(long, 0, np.random.default_rng(0))


def test_cylinders_with_size_spread(khepera):
    """Double 3's office: cylinders of mean diameter 0.5 m, +-30 % spread (robots/double3.yaml)."""
    params = params_from_spec(load_spec("double3"))
    radii = np.concatenate(
        [generate_world(params, 0, episode_streams(1, 0, i)[0]).circles[:, 2] for i in range(200)]
    )
    assert radii.min() >= 0.25 * 0.7 - 1e-12 and radii.max() <= 0.25 * 1.3 + 1e-12
    assert radii.mean() == pytest.approx(0.25, abs=0.01)


def test_density_with_clustering_gives_negative_binomial_counts(khepera):
    """Var/mean of counts is 1 + mean/k for a gamma-mixed Poisson (docs/model.md); 4 SE bounds."""
    params = dataclasses.replace(khepera, count_fixed=False, clustering_k=2.0, obstacle_count=15.0)
    rng = np.random.default_rng()
    counts = np.array([obstacle_count(params, rng) for _ in range(4000)])
    assert counts.mean() == pytest.approx(15.0, abs=4 * math.sqrt(15 * (1 + 7.5) / 4000))
    assert counts.var() / counts.mean() == pytest.approx(1 + 15 / 2.0, rel=0.2)
    poisson = dataclasses.replace(params, clustering_k=None)
    counts = np.array([obstacle_count(poisson, rng) for _ in range(4000)])
    assert counts.var() / counts.mean() == pytest.approx(1.0, rel=0.15)


@pytest.mark.parametrize("robot", ["khepera3", "pioneer3dx", "pioneer3at", "double3"])
def test_builtin_missions_never_need_the_direct_endpoint_sampler(robot, monkeypatch):
    """The built-in robots' straight missions (at most 0.71 of the usable diagonal) are placed
    within the first redraws, so their episodes keep the random streams they always had."""

    def refuse(*args):
        raise AssertionError("the direct sampler was used")

    monkeypatch.setattr(world, "_fitting_endpoints", refuse)
    params = params_from_spec(load_spec(robot))
    for mission, plan in enumerate(params.missions):
        if plan.waypoints is None:
            for i in range(200):
                generate_world(params, mission, episode_streams(3, mission, i)[0])
