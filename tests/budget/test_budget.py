"""The work budget: a closed-form count of a run's robot-steps, tests, memory and time.

Sources of truth: the simulator's timeout ``ceil(max_time_factor d / v / tau)``
(:meth:`SimParams.max_steps`) counted by hand; the design sizes of
:mod:`safetykit.sensitivity.factors` and :mod:`safetykit.sensitivity.sweep`; specs that pass
validation yet would run for hours (each must be refused with an estimate); a real small run's
``simulation.robot_steps``.
"""

from __future__ import annotations

import math
import re

import pytest

from safetykit import budget
from safetykit.budget import check_budget, estimate, estimate_sensitivity, estimate_work
from safetykit.errors import BudgetError
from safetykit.model.fusion import resolve
from safetykit.pipeline import Options, run
from safetykit.sensitivity import faults, sweep
from safetykit.sensitivity.paired import plan_paired
from safetykit.sim import work
from safetykit.sim.work import duration_text
from safetykit.spec import builtin_robots, load_spec

SIM_ONLY = Options(sensitivity=False)


@pytest.fixture(scope="module")
def khepera():
    return load_spec("khepera3")


@pytest.fixture(scope="module")
def small(khepera):
    """Khepera III with one 3 m mission and 10 episodes."""
    return khepera.with_values({"missions": [{"length": 3.0}], "simulation.episodes": 10})


def stage(estimate, name):
    return next(s for s in estimate.stages if s.name == name)


# ----------------------------------------------------------------------------- the count
def test_simulation_steps_are_episodes_times_the_timeout(small):
    # 3 m at 0.21 m/s, tau = 0.032 s, max_time_factor 5: the simulator stops at the timeout.
    timeout = math.ceil(5.0 * 3.0 / 0.21 / 0.032)
    traversal = math.ceil(3.0 / 0.21 / 0.032)
    assert (timeout, traversal) == (2233, 447)
    found = estimate_work(small, SIM_ONLY)
    assert [s.name for s in found.stages] == ["simulation", "sweep", "perfect sensing"]
    sim = stage(found, "simulation")
    assert (sim.episodes, sim.robot_steps, sim.typical_steps) == (10, 10 * 2233, 10 * 447)
    # The sweep: SIM_POINTS points x min(SIM_EPISODES, spec episodes), first mission.
    sweep_stage = stage(found, "sweep")
    assert sweep_stage.episodes == sweep.SIM_POINTS * 10 == 50
    assert sweep_stage.robot_steps == 50 * 2233
    # The diagnosis simulates the same 10 episodes again with perfect sensing.
    assert stage(found, "perfect sensing").robot_steps == sim.robot_steps
    assert found.robot_steps == 70 * 2233 and found.typical_steps == 70 * 447
    # 15 obstacles and 9 single rays: well under the reference cost, so unweighted.
    assert found.weighted_steps == found.robot_steps


def test_episodes_option_and_every_mission_count(khepera):
    found = estimate_work(khepera, Options(episodes=7, sensitivity=False))
    timeouts = [math.ceil(5.0 * m.length_m / 0.21 / 0.032) for m in khepera.missions]
    assert stage(found, "simulation").robot_steps == 7 * sum(timeouts)
    assert stage(found, "simulation").episodes == 7 * len(khepera.missions)


def test_sensitivity_stage_counts_the_design(small):
    # The simulator's paired design: its points x episodes per point, each at most the
    # mission's timeout in steps; the dose-response: its runs x episodes (the plan's progress
    # total is both); faults: the campaigns' runs as faults.fault_runs counts them,
    # min(FAULT_EPISODES, spec episodes) = 10 episodes each.
    found = estimate_work(small, Options())
    plan = plan_paired(small)
    design = stage(found, "sensitivity: paired design")
    assert design.episodes == plan.points * plan.episodes
    assert design.robot_steps == design.episodes * 2233
    dose = stage(found, "sensitivity: dose-response")
    assert design.episodes + dose.episodes == plan.total_episodes
    assert dose.episodes == plan.dose_runs * plan.dose_episodes > 0
    runs = faults.fault_runs(small, resolve(small))
    assert runs >= 1 + 2 * 9  # a baseline, a single and a correlated fault per sensor, ...
    assert stage(found, "sensitivity: faults").episodes == runs * 10
    assert [s.name for s in found.stages] == [
        "simulation",
        "sensitivity: model",
        "sensitivity: model, sensor sigmas",
        "sensitivity: paired design",
        "sensitivity: dose-response",
        "sensitivity: faults",
        "ranking stability",
        "sweep",
        "perfect sensing",
    ]
    # two fresh seeds x (the nominal and every fault at its envelope) x the dose episodes
    fault_factors = sum(f.kind == "fault" for f in plan.factors)
    stability = stage(found, "ranking stability").episodes
    assert stability == 2 * (1 + fault_factors) * plan.dose_episodes


