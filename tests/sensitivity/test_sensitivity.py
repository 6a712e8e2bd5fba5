"""Sensitivity analysis and sensor ranking; every assertion names its source of truth."""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import stats

from safetykit import model
from safetykit.errors import OptionError, SpecError
from safetykit.judge.criteria import judge_dose_level
from safetykit.model import fusion
from safetykit.results import to_jsonable
from safetykit.sensitivity import analysis as sensitivity
from safetykit.sensitivity import factors as sk_factors
from safetykit.sensitivity import faults
from safetykit.spec import builtin_robots, load_spec

SENSORS = tuple(f"ds{i}" for i in range(9))


@pytest.fixture(scope="module")
def khepera():
    return load_spec("khepera3")


@pytest.fixture(scope="module")
def khepera_result(khepera):
    return sensitivity.analyse(khepera, seed=1, with_simulation=False, samples=1024)


def sobol_st(result, output):
    return np.array([result.outputs[output].indices[s].ST for s in SENSORS])


def ishigami(X, a=7.0, b=0.1):
    x1, x2, x3 = X.T
    return {"y": np.sin(x1) + a * np.sin(x2) ** 2 + b * x3**4 * np.sin(x1)}


# ----------------------------------------------------------------------------- SALib wiring
@pytest.mark.slow
def test_sobol_wrapper_reproduces_the_ishigami_indices():
    # Analytic Ishigami indices (a = 7, b = 0.1), the reference of SALib's own tests.
    s1, st = (0.3139, 0.4424, 0.0), (0.5576, 0.4424, 0.2437)
    names, bounds = ("x1", "x2", "x3"), [(-math.pi, math.pi)] * 3
    result = sensitivity.sobol_analysis(names, bounds, ishigami, 4096, seed=2024)
    out = result.outputs["y"]
    assert out.informative and result.evaluations == 4096 * 5
    for name, ref_s1, ref_st in zip(names, s1, st, strict=True):
        index = out.indices[name]
        assert abs(index.S1 - ref_s1) <= index.S1_conf, name
        assert abs(index.ST - ref_st) <= index.ST_conf, name


def test_seed_makes_results_reproducible_and_a_new_seed_new_samples():
    # ARCHITECTURE.md convention 5: explicit seeds, no global state (SALib's seed=0 is).
    designs = []

    def recording(X):
        designs.append(X.copy())
        return ishigami(X)

    names, bounds = ("x1", "x2", "x3"), [(-math.pi, math.pi)] * 3
    seed = np.random.SeedSequence(7)
    first = sensitivity.sobol_analysis(names, bounds, recording, 64, seed)
    again = sensitivity.sobol_analysis(names, bounds, recording, 64, seed)
    other = sensitivity.sobol_analysis(names, bounds, recording, 64, np.random.SeedSequence(8))
    assert np.array_equal(designs[0], designs[1]) and first == again
    assert not np.allclose(designs[0], designs[2]) and first.outputs != other.outputs
    assert first.seed == sensitivity.salib_seed(sensitivity.child_seed(seed, 0)) != 0


@pytest.mark.parametrize("samples", [0, 3, 1000, 4097, 2.0, True])
def test_non_power_of_two_samples_are_a_usage_error(khepera, samples):
    # docs/cli.md: bad usage exits 2; Sobol base samples must be powers of 2.
    with pytest.raises(OptionError):
        sk_factors.check_samples(samples)
    with pytest.raises(OptionError):
        sensitivity.analyse(khepera, with_simulation=False, samples=samples)


