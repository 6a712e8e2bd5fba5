"""The three sensor rankings (safety, availability, efficiency) from constructed evidence.

Every case builds the model's Sobol result and a stand-in for the simulator's paired campaign
by hand, so each expected rank, tie, flag and agreement follows from the stated rules
(safetykit/sensitivity/ranking.py, docs/results.md ``ranking``) by arithmetic.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import pytest

from safetykit.compare import rank_table, ranking_changes
from safetykit.results import FactorIndices, OutputIndices, SobolResult
from safetykit.results.ranking import GROUPS
from safetykit.sensitivity import ranking
from safetykit.sensitivity.ranking import CRITICAL_SHARE, build_rankings

SENSORS = ("front", "left", "right")
ENTRY_KEYS = {"sensor", "rank", "score", "ci95", "critical", "model", "simulation", "agree"}


def sobol(outputs: dict[str, dict[str, tuple[float, float]]], converged=True) -> SobolResult:
    """A model Sobol result: per output, per factor ``(ST, ST_conf)``; an empty dict is an
    output that did not vary."""
    found = {}
    for name, indices in outputs.items():
        factors = {f: FactorIndices(st, conf, st, conf) for f, (st, conf) in indices.items()}
        if not indices:
            blank = FactorIndices(None, None, None, None)
            factors = dict.fromkeys(SENSORS, blank)
        found[name] = OutputIndices(name, bool(indices), 1.0, factors, converged)
    names = tuple(next(iter(outputs.values())) or SENSORS)
    bounds = tuple((0.0, 0.1) for _ in names)
    return SobolResult("model", 256, 256 * 5, names, bounds, found, 1, 0.95, 200)


@dataclass
class Paired:
    """Stand-in for :class:`safetykit.results.paired.PairedSensitivity` (the Protocol)."""

    shares: dict[str, dict[str, tuple[float, float, float]]]
    converged: bool = True
    extra: dict[str, dict[str, tuple[float, float, float]]] = field(default_factory=dict)

    def sensor_shares(self, group, output=None):
        return self.extra[output] if output else self.shares[group]

    def ranked_outputs(self):
        return ("min_clearance_m", *self.extra)


def model_evidence(front=(0.6, 0.02), left=(0.3, 0.02), right=(0.02, 0.01)):
    row = {"front": front, "left": left, "right": right}
    return sobol({"expected_collisions": row, "p_miss": row, "expected_time": row})


def simulator_evidence(converged=True, **groups):
    base = {"front": (0.5, 0.4, 0.6), "left": (0.3, 0.2, 0.4), "right": (0.05, 0.0, 0.1)}
    return Paired({g: groups.get(g, base) for g in GROUPS}, converged)


def by_sensor(group):
    return {e.sensor: e for e in group.entries}


# ----------------------------------------------------------------------------- never averaged
def test_disagreement_keeps_the_simulators_order_and_is_a_finding():
    # The model puts front first (ST 0.6 +/- 0.02); the simulator finds front the least
    # costly (share 0.02 in [0, 0.05], wholly below 0.1) and right the most (0.7 in [0.6, 0.8]).
    sim = simulator_evidence(
        safety={"front": (0.02, 0.0, 0.05), "left": (0.3, 0.2, 0.4), "right": (0.7, 0.6, 0.8)}
    )
    found = build_rankings(SENSORS, model_evidence(), sim)
    safety = found.safety
    assert [e.sensor for e in safety.entries] == ["right", "left", "front"]  # the simulator's
    assert [e.rank for e in safety.entries] == [1, 2, 3]  # [0.6,0.8] > [0.2,0.4] > [0,0.05]
    entries = by_sensor(safety)
    # The score is the simulator's share exactly, not a mean with the model's 0.6.
    assert entries["front"].score == 0.02 and entries["front"].ci95 == (0.0, 0.05)
    assert entries["front"].model.share == 0.6 and entries["front"].model.rank == 1
    assert entries["front"].simulation.rank == 3
    # front: model CI [0.58, 0.62] >= 0.1, simulator's [0, 0.05] < 0.1: opposite sides.
    # right: model CI [0.01, 0.03] < 0.1, simulator's [0.6, 0.8] >= 0.1: opposite sides.
    # left: both wholly above 0.1: agree.
    assert entries["front"].agree is False and entries["right"].agree is False
    assert entries["left"].agree is True
    assert {(f.group, f.sensor) for f in found.findings} == {
        ("safety", "front"),
        ("safety", "right"),
    }
    assert "follows the simulator" in found.findings[0].text
    assert all(e.basis == "simulation" for e in safety.entries)


def test_agree_rule_needs_both_intervals_resolved_on_opposite_sides():
    side = lambda lo, hi: ranking.Side("x", (lo + hi) / 2, (lo, hi))  # noqa: E731
    t = CRITICAL_SHARE
    assert ranking.agrees(side(t, 0.5), side(0.0, t - 1e-9)) is False
    assert ranking.agrees(side(t, 0.5), side(0.0, t)) is True  # straddles: cannot rule out
    assert ranking.agrees(side(0.0, 0.05), side(0.05, 0.3)) is True  # unresolved simulator
    assert ranking.agrees(side(0.0, 0.05), None) is None
    assert ranking.agrees(side(0.0, 0.05), ranking.Side("x", None, None)) is None


# ----------------------------------------------------------------------------- ranks and ties
def test_ranks_tie_exactly_when_intervals_overlap():
    # front [0.40, 0.60] and left [0.55, 0.65] overlap: both rank 1 (neither wholly above);
    # right [0.0, 0.1] lies wholly below both: rank 1 + 2 = 3.
    sim = simulator_evidence(
        safety={"front": (0.5, 0.4, 0.6), "left": (0.6, 0.55, 0.65), "right": (0.05, 0.0, 0.1)}
    )
    entries = by_sensor(build_rankings(SENSORS, model_evidence(), sim).safety)
    assert entries["front"].rank == entries["left"].rank == 1
    assert entries["front"].tied_with == ("left",) and entries["left"].tied_with == ("front",)
    assert entries["right"].rank == 3 and entries["right"].tied_with == ()
    # Touching ends still overlap (the rule is "wholly above"): [0.1, 0.2] against [0, 0.1].
    sim = simulator_evidence(
        safety={"front": (0.15, 0.1, 0.2), "left": (0.05, 0.0, 0.1), "right": (0.0, 0.0, 0.0)}
    )
    entries = by_sensor(build_rankings(SENSORS, model_evidence(), sim).safety)
    assert entries["front"].rank == entries["left"].rank == 1
    # right [0, 0] touches left's [0, 0.1] (tied) but front's [0.1, 0.2] lies wholly above.
    assert entries["right"].rank == 2 and entries["right"].tied_with == ("left",)
    assert entries["front"].critical and not entries["left"].critical  # lower ends 0.1, 0.0


def test_critical_is_the_lower_end_at_the_stated_share():
    sim = simulator_evidence(
        safety={"front": (0.5, 0.1, 0.9), "left": (0.3, 0.099, 0.5), "right": (0.0, 0.0, 0.0)}
    )
    found = build_rankings(SENSORS, model_evidence(), sim)
    assert found.safety.critical == ("front",)  # 0.1 >= 0.1; 0.099 < 0.1


# ----------------------------------------------------------------------------- convergence
@pytest.mark.parametrize("converged", [True, False])
def test_an_unconverged_simulator_makes_every_ranking_provisional(converged):
    found = build_rankings(SENSORS, model_evidence(), simulator_evidence(converged))
    assert found.converged is converged
    for group in found.groups:
        assert all(e.provisional is (not converged) for e in group.entries)
    assert bool(found.notes) is (not converged)


def test_model_basis_convergence_is_the_model_sobol_check():
    model = sobol(
        {
            "expected_collisions": {s: (0.3, 0.01) for s in SENSORS},
            "expected_time": {s: (0.3, 0.01) for s in SENSORS},
        },
        converged=False,
    )
    found = build_rankings(SENSORS, model)
    assert not found.converged and all(e.provisional for e in found.safety.entries)


# ----------------------------------------------------------------------------- --no-sim
def test_without_the_simulator_the_rankings_are_the_models():
    found = build_rankings(SENSORS, model_evidence())
    safety, efficiency = found.safety, found.efficiency
    assert safety.basis == efficiency.basis == "model"
    assert [e.sensor for e in safety.entries] == ["front", "left", "right"]
    entries = by_sensor(safety)
    # ST 0.6 +/- 0.02: the score is the ST, the interval ST -/+ its bootstrap half-width.
    assert entries["front"].score == 0.6 and entries["front"].ci95 == pytest.approx((0.58, 0.62))
    assert all(
        e.basis == "model" and e.simulation is None and e.agree is None for e in safety.entries
    )
    assert safety.model_output == "expected_collisions" and "model's" in safety.note
    # The model has no availability output: nothing to rank without the simulator.
    assert found.availability.basis == "none" and found.availability.entries == ()
    assert "not ranked" in found.availability.note


def test_safety_falls_back_to_pr_miss_and_sums_a_sensors_factors():
    # E[CC] constant (not informative); Pr(miss) has the sigma factors and a weight factor of
    # sensor 1 (sensors[1].weight): left's share is 0.2 + 0.15 = 0.35, its CI sums the ends.
    pm = {
        "front": (0.4, 0.02),
        "left": (0.2, 0.02),
        "right": (0.1, 0.01),
        "sensors[1].weight": (0.15, 0.01),
    }
    model = sobol({"p_miss": pm, "expected_collisions": {}, "expected_time": pm})
    entries = by_sensor(build_rankings(SENSORS, model).safety)
    assert entries["left"].score == pytest.approx(0.35)
    assert entries["left"].ci95 == pytest.approx((0.32, 0.38))
    assert entries["left"].model.output == "p_miss"


def test_availability_has_no_model_side():
    found = build_rankings(SENSORS, model_evidence(), simulator_evidence())
    availability = found.availability
    assert availability.basis == "simulation" and availability.model_output is None
    assert all(e.model is None and e.agree is None for e in availability.entries)


def test_an_output_the_simulator_did_not_vary_falls_back_to_the_model():
    zero = dict.fromkeys(SENSORS, (0.0, 0.0, 0.0))
    found = build_rankings(SENSORS, model_evidence(), simulator_evidence(efficiency=zero))
    efficiency = found.efficiency
    assert efficiency.basis == "model" and "did not vary" in efficiency.note
    assert all(e.agree is None for e in efficiency.entries)  # nothing measured to compare


# ----------------------------------------------------------------------------- the file
def test_json_has_the_contract_keys_for_every_group():
    sim = simulator_evidence()
    sim.extra["collisions"] = {s: (0.1, 0.0, 0.2) for s in SENSORS}
    found = build_rankings(SENSORS, model_evidence(), sim)
    data = json.loads(json.dumps(found.to_dict(), allow_nan=False))
    assert set(data) == set(GROUPS)
    for group in GROUPS:
        assert [e["sensor"] for e in data[group]]
        assert all(set(e) >= ENTRY_KEYS for e in data[group])
        assert all(isinstance(e["critical"], bool) and len(e["ci95"]) == 2 for e in data[group])
    assert data["availability"][0]["model"] is None
    assert set(data["safety"][0]["model"]) >= {"output", "share", "ci95"}
    # Collisions, when they vary, stand beside the minimum clearance (not averaged in).
    assert data["safety"][0]["simulation"]["collisions"] == {"share": 0.1, "ci95": [0.0, 0.2]}
    assert data["safety"][0]["score"] == data["safety"][0]["simulation"]["share"]
    info = found.info()
    assert info["converged"] is True and set(info["groups"]) == set(GROUPS)
    # The headline is the safety ranking.
    assert [e.sensor for e in found.headline] == [e["sensor"] for e in data["safety"]]


# ----------------------------------------------------------------------------- compare
def test_compare_reads_the_three_rankings_group_by_group():
    before = build_rankings(SENSORS, model_evidence(), simulator_evidence())
    swapped = {"front": (0.02, 0.0, 0.05), "left": (0.3, 0.2, 0.4), "right": (0.7, 0.6, 0.8)}
    after = build_rankings(SENSORS, model_evidence(), simulator_evidence(safety=swapped))
    tables = [rank_table(before), rank_table(after)]
    changes = {(c.ranking, c.sensor): c for c in ranking_changes(tables)}
    assert {name for name, _ in changes} == set(GROUPS)
    # Safety: front goes from rank 1 ([0.4, 0.6] above all) to 3 ([0, 0.05] below all).
    assert changes[("safety", "front")].ranks == (1, 3)
    assert changes[("safety", "front")].rank_deltas[1] == 2
    assert changes[("efficiency", "front")].rank_deltas[1] == 0  # efficiency unchanged
