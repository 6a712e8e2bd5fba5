"""The Python API (safetykit.load_spec, safetykit.assess, Assessment.to_frames), its doctests
(README and package docstring) and how spec files are read.

Sources of truth: the YAML loader for dict specs (a dict must give the spec the file gives),
``pipeline.run`` with :class:`Options` for the keyword API (the CLI's path), the Assessment's
own records for the frames.
"""

from __future__ import annotations

import doctest
import hashlib
import json
import os
import socket
import subprocess
import sys
import threading
from pathlib import Path

import pytest
from conftest import QUICK, robot_group

import safetykit
from safetykit.cli import main
from safetykit.errors import BudgetError, OptionError, SpecError
from safetykit.pipeline import Options, run
from safetykit.results import assessment_json, frames
from safetykit.spec import builtin_robots, load_spec, parse_spec, read_spec_text
from safetykit.spec.yamlsafe import MAX_SPEC_BYTES, parse_yaml

ROOT = Path(__file__).resolve().parents[1]
DOCTEST_FLAGS = doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE
KHEPERA = robot_group("khepera3")  # the tests that read the shared quick run of khepera3


@pytest.fixture
def full(robots):
    """One short run with every stage on, ``safetykit.assess("khepera3", **QUICK)`` (the
    session's shared one): the keyword API and the frames are checked on it."""
    return robots.quick("khepera3")


@pytest.fixture
def model_only(robots):
    """``safetykit.assess("khepera3", simulate=False, sensitivity=False)``, shared."""
    return robots.model_only("khepera3")


def spec_data(name: str) -> object:
    """A built-in spec as the YAML parses it: the dict a user would build."""
    return parse_yaml(builtin_robots()[name].read_text()).data


def without_run(assessment) -> dict:
    data = json.loads(assessment_json(assessment))
    del data["run"]  # timestamps, wall times and the command line differ by design
    if data["simulation"] is not None:
        del data["simulation"]["wall_s"]  # the contract's example has a wall time here too
    return data


# ----------------------------------------------------------------------------- doctests
@pytest.mark.slow
def test_readme_python_example_runs():
    result = doctest.testfile(
        str(ROOT / "README.md"), module_relative=False, optionflags=DOCTEST_FLAGS
    )
    # The Python section has 7 examples; fewer means the section lost its doctest.
    assert result.attempted >= 7 and result.failed == 0


def test_package_docstring_example_runs():
    result = doctest.testmod(safetykit, optionflags=DOCTEST_FLAGS)
    assert result.attempted >= 7 and result.failed == 0


# ----------------------------------------------------------------------------- load_spec
@pytest.mark.parametrize("name", sorted(builtin_robots()))
def test_dict_spec_equals_the_yaml_spec(name, monkeypatch):
    # A dict has no file: its relative paths (a site map) are read from the working folder.
    monkeypatch.chdir(builtin_robots()[name].parent)
    from_file = load_spec(name)
    from_dict = load_spec(spec_data(name))
    assert from_dict.model_dump() == from_file.model_dump()
    assert from_dict.source_file == "<dict>"
    # The text of a dict spec is its canonical JSON: hashed, and itself a spec that loads back.
    assert from_dict.sha256 == hashlib.sha256(from_dict.source_text.encode()).hexdigest()
    assert parse_spec(from_dict.source_text).model_dump() == from_file.model_dump()


def test_dict_spec_digest_ignores_key_order():
    data = spec_data("khepera3")
    reordered = dict(reversed(list(data.items())))
    assert list(reordered) != list(data)
    assert load_spec(reordered).sha256 == load_spec(data).sha256


def test_dict_spec_error_names_dict_and_key_path():
    data = spec_data("khepera3")
    data["sensors"][2]["error"]["sigma"] = -0.1
    with pytest.raises(SpecError) as caught:
        load_spec(data)
    assert caught.value.file == "<dict>"
    assert caught.value.key == "sensors[2].error.sigma"
    assert caught.value.line is None  # a dict has no lines
    assert str(caught.value).startswith("<dict>: sensors[2].error.sigma: ")
    assert caught.value.exit_code == 2