def test_zero_variance_outputs_are_reported_not_informative(khepera):
    # The brief: no silent NaN. sigma_f <= 1e-4 m against b_Y = 0.06 m: Pr(miss) = 0 exactly.
    spec = khepera.with_values(
        {"sensitivity.sigma_bounds": [0.0, 1e-4], "sensitivity.extra_factors": []}
    )
    result = sensitivity.analyse(spec, seed=3, with_simulation=False, samples=64)
    for name in ("expected_time", "expected_collisions", "p_miss"):
        out = result.global_model.outputs[name]
        assert not out.informative and "zero variance" in out.note
        assert all(i.ST is None for i in out.indices.values())
    assert any("zero variance" in w for w in result.warnings)
    notes: list[str] = []
    json.dumps(to_jsonable(result.to_dict(), "", notes), allow_nan=False)
    assert notes == []  # nothing non-finite reached the results file
    # Nothing varied, so no source can rank a sensor: no entries, and the note says why.
    assert result.ranking.safety.basis == "none" and result.ranking.safety.entries == ()
    assert "did not vary" in result.ranking.safety.note and not result.ranking.safety.critical


def test_convergence_check_flags_a_small_design(khepera):
    # The brief: indices at N/2 vs N, warn when they move more than the CI or CI > 0.05.
    result = sensitivity.analyse(khepera, seed=4, with_simulation=False, samples=16)
    out = result.global_model.outputs["expected_collisions"]
    assert out.informative and not out.converged and "CI half-width" in out.note


# ----------------------------------------------------------------------------- model as a function
@pytest.mark.parametrize("injection", ["cholesky", "scaling"])
def test_fused_sigma_rows_equals_fusion_at_lambda_one(khepera, injection):
    # docs/model.md "Sensor fusion": sigma_f = sqrt(w^T Cov w), Cov per injection (E11).
    rho = fusion.resolve(khepera).correlation.matrix
    rng = np.random.default_rng(0)
    w, s = rng.random((5, 9)), rng.random((5, 9)) * 0.05
    ones, zeros = np.ones(5), np.zeros(5)
    expected = [fusion.fused_sigma(w[i], s[i], rho, injection) for i in range(5)]
    assert np.allclose(sk_factors.fused_sigma_rows(w, s, rho, injection, ones), expected)
    independent = [fusion.fused_sigma(w[i], s[i], np.eye(9), injection) for i in range(5)]
    assert np.allclose(sk_factors.fused_sigma_rows(w, s, rho, injection, zeros), independent)


@pytest.mark.parametrize(
    ("path", "value"),
    [
        ("environment.obstacles.count", 22),
        ("environment.obstacles.side", 0.3),
        ("body.cruise_speed", 0.15),
        ("sensors[3].weight", 0.5),
        ("missions[0].length", 2.0),
    ],
)
def test_vectorised_factors_match_the_spec_level_model(khepera, path, value):
    # model.model_for_spec on spec.with_values is the reference for every mapped field.
    spec = khepera.with_values({f"sensors[{i}].error.sigma": 0.04 for i in range(9)})
    fused = fusion.resolve(spec)
    factor = sk_factors.Factor(path, "path", (0.0, 1.0), path=path)
    out = sk_factors.model_outputs(
        spec, (factor,), np.array([[value]]), variant="corrected", fused=fused
    )
    reference = model.model_for_spec(spec.with_values({path: value}), "corrected").missions[0]
    assert out.expected_time[0] == pytest.approx(reference.expected_time_s, rel=1e-12)
    assert out.expected_collisions[0] == pytest.approx(reference.expected_collisions, rel=1e-12)


def test_extra_factor_bounds_that_break_the_spec_are_spec_errors(khepera):
    # docs/spec-reference.md: red < yellow (0.086 m); the error names the key path.
    spec = khepera.with_values(
        {"sensitivity.extra_factors": [{"path": "zones.red", "bounds": [0.01, 0.1]}]}
    )
    with pytest.raises(SpecError, match="extra_factors"):
        sk_factors.factors_for_spec(spec, fusion.resolve(spec))


def test_a_field_outside_the_model_is_a_dummy_factor(khepera):
    # docs/model.md: the body radius does not enter Eq. 3-6, so its model indices are 0 (bounds
    # kept where the infrared mounts, 0.0674 m out, stay within 10 % of the body radius).
    spec = khepera.with_values(
        {"sensitivity.extra_factors": [{"path": "body.radius", "bounds": [0.062, 0.07]}]}
    )
    factors, notes = sk_factors.factors_for_spec(spec, fusion.resolve(spec))
    assert "body.radius" in [f.name for f in factors] and "does not enter" in notes[0]


