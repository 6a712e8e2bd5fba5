"""The command line in-process: exit codes, one-line errors, nothing written on bad input.

Also the console and exit-code rules of docs/cli.md (spec text shown literally, tables that
never cut a number, bad option values, a closed stdout, the exact exit codes). Interruption is
in cli/test_signals.py, output names and publishing in results/test_outputs.py.
"""

from __future__ import annotations

import dataclasses
import io
import json
import math
import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
from scipy.stats import norm

from safetykit.cli import main
from safetykit.judge.criteria import collision_power_at

DATA = Path(__file__).resolve().parents[1] / "data"
MINIMAL = (DATA / "minimal.yaml").read_text()
FAST = ["--no-sim", "--no-sensitivity", "--no-pdf"]
# MINIMAL's p_miss (corrected model, erratum E6): P(e > b_Y) for the fused error
# e ~ N(0, sigma_f^2), sigma_f^2 = w' Sigma w with w = (0.6, 0.4), sigmas (0.01, 0.02) m and
# correlation 0.5, b_Y = yellow - red = 0.07 m: z = 5.75, p_miss = 4.36e-9 < 0.01, a PASS.
MINIMAL_SIGMA_F = math.sqrt(0.6**2 * 0.01**2 + 0.4**2 * 0.02**2 + 2 * 0.6 * 0.4 * 0.5 * 0.01 * 0.02)
MINIMAL_P_MISS = float(norm.sf(0.07 / MINIMAL_SIGMA_F))


def errors(err: str) -> list[str]:
    """Standard error without the progress lines of a non-terminal run (docs/cli.md)."""
    return [line for line in err.splitlines() if not line.startswith("safetykit: ")]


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
    assert data["schema"] == "safetykit.assessment/3"
    assert data["simulation"] is None and data["sensitivity"] is None
    assert data["ranking"] is None and data["ranking_converged"] is None
    assert data["spec"]["sha256"] == __import__("hashlib").sha256(MINIMAL.encode()).hexdigest()
    (row,) = data["criteria"]
    assert row["metric"] == "p_miss" and row["source"] == "model" and row["kind"] == "max"
    assert row["value"] == pytest.approx(MINIMAL_P_MISS, rel=1e-6) and row["pass"] is True
    # The row passes but, without a simulation, no validation corroborates the model: it does
    # not count, so no row decides the criterion: exit 4 (docs/results.md, "Which rows count")
    assert row["counts_in_verdict"] is False and "not counted in the verdict" in row["note"]
    assert code == 4 and data["verdict"] == "inconclusive"
    assert "NaN" not in (tmp_path / "o" / "robot.json").read_text()


def test_failing_uncorroborated_model_row_is_inconclusive_exit_4(tmp_path, capsys):
    # The model row fails, but without a simulation no validation corroborates the model:
    # it keeps its status and does not count, so it cannot make the verdict fail either.
    spec = write(tmp_path, MINIMAL.replace("sigma: 0.01,", "sigma: 0.2,"))
    code, out, _ = run(capsys, "assess", str(spec), "--out", str(tmp_path), *FAST)
    data = json.loads((tmp_path / "robot.json").read_text())
    assert data["criteria"][0]["value"] > 0.01  # sigma_f of 0.12 m against b_Y = 0.07 m
    assert code == 4 and data["verdict"] == "inconclusive" and "FAIL" in out
    assert data["criteria"][0]["status"] == "fail" and data["criteria"][0]["pass"] is False
    assert data["criteria"][0]["counts_in_verdict"] is False


