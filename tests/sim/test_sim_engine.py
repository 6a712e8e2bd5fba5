"""The simulator's engine: reproducibility, batching, workers, results contract.

Sources of truth: the reproducibility contract of docs/simulator.md ("reproducible from (seed,
episode index) alone, whatever the batch size or number of workers"), the slow reference
stepping (:mod:`safetykit.sim.reference`) for the compiled kernel, and the `simulation` keys
of docs/results.md.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from safetykit.errors import DomainError
from safetykit.sim import compiled, digest, reference, simulate
from safetykit.sim.batch import ChunkOutput, ChunkTask
from safetykit.sim.engine import summarise
from safetykit.sim.params import params_from_spec
from safetykit.spec import load_spec

CONTRACT_MISSION_KEYS = {
    "length_m",
    "time_mean_s",
    "time_ci95",
    "collisions_mean",
    "collisions_ci95",
    "collisions_per_km",
    "success_rate",
    "timeouts",
}


@pytest.fixture(scope="module")
def khepera():
    return load_spec("khepera3")


def per_episode(result):
    return [
        (m.times_s, m.collisions, m.success, np.round(m.travelled_m, 9)) for m in result.missions
    ]


def assert_same_episodes(a, b):
    for (ta, ca, sa, da), (tb, cb, sb, db) in zip(per_episode(a), per_episode(b), strict=False):
        np.testing.assert_array_equal(ta, tb)
        np.testing.assert_array_equal(ca, cb)
        np.testing.assert_array_equal(sa, sb)
        np.testing.assert_allclose(da, db, atol=1e-9)


@pytest.mark.slow
def test_results_do_not_depend_on_chunking_or_workers(khepera):
    """Same seed, different chunk sizes and worker counts: identical per-episode results."""
    base = simulate(khepera, seed=11, episodes=12, workers=1, chunk_episodes=12, missions=(0,))
    small = simulate(khepera, seed=11, episodes=12, workers=1, chunk_episodes=5, missions=(0,))
    pooled = simulate(khepera, seed=11, episodes=12, workers=2, chunk_episodes=4, missions=(0,))
    assert_same_episodes(base, small)
    assert_same_episodes(base, pooled)
    # A prefix of a bigger batch is the smaller batch.
    bigger = simulate(khepera, seed=11, episodes=20, workers=1, missions=(0,))
    np.testing.assert_array_equal(bigger.missions[0].times_s[:12], base.missions[0].times_s)


@pytest.mark.slow
def test_same_seed_reproduces_and_another_seed_differs(khepera):
    a = simulate(khepera, seed=3, episodes=16, workers=1)
    b = simulate(khepera, seed=3, episodes=16, workers=1)
    c = simulate(khepera, seed=4, episodes=16, workers=1)
    assert_same_episodes(a, b)
    assert a.to_dict()["missions"] == b.to_dict()["missions"]
    assert not np.array_equal(a.missions[0].times_s, c.missions[0].times_s)


@pytest.mark.slow
@pytest.mark.parametrize("robot", ["khepera3", "pioneer3dx", "double3"])
def test_the_engine_reproduces_the_reference_stepping(robot):
    """The compiled kernel's outcomes are the plain numpy stepping's, perfect and noisy.

    Both read the same streams and do the same floating-point operations in the same order
    (the kernel loops where the reference broadcasts), so the counts are equal; the distance
    travelled is a sum over ~1e3 steps of ~1 cm, equal to a few ulps, so 1e-9 m is generous.
    """
    params = params_from_spec(load_spec(robot))
    for sigma in (None, np.full((3, params.n_sensors), 0.02)):
        task = ChunkTask(params, 0, 5, np.arange(3), sigma, (0,))
        a, b = reference.run_chunk(task), compiled.run_chunk(task)
        for name in ("steps", "collisions", "contacts", "success", "collisions_moving"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
        np.testing.assert_allclose(a.travelled, b.travelled, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.min_clearance, b.min_clearance, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.trajectories[0][0], b.trajectories[0][0], rtol=0, atol=1e-9)


@pytest.mark.slow
@pytest.mark.parametrize("perception", ["nearest", "fused"])
def test_the_engine_reproduces_the_reference_under_every_fault_mode(khepera, perception):
    """Every fault mode of the Khepera III's ds3 (and a fused controller): the same counts as
    the slow reference stepping, path lengths to 1e-9 m (as above)."""
    nominal = params_from_spec(khepera).with_controller(perception=perception)
    for fault in khepera.sensors[3].faults:
        task = ChunkTask(nominal.with_faults([(3, fault)]), 0, 5, np.arange(2), None)
        a, b = reference.run_chunk(task), compiled.run_chunk(task)
        for name in ("steps", "collisions", "contacts", "success"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=fault.mode)
        np.testing.assert_allclose(a.travelled, b.travelled, rtol=0, atol=1e-9)
        # The speed at each red-zone entry is |v| of the same cycle in both steppings.
        for name in ("impact_speed_sum", "impact_speed_max"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-12)


def test_dask_cluster_gives_the_same_results(khepera):
    """Chunks sent to a Dask LocalCluster come back as the local run's."""
    distributed = pytest.importorskip("dask.distributed")
    local = simulate(khepera, seed=8, episodes=8, workers=1, chunk_episodes=4, missions=(0,))
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False) as cluster:
        remote = simulate(
            khepera,
            seed=8,
            episodes=8,
            scheduler=cluster.scheduler_address,
            chunk_episodes=4,
            missions=(0,),
        )
    assert_same_episodes(local, remote)
    assert remote.workers == 2