# ----------------------------------------------------------------------------- indices and ranking
def test_a_single_weighted_sensor_takes_all_the_variance(khepera):
    # docs/model.md: sigma_f = w_4 sigma_4 when all weight sits on ds4 (cholesky, rho_44 = 1).
    weights = {f"sensors[{i}].weight": float(i == 4) for i in range(9)}
    spec = khepera.with_values({**weights, "sensitivity.extra_factors": []})
    result = sensitivity.analyse(spec, seed=5, with_simulation=False, samples=512)
    for output in ("expected_time", "expected_collisions", "p_miss"):
        st = sobol_st(result.global_model, output)
        assert st[4] > 0.95 and np.all(np.abs(np.delete(st, 4)) < 0.01), output
        lam = result.global_model.outputs[output].indices[sk_factors.LAMBDA].ST
        assert abs(lam) < 0.01
    assert result.ranking.headline[0].sensor == "ds4" and result.ranking.headline[0].critical


def test_khepera_ranks_ds3_and_ds4_first(khepera_result):
    # Paper Exp. III (Fig. 7c): the front sensors ds3 and ds4 matter most, w = 0.233, 0.216.
    ranked = khepera_result.ranking.headline
    top = [e.sensor for e in ranked[:2]]
    assert set(top) == {"ds3", "ds4"} and all(e.critical for e in ranked[:2])
    assert ranked[0].rank == 1
    assert [e.sensor for e in ranked[-2:]] in (["ds7", "ds0"], ["ds0", "ds7"])
    entries = khepera_result.to_dict()
    assert entries["outputs"]["expected_collisions"]["ds3"]["ST"] > 0.1
    for entry in khepera_result.ranking.headline:  # docs/results.md, ``ranking``
        keys = {"sensor", "rank", "score", "ci95", "critical", "model", "simulation", "agree"}
        assert keys <= set(entry.to_dict()) and entry.basis == "model"


def test_ranking_follows_the_weights(khepera):
    # Paper Exp. III: "the sensor associated with the highest normalized weight is most
    # sensitive": swap the weights of ds0 (0.016) and ds3 (0.233).
    swapped = khepera.with_values({"sensors[0].weight": 0.233, "sensors[3].weight": 0.016})
    result = sensitivity.analyse(swapped, seed=6, with_simulation=False, samples=512)
    assert result.ranking.headline[0].sensor == "ds0"
    assert result.ranking.headline[-1].sensor in ("ds3", "ds7")


def test_morris_ordering_agrees_with_sobol(khepera_result):
    # Campolongo et al. 2007: mu* is a proxy for the total index ST.
    st = sobol_st(khepera_result.global_model, "expected_collisions")
    screening = khepera_result.screening.outputs["expected_collisions"]
    mu_star = np.array([screening[s].mu_star for s in SENSORS])
    assert stats.spearmanr(mu_star, st).statistic > 0.9
    assert set(np.argsort(-mu_star)[:2]) == set(np.argsort(-st)[:2]) == {3, 4}


def test_the_lambda_factor_does_nothing_for_an_independent_spec(khepera):
    # rho_lambda = (1 - lambda) I + lambda I = I: E[CC] cannot depend on lambda.
    spec = khepera.with_values({"fusion.correlation": "independent"})
    fused = fusion.resolve(spec)
    assert sk_factors.LAMBDA not in [f.name for f in sk_factors.factors_for_spec(spec, fused)[0]]
    factors, _ = sk_factors.factors_for_spec(spec, fused, correlation=True)
    names, bounds = [f.name for f in factors], [f.bounds for f in factors]
    evaluate = sk_factors.model_evaluator(spec, factors, variant="corrected", fused=fused)
    result = sensitivity.sobol_analysis(names, bounds, evaluate, 256, seed=9)
    for output in ("expected_collisions", "p_miss"):
        lam = result.outputs[output].indices[sk_factors.LAMBDA]
        assert abs(lam.ST) < 1e-12 and abs(lam.S1) < 1e-12