def test_failing_simulator_criterion_exits_1(tmp_path, capsys):
    # The robot cannot beat its cruise speed along the planned path, so its simulated time
    # overhead is above 0 in every episode: the lower bound violates max 0 and the row, which
    # counts (simulator rows are the evidence), fails the verdict.
    text = MINIMAL + "  - {metric: time_overhead, max: 0.0}\n"
    extra = ["--no-sensitivity", "--no-pdf", "--episodes", "8", "--workers", "1"]
    code, out, _ = run(capsys, "assess", str(write(tmp_path, text)), "--out", str(tmp_path), *extra)
    data = json.loads((tmp_path / "robot.json").read_text())
    sim = next(r for r in data["criteria"] if r["source"] == "simulation")
    assert sim["status"] == "fail" and sim["counts_in_verdict"] is True
    assert code == 1 and data["verdict"] == "fail" and "FAIL" in out


def test_no_sim_with_a_simulator_criterion_is_inconclusive_exit_4(tmp_path, capsys):
    # The model passes p_miss; success_rate needs the simulator, switched off: not evidence
    # of failure, so inconclusive (docs/cli.md: exit 4), with no episodes_needed to state.
    success = "  - {metric: success_rate, min: 0.9}\n"
    text = MINIMAL + success
    code, out, _ = run(capsys, "assess", str(write(tmp_path, text)), "--out", str(tmp_path), *FAST)
    data = json.loads((tmp_path / "robot.json").read_text())
    assert code == 4 and data["verdict"] == "inconclusive" and "INCONCLUSIVE" in out
    model, sim = data["criteria"]
    assert model["status"] == "pass" and model["pass"] is True
    assert sim["status"] == "inconclusive" and sim["pass"] is False
    assert sim["value"] is None and sim["episodes_needed"] is None


@pytest.mark.slow
def test_quick_khepera3_is_inconclusive_with_episodes_needed(tmp_path, capsys):
    # 200 episodes per mission (--quick) are too few to bound collisions below 2 per km on the
    # short missions: zero collisions over 0.6 km bound the rate at -ln(0.05) / 0.6 = 5 per km.
    # That is lack of evidence, not failure: exit 4, and each such row states the episodes a
    # fresh run needs to pass it with 80 % power at half the limit (docs/results.md).
    # The criteria are judged on the model and the simulation only (pipeline.run), so the
    # sensitivity stage, nearly all of a quick run's work, is switched off.
    argv = ["assess", "khepera3", "--quick", "--no-sensitivity", "--no-pdf"]
    code, out, _ = run(capsys, *argv, "--out", str(tmp_path))
    data = json.loads((tmp_path / "khepera3.json").read_text())
    rows = data["criteria"]
    failed = [r for r in rows if r["status"] == "fail"]
    assert code == 4 and data["verdict"] == "inconclusive", failed
    assert "INCONCLUSIVE" in out and "episodes needed" in out
    inconclusive = [r for r in rows if r["status"] == "inconclusive"]
    assert inconclusive and all(r["episodes_needed"] > 200 for r in inconclusive)
    assert all(r["pass"] == (r["status"] == "pass") for r in rows)
    for r in inconclusive:
        if r["metric"] == "collisions_per_km" and r["value"] == 0:
            # The rule of three on episodes: Clopper-Pearson of 0 colliding episodes in n.
            n, c, km = data["simulation"]["episodes"], r["confidence"], r["length_m"] / 1000
            assert r["bound"] == pytest.approx((1 - (1 - c) ** (1 / n)) / km)
            power = collision_power_at("max", r["limit"], c, r["limit"] / 2, r["length_m"], 1, 0)
            assert power(r["episodes_needed"]) >= 0.8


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