def test_rays_and_obstacles_weigh_a_step(khepera):
    # 9 single rays; 15 obstacles in 25 m^2; reach 0.5 m + mount offset 0.064 m.
    assert work.ray_count(khepera) == 9
    reach = max(math.hypot(s.x, s.y) + s.range for s in khepera.sensors)
    near = 15 * math.pi * (reach + 0.2) ** 2 / 25.0
    assert work.obstacles_near(khepera) == pytest.approx(near)
    assert work.tests_per_step(khepera) == pytest.approx(15 + 9 * (1 + near))
    lidar = khepera.with_values({"sensors[0].fov_deg": 360.0, "sensors[0].rays": 4096})
    assert work.ray_count(lidar) == 4096 + 8


# ----------------------------------------------------------------------------- probes
def _waypoints(n: int, low: float, high: float) -> list[list[float]]:
    """A zig-zag polyline of ``n`` points between the corners of a square."""
    return [[low + (high - low) * ((i // 2) % 2), low + (high - low) * (i % 2)] for i in range(n)]


def _lidars(count: int, rays: int) -> list[dict]:
    """``count`` plain 360-degree lidars of ``rays`` rays each."""
    return [
        {
            "name": f"lidar{i}",
            "kind": "lidar",
            "x": 0.0,
            "y": 0.0,
            "range": 0.5,
            "fov_deg": 360.0,
            "rays": rays,
            "weight": 1.0,
        }
        for i in range(count)
    ]


PROBES = {
    "duty_cycle": lambda k: k.with_values({"duty_cycle": 1e-4}),
    "1e6 m mission": lambda k: k.with_values(
        {
            "environment.arena": {"width": 10000.0, "height": 10000.0},
            "missions": [
                {"waypoints": [[10.0 + 9980.0 * (i % 2), 10.0 + 99.0 * i] for i in range(101)]}
            ],
        }
    ),
    "10,000 waypoints": lambda k: k.with_values(
        {"missions": [{"waypoints": _waypoints(10_000, 0.8, 4.2)}]}
    ),
    "100,000 obstacles": lambda k: k.with_values(
        {
            "environment.arena": {"width": 1000.0, "height": 1000.0},
            "environment.obstacles.count": 100_000,
        }
    ),
    "256 sensors x 4,096 rays": lambda k: k.with_values(
        {
            "sensors": _lidars(256, 4096),
            "fusion.correlation": "independent",
            "controller.braitenberg": None,  # it steers with lookup-table sensors only
        }
    ),
}


@pytest.fixture(scope="module", params=sorted(PROBES))
def probe(request, khepera):
    return request.param, PROBES[request.param](khepera)


@pytest.fixture(scope="module")
def probe_work(probe):
    """``estimate_work(spec, Options())`` of the probe (seconds for 256 x 4,096 rays), once."""
    return estimate_work(probe[1], Options())


@pytest.mark.slow
def test_probe_is_refused_naming_the_option(probe, probe_work):
    name, found = probe[0], probe_work
    with pytest.raises(BudgetError, match="--max-robot-steps") as caught:
        check_budget(found)
    # The message states the estimate, and the number it names is the one that accepts it.
    accepting = int(re.search(r"--max-robot-steps (\d+)", str(caught.value)).group(1))
    assert accepting == found.weighted_steps > budget.DEFAULT_MAX_ROBOT_STEPS, name
    # (The memory limit lifted: a 1e6 m path kept for the arena figure needs 70 GB as well.)
    assert check_budget(found, max_robot_steps=accepting, memory_limit_bytes=2**62) is found


@pytest.mark.slow
def test_probe_stops_the_pipeline_before_any_work(probe, monkeypatch):
    # "Quickly" without a clock: the pipeline raises before the model or the simulator runs.
    import safetykit.pipeline
    import safetykit.sim

    def forbidden(*args, **kwargs):
        raise AssertionError("work started before the budget check")

    monkeypatch.setattr(safetykit.pipeline, "model_for_spec", forbidden)
    monkeypatch.setattr(safetykit.pipeline, "resolve", forbidden)
    monkeypatch.setattr(safetykit.sim, "simulate", forbidden)
    with pytest.raises(BudgetError) as caught:
        run(probe[1], Options())
    assert caught.value.exit_code == 2


@pytest.mark.slow
def test_heavy_steps_count_as_several(probe, probe_work):
    (name, spec), found = probe, probe_work
    if name in ("100,000 obstacles", "256 sensors x 4,096 rays"):
        # Ordinary step counts (a few 1e7), each step costing 1e5 or more tests.
        assert found.robot_steps < budget.DEFAULT_MAX_ROBOT_STEPS
        assert work.tests_per_step(spec) > 100_000
        assert found.weighted_steps > 300 * found.robot_steps
    else:
        assert found.weighted_steps == found.robot_steps > budget.DEFAULT_MAX_ROBOT_STEPS


def test_sobol_memory_above_the_machine_is_refused_naming_samples(khepera, monkeypatch):
    # N = 2**20: SALib's bootstrap alone holds (N, 200) index and float arrays, about 15 GB.
    huge = khepera.with_values({"sensitivity.samples": 2**20})
    found = estimate_work(huge, Options(simulate=False))
    assert 14 * 2**30 < found.memory_bytes < 17 * 2**30
    monkeypatch.setattr(estimate, "physical_memory", lambda: 16 * 2**30)  # half of it: 8 GB
    with pytest.raises(BudgetError, match="--samples"):
        check_budget(found)
    with pytest.raises(BudgetError, match="--samples"):
        check_budget(estimate_sensitivity(khepera, with_simulation=False, samples=2**20))
    # The default design of the spec (N = 4096) needs a few hundred MB.
    assert estimate_work(khepera, Options(simulate=False)).memory_bytes < 2**30


def test_explicit_memory_limit(khepera):
    found = estimate_work(khepera, Options(simulate=False))
    with pytest.raises(BudgetError, match="memory"):
        check_budget(found, memory_limit_bytes=found.memory_bytes - 1)
    assert check_budget(found, memory_limit_bytes=found.memory_bytes) is found


def test_a_huge_paired_design_is_refused_before_any_work(khepera):
    # The simulator's paired design of 2**20 points x its episodes per point: far above the
    # default limit (over 1e10 robot-steps), refused by the check the callers of analyse run.
    found = estimate_sensitivity(khepera, with_simulation=True, sim_samples=2**20)
    assert found.weighted_steps > 10 * budget.DEFAULT_MAX_ROBOT_STEPS
    with pytest.raises(BudgetError, match="--max-robot-steps"):
        check_budget(found)


# ----------------------------------------------------------------------------- accepted
@pytest.mark.parametrize("robot", sorted(builtin_robots()))
@pytest.mark.parametrize("quick", [False, True])
def test_every_builtin_default_run_is_accepted_with_room(robot, quick):
    spec = load_spec(robot)
    found = check_budget(estimate_work(spec, Options(quick=quick)))
    # At least four times below the default limit, so edits of a built-in stay accepted (the
    # Pioneer 3-AT's 17 sensors give the paired design the most points: about 0.22 of it).
    assert 4 * found.weighted_steps < budget.DEFAULT_MAX_ROBOT_STEPS
    assert found.memory_bytes < 2**30
    assert found.typical_steps < found.robot_steps


def test_estimate_bounds_a_real_run(small):
    options = Options(episodes=20, sensitivity=False, workers=1)
    found = estimate_work(small, options)
    a = run(small, options)
    actual = a.to_dict()["simulation"]["robot_steps"]
    assert actual == a.simulation.robot_steps > 0
    sim = stage(found, "simulation")
    assert actual <= sim.robot_steps  # no episode runs past its timeout
    # An unobstructed traversal is the fastest an episode can be (less the goal tolerance
    # of half a body radius, 0.032 m of 3 m): detours and timeouts only add steps.
    assert actual >= 0.98 * sim.typical_steps


def test_summary_states_both_ends(small):
    found = estimate_work(small, SIM_ONLY)
    text = found.summary()
    assert f"{found.typical_steps:.3g} to {found.robot_steps:.3g} robot-steps" in text
    assert found.wall_s_typical <= found.wall_s


def test_a_rare_event_run_is_counted_before_it_starts(khepera):
    # At most N + (L - 1)(1 - p0) N + p0 N episodes per mission (rare/simulator.py: N = 1000,
    # p0 = 0.1, L = 10 levels): 9,200 on each of the three missions; none without the option.
    plain = estimate_work(khepera, Options())
    assert "rare event" not in [s.name for s in plain.stages]
    found = stage(estimate_work(khepera, Options(rare_event=True)), "rare event")
    assert found.episodes == 9200 * len(khepera.missions)


def test_the_forecast_names_both_ends_and_the_longest_stages():
    """The line printed before the work: the estimate's typical and longest wall times and
    its three longest stages with theirs (the same numbers the budget check reads)."""
    estimate = estimate_work(load_spec("khepera3"), Options())
    line = estimate.forecast()
    assert line.startswith(
        f"about {duration_text(estimate.wall_s_typical)} to {duration_text(estimate.wall_s)}"
    )
    longest = max(estimate.stages, key=lambda st: st.wall_s)
    assert f"{longest.name} {duration_text(longest.wall_s_typical)}" in line
