"""Rare events on the simulator: the latent episode mapping and the subset simulation of
collisions (docs/rare-events.md, safetykit.sim.latent, safetykit.rare.simulator)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy import stats

from safetykit.errors import DomainError, SpecError
from safetykit.judge.criteria import simulation_rows
from safetykit.rare.simulator import (
    EpisodePerformance,
    collision_rate,
    executor_map,
    latent_blocks,
    performance,
    simulate_latent,
)
from safetykit.results.rare import RARE_EVENT_KEYS
from safetykit.sim import movers, reference, simulate
from safetykit.sim.batch import ChunkOutput
from safetykit.sim.compiled import run_chunk
from safetykit.sim.latent import LatentSource
from safetykit.sim.params import params_from_spec
from safetykit.spec import builtin_robots, load_spec
from safetykit.spec.yamlsafe import parse_yaml


def spec_data(name: str) -> dict:
    """A built-in spec as the YAML parses it."""
    return parse_yaml(builtin_robots()[name].read_text()).data


#: Six standard errors: a bound a correct sampler violates with probability ~2e-9.
Z = 6.0


def noisy_khepera(sigma: float = 0.06, obstacles: int = 15) -> dict:
    """Khepera III with a persistent error (T = 1 s) on every sensor: collisions are common."""
    data = spec_data("khepera3")
    for sensor in data["sensors"]:
        sensor["error"] = {"sigma": sigma, "bias": 0.0, "correlation_time": 1.0}
    data["environment"]["obstacles"]["count"] = obstacles
    return data


@pytest.fixture(scope="module")
def noisy():
    spec = load_spec(noisy_khepera())
    return spec, EpisodePerformance(params_from_spec(spec), 0)


def test_layout_covers_every_stream(noisy):
    # Khepera: a random 3 m mission, 15 fixed boxes, 9 one-ray sensors with table noise and
    # a nominal error: endpoints, sizes, positions, relocation, control, noise, response.
    spec, g = noisy
    layout = g.layout
    steps = layout.steps
    assert steps % 256 == 0 and steps >= g.params.max_steps(0)
    names = [name for name, _, _ in layout.sections]
    assert names == [
        "world.endpoints",
        "world.sizes",
        "world.positions",
        "world.relocation",
        "control",
        "noise",
        "response",
    ]
    assert layout.span("noise")[1] - layout.span("noise")[0] == steps * 9
    assert layout.dim == 264 + 15 + 30 + 30 + steps * (1 + 9 + 9)


@pytest.mark.slow
def test_latent_episodes_are_reproducible_and_the_reference_steppings(noisy):
    _, g = noisy
    u = np.random.default_rng(3).standard_normal((6, g.layout.dim))
    first, again = g.task(u), g.task(u.copy())
    a = run_chunk(first)
    b = run_chunk(again)
    c = reference.run_chunk(g.task(u[:1]))
    for name in ("steps", "collisions", "success", "travelled", "min_clearance"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    np.testing.assert_allclose(c.min_clearance, a.min_clearance[:1], atol=1e-9)
    np.testing.assert_array_equal(c.steps, a.steps[:1])
    # A different point is a different episode.
    other = run_chunk(g.task(u[::-1].copy()))
    assert not np.array_equal(other.min_clearance, a.min_clearance)


def test_sampler_blocks_split_world_from_per_step_draws(noisy):
    # The world placement is its own block (few, very influential coordinates), the
    # per-step draws the other; together they are every coordinate once.
    _, g = noisy
    world, rest = latent_blocks(g.layout)
    assert world[0] == 0 and world[-1] + 1 == g.layout.span("control")[0] == rest[0]
    assert len(world) == 264 + 15 + 30 + 30 and rest[-1] + 1 == g.layout.dim
    np.testing.assert_array_equal(np.concatenate([world, rest]), np.arange(g.layout.dim))


def test_latent_points_must_match_the_layout(noisy):
    _, g = noisy
    with pytest.raises(DomainError, match="shape"):
        g(np.zeros((2, 5)))


def test_latent_source_inverse_transforms_have_the_right_moments():
    # Means within six standard errors: holds for any seed of a correct sampler.
    n = 20_000
    for seed in (0, 1):
        z = np.random.default_rng(seed).standard_normal(6 * n)
        src = LatentSource(z, z, "test")
        uni = src.random(n)
        assert abs(uni.mean() - 0.5) < Z * math.sqrt(1 / 12 / n) and 0 <= uni.min() < uni.max() < 1
        poisson = src.poisson(3.5, n)
        assert abs(poisson.mean() - 3.5) < Z * math.sqrt(3.5 / n)
        gamma = src.gamma(2.0, 0.5, n)  # mean k theta = 1, variance k theta^2 = 0.5
        assert abs(gamma.mean() - 1.0) < Z * math.sqrt(0.5 / n)
        picks = src.choice(3, size=n, p=np.array([0.2, 0.3, 0.5]))
        assert abs(np.mean(picks == 2) - 0.5) < Z * math.sqrt(0.25 / n)
        # Past the slice: the overflow generator, deterministic in the whole point.
        more = src.standard_normal(3 * n)  # 2 n from the slice, n past its end
        np.testing.assert_array_equal(more[: 2 * n], z[4 * n :])
        again = LatentSource(z, z, "test")
        again.normals(4 * n)
        np.testing.assert_array_equal(again.standard_normal(3 * n), more)
        assert abs(more[2 * n :].mean()) < Z / math.sqrt(n)


@pytest.mark.slow
def test_latent_episodes_have_the_production_distribution(noisy):
    # u ~ N(0, I) through the latent path against the production streams (seed 0): collision
    # probability, success rate and mean steps agree within a six-sigma two-sample bound.
    spec, g = noisy
    n = 256
    u = np.random.default_rng(11).standard_normal((n, g.layout.dim))
    latent = simulate_latent(g, u, workers=1, block=128)
    coll = np.concatenate([o.collisions for o in latent]) > 0
    succ = np.concatenate([o.success for o in latent])
    steps = np.concatenate([o.steps for o in latent]).astype(float)
    prod = simulate(spec, seed=0, episodes=n, missions=(0,), workers=1, keep_trajectories=0)
    m = prod.missions[0]
    for a, b in ((coll, m.collisions > 0), (succ, m.success)):
        p = 0.5 * (a.mean() + b.mean())
        assert abs(a.mean() - b.mean()) <= Z * math.sqrt(max(p * (1 - p), 1 / n) * 2 / n)
    prod_steps = np.asarray(m.times_s) / spec.duty_cycle
    se = math.sqrt((steps.var(ddof=1) + prod_steps.var(ddof=1)) / n)
    assert abs(steps.mean() - prod_steps.mean()) <= Z * se


def test_g_is_not_positive_exactly_when_the_episode_collides(noisy):
    _, g = noisy
    u = np.random.default_rng(5).standard_normal((96, g.layout.dim))
    out = run_chunk(g.task(u))
    values = g.values(out)
    np.testing.assert_array_equal(values <= 0, out.collisions > 0)
    assert (values <= 0).any() and (values > 0).any()  # both outcomes occur at sigma 0.06
    # On the boundary, clearance exactly r_R is not a red-zone entry (strict <): g > 0.
    r = g.params.r_red
    edge = ChunkOutput(
        np.arange(2),
        np.ones(2),
        np.array([0, 1]),
        np.zeros(2),
        np.ones(2, bool),
        np.zeros(2),
        np.array([r, r]),
        {},
    )
    assert performance(edge, r)[0] > 0 and performance(edge, r)[1] <= 0


@pytest.mark.slow
def test_tiny_subset_run_is_deterministic_for_a_seed(noisy):
    spec, g = noisy
    kwargs = {"seed": 4, "n_per_level": 20, "p0": 0.1, "max_levels": 2, "workers": 1}
    a = collision_rate(spec, **kwargs)
    b = collision_rate(spec, **kwargs)
    da, db = a.to_dict(), b.to_dict()
    da.pop("wall_s"), db.pop("wall_s")
    assert da == db
    assert set(RARE_EVENT_KEYS) <= set(da)
    assert da["subset_evaluations"] in (20, 38)  # N, or N + (1 - p0) N with a second level
    # The executor hook (chunks through run_tasks) changes nothing.
    from safetykit.rare import subset_simulation

    rng = np.random.default_rng(np.random.SeedSequence([4, 0, 2**31 - 2]))
    # T = 1 s is far shorter than the mission: no error lasts, two blocks as ever.
    hooked = subset_simulation(
        g,
        g.layout.dim,
        rng,
        n_per_level=20,
        p0=0.1,
        max_levels=2,
        blocks=latent_blocks(g.layout),
        map_fn=executor_map(1),
        batch_size=7,
    )
    assert hooked.probability == a.p_collision_per_episode and hooked.cov == a.cov
    # Collisions per km: p * E[collisions | collision] / km.
    if a.collisions_given_collision is not None:
        expected = a.p_collision_per_episode * a.collisions_given_collision / 0.003
        assert a.collisions_per_km == pytest.approx(expected)


def test_rare_event_method_only_on_collision_criteria():
    data = spec_data("khepera3")
    data["acceptance"][1]["method"] = "rare_event"  # time_overhead
    with pytest.raises(SpecError, match="collisions_per_km"):
        load_spec(data)
    data = spec_data("khepera3")
    data["acceptance"][0]["method"] = "rare_event"
    assert load_spec(data).acceptance[0].method == "rare_event"


@pytest.fixture(scope="module")
def tiny_rare(noisy):
    spec, _ = noisy
    return collision_rate(spec, seed=1, n_per_level=20, p0=0.1, max_levels=2, workers=1)


@pytest.mark.slow
def test_criterion_is_judged_on_the_estimator_its_plan_chose(noisy, tiny_rare):
    spec, _ = noisy
    sim = simulate(spec, seed=0, episodes=20, missions=(0,), workers=1, keep_trajectories=0)
    sim = dataclasses.replace(sim, missions=sim.missions * len(spec.missions))
    rng = np.random.default_rng(0)
    crude = [r for r in simulation_rows(spec, sim, rng) if r.metric == "collisions_per_km"][0]
    fake = dataclasses.replace(
        tiny_rare,
        p_collision_per_episode=1e-4,
        collisions_per_km=1e-4 / 0.003,
        collisions_given_collision=1.0,
        result=dataclasses.replace(tiny_rare.result, converged=True, cov=0.2, cov_dof=10.0),
    )
    # A crude criterion (the spec's): the crude row judges, the rare-event bounds a check.
    rows = simulation_rows(spec, sim, np.random.default_rng(0), (fake,))
    row = [r for r in rows if r.metric == "collisions_per_km" and r.mission == 0][0]
    assert row.bound == crude.bound and "check: rare-event bounds (subset simulation" in row.note
    # method: rare_event: the row is judged on the lognormal one-sided upper bound at 0.95 of
    # p = 1e-4, CoV 0.2 (t with 10 degrees of freedom), per 3 m, whichever bound is smaller.
    planned = spec.with_values({"acceptance[0].method": "rare_event"})
    assert planned.acceptance[0].metric == "collisions_per_km"
    s = math.sqrt(math.log1p(0.04))
    upper = 1e-4 * math.exp(s * s / 2 + stats.t.ppf(0.95, 10) * s) / 0.003
    for p, better in ((1e-4, True), (0.9, False)):
        estimate = dataclasses.replace(fake, p_collision_per_episode=p)
        rows = simulation_rows(planned, sim, np.random.default_rng(0), (estimate,))
        row = [r for r in rows if r.metric == "collisions_per_km" and r.mission == 0][0]
        assert row.note.startswith("rare-event bound (subset simulation, ")
        assert (row.bound < crude.bound) is better
    rows = simulation_rows(planned, sim, np.random.default_rng(0), (fake,))
    row = [r for r in rows if r.metric == "collisions_per_km" and r.mission == 0][0]
    assert row.bound == pytest.approx(upper)


@pytest.mark.slow
def test_results_file_and_frames_hold_the_rare_event_block(tiny_rare):
    from safetykit.model import model_for_spec
    from safetykit.model.fusion import resolve
    from safetykit.results import Assessment, RunInfo, SpecInfo

    # Two chains cannot pass the genealogy check: the block of a converged run is shown.
    tiny_rare = dataclasses.replace(
        tiny_rare, result=dataclasses.replace(tiny_rare.result, converged=True, reason="")
    )
    spec = load_spec("khepera3")
    model = model_for_spec(spec, "corrected", resolve(spec))
    a = Assessment(
        tool_version="test",
        run=RunInfo("now", 0, 0.0, "", {}),
        spec_info=SpecInfo(spec.name, "robots/khepera3.yaml", spec.sha256, spec.source_text),
        spec=spec,
        model=model,
        alternative_model=model,
        simulation=None,
        sensitivity=None,
        ranking=None,
        criteria=(),
        verdict="none",
        rare_event=(tiny_rare,),
    )
    entry = a.to_dict()["rare_event"][0]
    assert set(RARE_EVENT_KEYS) <= set(entry)
    assert entry["mission"] == 0
    assert entry["p_collision_per_episode"] == tiny_rare.result.probability
    frame = a.to_frames()["rare_event"]
    assert len(frame) == 1 and frame["cov"].iloc[0] == tiny_rare.cov
    from safetykit.report.context import rare_event

    block = rare_event(a)
    assert block is not None and block["rows"][0]["mission"] == "1"
    assert block["figure"].startswith("data:image/svg+xml;base64,")
    assert rare_event(dataclasses.replace(a, rare_event=None)) is None


def test_injected_fault_processes_read_their_own_sections(noisy):
    # A noise fault on ds0 and a dropout on ds1 (spec entries 0 and 3): columns 0 and 9 + 1.
    _, g = noisy
    spec_faults = load_spec(noisy_khepera()).sensors
    params = g.params.with_faults([(0, spec_faults[0].faults[0]), (1, spec_faults[1].faults[3])])
    faulty = EpisodePerformance(params, 0)
    layout = faulty.layout
    assert [n for n, _, _ in layout.sections][-2:] == ["fault.0", "fault.10"]
    assert layout.dim == g.layout.dim + 2 * layout.steps
    u = np.random.default_rng(2).standard_normal((3, layout.dim))
    a, b = faulty(u), faulty(u.copy())
    np.testing.assert_array_equal(a, b)
    # The fault draws come from u: changing only the dropout section changes the episodes.
    lo, hi = layout.span("fault.10")
    v = u.copy()
    v[:, lo:hi] = -v[:, lo:hi]
    assert not np.array_equal(faulty(v), a)


def test_an_unconverged_run_reports_no_estimate_and_no_bound(tiny_rare):
    # docs/rare-events.md: a run that stops above the failure threshold has no estimate; the
    # bound its last level implies is not reported (stalled chains can make it false).
    why = "no chain moved at level 1"
    stalled = dataclasses.replace(
        tiny_rare, result=dataclasses.replace(tiny_rare.result, converged=False, reason=why)
    )
    data = stalled.to_dict()
    assert data["note"].endswith(f"({why})") and data["levels"]
    assert set(RARE_EVENT_KEYS) <= set(data)
    assert data["p_collision_per_episode"] is None and data["ci95"] is None
    assert data["collisions_per_km"] is None and data["collisions_per_km_ci95"] is None
    assert data["converged"] is False and "not converged" in data["note"]
    done = dataclasses.replace(
        tiny_rare, result=dataclasses.replace(tiny_rare.result, converged=True)
    )
    assert done.to_dict()["ci95"] == list(tiny_rare.result.ci95) and done.to_dict()["note"] == ""


def test_random_walkers_depend_on_the_latent_point_not_its_place_in_the_chunk():
    # g must be a function of u (the Markov chains rely on it): walkers seeded by the row's
    # place in its chunk would give a point another episode when its neighbours change.
    data = noisy_khepera(obstacles=5)
    data["environment"]["moving_obstacles"] = [
        {
            "kind": "person",
            "count": 2,
            "radius": 0.1,
            "speed": 0.3,
            "motion": {"kind": "random_walk", "turn_rate": 0.5},
        }
    ]
    g = EpisodePerformance(params_from_spec(load_spec(data)), 0)
    u = np.random.default_rng(5).standard_normal((4, g.layout.dim))
    forward = run_chunk(g.task(u))
    backward = run_chunk(g.task(u[::-1].copy()))
    for name in ("steps", "collisions", "min_clearance", "travelled"):
        np.testing.assert_array_equal(getattr(forward, name), getattr(backward, name)[::-1])
    # ... and the walkers do move with the point: another point, other walks.
    walkers = [
        movers.ChunkMovers(
            g.params,
            0,
            0,
            [0],
            [g.params.missions[0].waypoints or [[1.0, 1.0], [4.0, 4.0]]],
            u[i : i + 1],
        )
        for i in range(2)
    ]
    first, second = (w.block([0], 0, 8)[0] for w in walkers)
    assert not np.array_equal(first, second)


@pytest.mark.slow
def test_the_report_shows_no_cov_for_an_unconverged_run_and_says_why(tiny_rare):
    from types import SimpleNamespace

    from safetykit.report.context import rare_event

    why = "the samples below level 2's threshold descend from 5 level-0 draws"
    stalled = dataclasses.replace(
        tiny_rare, result=dataclasses.replace(tiny_rare.result, converged=False, reason=why)
    )
    block = rare_event(SimpleNamespace(rare_event=(stalled,), simulation=None))
    row = block["rows"][0]
    assert row["p"] == row["cov"] == row["per_km"] == "–" and row["converged"].startswith("no")
    assert block["stopped"] == [f"mission {tiny_rare.mission + 1}: {why}"]