@pytest.mark.parametrize(
    ("criterion", "words"),
    [
        ("{metric: impact_speed_mps, min: 0.1}", "acceptance[1].min: impact_speed_mps takes max"),
        ("{metric: impact_speed_mps, max: 0.0}", "acceptance[1].max: impact_speed_mps max is a"),
        (
            "{metric: impact_speed_mps, max: 0.3, method: rare_event}",
            "acceptance[1].method: method rare_event estimates collision rates only",
        ),
        ("{metric: success_rate, min: 0.9, p_max: 0.01}", "acceptance[1].p_max: p_max is the"),
        ("{metric: impact_speed_mps}", "acceptance[1]: impact_speed_mps needs max"),
    ],
)
def test_impact_speed_criterion_errors_are_one_line_with_the_key_path(
    tmp_path, capsys, criterion, words
):
    # docs/results.md, "Impact speed": max only, a positive speed, crude evidence only;
    # p_max belongs to impact_speed_mps alone. The acceptance list is the file's last lines.
    spec = write(tmp_path, MINIMAL + f"  - {criterion}\n")
    line = len(MINIMAL.splitlines()) + 1
    code, out, err = run(capsys, "validate", str(spec))
    lines = err.strip().splitlines()
    assert code == 2 and not out
    assert len(lines) == 1 and lines[0].startswith(f"error: {spec}:{line}: "), lines
    assert words in lines[0]


def test_assess_judges_an_impact_speed_criterion_on_the_simulator(tmp_path, capsys):
    # MINIMAL's reactive controller never commands more than its 0.25 m/s cruise speed, so
    # no episode can enter the red zone faster than 0.3 m/s: k = 0, and 64 episodes bound
    # the probability of one at 1 - 0.05^(1/64) = 0.0457 <= p_max 0.05: pass (the
    # inconclusive and failing cases: tests/judge/test_criteria.py). The model has no impact
    # speed: a simulator row only, counted in the verdict.
    text = MINIMAL + "  - {metric: impact_speed_mps, max: 0.3, confidence: 0.95}\n"
    extra = ["--no-sensitivity", "--no-pdf", "--episodes", "64", "--workers", "1"]
    code, out, _ = run(capsys, "assess", str(write(tmp_path, text)), "--out", str(tmp_path), *extra)
    data = json.loads((tmp_path / "robot.json").read_text())
    (row,) = [r for r in data["criteria"] if r["metric"] == "impact_speed_mps"]
    impact = data["simulation"]["missions"][0]["impact_speed_mps"]
    assert row["source"] == "simulation" and row["counts_in_verdict"] is True
    assert row["value"] == (0.0 if impact is None else impact["max"]) <= 0.25 + 1e-12
    assert row["exceeding"] == 0 and row["p_max"] == 0.05
    assert row["exceedance_bound"] == pytest.approx(1 - 0.05 ** (1 / 64))
    assert row["status"] == "pass" and row["bound"] == row["value"]
    assert row["episodes_needed"] is None and "impact_speed_mps" in out


def test_a_bad_spec_among_several_stops_everything(tmp_path, capsys):
    good = write(tmp_path, MINIMAL, "good.yaml")
    bad = write(tmp_path, MINIMAL.replace("radius: 0.1", "radius: -1"), "bad.yaml")
    code, _, err = run(capsys, "assess", str(good), str(bad), "--out", str(tmp_path / "o"))
    assert code == 2 and "bad.yaml" in err
    assert not (tmp_path / "o").exists()


def test_missing_file_and_unknown_robot(capsys, tmp_path):
    code, _, err = run(capsys, "validate", str(tmp_path / "none.yaml"))
    assert code == 2 and err.startswith("error: ") and "no such spec file" in err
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


@pytest.mark.slow
def test_assess_writes_the_pdf_beside_the_json(tmp_path, capsys):
    spec = write(tmp_path, MINIMAL)
    code, out, _ = _pdf_run(capsys, spec, tmp_path / "o")
    pdf = (tmp_path / "o" / "robot.pdf").read_bytes()
    # MINIMAL passes its one criterion (p_miss 4.4e-9 against 0.01, MINIMAL_P_MISS), but the
    # model row does not count without a simulation to validate it: inconclusive, exit 4.
    assert pdf.startswith(b"%PDF-") and code == 4
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["robot.json", "robot.pdf"]


@pytest.mark.slow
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


