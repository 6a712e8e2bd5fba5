"""Output names and publishing (docs/cli.md, "Output names"; safetykit/results/io.py).

The probes of the output-name rule: specs that resolve to one output name, a spec beside the
fleet report, a JSON spec assessed into its own folder, a 250-character spec name, folders
left behind by a failed run, and two runs on one folder. Each asserts the exit code and what
is (not) written.
"""

from __future__ import annotations

import fcntl
import json
import os
import threading
from pathlib import Path

import pytest
import yaml

from safetykit.cli import main
from safetykit.errors import OptionError
from safetykit.results import io

DATA = Path(__file__).resolve().parents[1] / "data"
MINIMAL = (DATA / "minimal.yaml").read_text()
FAST = ["--no-sim", "--no-sensitivity"]


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def spec_file(folder: Path, name: str, text: str = MINIMAL) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / name
    path.write_text(text)
    return path


def one_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


def tree(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


# ------------------------------------------------------------------ names, before any work
def test_two_specs_with_one_stem_are_refused_before_any_work(tmp_path, capsys):
    a = spec_file(tmp_path / "dupA", "robot.yaml")
    b = spec_file(tmp_path / "dupB", "robot.yaml")
    code, _, err = run(capsys, "assess", a, b, *FAST, "--out", tmp_path / "o")
    line = one_error(err)
    assert code == 2  # usage: the run could not keep both results
    assert "dupA/robot.yaml and " in line and "dupB/robot.yaml" in line and "robot.json" in line
    assert not (tmp_path / "o").exists()


def test_the_same_spec_twice_and_a_case_only_difference_are_refused(tmp_path, capsys):
    a = spec_file(tmp_path, "robot.yaml")
    b = spec_file(tmp_path / "other", "Robot.yaml")  # one file on a case-insensitive disk
    for argv in ((a, a), (a, b)):
        code, _, err = run(capsys, "assess", *argv, *FAST, "--out", tmp_path / "o")
        assert code == 2 and "would both write" in one_error(err)
        assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_dotted_stems_keep_everything_but_the_last_extension(tmp_path, capsys):
    # robot.v1.yaml -> robot.v1.json: Path.with_suffix would have made both robot.json.
    v1 = spec_file(tmp_path, "robot.v1.yaml")
    v2 = spec_file(tmp_path, "robot.v2.yaml", MINIMAL.replace("sigma: 0.01,", "sigma: 0.2,"))
    code, out, _ = run(capsys, "assess", v1, v2, *FAST, "--out", tmp_path / "o")
    # --no-sim: the model rows (v1 passes p_miss, v2 fails it) do not count without a
    # validation, so both verdicts are inconclusive: exit 4 (docs/results.md, "Which rows count")
    assert code == 4
    names = ["fleet.pdf", "robot.v1.json", "robot.v1.pdf", "robot.v2.json", "robot.v2.pdf"]
    assert tree(tmp_path / "o") == names
    v1 = json.loads((tmp_path / "o" / "robot.v1.json").read_text())
    v2 = json.loads((tmp_path / "o" / "robot.v2.json").read_text())
    assert (v1["verdict"], v2["verdict"]) == ("inconclusive", "inconclusive")
    assert (v1["criteria"][0]["status"], v2["criteria"][0]["status"]) == ("pass", "fail")
    assert "wrote " in out


def test_a_spec_named_fleet_beside_the_fleet_report_is_refused(tmp_path, capsys):
    fleet = spec_file(tmp_path, "fleet.yaml")
    other = spec_file(tmp_path, "other.yaml")
    code, _, err = run(capsys, "assess", fleet, other, *FAST, "--out", tmp_path / "o")
    line = one_error(err)
    assert code == 2 and "fleet.pdf" in line and "fleet report" in line
    assert not (tmp_path / "o").exists()
    # Without PDFs there is no fleet report, so the name is free.
    code, _, _ = run(capsys, "assess", fleet, other, *FAST, "--no-pdf", "--out", tmp_path / "o")
    # --no-sim: the model rows do not count, so each verdict is inconclusive (exit 4)
    assert code == 4 and tree(tmp_path / "o") == ["fleet.json", "other.json"]


def test_a_json_spec_is_never_overwritten_by_its_results(tmp_path, capsys):
    spec = tmp_path / "robot.json"
    spec.write_text(json.dumps(yaml.safe_load(MINIMAL)))
    before = spec.read_bytes()
    code, _, err = run(capsys, "assess", spec, *FAST, "--out", tmp_path)
    assert code == 2 and "would replace an input file" in one_error(err)
    assert spec.read_bytes() == before and tree(tmp_path) == ["robot.json"]


def test_an_output_path_that_is_a_folder_is_refused(tmp_path, capsys):
    spec = spec_file(tmp_path, "robot.yaml")
    (tmp_path / "o" / "robot.pdf").mkdir(parents=True)
    code, _, err = run(capsys, "assess", spec, *FAST, "--out", tmp_path / "o")
    assert code == 2 and "not a regular file" in one_error(err)
    assert tree(tmp_path / "o") == ["robot.pdf"]


@pytest.mark.slow
def test_a_250_character_spec_name_runs_and_a_too_long_output_name_is_refused(tmp_path, capsys):
    stem = "r" * 250  # robot file name of 255 bytes: NAME_MAX on Linux
    spec = spec_file(tmp_path, f"{stem}.yaml")
    code, _, _ = run(capsys, "assess", spec, *FAST, "--html", "--out", tmp_path / "o")
    assert code == 4  # --no-sim: the model row does not count, inconclusive
    assert tree(tmp_path / "o") == [f"{stem}.html", f"{stem}.json", f"{stem}.pdf"]
    # The sensitivity file's longer suffix does not fit: refused before the analysis runs.
    code, _, err = run(capsys, "sensitivity", spec, "--samples", "16", "--out", tmp_path / "s")
    assert code == 2 and "longer than 255 bytes" in one_error(err)
    assert not (tmp_path / "s").exists()


# ------------------------------------------------------------------ folders and sets
@pytest.mark.slow
def test_a_failed_run_removes_the_folders_it_created(tmp_path, capsys, monkeypatch):
    spec = spec_file(tmp_path, "robot.yaml")
    monkeypatch.setattr("safetykit.cli.actions.render_pdf", _broken_renderer)
    code, _, err = run(capsys, "assess", spec, *FAST, "--out", tmp_path / "new" / "deeper")
    assert code == 3 and "internal error" in one_error(err)
    assert tree(tmp_path) == ["robot.yaml"]  # new/ and new/deeper/ are gone again


@pytest.mark.slow
def test_a_failed_run_keeps_a_folder_that_was_there(tmp_path, capsys, monkeypatch):
    spec = spec_file(tmp_path, "robot.yaml")
    (tmp_path / "o").mkdir()
    monkeypatch.setattr("safetykit.cli.actions.render_pdf", _broken_renderer)
    code, _, _ = run(capsys, "assess", spec, *FAST, "--out", tmp_path / "o")
    assert code == 3 and (tmp_path / "o").is_dir() and tree(tmp_path / "o") == []


def _broken_renderer(*args, **kwargs):
    raise RuntimeError("renderer crashed")


@pytest.mark.slow
def test_a_json_only_run_removes_the_older_pdf_of_its_set(tmp_path, capsys):
    # A PDF of an earlier run beside this run's JSON would describe another run.
    spec = spec_file(tmp_path, "robot.yaml")
    out = tmp_path / "o"
    # --no-sim: the model row does not count, so each run is inconclusive (exit 4)
    assert run(capsys, "assess", spec, *FAST, "--out", out)[0] == 4
    (out / "notes.txt").write_text("mine")
    assert run(capsys, "assess", spec, *FAST, "--no-pdf", "--out", out)[0] == 4
    assert tree(out) == ["notes.txt", "robot.json"]


def test_sensitivity_writes_its_json_like_assess(tmp_path, capsys):
    spec = spec_file(tmp_path, "robot.yaml")
    argv = ["sensitivity", spec, "--samples", "16", "--seed", "3", "--out", tmp_path / "o"]
    code, out, _ = run(capsys, *argv)
    path = tmp_path / "o" / "robot.sensitivity.json"
    assert code == 0 and f"wrote {path}" in out.replace("\n", "")
    data = json.loads(path.read_text())
    assert data["schema"] == "safetykit.sensitivity/2" and data["run"]["seed"] == 3
    assert data["spec"]["path"] == str(spec) and data["sensitivity"]["samples"] == 16
    assert {r["sensor"] for r in data["ranking"]["safety"]} == {"front", "left"}
    assert set(data["ranking"]) == {"safety", "availability", "efficiency"}
    assert isinstance(data["ranking_converged"], bool)
    # Same spec and seed, the same file but for the run section (docs/results.md).
    first = {k: v for k, v in data.items() if k != "run"}
    run(capsys, *argv)
    again = json.loads(path.read_text())
    assert {k: v for k, v in again.items() if k != "run"} == first
    assert tree(tmp_path / "o") == ["robot.sensitivity.json"]


# ------------------------------------------------------------------ publish and its lock
def test_publish_waits_for_the_folder_lock_and_writes_the_set_at_once(tmp_path):
    folder = tmp_path / "o"
    folder.mkdir()
    (folder / "robot.pdf").write_bytes(b"old pdf")
    holder = os.open(folder, os.O_RDONLY)
    fcntl.flock(holder, fcntl.LOCK_EX)  # another run is publishing
    files = {"robot.json": b"{}\n", "robot.pdf": b"%PDF-new"}
    worker = threading.Thread(target=io.publish, args=(folder, files))
    worker.start()
    worker.join(0.5)
    # Staged but not published: the old set stands while the lock is held.
    assert worker.is_alive() and (folder / "robot.pdf").read_bytes() == b"old pdf"
    assert not (folder / "robot.json").exists()
    os.close(holder)
    worker.join(10)
    assert not worker.is_alive()
    assert tree(folder) == ["robot.json", "robot.pdf"]  # no staging folder, no lock file
    assert (folder / "robot.pdf").read_bytes() == b"%PDF-new"


def test_a_failing_write_publishes_nothing(tmp_path, monkeypatch):
    folder = tmp_path / "o"
    folder.mkdir()
    (folder / "robot.json").write_text("old json")
    real = io._write_staged

    def disk_full_on_the_pdf(path, payload):
        if path.name == "robot.pdf":
            raise OSError(28, "No space left on device", str(path))
        real(path, payload)

    monkeypatch.setattr(io, "_write_staged", disk_full_on_the_pdf)
    with pytest.raises(OSError, match="No space"):
        io.publish(folder, {"robot.json": b"{}", "robot.pdf": b"%PDF"})
    assert tree(folder) == ["robot.json"] and (folder / "robot.json").read_text() == "old json"


def test_output_stem_rule():
    assert io.output_stem("a/robot.v1.yaml") == "robot.v1"
    assert io.output_stem("/x/khepera3.yaml") == "khepera3"
    assert io.output_stem("robot") == "robot"
    assert io.output_stem(".hidden") == ".hidden"
    with pytest.raises(OptionError, match="replace an input"):
        io.check_outputs(Path("/x"), [("spec", ["robot.json"])], ["/x/robot.json"])