def test_local_derivatives_match_the_model_and_vanish_at_perfect_sensing(khepera, khepera_result):
    # docs/model.md item 6: dPm/dsigma_f = phi(z) z / sigma_f -> 0 as sigma_f -> 0.
    operating, centre = khepera_result.local
    assert all(s.collisions == 0 for m in operating.missions for s in m.values())
    mission = centre.missions[0]
    assert max(mission, key=lambda n: mission[n].collisions) == "ds3"
    sigmas = khepera.with_values({f"sensors[{i}].error.sigma": 0.025 for i in range(9)})
    reference = model.model_for_spec(sigmas, "corrected").missions[0].sensitivity
    assert mission["ds4"].time == pytest.approx(reference["ds4"].time, rel=1e-12)


def test_fault_rows_follow_the_injection(khepera):
    # docs/model.md E11 and paper Sec. IV-C.4: "ds1 gets 0.8 eps" under scaling; cholesky reading.
    rho = fusion.resolve(khepera).correlation.matrix
    assert np.array_equal(faults.fault_sigmas(rho, 0.05, "scaling", True), 0.05 * np.eye(9))
    assert np.allclose(faults.fault_sigmas(rho, 0.05, "cholesky", True)[0, :2], [0.05, 0.04])
    assert np.array_equal(faults.fault_sigmas(rho, 0.05, "cholesky", False), 0.05 * np.eye(9))


def test_model_single_fault_follows_the_weights(khepera_result):
    # Paper Exp. III: extra time is largest for the largest weight (ds3, then ds4).
    single = khepera_result.single_fault
    first = {e.sensor: e.extra_time_s for e in single.effects if e.mission == 0}
    assert sorted(first, key=first.get, reverse=True)[:2] == ["ds3", "ds4"]
    correlated = khepera_result.correlated_fault
    assert correlated is not None and "Cholesky" in correlated.reading
    more = {e.sensor: e.extra_collisions for e in correlated.effects if e.mission == 0}
    assert more["ds3"] > first["ds3"]  # correlated errors raise the fused sigma


# ----------------------------------------------------------------------------- simulator wiring
def fake_simulate(spec, *, seed, episodes, workers=None, sigmas=None, progress=None, **_):
    """A stand-in with the simulator's contract: per-episode outcomes keyed by (seed, episode)
    and a response to the fused (weighted) sigma."""
    sigmas = np.tile(spec.sigmas, (episodes, 1)) if sigmas is None else sigmas
    world = np.array([np.random.default_rng([seed, i]).standard_normal() for i in range(episodes)])
    signal = sigmas @ (spec.weights / spec.weights.sum())
    missions = []
    for mission in spec.missions:
        times = mission.length_m / spec.body.cruise_speed + 0.3 * world + 400 * signal
        collisions = 2e3 * signal**2 * np.exp(0.1 * world)  # a rate, not a count: smooth
        missions.append(
            SimpleNamespace(
                times_s=times,
                collisions=collisions,
                time_mean_s=times.mean(),
                collisions_mean=collisions.mean(),
            )
        )
    if progress:
        progress(episodes * len(spec.missions))
    return SimpleNamespace(missions=tuple(missions))


def no_fault_mode_study(*_, **__):
    """Stands in for the declared fault modes' study, which runs the real simulator
    (tests/sim/test_faults.py holds it, and the real-simulator tests below run it through
    ``analyse``): None, its result without a simulator."""
    return None


class FaithfulPaired:
    """A stand-in for the paired campaign (safetykit.sensitivity.ranking.SimulatedShares)
    whose shares are the given ones, +/- 0.02, in every group."""

    converged = True

    def __init__(self, shares):
        self.shares = {s: (v, max(v - 0.02, 0.0), min(v + 0.02, 1.0)) for s, v in shares.items()}

    def sensor_shares(self, group):
        return self.shares