@pytest.mark.slow
def test_failing_write_replaces_nothing(tmp_path, capsys, monkeypatch):
    from safetykit.results import io as results_io

    spec = write(tmp_path, MINIMAL)
    out_dir = tmp_path / "o"
    out_dir.mkdir()
    (out_dir / "robot.pdf").write_bytes(b"old pdf")
    (out_dir / "robot.json").write_text("old json")
    real = results_io._write_staged

    def disk_full_on_the_pdf(path, payload):  # the JSON stages, then the disk "fills up"
        if path.name == "robot.pdf":
            raise OSError(28, "No space left on device", str(path))
        real(path, payload)

    monkeypatch.setattr(results_io, "_write_staged", disk_full_on_the_pdf)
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


@pytest.mark.slow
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


# ---------------------------------------------------------------------- bad option values
def one_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    return lines[0]


def test_a_trillion_episodes_is_refused_by_the_budget(tmp_path, capsys):
    argv = ["assess", "khepera3", "--episodes", str(10**12), "--no-sensitivity", "--no-pdf"]
    start = time.perf_counter()
    code, _, err = run(capsys, *argv, "--out", str(tmp_path / "o"))
    line = one_error(err)
    assert code == 2 and "robot-steps" in line and "--max-robot-steps" in line
    assert time.perf_counter() - start < 60  # refused before the simulator starts
    assert not (tmp_path / "o").exists()


def test_max_robot_steps_reaches_the_budget_check(tmp_path, capsys):
    spec = write(tmp_path, MINIMAL)
    out = ["--out", str(tmp_path / "o")]
    argv = ["assess", str(spec), "--episodes", "8", "--no-sensitivity", "--no-pdf", *out]
    code, _, err = run(capsys, *argv, "--max-robot-steps", "1")
    assert code == 2 and "the limit is 1" in one_error(err) and not (tmp_path / "o").exists()
    code, _, err = run(
        capsys,
        "sensitivity",
        str(spec),
        "--target",
        "sim",
        "--samples",
        "4",
        "--max-robot-steps",
        "1",
        *out,
    )
    assert code == 2 and "the limit is 1" in one_error(err) and not (tmp_path / "o").exists()


def test_sensitivity_samples_two_to_the_40_is_refused(tmp_path, capsys):
    argv = ["sensitivity", "khepera3", "--samples", str(2**40), "--out", str(tmp_path / "o")]
    code, _, err = run(capsys, *argv)
    assert code == 2 and "memory" in one_error(err) and "--samples" in err
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("address", ["not a url", "", "tcp://", "127.0.0.1:8786"])
def test_scheduler_values_that_are_no_address_are_usage_errors(tmp_path, capsys, address):
    argv = ["assess", "khepera3", "--quick", "--no-pdf", "--scheduler", address]
    code, _, err = run(capsys, *argv, "--out", str(tmp_path / "o"))
    assert code == 2 and "is not a Dask scheduler address" in one_error(err)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize(
    "command", [["reproduce", "--quick"], ["sensitivity", "khepera3", "--target", "sim"]]
)
def test_every_campaign_command_checks_its_scheduler_before_any_work(tmp_path, capsys, command):
    # docs/cli.md: the same --scheduler check as assess, one error line, exit 2, no folder.
    code, _, err = run(capsys, *command, "--scheduler", "nonsense", "--out", str(tmp_path / "o"))
    assert code == 2 and "is not a Dask scheduler address" in one_error(err)
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_a_scheduler_nothing_answers_on_is_exit_2_after_the_connect_timeout(tmp_path, capsys):
    from safetykit.sim.parallel import CONNECT_TIMEOUT_S

    argv = ["assess", "khepera3", "--quick", "--no-pdf", "--scheduler", "tcp://127.0.0.1:1"]
    start = time.perf_counter()
    code, _, err = run(capsys, *argv, "--out", str(tmp_path / "o"))
    assert code == 2 and "tcp://127.0.0.1:1" in one_error(err)
    assert time.perf_counter() - start < CONNECT_TIMEOUT_S + 20  # not dask's default 30 s
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
@pytest.mark.parametrize(("sigma", "expected"), [("0.01", 4), ("0.2", 4)])
def test_a_closed_stdout_keeps_the_verdicts_exit_code(tmp_path, sigma, expected):
    # `safetykit assess ... | head -1`: the reader goes away; the verdict's code stands. With
    # --no-sim the p_miss row (passing at 0.01, failing at 0.2) does not count: inconclusive.
    spec = write(tmp_path, MINIMAL.replace("sigma: 0.01,", f"sigma: {sigma},"))
    exe = Path(sys.executable).with_name("safetykit")
    argv = [str(exe), "assess", str(spec), *FAST, "--out", str(tmp_path / "o")]
    child = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert child.stdout is not None and child.stderr is not None
    child.stdout.close()  # before the child prints anything
    err = child.stderr.read().decode()
    assert child.wait(timeout=120) == expected and errors(err) == []
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["robot.json"]


