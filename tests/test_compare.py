"""``safetykit compare``: deltas read from results files, refusals of files that are not ones.

Sources of truth: the results files themselves (every delta printed must equal the
difference of the two files' JSON numbers, formatted as the console formats numbers), and
hand-made files with known differences for the matching rules.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pypdf
import pytest

from safetykit.cli import main
from safetykit.compare import compare_files
from safetykit.report.comparison import signed
from safetykit.report.text import fmt
from safetykit.results import ASSESSMENT_SCHEMA

DATA = Path(__file__).parent / "data"
MINIMAL = (DATA / "minimal.yaml").read_text()
# MINIMAL with simulator criteria: every status is reachable in a 40-episode run.
CRITERIA = """  - {metric: p_miss, max: 0.01}
  - {metric: success_rate, min: 0.9}
  - {metric: collisions_per_km, max: 5.0}
  - {metric: time_overhead, max: 0.5}
"""


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def row(
    metric="success_rate",
    source="simulation",
    mission=0,
    value=0.9,
    bound=0.85,
    status="inconclusive",
    needed=300,
    limit=0.9,
    kind="min",
):
    return {
        "metric": metric,
        "source": source,
        "kind": kind,
        "limit": limit,
        "confidence": 0.95,
        "mission": mission,
        "length_m": 3.0,
        "value": value,
        "bound": bound,
        "opposite_bound": 0.95,
        "status": status,
        "pass": status == "pass",
        "episodes_needed": needed,
        "note": "",
    }


def results(criteria, *, ranking=None, margins=None, sha="a" * 64, seed=0):
    data = {
        "schema": ASSESSMENT_SCHEMA,
        "spec": {"name": "R", "path": "r.yaml", "sha256": sha},
        "run": {"seed": seed},
        "simulation": {"episodes": 100},
        "ranking": ranking,
        "criteria": criteria,
        "verdict": "inconclusive",
    }
    if margins is not None:
        data["margins"] = margins
    return data


def write(tmp_path: Path, name: str, data) -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


# ----------------------------------------------------------------------------- matching
def test_criteria_match_by_metric_source_mission_and_give_deltas(tmp_path):
    a = results(
        [
            row(value=0.9, bound=0.85),
            row(
                metric="p_miss",
                source="model",
                kind="max",
                limit=0.01,
                value=0.002,
                bound=0.002,
                status="pass",
                needed=None,
            ),
        ]
    )
    b = results(
        [
            row(
                metric="p_miss",
                source="model",
                kind="max",
                limit=0.01,
                value=0.02,
                bound=0.02,
                status="fail",
                needed=None,
            ),
            row(value=0.96, bound=0.93, status="pass", needed=None),
            row(mission=1, value=1.0, bound=0.97, status="pass", needed=None),
        ],
        sha="b" * 64,
    )
    comparison = compare_files([write(tmp_path, "a.json", a), write(tmp_path, "b.json", b)])
    by_key = {(c.metric, c.mission): c for c in comparison.criteria}
    success = by_key[("success_rate", 0)]
    assert success.value_deltas[1] == pytest.approx(0.96 - 0.9)
    assert success.bound_deltas[1] == pytest.approx(0.93 - 0.85)
    assert success.status_changes == ("inconclusive", "inconclusive -> pass")
    assert by_key[("p_miss", 0)].status_changes[1] == "pass -> fail"
    # A key only B has: absent in A, no delta.
    only_b = by_key[("success_rate", 1)]
    assert only_b.cells[0] is None and only_b.value_deltas[1] is None
    assert only_b.status_changes[1] == "absent -> pass"
    assert any("different specs" in n for n in comparison.notes)
    assert comparison.margins == ()  # neither file has margins


def test_ranking_and_margin_changes(tmp_path):
    rank_a = [{"sensor": "s1", "rank": 1}, {"sensor": "s2", "rank": 2}]
    rank_b = {"safety": [{"sensor": "s2", "rank": 1}, {"sensor": "s1", "rank": 3}]}
    margins_a = {
        "model": {"s1": {"sigma_max_m": 0.05, "bias_max_m": None, "limiting_criterion": "p_miss"}},
        "simulation": {"s1": {"sigma_max_m": [0.03, 0.06]}},
    }
    margins_b = {"model": {"s1": {"sigma_max_m": 0.08, "bias_max_m": 0.01}}}
    a = write(tmp_path, "a.json", results([row()], ranking=rank_a, margins=margins_a))
    b = write(tmp_path, "b.json", results([row()], ranking=rank_b, margins=margins_b))
    comparison = compare_files([a, b])
    ranks = {(r.ranking, r.sensor): r for r in comparison.ranking}
    # A list ranking is named "ranking"; named rankings are compared name by name.
    assert ranks[("ranking", "s1")].ranks == (1, None)
    assert ranks[("safety", "s1")].ranks == (None, 3)
    margins = {m.key: m for m in comparison.margins}
    assert margins["model.s1.sigma_max_m"].deltas[1] == pytest.approx(0.03)
    assert margins["model.s1.bias_max_m"].values == (None, 0.01)
    assert margins["simulation.s1.sigma_max_m"].values == ([0.03, 0.06], None)
    assert "model.s1.limiting_criterion" not in margins  # text is not a margin


# ----------------------------------------------------------------------------- refusals
NOT_RESULTS = {
    "not JSON": "{not json",
    "no 'schema' key": json.dumps({"criteria": []}),
    "is not the one compare reads": json.dumps({"schema": "safetykit.sensitivity/1"}),
    "a list": json.dumps([1, 2]),
    "criteria[0].status": json.dumps(
        {"schema": ASSESSMENT_SCHEMA, "criteria": [{"metric": "p_miss", "pass": True}]}
    ),
}


@pytest.mark.parametrize("words", sorted(NOT_RESULTS))
def test_files_that_are_not_results_files_are_exit_2_with_one_error_line(tmp_path, capsys, words):
    good = write(tmp_path, "good.json", results([row()]))
    bad = write(tmp_path, "bad.json", NOT_RESULTS[words])
    code, out, err = run(capsys, "compare", good, bad, "--out", tmp_path / "o")
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("error: ")
    assert str(bad) in lines[0]
    if words != "a list":
        assert words in lines[0]
    assert out == "" and not (tmp_path / "o").exists()  # nothing written


def test_a_missing_file_and_a_single_file_are_exit_2(tmp_path, capsys):
    good = write(tmp_path, "good.json", results([row()]))
    code, _, err = run(capsys, "compare", good, tmp_path / "nowhere.json")
    assert code == 2 and "nowhere.json" in err and "cannot read" in err
    code, _, err = run(capsys, "compare", good)
    assert code == 2 and "2 to 26 results files" in err


# ----------------------------------------------------------------------------- end to end
@pytest.fixture(scope="module")
def two_sigmas(tmp_path_factory):
    """MINIMAL assessed at two fusion-sigma designs (the same seed and episodes)."""
    folder = tmp_path_factory.mktemp("designs")
    paths = []
    for sigma in ("0.01", "0.05"):
        spec = folder / f"robot_{sigma}.yaml"
        text = MINIMAL.replace("sigma: 0.01,", f"sigma: {sigma},")
        spec.write_text(text.replace("  - {metric: p_miss, max: 0.01}\n", CRITERIA))
        argv = ["assess", spec, "--episodes", "40", "--no-sensitivity", "--no-pdf"]
        assert main([str(a) for a in [*argv, "--out", folder]]) in (0, 1, 4)
        paths.append(folder / f"robot_{sigma}.json")
    return paths


@pytest.mark.slow
def test_compare_prints_deltas_equal_to_the_json_differences(two_sigmas, capsys, tmp_path):
    a_path, b_path = two_sigmas
    a, b = (json.loads(p.read_text()) for p in two_sigmas)
    code, out, err = run(capsys, "compare", a_path, b_path, "--out", tmp_path / "o")
    assert code == 0 and err == ""
    table = [line for line in out.splitlines() if line.startswith("│")]
    for old, new in zip(a["criteria"], b["criteria"], strict=True):
        assert (old["metric"], old["source"]) == (new["metric"], new["source"])
        mission = f"{old['mission']} ({fmt(old['length_m'])} m)"
        cells = next(
            [c.strip() for c in line.strip("│").split("│")]
            for line in table
            if re.match(rf"│ {old['metric']}\s+│ {old['source']}\s+│ {re.escape(mission)}", line)
        )
        # metric, source, mission, limit, value A, value B, change, bound A, bound B, change
        assert cells[4:6] == [fmt(old["value"]), fmt(new["value"])]
        assert cells[6] == signed(_difference(new["value"], old["value"]))
        assert cells[7:9] == [fmt(old["bound"]), fmt(new["bound"])]
        assert cells[9] == signed(_difference(new["bound"], old["bound"]))
        expected = new["status"] if new["status"] == old["status"] else "->"
        assert expected.replace("fail", "FAIL") in cells[10]
    # The fusion sigma moved the model's Pr(miss): a non-zero delta is printed, not hidden.
    p_miss = next(c for c in b["criteria"] if c["metric"] == "p_miss")["value"]
    assert p_miss > next(c for c in a["criteria"] if c["metric"] == "p_miss")["value"]
    # Both files carry the model margins (sensitivity/margins.py): the table shows each
    # sensor's sigma_max of both designs, e.g. the first sensor's, and its change.
    first = next(iter(a["margins"]["model"]))
    key = f"model.{first}.sigma_max_m"
    row = next(line for line in out.splitlines() if key in line)
    for value in (
        a["margins"]["model"][first]["sigma_max_m"],
        b["margins"]["model"][first]["sigma_max_m"],
    ):
        assert fmt(value) in row
    assert "no file has margins" not in out and "wrote" in out
    pdf = pypdf.PdfReader(tmp_path / "o" / "compare.pdf")
    text = " ".join(page.extract_text() for page in pdf.pages)
    assert "Design comparison" in text and "B against A" in text
    assert fmt(b["criteria"][0]["value"]) in text


def _difference(new, old):
    return None if new is None or old is None else new - old


@pytest.mark.slow
def test_the_same_file_twice_changes_nothing(two_sigmas, capsys):
    code, out, _ = run(capsys, "compare", two_sigmas[0], two_sigmas[0])
    assert code == 0 and "->" not in out
    comparison = compare_files([two_sigmas[0], two_sigmas[0]])
    assert all(d in (0.0, None) for c in comparison.criteria for d in c.value_deltas)
