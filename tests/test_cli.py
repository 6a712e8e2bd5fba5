"""The command line in-process: exit codes, one-line errors, nothing written on bad input."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from safetykit.cli import main

DATA = Path(__file__).parent / "data"
MINIMAL = (DATA / "minimal.yaml").read_text()
FAST = ["--no-sim", "--no-sensitivity", "--no-pdf"]


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def write(tmp_path: Path, text: str, name: str = "robot.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_validate_prints_the_derived_values(capsys):
    code, out, _ = run(capsys, "validate", "khepera3")
    assert code == 0
    # 15 boxes in 25 m^2 (robots/khepera3.yaml): mu_O = 0.6, mu_R = 0.2, R = 0.286, b_Y = 0.06
    assert "0.6 1/m^2" in out and "0.286 m" in out and "0.06 m" in out
    assert "0.996" in out  # the paper's weights sum warning (docs/model.md E10)


def test_robots_lists_the_builtins(capsys):
    code, out, _ = run(capsys, "robots")
    assert code == 0
    for name in ("khepera3", "pioneer3dx", "pioneer3at", "double3"):
        assert name in out


def test_schema_is_json(capsys):
    code, out, _ = run(capsys, "schema")
    assert code == 0 and json.loads(out)["$id"] == "safetykit.robot/1"


def test_assess_writes_the_contract_json(tmp_path, capsys):
    spec = write(tmp_path, MINIMAL)
    code, out, _ = run(capsys, "assess", str(spec), "--out", str(tmp_path / "o"), *FAST)
    data = json.loads((tmp_path / "o" / "robot.json").read_text())
    assert data["schema"] == "safetykit.assessment/1"
    assert data["simulation"] is None and data["sensitivity"] is None
    assert data["ranking"] is None
    assert data["spec"]["sha256"] == __import__("hashlib").sha256(MINIMAL.encode()).hexdigest()
    (row,) = data["criteria"]
    assert row["metric"] == "p_miss" and row["source"] == "model" and row["kind"] == "max"
    # exit 0 iff every criterion passed (docs/cli.md)
    assert code == (0 if row["pass"] else 1)
    assert data["verdict"] == ("pass" if row["pass"] else "fail")
    assert "NaN" not in (tmp_path / "o" / "robot.json").read_text()


def test_failing_criterion_exits_1(tmp_path, capsys):
    spec = write(tmp_path, MINIMAL.replace("sigma: 0.01,", "sigma: 0.2,"))
    code, out, _ = run(capsys, "assess", str(spec), "--out", str(tmp_path), *FAST)
    data = json.loads((tmp_path / "robot.json").read_text())
    assert data["criteria"][0]["value"] > 0.01  # sigma_f of 0.12 m against b_Y = 0.07 m
    assert code == 1 and data["verdict"] == "fail" and "FAIL" in out


def test_same_seed_same_json_timestamps_aside(tmp_path, capsys):
    spec = write(tmp_path, MINIMAL)
    texts = []
    for out in ("a", "b"):
        run(capsys, "assess", str(spec), "--out", str(tmp_path / out), "--seed", "7", *FAST)
        data = json.loads((tmp_path / out / "robot.json").read_text())
        data.pop("run")
        texts.append(json.dumps(data))
    assert texts[0] == texts[1]


@pytest.mark.parametrize(
    ("mutation", "words"),
    [
        (("    weight: 0.6", "    weight: -0.6"), "robot.yaml:18: sensors[0].weight"),
        (("name: Test robot", "name: [unclosed"), "robot.yaml:3: malformed YAML"),
        (("duty_cycle: 0.05", "duty_cycel: 0.05"), "did you mean 'duty_cycle'"),
    ],
)
def test_bad_spec_one_error_line_exit_2_nothing_written(tmp_path, capsys, mutation, words):
    spec = write(tmp_path, MINIMAL.replace(*mutation))
    out_dir = tmp_path / "o"
    code, out, err = run(capsys, "assess", str(spec), "--out", str(out_dir))
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and words in lines[0]
    assert not out_dir.exists()


def test_a_bad_spec_among_several_stops_everything(tmp_path, capsys):
    good = write(tmp_path, MINIMAL, "good.yaml")
    bad = write(tmp_path, MINIMAL.replace("radius: 0.1", "radius: -1"), "bad.yaml")
    code, _, err = run(capsys, "assess", str(good), str(bad), "--out", str(tmp_path / "o"))
    assert code == 2 and "bad.yaml" in err
    assert not (tmp_path / "o").exists()


def test_missing_file_and_unknown_robot(capsys, tmp_path):
    code, _, err = run(capsys, "validate", str(tmp_path / "none.yaml"))
    assert code == 2 and err.startswith("error: ") and "no such file" in err
    code, _, err = run(capsys, "assess", "pioneer3", *FAST)
    assert code == 2 and "built-in robot" in err


def test_unwritable_output_folder_is_a_usage_error(tmp_path, capsys):
    spec = write(tmp_path, MINIMAL)
    blocker = write(tmp_path, "not a folder", "blocker")
    code, _, err = run(capsys, "assess", str(spec), "--out", str(blocker / "sub"), *FAST)
    assert code == 2 and err.startswith("error: ") and len(err.strip().splitlines()) == 1


def test_usage_errors_are_one_line(capsys):
    for argv in (["assess", "--bogus"], ["assess", "khepera3", "--seed", "-1"], ["validate"]):
        code, _, err = run(capsys, *argv)
        assert code == 2
        assert len(err.strip().splitlines()) == 1 and err.startswith("error: ")


def test_help_imports_no_heavy_module():
    # `safetykit --help` must answer fast: the CLI module may not import the numeric stack.
    probe = (
        "import sys, safetykit.cli; "
        "heavy = {'numpy', 'scipy', 'pydantic', 'SALib', 'matplotlib', 'weasyprint', 'pandas'}; "
        "print(sorted(heavy & set(sys.modules)))"
    )
    out = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# ---------------------------------------------------------------------- the PDF
def _pdf_run(capsys, spec: Path, out: Path):
    return run(capsys, "assess", str(spec), "--out", str(out), "--no-sim", "--no-sensitivity")


def test_assess_writes_the_pdf_beside_the_json(tmp_path, capsys):
    spec = write(tmp_path, MINIMAL)
    code, out, _ = _pdf_run(capsys, spec, tmp_path / "o")
    pdf = (tmp_path / "o" / "robot.pdf").read_bytes()
    assert pdf.startswith(b"%PDF-") and code in (0, 1)
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["robot.json", "robot.pdf"]


def test_broken_template_is_exit_3_and_leaves_old_files(tmp_path, capsys, monkeypatch):
    from safetykit.report import render

    spec = write(tmp_path, MINIMAL)
    out_dir = tmp_path / "o"
    out_dir.mkdir()
    (out_dir / "robot.pdf").write_bytes(b"old pdf")
    (out_dir / "robot.json").write_text("old json")
    broken = tmp_path / "templates"
    shutil.copytree(render.templates_dir(), broken)
    (broken / "safety_case.html.j2").write_text("{% for x in %}")
    monkeypatch.setattr(render, "templates_dir", lambda: broken)
    code, _, err = _pdf_run(capsys, spec, out_dir)
    assert code == 3  # not the user's fault (docs/cli.md)
    assert err.startswith("error: ") and len(err.strip().splitlines()) == 1
    assert (out_dir / "robot.pdf").read_bytes() == b"old pdf"
    assert (out_dir / "robot.json").read_text() == "old json"
    assert sorted(p.name for p in out_dir.iterdir()) == ["robot.json", "robot.pdf"]


def test_unwritable_output_folder_leaves_the_old_pdf(tmp_path, capsys, monkeypatch):
    spec = write(tmp_path, MINIMAL)
    out_dir = tmp_path / "o"
    out_dir.mkdir()
    (out_dir / "robot.pdf").write_bytes(b"old pdf")
    real_access = os.access
    # Root passes permission bits, so the folder is made to look read-only to the check.

    def access(path, mode):
        if Path(path) == out_dir and mode & os.W_OK:
            return False
        return real_access(path, mode)

    monkeypatch.setattr(os, "access", access)
    code, _, err = _pdf_run(capsys, spec, out_dir)
    assert code == 2 and err.startswith("error: ") and "not writable" in err
    assert (out_dir / "robot.pdf").read_bytes() == b"old pdf"


def test_failing_write_replaces_nothing(tmp_path, capsys, monkeypatch):
    import tempfile

    spec = write(tmp_path, MINIMAL)
    out_dir = tmp_path / "o"
    out_dir.mkdir()
    (out_dir / "robot.pdf").write_bytes(b"old pdf")
    (out_dir / "robot.json").write_text("old json")
    real_mkstemp = tempfile.mkstemp
    calls = []

    def second_write_fails(*args, **kwargs):  # the JSON stages, then the disk "fills up"
        calls.append(kwargs.get("prefix"))
        if len(calls) == 2:
            raise OSError(28, "No space left on device", str(out_dir / "robot.pdf"))
        return real_mkstemp(*args, **kwargs)

    monkeypatch.setattr(tempfile, "mkstemp", second_write_fails)
    code, _, err = _pdf_run(capsys, spec, out_dir)
    assert code == 2 and "No space left on device" in err and len(err.strip().splitlines()) == 1
    assert (out_dir / "robot.pdf").read_bytes() == b"old pdf"
    assert (out_dir / "robot.json").read_text() == "old json"
    assert sorted(p.name for p in out_dir.iterdir()) == ["robot.json", "robot.pdf"]


def test_output_path_that_is_a_file_leaves_it_untouched(tmp_path, capsys):
    spec = write(tmp_path, MINIMAL)
    blocker = write(tmp_path, "keep me", "reports")
    code, _, err = _pdf_run(capsys, spec, blocker)
    assert code == 2 and "output folder" in err
    assert blocker.read_text() == "keep me"


def test_simulated_json_is_reproducible_whatever_the_worker_count(tmp_path, capsys):
    # docs/cli.md: same spec + same seed = the same JSON, byte for byte (run aside);
    # episodes are keyed by (seed, mission, episode), so the worker count cannot matter.
    spec = write(tmp_path, MINIMAL)
    texts = []
    for out, workers in (("a", "1"), ("b", "2")):
        argv = ["assess", str(spec), "--out", str(tmp_path / out), "--seed", "11"]
        run(capsys, *argv, "--episodes", "24", "--workers", workers, "--no-sensitivity", "--no-pdf")
        data = json.loads((tmp_path / out / "robot.json").read_text())
        assert data["simulation"]["episodes"] == 24
        data.pop("run")
        data["simulation"].pop("wall_s")
        data["simulation"].pop("workers", None)
        texts.append(json.dumps(data))
    assert texts[0] == texts[1]