@pytest.mark.parametrize(
    ("change", "key", "words"),
    [
        (lambda d: d["body"].update(radus=0.1), "body.radus", "did you mean 'radius'"),
        (lambda d: d["zones"].update(red={1, 2}), "zones.red", "type set is not spec data"),
        (lambda d: d["body"].update({3: 1}), "body", "keys must be strings"),
        (lambda d: d.update(name=None), "name", ""),
        (lambda d: d["simulation"].update(episodes=10**5000), "simulation.episodes", "range"),
    ],
    ids=["misspelt key", "a set", "an int key", "null name", "a 5001-digit integer"],
)
def test_bad_dict_specs_are_one_spec_error(change, key, words):
    data = spec_data("khepera3")
    change(data)
    with pytest.raises(SpecError) as caught:
        load_spec(data)
    assert caught.value.file == "<dict>" and caught.value.key == key
    assert words in caught.value.message


def test_dict_spec_nesting_is_bounded():
    data = spec_data("khepera3")
    deep: dict = {}
    data["description"] = deep
    for _ in range(100):
        deep["a"] = {}
        deep = deep["a"]
    with pytest.raises(SpecError, match="nesting deeper"):
        load_spec(data)


def test_load_spec_refuses_what_is_not_a_spec():
    with pytest.raises(TypeError, match="path, a built-in robot name or a mapping"):
        load_spec(42)  # type: ignore[arg-type]


# ----------------------------------------------------------------------------- assess
@pytest.mark.slow
@KHEPERA
def test_keyword_api_equals_the_options_path(full):
    assert full.run.command == (
        "safetykit.assess('robots/khepera3.yaml', seed=3, episodes=16, quick=True, workers=1)"
    )
    # The same keywords and the same Options give the same results file (the sensitivity
    # stage left out: it reads the same options, and is nearly all of the run's work).
    by_keywords = safetykit.assess("khepera3", **QUICK, sensitivity=False)
    via_options = run(load_spec("khepera3"), Options(**QUICK, sensitivity=False))
    assert without_run(by_keywords) == without_run(via_options)
    assert by_keywords.run.command == (
        "safetykit.assess('robots/khepera3.yaml', seed=3, episodes=16, sensitivity=False, "
        "quick=True, workers=1)"
    )


@pytest.mark.slow
@KHEPERA
def test_assessed_margins_carry_the_simulator_brackets(full):
    # CONTRACTS: margins.simulation[sensor] = {"sigma_max_m": [lo, hi], "bias_max_m": [lo, hi]}
    # from the dose-response; lo passes, hi fails, so lo < hi where both ends were found.
    simulated = full.to_dict()["margins"]["simulation"]
    assert set(simulated) == set(full.spec.sensor_names)
    for entry in simulated.values():
        for key in ("sigma_max_m", "bias_max_m"):
            lo, hi = entry[key]
            assert lo is None or hi is None or lo < hi


@pytest.mark.slow
def test_assess_takes_a_name_a_path_or_a_dict(model_only):
    by_path = safetykit.assess(builtin_robots()["khepera3"], simulate=False, sensitivity=False)
    by_dict = safetykit.assess(spec_data("khepera3"), simulate=False, sensitivity=False)
    assert without_run(by_path) == without_run(model_only)
    # A dict spec differs only in where it came from.
    dict_json, name_json = without_run(by_dict), without_run(model_only)
    assert dict_json.pop("spec")["path"] == "<dict>"
    name_json.pop("spec")
    assert dict_json == name_json


@pytest.mark.slow
def test_report_of_a_dict_spec_lists_its_canonical_text():
    from safetykit.report import render_html
    from safetykit.report.context import build_context
    from safetykit.report.text import CONTINUATION

    a = safetykit.assess(spec_data("khepera3"), simulate=False, sensitivity=False)
    assert (a.spec_info.path, a.spec_info.text) == ("<dict>", a.spec.source_text)
    context = build_context(a)
    # The listing is the canonical text, hard-wrapped and capped for the page
    # (report.text.listing): unwrapped, it is the text itself or, when cut, its beginning.
    shown = context["appendix"]["spec_text"].replace("\n" + CONTINUATION, "")
    assert a.spec.source_text.startswith(shown) and len(shown) > 1000
    page = render_html(a)
    assert "&lt;dict&gt;" in page and a.spec_info.sha256 in page


def test_assess_options_are_keywords_and_checked():
    spec = load_spec("khepera3")
    with pytest.raises(TypeError):
        safetykit.assess(spec, 0)  # type: ignore[misc]
    bad = [{"seed": -1}, {"seed": True}, {"episodes": 0}, {"workers": 0}, {"variant": "best"}]
    for options in bad:
        with pytest.raises(OptionError):
            safetykit.assess(spec, simulate=False, sensitivity=False, **options)
    with pytest.raises(BudgetError, match="max-robot-steps"):
        safetykit.assess(spec, max_robot_steps=1)  # refused before any work is done