@pytest.mark.slow
def test_simulator_stage_confirms_the_model_with_a_faithful_simulator(khepera, monkeypatch):
    # A simulator that measures exactly the model's E[CC] shares (the model over the sensors
    # alone, like for like) agrees on every sensor: the safety ranking is the simulator's,
    # ds3 and ds4 (the largest weights) first, no finding.
    monkeypatch.setattr(faults, "simulate", fake_simulate)
    monkeypatch.setattr(faults, "fault_mode_study", no_fault_mode_study)
    blind = FaithfulPaired(dict.fromkeys(SENSORS, 0.0))
    first = sensitivity.analyse(khepera, seed=2, quick=True, paired=blind)
    out = first.model_like_sim.outputs["expected_collisions"]
    assert first.model_like_sim.factors == SENSORS  # the sensors' sigmas only
    paired = FaithfulPaired({s: out.indices[s].ST for s in SENSORS})
    advanced = []
    result = sensitivity.analyse(
        khepera,
        seed=2,
        quick=True,
        progress=lambda stage, total: advanced.append,
        paired=paired,
    )
    safety = result.ranking.safety
    assert safety.basis == "simulation" and result.paired is paired
    assert {e.sensor for e in safety.entries[:2]} == {"ds3", "ds4"} and sum(advanced) > 0
    assert all(e.agree is True for e in safety.entries)
    assert [f for f in result.ranking.findings if f.group == "safety"] == []
    sim = [e for e in result.single_fault.effects if e.source == "simulator"]
    assert len(sim) == 9 and all(e.extra_time_ci95[0] <= e.extra_time_s for e in sim)


@pytest.mark.slow
def test_morris_on_the_simulator_uses_the_same_wiring(khepera, monkeypatch):
    # With Morris the model's share is mu* over the sum of every factor's mu*: the sensors'
    # shares sum to at most 1 and the largest is a front sensor (largest weights).
    monkeypatch.setattr(faults, "simulate", fake_simulate)
    monkeypatch.setattr(faults, "fault_mode_study", no_fault_mode_study)
    paired = FaithfulPaired(dict.fromkeys(SENSORS, 0.1))
    result = sensitivity.analyse(khepera, seed=3, quick=True, method="morris", paired=paired)
    assert result.global_model is result.screening
    shares = {e.sensor: e.model.share for e in result.ranking.safety.entries}
    assert sum(shares.values()) <= 1 + 1e-9 and max(shares, key=shares.get) in ("ds3", "ds4")
    # Morris has no convergence check, but the simulator's basis decides: converged.
    assert result.ranking.safety.basis == "simulation" and result.ranking.converged is True


# ----------------------------------------------------------------------------- the real simulator
@pytest.fixture(scope="module")
def small(khepera):
    return khepera.with_values({"simulation.episodes": 6})


def analyse_small(small, workers):
    """The whole stage on the real simulator, small budgets (6 episodes per fault run, 32
    paired points), seeded by ``SeedSequence(8)``, on ``workers`` processes."""
    return sensitivity.analyse(
        small,
        seed=np.random.SeedSequence(8),
        quick=True,
        samples=64,
        workers=workers,
        sim_samples=32,
        judge=judge_dose_level,
    )


@pytest.fixture(scope="module")
def small_result(small):
    """:func:`analyse_small` in-process (``workers=1``)."""
    return analyse_small(small, 1)


@pytest.mark.slow
def test_real_simulator_faults_are_paired_on_common_random_numbers(small):
    # docs/simulator.md: an episode depends only on (seed, mission, episode); a negligible fault
    # (1e-12 m against a 0.06 m band) changes no decision, so every paired difference is 0.
    spec = small.with_values({"sensitivity.sigma_bounds": [0.0, 1e-12]})
    single, correlated = faults.fault_campaigns(
        spec, fusion.resolve(spec), "corrected", seed=5, episodes=6
    )
    for effect in (e for c in (single, correlated) for e in c.effects if e.source == "simulator"):
        assert effect.extra_time_s == 0 and effect.extra_time_ci95 == (0.0, 0.0)
        assert effect.extra_collisions == 0


