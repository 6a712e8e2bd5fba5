"""Model margins (safetykit/sensitivity/margins.py, docs/margins.md).

The margin search goes spec -> fused errors -> model slacks -> grid bracket -> brentq. The
tests check it against paths that share none of that: the closed form of p_miss solved by
hand, and the public pipeline (load_spec -> model_for_spec -> criteria.model_rows) on a spec
rewritten at the margin.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path

import pytest
from scipy import optimize, stats

from safetykit import load_spec
from safetykit.cli import main
from safetykit.judge.criteria import model_rows
from safetykit.model import model_for_spec
from safetykit.sensitivity.margins import margins
from safetykit.spec.yamlsafe import parse_yaml

MINIMAL = Path(__file__).resolve().parents[1] / "data" / "minimal.yaml"
B_Y = 0.1 - 0.03  # minimal.yaml's zones: yellow - red
LIMIT = 0.01


def spec_dict(acceptance=None, correlation="independent") -> dict:
    """minimal.yaml with independent errors, a third sensor of weight 0, zero biases."""
    data = copy.deepcopy(parse_yaml(MINIMAL.read_text()).data)
    third = dict(data["sensors"][1], name="right", y=-0.1, heading_deg=-90, weight=0.0)
    third["error"] = {"sigma": 0.015}
    data["sensors"].append(third)
    data["fusion"] = {"correlation": correlation}
    if acceptance is not None:
        data["acceptance"] = acceptance
    return data


def with_error(data: dict, index: int, **error) -> dict:
    changed = copy.deepcopy(data)
    changed["sensors"][index]["error"] = {**changed["sensors"][index].get("error", {}), **error}
    return changed


def model_row(data: dict, metric: str):
    """The model row of ``metric`` (mission 0) judged by the public criteria path."""
    spec = load_spec(data)
    rows = model_rows(spec, model_for_spec(spec))
    return next(r for r in rows if r.metric == metric and r.mission == 0)


def test_p_miss_margin_equals_the_closed_form():
    # Zero bias: p_miss = 1 - Phi(b_Y / sigma_f) = limit gives sigma_f* = b_Y / Phi^-1(1 - limit);
    # independent errors, normalised weights: w_i^2 s_i^2 + sum_{j != i} w_j^2 s_j^2 = sigma_f*^2.
    data = spec_dict()
    spec = load_spec(data)
    result = margins(spec)
    sigma_f_star = B_Y / stats.norm.ppf(1 - LIMIT)
    w = [0.6, 0.4, 0.0]  # already summing to 1
    s = [0.01, 0.02, 0.015]
    assert result.fused.sigma_max_m == pytest.approx(sigma_f_star, rel=1e-12)
    assert result.fused.limiting_criterion == "p_miss"
    nominal = math.sqrt(sum((wi * si) ** 2 for wi, si in zip(w, s, strict=True)))
    assert result.fused.scale == pytest.approx(sigma_f_star / nominal, rel=1e-12)
    for i in (0, 1):
        others = sum((w[j] * s[j]) ** 2 for j in range(3) if j != i)
        by_hand = math.sqrt(sigma_f_star**2 - others) / w[i]
        margin = result.sensor(spec.sensor_names[i])
        assert margin.sigma_max_m == pytest.approx(by_hand, rel=1e-12)
        assert margin.limiting_criterion == "p_miss"


def test_at_the_margin_the_criterion_is_at_its_limit_and_one_percent_above_fails():
    # Judged by the public path on a spec rewritten with the sensor's sigma at the margin.
    data = spec_dict()
    result = margins(load_spec(data))
    for i, name in enumerate(("front", "left")):
        sigma_max = result.sensor(name).sigma_max_m
        at = model_row(with_error(data, i, sigma=sigma_max), "p_miss")
        assert at.status == "pass"
        assert at.value == pytest.approx(LIMIT, rel=1e-9)
        above = model_row(with_error(data, i, sigma=1.01 * sigma_max), "p_miss")
        assert above.status == "fail"


def test_collision_margin_equals_an_independent_root_find():
    # Collisions and time grow with Pr(miss), so with a tight collision limit that criterion
    # limits; an independent brentq over the public model path must give the same sigma.
    acceptance = [
        {"metric": "collisions_per_km", "max": 5.0},
        {"metric": "time_overhead", "max": 5.0},
        {"metric": "p_miss", "max": 0.5},
    ]
    data = spec_dict(acceptance)
    result = margins(load_spec(data))
    margin = result.sensor("front")
    assert margin.limiting_criterion == "collisions_per_km"

    def excess(sigma: float) -> float:
        return model_row(with_error(data, 0, sigma=sigma), "collisions_per_km").value - 5.0

    independent = optimize.brentq(excess, 0.0, 0.5, xtol=1e-14)
    assert margin.sigma_max_m == pytest.approx(independent, rel=1e-9)
    at = model_row(with_error(data, 0, sigma=margin.sigma_max_m), "collisions_per_km")
    assert at.status == "pass" and at.value == pytest.approx(5.0, rel=1e-9)
    assert (
        model_row(with_error(data, 0, sigma=1.01 * margin.sigma_max_m), "collisions_per_km").status
        == "fail"
    )


def test_bias_margin_equals_the_closed_form():
    # p_miss = Phi((mu_f - b_Y) / sigma_f) = limit with mu_f = w_i b: b* = (b_Y + sigma_f z) / w_i,
    # z = Phi^-1(limit) < 0; positive bias = readings too long.
    data = spec_dict()
    spec = load_spec(data)
    result = margins(spec)
    sigma_f = math.sqrt((0.6 * 0.01) ** 2 + (0.4 * 0.02) ** 2)
    for i, w in ((0, 0.6), (1, 0.4)):
        by_hand = (B_Y + sigma_f * stats.norm.ppf(LIMIT)) / w
        margin = result.sensor(spec.sensor_names[i])
        assert margin.bias_max_m == pytest.approx(by_hand, rel=1e-12)
        at = model_row(with_error(data, i, bias=margin.bias_max_m), "p_miss")
        assert at.value == pytest.approx(LIMIT, rel=1e-9)
        assert (
            model_row(with_error(data, i, bias=1.01 * margin.bias_max_m), "p_miss").status == "fail"
        )


def test_a_weight_zero_sensor_has_no_margin_in_the_searched_range():
    # Its error never reaches the fused error: no severity up to its range fails anything.
    result = margins(load_spec(spec_dict()))
    right = result.sensor("right")
    assert right.sigma_max_m is None and right.bias_max_m is None
    assert right.limiting_criterion is None
    assert any("beyond the searched range" in note for note in right.notes)
    assert right.to_dict()["sigma_max_m"] is None


def test_no_model_criterion_gives_null_margins_with_a_note():
    result = margins(load_spec(spec_dict([{"metric": "success_rate", "min": 0.9}])))
    assert result.criteria == ()
    assert all(m.sigma_max_m is None and m.bias_max_m is None for m in result.model)
    assert result.fused.sigma_max_m is None
    assert all("no model-source criterion" in m.notes[0] for m in result.model)
    assert any("no model-source criterion" in note for note in result.notes)


def test_failing_at_zero_severity_is_null_with_a_note():
    # time_overhead at perfect sensing is already above a limit of 0: no severity passes.
    result = margins(load_spec(spec_dict([{"metric": "time_overhead", "max": 0.0}])))
    front = result.sensor("front")
    assert front.sigma_max_m is None
    assert any("fails even at zero severity" in note for note in front.notes)


@pytest.mark.slow
def test_khepera_bias_margin_at_zero_sigma_is_the_step():
    # Khepera III has sigma 0 everywhere: p_miss is then 1 when mu_f > b_Y, else 0, so the
    # bias margin of sensor i is b_Y / w_i (normalised weight), the first bias where mu_f > b_Y.
    spec = load_spec("khepera3")
    result = margins(spec)
    weights = spec.weights / spec.weights.sum()
    for name, w in zip(spec.sensor_names, weights, strict=True):
        margin = result.sensor(name)
        expected = spec.yellow_band / w
        if expected > spec.sensors[0].range:
            assert margin.bias_max_m is None
        else:
            assert margin.bias_max_m == pytest.approx(expected, rel=1e-9)


def test_json_shape_follows_the_contract():
    data = margins(load_spec(spec_dict())).to_dict()
    assert set(data) >= {"model", "simulation", "fused"}
    # The model's search alone: the simulator's brackets come from the paired stage's
    # dose-response (pipeline), and the notes say so.
    assert data["simulation"] == {}
    assert any("dose-response" in note for note in data["notes"])
    for entry in data["model"].values():
        assert {"sigma_max_m", "bias_max_m", "limiting_criterion"} <= set(entry)
    assert "sigma_max_m" in data["fused"]


def test_margins_command_prints_the_table(capsys):
    assert main(["margins", str(MINIMAL)]) == 0
    out = capsys.readouterr().out
    assert "sigma_max" in out and "front" in out and "all (fused)" in out


def test_margins_command_bad_input_exits_2(tmp_path):
    assert main(["margins", str(tmp_path / "missing.yaml")]) == 2