@pytest.mark.slow
@pytest.mark.parametrize(
    "code",
    [
        "import safetykit.pipeline\nfrom safetykit import assess, load_spec",
        "from safetykit import assess, load_spec\nimport safetykit.pipeline",
        "import safetykit\nsafetykit.assess\nimport safetykit.pipeline\n"
        "from safetykit import assess, load_spec",
        "from safetykit import Assessment, load_spec\nfrom safetykit import assess",
    ],
    ids=["pipeline first", "names first", "attribute first", "Assessment first"],
)
def test_public_names_resolve_in_any_import_order(code):
    check = (
        "\nimport safetykit, safetykit.pipeline, safetykit.spec\n"
        "assert safetykit.assess is safetykit.pipeline.assess is assess\n"
        "assert safetykit.load_spec is safetykit.spec.load_spec is load_spec\n"
        "assert callable(safetykit.assess) and 'assess' in dir(safetykit)\n"
    )
    subprocess.run([sys.executable, "-c", code + check], check=True, capture_output=True)


# ----------------------------------------------------------------------------- to_frames
FRAMES = {"criteria", "ranking", "model", "model_alternative", "local_sensitivity"}
FRAMES |= {"simulation", "sobol", "morris", "faults", "sweep", "diagnosis", "margins"}
FRAMES |= {"validation", "rare_event", "criticality"}


@pytest.mark.slow
@KHEPERA
def test_frames_have_one_row_per_record(full):
    tables = full.to_frames()
    assert set(tables) == FRAMES
    spec, n_missions = full.spec, len(full.spec.missions)
    assert len(tables["criteria"]) == len(full.criteria)
    assert tables["criteria"]["passed"].tolist() == [c.passed for c in full.criteria]
    ranking = tables["ranking"]  # one row per group and sensor, each group in rank order
    for group in full.ranking.groups:
        rows = ranking[ranking["group"] == group.group]
        assert rows["sensor"].tolist() == [e.sensor for e in group.entries]
        assert rows["score"].tolist() == [e.score for e in group.entries]
    assert len(ranking) == sum(len(g.entries) for g in full.ranking.groups)
    assert len(tables["model"]) == len(tables["simulation"]) == n_missions
    assert len(tables["local_sensitivity"]) == n_missions * len(spec.sensors)
    sim = tables["simulation"]
    assert sim["time_mean_s"].tolist() == [m.time_mean_s for m in full.simulation.missions]
    assert sim["time_ci95_hi_s"].tolist() == [m.time_ci95[1] for m in full.simulation.missions]
    assert tables["model"]["expected_time_s"].tolist() == [
        m.expected_time_s for m in full.model.missions
    ]
    assert tables["model_alternative"]["variant"].unique().tolist() == ["paper"]


@pytest.mark.slow
@KHEPERA
def test_sensitivity_frames_are_long_format(full):
    tables, s = full.to_frames(), full.sensitivity
    sobol = [("model", s.global_model), ("model_like_sim", s.model_like_sim)]
    sobol += [("simulation", s.simulation)]
    expected = sum(len(out.indices) for _, r in sobol if r for out in r.outputs.values())
    assert expected > 0 and len(tables["sobol"]) == expected
    row = tables["sobol"].iloc[0]
    first = next(iter(s.global_model.outputs.values()))
    factor = first.indices[row["factor"]]
    assert (row["analysis"], row["output"], row["ST"]) == ("model", first.output, factor.ST)
    screening = sum(len(f) for f in s.screening.outputs.values())
    assert len(tables["morris"]) == screening  # only the screening is Morris by default
    effects = len(s.single_fault.effects) + len(s.correlated_fault.effects)
    assert len(tables["faults"]) == effects
    sweep = full.sweep
    points = len(sweep.scale) * len(sweep.missions) + len(sweep.sim_scale)
    assert len(tables["sweep"]) == points
    assert set(tables["sweep"]["source"]) == {"model", "simulation"}


def test_switched_off_sections_are_empty_frames_with_columns(model_only):
    tables = model_only.to_frames()
    assert set(tables) == FRAMES
    empty = {
        "ranking": frames.RANKING_COLUMNS,
        "simulation": frames.SIMULATION_COLUMNS,
        "sobol": frames.SOBOL_COLUMNS,
        "morris": frames.MORRIS_COLUMNS,
        "faults": frames.FAULT_COLUMNS,
        "criticality": frames.CRITICALITY_COLUMNS,
    }
    for name, columns in empty.items():
        assert tables[name].empty and tuple(tables[name].columns) == columns, name
    # The sweep still runs on the model alone: no simulated points.
    assert set(tables["sweep"]["source"]) == {"model"}
    assert len(tables["criteria"]) == len(model_only.criteria) > 0