@pytest.mark.slow
def test_real_simulator_stage_runs_and_reports_its_noise(small_result):
    # The brief: per-point means are noisy; the noise enters the interpretation. The paired
    # campaign's intervals carry it, and its halving check decides "provisional".
    from safetykit.sensitivity import paired as campaign

    result = small_result
    assert result.paired.points == 32 and result.paired.episodes == campaign.QUICK_EPISODES
    assert result.ranking.converged is result.paired.converged
    for group in result.ranking.groups:
        # "none": no source varied (availability has no model output): nothing ranked.
        assert group.basis in ("simulation", "model") or (group.entries == () and group.note)
        for e in group.entries:
            assert e.ci95[0] <= e.score <= e.ci95[1] and e.provisional is not group.converged
    texts = {a.output: a.text for a in result.agreement}
    assert {"single_fault_time", "single_fault_collisions"} <= set(texts)
    sim = [e for e in result.single_fault.effects if e.source == "simulator"]
    assert len(sim) == 9 and result.single_fault.episodes == 6
    assert all(e.extra_time_ci95[0] <= e.extra_time_s <= e.extra_time_ci95[1] for e in sim)


@pytest.mark.slow
def test_equal_seeds_give_equal_results_whatever_the_workers(small, small_result):
    # docs/cli.md: same spec + same seed = the same JSON (timestamps aside): in-process
    # (small_result) and on every core.
    runs = [
        json.dumps(to_jsonable(result.to_dict(), "", []))
        for result in (small_result, analyse_small(small, None))
    ]
    assert runs[0] == runs[1]


@pytest.mark.parametrize("robot", sorted(builtin_robots()))
def test_every_builtin_robot_gets_a_ranking(robot):
    # ARCHITECTURE.md convention 11: every shipped robots/*.yaml in a parametrised test.
    spec = load_spec(robot)
    result = sensitivity.analyse(spec, seed=1, with_simulation=False, samples=128)
    ranked = result.ranking.headline
    assert [e.sensor for e in ranked] != [] and ranked[0].rank == 1
    assert sorted(e.sensor for e in ranked) == sorted(spec.sensor_names)
    notes: list[str] = []
    json.dumps(to_jsonable(result.to_dict(), "", notes), allow_nan=False)
    assert notes == []


# ----------------------------------------------------------------------------- command line
def test_cli_sensitivity_prints_the_ranking(capsys):
    from safetykit.cli import main

    code = main(["sensitivity", "khepera3", "--samples", "256", "--seed", "3"])
    out, err = capsys.readouterr()
    assert code == 0 and "safety ranking (model)" in out and "ds3" in out
    assert "efficiency ranking" in out and "ranking rule" in out


@pytest.mark.parametrize("argv", [["--samples", "1000"], ["--method", "fast"]])
def test_cli_sensitivity_rejects_bad_usage(capsys, argv):
    # docs/cli.md: exit 2 and one line starting with "error:".
    from safetykit.cli import main

    code = main(["sensitivity", "khepera3", *argv])
    _, err = capsys.readouterr()
    assert code == 2 and err.startswith("error:") and len(err.strip().splitlines()) == 1


def test_a_quick_run_says_once_that_it_cannot_rank():
    """Under --quick the model's small Sobol design cannot converge: its per-output warnings
    and the provisional ranking become one line naming N, and the outputs keep their notes."""
    result = sensitivity.analyse(load_spec("khepera3"), seed=3, with_simulation=False, quick=True)
    assert not [w for w in result.warnings if "may not have converged" in w]
    line = sensitivity.QUICK_RANKING.format(n=result.samples)
    assert result.warnings.count(line) == 1
    assert any(o.note for o in result.global_model.outputs.values())  # kept in the results
