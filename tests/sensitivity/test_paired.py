"""The paired-world simulator sensitivity, dose-response and simulator margins
(safetykit.sensitivity.paired, safetykit.sensitivity.dose; docs/sensitivity-paired.md).

Tiny budgets: a three-sensor Khepera III on one short mission, a few episodes per point.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import robot_group

from safetykit.judge.criteria import judge_dose_level
from safetykit.results.io import to_jsonable
from safetykit.results.paired import (
    DoseCurve,
    DoseLevel,
    Estimate,
    PairedFactor,
    PairedOutput,
    PairedSensitivity,
)
from safetykit.sensitivity import dose, paired
from safetykit.sim import simulate
from safetykit.spec import load_spec
from safetykit.spec.sensors import BiasFault, DropoutFault, NoiseFault, StuckFault

SEED = 11


def _small(perception: str = "nearest", weights=(0.3, 0.4, 0.3), faults=True) -> dict:
    """Khepera III with its three front sensors (ds2-ds4), one 1.5 m mission, 40 boxes."""
    data = load_spec("khepera3").model_dump(mode="json", by_alias=True, exclude_none=True)
    sensors = [s for s in data["sensors"] if s["name"] in ("ds2", "ds3", "ds4")]
    for sensor, weight in zip(sensors, weights, strict=True):
        sensor["weight"] = weight
        sensor["faults"] = (
            [{"mode": "noise", "sigma": 0.05}, {"mode": "bias", "value": 0.06}] if faults else []
        )
    data.update(sensors=sensors, missions=[{"length": 1.5}])
    data["environment"]["obstacles"]["count"] = 40  # cluttered: faults matter within 1.5 m
    data["fusion"] = {"correlation": "independent", "injection": "cholesky", "repair": "none"}
    data["controller"]["perception"] = perception
    data["sensitivity"]["extra_factors"] = []
    data["acceptance"] = [
        {"metric": "success_rate", "min": 0.5, "confidence": 0.9},
        {"metric": "time_overhead", "max": 1.0, "confidence": 0.9},
    ]
    return data


@pytest.fixture(scope="module")
def small():
    return load_spec(_small())


@pytest.fixture(scope="module")
def result(small):
    return paired.paired_sensitivity(
        small,
        seed=SEED,
        points=32,
        episodes=4,
        severities=(0, 1, 3),
        dose_episodes=6,
        judge=judge_dose_level,
        workers=1,
        resamples=20,
    )


# ----------------------------------------------------------------------------- factors
def test_factors_are_the_declared_modes_and_a_default_noise():
    spec = load_spec(_small())
    factors, _ = paired.paired_factors(spec)
    assert [f.name for f in factors] == [
        f"{s}.{m}" for s in ("ds2", "ds3", "ds4") for m in ("noise", "bias")
    ]
    bare = load_spec(_small(faults=False))
    factors, notes = paired.paired_factors(bare)
    # No declared fault: the infrared kind's envelope (docs/sensors.md, "Fault envelopes"),
    # a 0.01 m noise and a 0.05 dropout, not the top of sigma_bounds.
    assert [(f.name, f.source, getattr(f.fault, "sigma", None)) for f in factors] == [
        (f"{s}.{m}", "default", 0.01 if m == "noise" else None)
        for s in ("ds2", "ds3", "ds4")
        for m in ("noise", "dropout")
    ]
    assert len(notes) == 3


def test_a_second_fault_of_one_mode_is_left_out_with_a_note():
    khepera = load_spec("khepera3")  # lists a metre noise and a raw noise per sensor
    factors, notes = paired.paired_factors(khepera, extra="none")
    assert len(factors) == 9 * 4  # noise, bias, stuck, dropout per sensor
    assert all(f.fault.units == "m" for f in factors if f.mode == "noise")
    assert sum("second noise fault" in n for n in notes) == 9


def test_extra_factors_enter_the_design_unless_they_unpair_it():
    khepera = load_spec("khepera3")
    # The obstacle count changes the worlds drawn from each seed: left out by default.
    factors, notes = paired.paired_factors(khepera)
    assert all(f.kind == "fault" for f in factors)
    assert any("environment.obstacles.count changes the worlds" in n for n in notes)
    factors, _ = paired.paired_factors(khepera, extra="all")
    extra = [f for f in factors if f.kind == "path"]
    assert [(f.name, f.bounds) for f in extra] == [("environment.obstacles.count", (5.0, 25.0))]
    # The cruise speed changes the robot, not its worlds: a factor of the paired design.
    data = _small()
    data["sensitivity"]["extra_factors"] = [{"path": "body.cruise_speed", "bounds": [0.15, 0.25]}]
    factors, _ = paired.paired_factors(load_spec(data))
    assert [f.name for f in factors if f.kind == "path"] == ["body.cruise_speed"]


def test_severity_scales_each_fault_as_documented():
    noise = NoiseFault(mode="noise", sigma=0.04, correlation_time=1.0)
    assert paired.scaled_fault(noise, 0.0, 10.0) is None  # severity 0 = no fault at all
    assert paired.scaled_fault(noise, 0.5, 10.0).sigma == pytest.approx(0.02)
    assert paired.scaled_fault(noise, 1.0, 10.0) == noise
    assert paired.scaled_fault(BiasFault(mode="bias", value=-0.06), 2.0, 10.0).value == -0.12
    assert paired.scaled_fault(DropoutFault(mode="dropout", p=0.5), 3.0, 10.0).p == 1.0
    stuck = StuckFault(mode="stuck", value=0.5, onset=1.0)
    # Stuck: the onset moves later by (1 - s) d / v, so it covers the last share s.
    assert paired.scaled_fault(stuck, 0.25, 10.0).onset == pytest.approx(1.0 + 7.5)
    assert paired.scaled_fault(stuck, 1.0, 10.0) == stuck


def test_the_design_is_a_balanced_scrambled_sobol_sample():
    X = paired.sobol_design(3, 64, np.random.SeedSequence(1))
    assert X.shape == (64, 3)
    # A scrambled Sobol sample of 2^m points has exactly one point in each 1/64 slab.
    assert sorted(np.floor(X[:, 0] * 64).astype(int)) == list(range(64))
    again = paired.sobol_design(3, 64, np.random.SeedSequence(1))
    assert np.array_equal(X, again)


# ----------------------------------------------------------------------------- pairing
def test_equal_severities_give_identical_episodes(small):
    factors, _ = paired.paired_factors(small)
    row = np.linspace(0.2, 0.9, len(factors))
    a, _ = paired.point_params(small, factors, row)
    b, _ = paired.point_params(small, factors, row.copy())  # built again, not shared
    other, _ = paired.point_params(small, factors, np.ones(len(factors)))
    runs, _ = paired.run_variants([a, b, other], seed=SEED, episodes=6, workers=1)
    for name in ("collisions", "success_rate", "min_clearance_m", "time_s"):
        assert np.array_equal(runs[0].values(name), runs[1].values(name))
    # Other severities in the same worlds do change the outcome (so equality is not trivial).
    assert not np.array_equal(runs[0].values("time_s"), runs[2].values("time_s"))


def test_severity_zero_is_the_nominal_simulation_exactly(small):
    factors, _ = paired.paired_factors(small)
    zero, _ = paired.point_params(small, factors, np.zeros(len(factors)))
    assert zero.faults == ()
    (run,), _ = paired.run_variants([zero], seed=SEED, episodes=8, workers=1)
    nominal = simulate(small, seed=SEED, episodes=8, workers=1, keep_trajectories=0).missions[0]
    assert np.array_equal(run.time_s, nominal.times_s)
    assert np.array_equal(run.collisions, nominal.collisions)
    assert np.array_equal(run.success.astype(bool), nominal.success)
    assert run.min_clearance.min() == nominal.min_clearance_m


def test_paired_noise_removes_the_common_world_effect():
    rng = np.random.default_rng(0)
    world = rng.normal(0.0, 5.0, 40)  # a large effect every point shares
    per_episode = world[None, :] + rng.normal(0.0, 1.0, (64, 40))
    naive, paired_var = paired.point_noise(per_episode)
    # Alone, each point's noise holds the worlds' spread too: (var(world) + 1) / episodes.
    assert np.mean(naive) == pytest.approx((np.var(world, ddof=1) + 1.0) / 40, rel=0.1)
    assert np.mean(paired_var) == pytest.approx(1.0 / 40, rel=0.1)  # only the point's own


# ----------------------------------------------------------------------------- dose-response
def test_a_sensor_with_zero_fusion_weight_shows_zero_paired_difference():
    data = _small(perception="fused", weights=(0.5, 0.5, 0.0))
    # Not used at all: not fused (weight 0), no Braitenberg steering on its raw value, and
    # no memory add-on (which remembers every sensor's measured hit points).
    data["sensors"][2]["steering"] = [0.0, 0.0]
    data["controller"]["addons"] = ["speed_cap", "turn_commit", "progress_escape"]
    spec = load_spec(data)
    factors, _ = paired.paired_factors(spec)
    plans = [p for p in dose.plan_curves(spec, factors) if p.role != "margin"]
    found = dose.dose_response(
        spec, plans, severities=(0, 1, 3), episodes=6, seed=SEED, judge=judge_dose_level, workers=1
    )
    moved = False
    for curve in found.curves:
        diffs = [d for level in curve.levels for d in level.differences.values()]
        if curve.sensor == "ds4":  # weight 0: not fused, so its faults change nothing
            assert all(d.mean == d.lo == d.hi == 0.0 for d in diffs), curve.mode
        else:
            moved |= any(d.mean != 0.0 for d in diffs)
    assert moved  # the same faults on a fused sensor do change the outcomes


def test_dose_levels_are_paired_with_severity_zero(result):
    for curve in result.dose.curves:
        first = curve.levels[0]
        assert first.severity == 0.0 and first.magnitude == 0.0
        assert all(d.mean == 0.0 for d in first.differences.values())
        assert "impact_speed_mps" in first.differences  # the hazard's severity beside its count
        for level in curve.levels[1:]:  # a paired difference's mean is the difference of means
            for name, diff in level.differences.items():
                expected = level.outputs[name].mean - first.outputs[name].mean
                assert diff.mean == pytest.approx(expected, abs=1e-12)


def test_levels_respect_the_mode_caps():
    plan = dose.CurvePlan("s", 0, "dropout", DropoutFault(mode="dropout", p=0.5), "", "factor")
    assert dose.levels_for(plan, dose.SEVERITIES) == (0.0, 0.25, 0.5, 1.0, 2.0)  # p <= 1
    stuck = dose.CurvePlan("s", 0, "stuck", StuckFault(mode="stuck", value=0.5), "", "factor")
    assert dose.levels_for(stuck, dose.SEVERITIES) == (0.0, 0.25, 0.5, 1.0)


# ----------------------------------------------------------------------------- margins
def _curve(statuses, mags=(0.0, 0.01, 0.02, 0.03, 0.04)) -> DoseCurve:
    from safetykit.results import CriterionResult

    def row(status):
        return CriterionResult(
            "success_rate",
            "simulation",
            "min",
            0.9,
            0.95,
            0,
            1.0,
            0.5,
            0.4,
            0.6,
            status,
            status == "pass",
            None,
        )

    est = Estimate(0.0, 0.0, 0.0)
    levels = tuple(
        DoseLevel(m / 0.01, m, {"time_s": est}, {"time_s": est}, s, (row(s),))
        for m, s in zip(mags, statuses, strict=True)
    )
    return DoseCurve("ds3", "noise", "noise 0.01 m", "m", 0.01, "factor+margin", 20, levels)


def test_bracket_is_last_pass_below_the_first_fail():
    found = dose.bracket(_curve(["pass", "pass", "inconclusive", "fail", "pass"]), "sigma_max_m")
    assert found.bracket == [0.01, 0.03]
    assert found.limiting_criterion == "success_rate"
    assert "non-monotone" in found.note
    beyond = dose.bracket(_curve(["pass"] * 5), "sigma_max_m")
    assert beyond.bracket == [0.04, None] and "beyond the searched range" in beyond.note
    unknown = dose.bracket(_curve(["inconclusive"] * 4 + ["fail"]), "bias_max_m")
    assert unknown.bracket == [None, 0.04] and "no level passes" in unknown.note


def test_margin_brackets_are_ordered_and_match_the_dose_response(result):
    assert {m.sensor for m in result.dose.margins} == {"ds2", "ds3", "ds4"}
    for margin in result.dose.margins:
        mode = "noise" if margin.quantity == "sigma_max_m" else "bias"
        curve = result.dose.curve(margin.sensor, mode)
        by_mag = {level.magnitude: level for level in curve.levels}
        if margin.lo is not None and margin.hi is not None:
            assert margin.lo < margin.hi
        if margin.lo is not None:
            assert by_mag[margin.lo].status == "pass"
        if margin.hi is not None:
            level = by_mag[margin.hi]
            assert level.status == "fail"
            # The failing row reads the level's own mean (success rate is the episodes' mean).
            row = next(r for r in level.criteria if r.status == "fail")
            if row.metric == "success_rate":
                assert row.value == pytest.approx(level.outputs["success_rate"].mean)
                assert level.outputs["success_rate"].mean < row.limit
    table = result.dose.simulation_margins()
    assert set(table["ds3"]) >= {"sigma_max_m", "bias_max_m"}


# ----------------------------------------------------------------------------- the stage
@pytest.mark.slow
def test_the_stage_is_deterministic_for_a_seed(small, result):
    again = paired.paired_sensitivity(
        small, seed=SEED, points=32, episodes=4, dose=False, workers=1, resamples=20
    )
    other = paired.paired_sensitivity(
        small, seed=SEED + 1, points=16, episodes=4, dose=False, workers=1, resamples=20
    )
    assert np.array_equal(again.design, result.design)
    for name, out in result.outputs.items():
        assert np.array_equal(again.outputs[name].means, out.means)
    assert again.sensor_shares("efficiency") == result.sensor_shares("efficiency")
    assert other.seed != result.seed  # another simulation seed: other worlds
    assert not np.array_equal(other.design, result.design[:16])
    assert not np.array_equal(other.outputs["time_s"].means, result.outputs["time_s"].means[:16])


def test_the_result_is_json_ready(result):
    warnings: list[str] = []
    text = json.dumps(to_jsonable(result.to_dict(), "", warnings))
    assert warnings == []
    data = json.loads(text)
    assert data["points"] == 32 and data["episodes_per_point"] == 4
    assert set(data["shares"]) == {"safety", "availability", "efficiency"}
    for group in ("safety", "availability", "efficiency"):
        for score, lo, hi in result.sensor_shares(group).values():
            assert 0.0 <= lo <= hi <= 1.0 and 0.0 <= score <= 1.0  # shares of a variance


def _synthetic(converged: dict[str, bool], collisions_informative: bool) -> PairedSensitivity:
    from types import SimpleNamespace

    names = ("a.noise", "a.bias", "b.noise", "obstacles")
    factors = tuple(
        PairedFactor(
            n,
            "fault" if n != "obstacles" else "path",
            n.split(".")[0] if "." in n else None,
            None,
            None,
            "",
            "",
            (0.0, 1.0),
            "declared",
        )
        for n in names
    )
    indices = SimpleNamespace(
        names=names,
        total=np.array([0.2, 0.1, 0.3, 0.4]),
        total_ci=np.array([[0.1, 0.3], [0.0, 0.2], [0.2, 0.5], [0.3, 0.5]]),
    )
    # The first half of the design: the shares stay within their CIs (a: 0.3 +- 0.2, b: 0.3
    # +- 0.15), or b's share moves 0.5, beyond its CI half-width.
    steady = SimpleNamespace(names=names, total=np.array([0.25, 0.1, 0.35, 0.4]))
    moved = SimpleNamespace(names=names, total=np.array([0.2, 0.1, 0.8, 0.4]))
    for half in (steady, moved):
        half.total_ci = indices.total_ci
    outputs = {}
    for name in ("min_clearance_m", "collisions", "success_rate", "timeout_rate", "time_s"):
        informative = name != "timeout_rate" and (name != "collisions" or collisions_informative)
        ok = converged.get(name, True)
        # The per-factor check fails whenever the shares do (and by chance otherwise).
        check = SimpleNamespace(converged=False, half=steady if ok else moved)
        check = check if informative else None
        z = np.zeros(4)
        outputs[name] = PairedOutput(
            name, "-", "g", z, z, z, informative, indices if informative else None, check
        )
    return PairedSensitivity(
        factors, np.zeros((4, 4)), 2, 0, 0, outputs, None, 0, 0.0, 1, "numba", 0.95
    )


def test_sensor_shares_sum_the_sensors_total_indices():
    found = _synthetic({}, False).sensor_shares("safety")
    # a: 0.2 + 0.1 with CI (0.1 + 0.0, 0.3 + 0.2); the path factor belongs to no sensor.
    assert found["a"] == pytest.approx((0.3, 0.1, 0.5))
    assert found["b"] == pytest.approx((0.3, 0.2, 0.5))


def test_an_unconverged_ranked_output_makes_the_ranking_provisional():
    # Converged: halving the design moves no sensor's share by more than its CI half-width,
    # even though a single factor's index moved (the per-factor check is a diagnostic).
    assert _synthetic({}, False).converged
    ok, text = _synthetic({"time_s": False}, False).share_convergence("time_s")
    assert not ok and "share of b moved 0.500" in text
    assert not _synthetic({"time_s": False}, False).converged
    # Collisions count only when informative: then their halving check counts too.
    assert _synthetic({"collisions": False}, False).converged
    assert not _synthetic({"collisions": False}, True).converged


def test_sensor_shares_read_the_replicate_sum_intervals():
    # With share_ci (the percentile interval of each sensor's summed totals over the joint
    # bootstrap) the interval is that one, widened to hold the score; without, the ends sum.
    from dataclasses import replace

    base = _synthetic({}, False)
    out = replace(base.outputs["min_clearance_m"], share_ci={"a": (0.35, 0.4), "b": (0.2, 0.45)})
    found = replace(base, outputs={**base.outputs, "min_clearance_m": out}).sensor_shares("safety")
    assert found["a"] == pytest.approx((0.3, 0.3, 0.4))  # 0.3 below 0.35: widened to it
    assert found["b"] == pytest.approx((0.3, 0.2, 0.45))


def test_the_worlds_half_counts_in_the_share_check():
    # A fit whose interval resampled the worlds (indices.worlds > 0) is checked on the first
    # half of the worlds too: missing, it is not converged; a share that moves there by more
    # than its CI half-width is not converged either.
    from types import SimpleNamespace

    base = _synthetic({}, False)
    out = base.outputs["min_clearance_m"]
    indices = SimpleNamespace(**vars(out.indices), worlds=16)
    steady = out.convergence.half
    moved = SimpleNamespace(
        names=indices.names, total=np.array([0.6, 0.1, 0.3, 0.4]), total_ci=indices.total_ci
    )
    for half_worlds, ok, text in ((steady, True, ""), (None, False, "no half of the worlds")):
        check = SimpleNamespace(converged=False, half=steady, half_worlds=half_worlds, note="")
        fitted = PairedOutput(*vars(out).values())
        object.__setattr__(fitted, "indices", indices)
        object.__setattr__(fitted, "convergence", check)
        result = PairedSensitivity(
            *[getattr(base, f) for f in ("factors", "design", "episodes", "mission", "seed")],
            {**base.outputs, "min_clearance_m": fitted},
            *[getattr(base, f) for f in ("dose", "robot_steps", "wall_s", "workers", "engine")],
            0.95,
        )
        converged, note = result.share_convergence("min_clearance_m")
        assert converged is ok and text in note
    check = SimpleNamespace(converged=False, half=steady, half_worlds=moved, note="")
    object.__setattr__(fitted, "convergence", check)
    converged, note = result.share_convergence("min_clearance_m")
    # a: 0.6 + 0.1 against 0.3 +- 0.2: moved 0.4 between E/2 and E worlds.
    assert not converged and "share of a moved 0.400 from E/2 to E (worlds)" in note


@pytest.mark.slow
@robot_group("khepera3")
def test_two_seeds_give_the_same_khepera_safety_top_set_within_cis(robots):
    # The safety headline ranks on this campaign (docs/sensitivity-paired.md): it must not be
    # an artefact of one seed. Two independent seeds (other Sobol scrambling, other worlds)
    # at the quick budget: a sensor one seed calls critical (share CI above CRITICAL_SHARE)
    # is never excluded by the other seed's CI, and the two share estimates of every sensor
    # overlap within their CIs. The intervals resample the worlds as well as the design
    # points ("Intervals"), so a second design's worlds are inside them; at the quick
    # budget's 4 worlds per point they are wide and may resolve no critical sensor at all
    # (the default budget's 16 do, docs). One campaign is the shared quick assessment's
    # (quick budget, seeded from SeedSequence(3)'s sensitivity stream; the dose-response it
    # adds runs after the shares are fitted), the other is seeded 1.
    from safetykit.sensitivity.ranking import CRITICAL_SHARE

    spec = load_spec("khepera3")
    a = robots.quick("khepera3").sensitivity.paired.sensor_shares("safety")
    b = paired.paired_sensitivity(spec, seed=1, quick=True, dose=False, workers=1).sensor_shares(
        "safety"
    )
    for first, second in ((a, b), (b, a)):
        critical = {s for s, (_, lo, _) in first.items() if lo >= CRITICAL_SHARE}
        assert all(second[s][2] >= CRITICAL_SHARE for s in critical)
    for sensor in a:
        assert a[sensor][1] <= b[sensor][2] and b[sensor][1] <= a[sensor][2], sensor