@pytest.mark.slow
def test_frames_do_not_import_pandas_before_asked():
    probe = (
        "import sys, safetykit\n"
        "a = safetykit.assess('khepera3', simulate=False, sensitivity=False)\n"
        "assert 'pandas' not in sys.modules\n"
        "a.to_frames()\n"
        "assert 'pandas' in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", probe], check=True, capture_output=True)


# ----------------------------------------------------------------------------- spec files
def refused(path, words: str) -> SpecError:
    with pytest.raises(SpecError) as caught:
        load_spec(path)
    assert words in caught.value.message and caught.value.file == str(path)
    assert caught.value.exit_code == 2
    return caught.value


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero here")
def test_devices_are_refused_before_reading():
    refused("/dev/zero", "character device")
    refused("/dev/null", "character device")


def test_a_fifo_is_refused_without_blocking(tmp_path):
    fifo = tmp_path / "spec.yaml"
    os.mkfifo(fifo)
    outcome: list[BaseException] = []

    def load() -> None:
        try:
            load_spec(fifo)
        except BaseException as exc:  # noqa: BLE001 - handed to the test thread
            outcome.append(exc)

    worker = threading.Thread(target=load, daemon=True)
    worker.start()
    worker.join(timeout=20)
    if worker.is_alive():  # blocked in open(): a writer releases it, then the test fails
        os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
        worker.join(timeout=5)
        pytest.fail("loading a FIFO blocked")
    (error,) = outcome
    assert isinstance(error, SpecError) and "FIFO" in error.message


def test_a_socket_is_refused(tmp_path):
    path = tmp_path / "s.yaml"
    if len(str(path)) > 100:
        pytest.skip("path too long for a unix socket")
    with socket.socket(socket.AF_UNIX) as server:
        server.bind(str(path))
        refused(path, "socket")


def test_a_symlink_to_a_device_is_refused(tmp_path):
    link = tmp_path / "robot.yaml"
    link.symlink_to("/dev/zero")
    refused(link, "character device")


def test_a_huge_sparse_file_is_refused_after_the_cap(tmp_path):
    # 8 GiB of holes: reading it whole would exhaust memory; the cap reads 1 MiB + 1 byte.
    big = tmp_path / "big.yaml"
    with open(big, "wb") as handle:
        handle.truncate(8 << 30)
    refused(big, "larger than")


def test_binary_files_quote_no_content(tmp_path):
    token = "SECRET_TOKEN_4711"
    cases = {
        "nul.yaml": (f"{token}: x\n".encode() + b"\x00\x01\x02", "binary"),
        "escape.yaml": (f"name: {token}\x1b[2J\n".encode(), "binary"),
        "latin1.yaml": (f"name: {token} caf\xe9\n".encode("latin-1"), "not UTF-8"),
    }
    for name, (raw, words) in cases.items():
        path = tmp_path / name
        path.write_bytes(raw)
        error = refused(path, words)
        assert token not in str(error), name
        assert len(str(error).splitlines()) == 1, name


def test_unreadable_paths_are_spec_errors_even_as_root(tmp_path):
    # Root reads any file, so "unreadable" is made of paths no one can open.
    parent = tmp_path / "a_file"
    parent.write_text("SECRET_TOKEN_4711\n")
    error = refused(parent / "robot.yaml", "not a folder")
    assert "SECRET" not in str(error)
    loop = tmp_path / "loop.yaml"
    loop.symlink_to(loop)
    refused(loop, "cannot read the spec file")
    refused("x" * 5000, "cannot read the spec file")  # a name longer than the file system takes
    with pytest.raises(SpecError, match="NUL"):
        load_spec("robot\0.yaml")


def test_a_regular_spec_reads_as_before(tmp_path):
    text = builtin_robots()["khepera3"].read_text()
    path = tmp_path / "k3.yaml"
    path.write_text(text)
    assert read_spec_text(path) == (path, text)
    assert len(text.encode()) < MAX_SPEC_BYTES


def test_cli_refuses_a_device_with_exit_2(capsys):
    code = main(["validate", "/dev/zero"])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("error: /dev/zero: ") and len(err.splitlines()) == 1