def test_campaigns_run_on_the_same_executor_with_the_same_results(khepera):
    """A campaign's variants (fault campaigns, paired design, dose-response) sent to a Dask
    LocalCluster come back as the local run's: one executor, the same seed, the same
    episodes (docs/cli.md, --scheduler)."""
    distributed = pytest.importorskip("dask.distributed")
    from safetykit.sim.campaign import simulate_variants
    from safetykit.sim.params import params_from_spec

    nominal = params_from_spec(khepera)
    stuck = nominal.with_faults([(3, khepera.sensors[3].faults[2])])  # ds3 stuck
    variants = [nominal, stuck]
    local = simulate_variants(variants, seed=4, episodes=6, workers=1)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False) as cluster:
        remote = simulate_variants(
            variants, seed=4, episodes=6, scheduler=cluster.scheduler_address
        )
    for a, b in zip(local, remote, strict=True):
        assert np.array_equal(a.times_s, b.times_s) and np.array_equal(a.collisions, b.collisions)


def test_per_episode_sigmas_override_the_spec(khepera):
    """Row i of `sigmas` is episode i's error scale; zeros give the perfect-sensing run."""
    n = len(khepera.sensors)
    perfect = simulate(khepera, seed=2, episodes=6, workers=1, missions=(0,))
    zeros = simulate(khepera, seed=2, episodes=6, workers=1, sigmas=np.zeros((6, n)), missions=(0,))
    assert_same_episodes(perfect, zeros)
    noisy = simulate(
        khepera, seed=2, episodes=6, workers=1, sigmas=np.full((6, n), 0.04), missions=(0,)
    )
    assert not np.array_equal(noisy.missions[0].times_s, perfect.missions[0].times_s)
    with pytest.raises(DomainError, match="shape"):
        simulate(khepera, seed=2, sigmas=np.zeros((6, n + 1)))
    with pytest.raises(DomainError, match=">= 0"):
        simulate(khepera, seed=2, sigmas=np.full((6, n), -1.0))


