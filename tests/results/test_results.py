"""The results file against its JSON Schema and its reader (docs/results.md, "Schema and
reading the file back"; safetykit/results/record.py and io.py).

The source of truth is the schema generated from the records' types: the shipped copy must
equal it, a written file must validate against it, and ``load_results`` must give back an
``Assessment`` equal to the one written.
"""

from __future__ import annotations

import json
from pathlib import Path

import jsonschema
import pytest
from conftest import robot_group

import safetykit
from safetykit.cli import main
from safetykit.errors import OptionError
from safetykit.results import (
    ASSESSMENT_SCHEMA,
    assessment_json,
    load_results,
    results_json_schema,
    write_json,
)

ROOT = Path(__file__).resolve().parents[2]
SHIPPED = ROOT / "docs" / "results-schema.json"


@pytest.fixture
def model_only(robots):
    """``safetykit.assess("khepera3", simulate=False, sensitivity=False)``, shared."""
    return robots.model_only("khepera3")


def written(assessment, folder: Path) -> Path:
    path = folder / "khepera3.json"
    write_json(assessment, path)
    return path


def test_the_shipped_schema_is_the_generated_one():
    # The records' docstrings are the schema's descriptions: after editing one, regenerate
    # with `.venv/bin/safetykit schema --results > docs/results-schema.json`.
    assert json.loads(SHIPPED.read_text()) == results_json_schema()


def test_schema_results_prints_the_generated_schema(capsys):
    assert main(["schema", "--results"]) == 0
    assert json.loads(capsys.readouterr().out) == results_json_schema()


def test_a_written_file_validates_and_reads_back_equal(model_only, tmp_path):
    path = written(model_only, tmp_path)
    data = json.loads(path.read_text())
    assert data["schema"] == ASSESSMENT_SCHEMA == "safetykit.assessment/3"
    jsonschema.Draft202012Validator(results_json_schema()).validate(data)
    back = load_results(path)
    assert back == model_only
    assert assessment_json(back) == path.read_text()  # the same file, byte for byte
    assert back.to_frames()["model"].equals(model_only.to_frames()["model"])


@pytest.mark.slow
@robot_group("khepera3")
def test_a_quick_run_validates_and_reads_back_equal(robots, tmp_path):
    a = robots.quick("khepera3")  # every stage on: simulation, sensitivity, sweep, dose
    path = written(a, tmp_path)
    jsonschema.Draft202012Validator(results_json_schema()).validate(json.loads(path.read_text()))
    back = load_results(path)
    assert back == a
    assert back.ranking == a.ranking and back.sensitivity == a.sensitivity


def test_load_results_is_exported():
    assert "load_results" in safetykit.__all__ and safetykit.load_results is load_results


def _bad(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("make", "words"),
    [
        (lambda d, good: d / "missing.json", "no such results file"),
        (lambda d, good: _bad(d, "text.json", "not json {"), "not a JSON results file"),
        (
            lambda d, good: _bad(d, "old.json", good.replace(ASSESSMENT_SCHEMA, "x/2")),
            "is not 'safetykit.assessment/3'",
        ),
        (
            lambda d, good: _bad(d, "bad.json", good.replace('"verdict": "', '"verdict": "x')),
            "does not match the results schema at verdict",
        ),
    ],
)
def test_bad_files_are_one_option_error_naming_the_file(model_only, tmp_path, make, words):
    path = make(tmp_path, assessment_json(model_only))
    with pytest.raises(OptionError) as caught:
        load_results(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: ") and words in message and "\n" not in message