# ---------------------------------------------------------------------- spec text, literally
ESCAPES = "Bad\\e]0;pwned\\a\\e[2J\\e[31mred\\u202egnp.exe :warning:"


@pytest.mark.parametrize("command", ["validate", "assess", "sensitivity"])
def test_rich_markup_in_a_name_is_shown_as_typed(tmp_path, capsys, command):
    spec = write(tmp_path, MINIMAL.replace("name: Test robot", 'name: "R [/bold]"'))
    extra = {
        "validate": [],
        "assess": [*FAST, "--out", str(tmp_path / "o")],
        "sensitivity": ["--samples", "16"],
    }[command]
    code, out, err = run(capsys, command, str(spec), *extra)
    # assess --no-sim: the model row does not count, so inconclusive (exit 4)
    assert code == (4 if command == "assess" else 0) and errors(err) == [] and "R [/bold]" in out


def test_a_name_cannot_hide_the_verdict(tmp_path, capsys):
    text = MINIMAL.replace("sigma: 0.01,", "sigma: 0.2,")
    spec = write(
        tmp_path, text.replace("name: Test robot", 'name: "Robot: PASS[conceal black on black]"')
    )
    code, out, _ = run(capsys, "assess", str(spec), *FAST, "--out", str(tmp_path / "o"))
    # --no-sim: the failing model row does not count, so the verdict is inconclusive (exit 4)
    assert code == 4 and "Robot: PASS[conceal black on black]: INCONCLUSIVE" in out


def test_the_console_says_which_rows_do_not_count_and_why(tmp_path, capsys):
    # docs/cli.md, "What the console shows": --no-sim leaves every model row uncounted (no
    # validation), marked *, and each criterion without a counting row is named with why.
    spec = write(tmp_path, MINIMAL)
    code, out, _ = run(capsys, "assess", str(spec), *FAST, "--out", str(tmp_path / "o"))
    flat = " ".join(out.split())
    assert code == 4 and "pass *" in flat
    assert "* not counted in the verdict" in flat
    assert "no counting row judges p_miss max 0.01 on mission 0, so the verdict cannot be pass" in (
        flat
    )


@pytest.mark.parametrize("command", ["validate", "assess", "sensitivity"])
def test_terminal_escapes_in_names_are_shown_as_escapes(tmp_path, capsys, command):
    text = MINIMAL.replace("name: Test robot", f'name: "{ESCAPES}"')
    spec = write(tmp_path, text.replace("  - name: front", '  - name: "fr\\e[1mont\\nx"'))
    extra = {
        "validate": [],
        "assess": [*FAST, "--out", str(tmp_path / "o")],
        "sensitivity": ["--samples", "16"],
    }[command]
    code, out, err = run(capsys, command, str(spec), *extra)
    # assess --no-sim: the model row does not count, so inconclusive (exit 4)
    assert code == (4 if command == "assess" else 0) and errors(err) == []
    assert "\x1b" not in out and "\x07" not in out and "\u202e" not in out
    assert r"Bad\x1b]0;pwned\x07\x1b[2J\x1b[31mred\u202egnp.exe :warning:" in out
    if command == "sensitivity":
        assert r"fr\x1b[1mont\nx" in out  # a sensor name, in the factor and ranking tables