def test_result_contract_and_progress(khepera):
    """to_dict has the docs/results.md keys; trajectories only on request."""
    seen = []
    result = simulate(
        khepera, seed=1, episodes=10, workers=1, chunk_episodes=4, progress=seen.append
    )
    # one call per chunk of at most 4 episodes, adding up to every episode of every mission
    assert sum(seen) == 10 * len(khepera.missions) and max(seen) <= 4 and min(seen) >= 1
    data = result.to_dict()
    assert {"episodes", "robot_steps", "wall_s", "missions"} <= set(data)
    assert "trajectories" not in data
    for mission, spec_mission in zip(data["missions"], khepera.missions, strict=False):
        assert set(mission) >= CONTRACT_MISSION_KEYS
        assert mission["length_m"] == pytest.approx(spec_mission.length_m)
    m = result.missions[0]
    assert result.robot_steps == sum(
        int(round(x.times_s.sum() / khepera.duty_cycle)) for x in result.missions
    )
    assert m.collisions_per_km == pytest.approx(
        m.collisions_total / (m.length_m * m.episodes / 1000)
    )
    assert m.successes + m.timeouts == m.episodes == 10
    assert len(result.trajectories) == 4 * len(khepera.missions)
    traj = result.trajectories[0]
    np.testing.assert_allclose(traj.xy[0], traj.start)
    assert traj.xy.shape[1] == 2 and traj.boxes.shape[1] == 4
    assert "trajectories" in result.to_dict(include_trajectories=True)


def test_the_digest_rounds_last_bits_away_but_sees_a_changed_episode():
    """The version digest hashes outcomes at 10 significant digits: a relative change of
    1e-13 (a few hundred ulps, more than CPUs or compilers differ by) keeps an episode's line,
    a change of 1e-7 m in its path moves it."""
    out = ChunkOutput(
        episodes=np.arange(2),
        steps=np.array([100, 200]),
        collisions=np.array([0, 1]),
        contacts=np.array([0, 3]),
        success=np.array([True, False]),
        travelled=np.array([1.2345678901234, 2.0]),
        min_clearance=np.array([0.01, -0.002]),
        trajectories={},
    )
    lines = digest.outcome_lines("r", out)
    jitter = dataclasses.replace(out, travelled=out.travelled * (1.0 + 1e-13))
    assert digest.outcome_lines("r", jitter) == lines
    moved = dataclasses.replace(out, travelled=out.travelled + np.array([1e-7, 0.0]))
    assert digest.outcome_lines("r", moved)[0] != lines[0]


@pytest.mark.slow
def test_the_digest_is_twelve_hex_digits_of_the_reference_batch():
    value = digest.behaviour_digest()
    assert len(value) == 12 and int(value, 16) >= 0
    assert digest.behaviour_digest() == value


def test_impact_speed_is_the_speed_of_the_moves_that_enter_the_red_zone(khepera):
    """docs/simulator.md, "Impact speed": with every sensor reading 0.2 m long the robot
    drives into its obstacles; each red-zone entry counts |v| of the cycle that entered, so
    the mission's mean lies between 0 and its largest, which no wheel command exceeds; a
    mission without an entry has none."""
    biased = [{"mode": "bias", "value": 0.2}]
    spec = khepera.with_values({f"sensors[{i}].faults": biased for i in range(9)})
    params = params_from_spec(spec)
    params = params.with_faults([(i, spec.sensors[i].faults[0]) for i in range(9)])
    out = compiled.run_chunk(ChunkTask(params, 0, 5, np.arange(6), None))
    assert out.collisions.sum() > 0
    hit = out.collisions > 0
    assert np.all(out.impact_speed_sum[~hit] == 0) and np.all(out.impact_speed_max[~hit] == 0)
    per_entry = out.impact_speed_sum[hit] / out.collisions[hit]
    assert np.all(per_entry > 0) and np.all(per_entry <= out.impact_speed_max[hit] + 1e-15)
    assert out.impact_speed_max.max() <= params.max_speed + 1e-12
    summary = summarise(params, 0, [out], seed=5)
    total = out.impact_speed_sum.sum() / out.collisions.sum()
    assert summary.impact_speed_mps is not None
    assert summary.impact_speed_mps.mean == pytest.approx(total, rel=1e-12)
    assert summary.impact_speed_mps.max == out.impact_speed_max.max()
    clean = compiled.run_chunk(ChunkTask(params_from_spec(khepera), 0, 5, np.arange(2), None))
    assert clean.collisions.sum() == 0  # perfect sensing on these two episodes
    assert summarise(params_from_spec(khepera), 0, [clean], seed=5).impact_speed_mps is None
