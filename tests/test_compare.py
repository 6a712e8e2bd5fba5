"""``safetykit compare``: deltas read from results files, refusals of files that are not ones.

Sources of truth: the results files themselves (every delta printed must equal the
difference of the two files' JSON numbers, formatted as the console formats numbers), and
hand-made criteria rows, rank tables and margins with known differences for the matching
rules.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
from pathlib import Path
from types import SimpleNamespace

import pypdf
import pytest

from safetykit.cli import main
from safetykit.compare import (
    compare_files,
    criteria_changes,
    margin_changes,
    ranking_changes,
    status_label,
)
from safetykit.errors import OptionError
from safetykit.report.comparison import criteria_tables, signed
from safetykit.report.text import fmt
from safetykit.results import ASSESSMENT_SCHEMA, CriterionResult

DATA = Path(__file__).parent / "data"
MINIMAL = (DATA / "minimal.yaml").read_text()
# MINIMAL with simulator criteria: every status is reachable in a 40-episode run.
CRITERIA = """  - {metric: p_miss, max: 0.01}
  - {metric: success_rate, min: 0.9}
  - {metric: collisions_per_km, max: 5.0}
  - {metric: time_overhead, max: 0.5}
"""


def errors(err: str) -> list[str]:
    """Standard error without the progress lines of a non-terminal run (docs/cli.md)."""
    return [line for line in err.splitlines() if not line.startswith("safetykit: ")]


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
    return CriterionResult(
        metric=metric,
        source=source,
        kind=kind,
        limit=limit,
        confidence=0.95,
        mission=mission,
        length_m=3.0,
        value=value,
        bound=bound,
        opposite_bound=0.95,
        status=status,
        passed=status == "pass",
        episodes_needed=needed,
    )


def write(tmp_path: Path, name: str, data) -> Path:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return path


# ----------------------------------------------------------------------------- matching
def test_criteria_match_by_metric_source_mission_and_give_deltas():
    p_miss = {"metric": "p_miss", "source": "model", "kind": "max", "limit": 0.01}
    a = [row(value=0.9, bound=0.85), row(**p_miss, value=0.002, bound=0.002, status="pass")]
    b = [
        row(**p_miss, value=0.02, bound=0.02, status="fail", needed=None),
        row(value=0.96, bound=0.93, status="pass", needed=None),
        row(mission=1, value=1.0, bound=0.97, status="pass", needed=None),
    ]
    by_key = {(c.metric, c.mission): c for c in criteria_changes([a, b])}
    success = by_key[("success_rate", 0)]
    assert success.value_deltas[1] == pytest.approx(0.96 - 0.9)
    assert success.bound_deltas[1] == pytest.approx(0.93 - 0.85)
    assert success.status_changes == ("inconclusive", "inconclusive -> pass")
    assert by_key[("p_miss", 0)].status_changes[1] == "pass -> fail"
    # A key only B has: absent in A, no delta.
    only_b = by_key[("success_rate", 1)]
    assert only_b.cells[0] is None and only_b.value_deltas[1] is None
    assert only_b.status_changes[1] == "absent -> pass"


def test_a_row_that_stops_counting_is_a_status_change():
    # The same passing model row, counted in A (validation corroborates), not in B: the
    # verdicts rest on different evidence, so the comparison shows the change
    # (docs/results.md, "Which rows count").
    p_miss = {"metric": "p_miss", "source": "model", "kind": "max", "limit": 0.01}
    a = [row(**p_miss, value=0.002, bound=0.002, status="pass", needed=None)]
    b = [dataclasses.replace(a[0], counts_in_verdict=False)]
    (change,) = criteria_changes([a, b])
    assert change.status_changes == ("pass", "pass -> pass (not counted)")
    assert status_label(None) == "absent" and status_label(a[0]) == "pass"
    # The comparison PDF says so in the option's status cell (docs/cli.md, compare).
    options = [SimpleNamespace(label="A"), SimpleNamespace(label="B")]
    (table,) = criteria_tables(SimpleNamespace(options=options, criteria=(change,)))
    (shown,) = table["rows"]
    assert (shown["base_status"], shown["status"]) == ("pass", "pass, not counted")
    assert shown["changed"]


def test_impact_speed_rows_compare_in_metres_per_second():
    # An impact-speed row's value and bound are speeds [m/s] (docs/results.md, "Impact
    # speed"): A passes with its largest impact 0.21 m/s as the bound; B saw 0.8 m/s, a
    # counterexample, with no bound (too few episodes to pass) but a failing opposite bound.
    impact = {"metric": "impact_speed_mps", "kind": "max", "limit": 0.3, "needed": None}
    a = [row(**impact, value=0.21, bound=0.21, status="pass")]
    b = [dataclasses.replace(row(**impact, value=0.8, bound=None, status="fail"), exceeding=2)]
    (change,) = criteria_changes([a, b])
    assert change.value_deltas[1] == pytest.approx(0.8 - 0.21) and change.bound_deltas[1] is None
    assert change.status_changes[1] == "pass -> fail"
    options = [SimpleNamespace(label="A"), SimpleNamespace(label="B")]
    (table,) = criteria_tables(SimpleNamespace(options=options, criteria=(change,)))
    (shown,) = table["rows"]
    assert shown["criterion"] == "impact speed [m/s] ≤ 0.3"
    assert (shown["base_value"], shown["value"], shown["value_delta"]) == ("0.21", "0.8", "+0.59")
    assert (shown["base_bound"], shown["bound"]) == ("0.21", "–")


def test_a_key_judged_twice_matches_the_kth_row_with_the_kth():
    a = [row(value=0.9), row(value=0.8)]
    b = [row(value=0.95)]
    first, second = criteria_changes([a, b])
    assert (first.occurrence, second.occurrence) == (0, 1)
    assert first.value_deltas[1] == pytest.approx(0.05)
    assert second.cells[1] is None and second.status_changes[1] == "inconclusive -> absent"


def test_twenty_thousand_repeats_of_one_key_pair_up_in_order():
    # A hostile results file repeats one key 20,000 times; each repeat is paired with the
    # same repeat of the other file by counting, once over the rows (a rescan per row took
    # minutes at this size).
    a = [row(value=i / 20_000) for i in range(20_000)]
    b = [row(value=i / 20_000 + 0.5) for i in range(20_000)]
    changes = criteria_changes([a, b])
    assert [c.occurrence for c in changes] == list(range(20_000))
    assert all(c.value_deltas[1] == pytest.approx(0.5) for c in changes)


def test_ranking_and_margin_changes():
    rank_a = {"safety": {"s1": 1, "s2": 2}, "efficiency": {"s1": 1}}
    rank_b = {"safety": {"s2": 1, "s1": 3}}
    margins_a = {
        "model": {"s1": {"sigma_max_m": 0.05, "bias_max_m": None, "limiting_criterion": "p_miss"}},
        "simulation": {"s1": {"sigma_max_m": [0.03, 0.06]}},
        "fused": {"notes": []},
    }
    margins_b = {"model": {"s1": {"sigma_max_m": 0.08, "bias_max_m": 0.01}}}
    ranks = {(r.ranking, r.sensor): r for r in ranking_changes([rank_a, rank_b])}
    assert ranks[("safety", "s1")].ranks == (1, 3) and ranks[("safety", "s1")].rank_deltas[1] == 2
    assert ranks[("efficiency", "s1")].ranks == (1, None)
    assert ranks[("efficiency", "s1")].rank_deltas[1] is None
    margins = {m.key: m for m in margin_changes([margins_a, margins_b])}
    assert margins["model.s1.sigma_max_m"].deltas[1] == pytest.approx(0.03)
    assert margins["model.s1.bias_max_m"].values == (None, 0.01)
    assert margins["simulation.s1.sigma_max_m"].values == ([0.03, 0.06], None)
    assert "model.s1.limiting_criterion" not in margins  # text is not a margin
    assert "fused.notes" not in margins  # nor is an empty list of notes
    assert margin_changes([None, None]) == ()


# ----------------------------------------------------------------------------- refusals
NOT_RESULTS = {
    "not a JSON results file": "{not json",
    "schema None": json.dumps({"criteria": []}),
    "is not 'safetykit.assessment/3'": json.dumps({"schema": "safetykit.assessment/2"}),
    "a list": json.dumps([1, 2]),
    "does not match the results schema at tool.version": json.dumps(
        {"schema": ASSESSMENT_SCHEMA, "criteria": [{"metric": "p_miss", "pass": True}]}
    ),
    "a 5000-digit number": '{"schema": ' + "9" * 5000 + "}",
    # A float field given an integer no float holds (Python's float() raises OverflowError).
    "a 401-digit number in a float field": '{"schema": "'
    + ASSESSMENT_SCHEMA
    + '", "criteria": [{"value": '
    + "9" * 401
    + "}]}",
}


@pytest.mark.parametrize("words", sorted(NOT_RESULTS))
def test_files_that_are_not_results_files_are_exit_2_with_one_error_line(tmp_path, capsys, words):
    # compare reads every file through load_results before anything else: the first file
    # refused ends the run, so the second needs no valid content.
    bad = write(tmp_path, "bad.json", NOT_RESULTS[words])
    other = write(tmp_path, "other.json", "{}")
    code, out, err = run(capsys, "compare", bad, other, "--out", tmp_path / "o")
    lines = err.strip().splitlines()
    assert code == 2 and len(lines) == 1 and lines[0].startswith("error: ")
    assert str(bad) in lines[0]
    if not words.startswith("a "):
        assert words in lines[0]
    assert out == "" and not (tmp_path / "o").exists()  # nothing written


def test_a_fifo_and_a_device_are_refused_unread(tmp_path, capsys):
    fifo = tmp_path / "pipe.json"
    os.mkfifo(fifo)  # nobody writes: opening it for reading would block
    for path in (fifo, Path("/dev/zero")):
        code, _, err = run(capsys, "compare", path, path)
        assert code == 2 and f"{path}: is a " in err and "not a regular results file" in err


def test_a_missing_file_and_a_single_file_are_exit_2(tmp_path, capsys):
    code, _, err = run(capsys, "compare", tmp_path / "nowhere.json", tmp_path / "x.json")
    assert code == 2 and "nowhere.json: no such results file" in err
    code, _, err = run(capsys, "compare", tmp_path / "x.json")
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
    assert code == 0 and errors(err) == []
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


@pytest.mark.slow
def test_files_of_different_specs_compare_without_their_spec_files(two_sigmas, tmp_path):
    # Each file carries its spec's text: the spec file may be edited or gone since.
    moved = []
    for path in two_sigmas:
        data = json.loads(path.read_text())
        data["spec"]["path"] = str(tmp_path / "gone.yaml")
        moved.append(write(tmp_path, path.name, data))
    comparison = compare_files(moved)
    assert any("different specs" in n for n in comparison.notes)
    assert comparison.criteria == compare_files(two_sigmas).criteria
    data = json.loads(moved[1].read_text())
    data["spec"]["text"] += "# edited\n"
    with pytest.raises(OptionError, match="spec text does not have the recorded sha256"):
        compare_files([moved[0], write(tmp_path, "edited.json", data)])