def test_an_error_line_quoting_the_spec_shows_escapes_on_one_line(tmp_path, capsys):
    spec = write(tmp_path, MINIMAL + '"evil\\e[2J\\nkey": 1\n')
    code, _, err = run(capsys, "validate", str(spec))
    line = one_error(err)
    assert code == 2 and "\x1b" not in err and r"evil\x1b[2J\nkey" in line


# ---------------------------------------------------------------------- tables
def _verdict_output(width: int, values: list[float]) -> str:
    from rich.console import Console

    from safetykit.cli.actions import print_verdicts
    from safetykit.pipeline import Options
    from safetykit.pipeline import run as run_pipeline
    from safetykit.spec import load_spec

    assessment = run_pipeline(
        load_spec(DATA / "minimal.yaml"), Options(simulate=False, sensitivity=False)
    )
    (row,) = assessment.criteria
    rows = tuple(dataclasses.replace(row, value=v, bound=v * 1.5) for v in values)
    assessment = dataclasses.replace(assessment, criteria=rows)
    buffer = io.StringIO()
    console = Console(file=buffer, width=width, markup=False, emoji=False, highlight=False)
    print_verdicts(console, [assessment], [])
    return buffer.getvalue()


@pytest.mark.parametrize("width", [20, 40, 60, 120])
def test_the_verdict_table_never_cuts_a_number(width):
    out = _verdict_output(width, [8.341e-266, 1.23456e-5, -0.0123456, 12345.678])
    assert "…" not in out
    for number in ("1.235e-05", "1.852e-05", "-0.01235", "-0.01852", "1.235e+04", "1.852e+04"):
        assert any(number in line for line in out.splitlines()), (number, out)


def test_numbers_below_the_display_floor_print_as_0():
    # 8.341e-266 underflows no criterion: below DISPLAY_FLOOR it prints as 0, the limit (a
    # spec's own number) stays as written.
    from safetykit.report.text import DISPLAY_FLOOR

    out = _verdict_output(120, [8.341e-266])
    row = next(line for line in out.splitlines() if "p_miss" in line)
    cells = [c.strip() for c in row.split("│")[1:-1]]
    assert cells[3:6] == ["max 0.01", "0", "0"] and DISPLAY_FLOOR > 8.341e-266 * 1.5
    assert "e-266" not in out


@pytest.mark.slow
def test_a_failed_final_write_keeps_the_checkpoints_for_resume(tmp_path, capsys, monkeypatch):
    # docs/campaigns.md: the results cannot be written (a full disk): the earlier results
    # stay, and so do the finished chunks, which a --resume reads back instead of running.
    from safetykit.results import io as results_io

    spec = write(tmp_path, MINIMAL)
    out_dir = tmp_path / "o"
    out_dir.mkdir()
    (out_dir / "robot.json").write_text("old json")
    args = ["assess", str(spec), "--out", str(out_dir), "--quick", "--no-pdf", "--workers", "1"]

    def disk_full(path, payload):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(results_io, "_write_staged", disk_full)
    assert main(args) == 2
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "No space left on device" in errors[0]
    assert (out_dir / "robot.json").read_text() == "old json"
    found = re.search(r"([\d,]+) finished chunks kept in", err)
    assert found and int(found.group(1).replace(",", "")) > 0
    kept = int(found.group(1).replace(",", ""))
    monkeypatch.undo()
    code = main([*args, "--resume"])
    assert code in (0, 1, 4)
    assert f"resuming from the {kept:,} finished chunks" in capsys.readouterr().err
    assert json.loads((out_dir / "robot.json").read_text())["spec"]["name"]
    assert not (out_dir / "robot.run").exists()
