"""Checkpoints and --resume end to end (docs/campaigns.md): a run stopped by a signal at any
stage, or losing a worker, ends with the JSON of the undisturbed run with the same seed.
Source of truth: the reproducibility contract (docs/cli.md, "Reproducibility"): same spec,
seed and options give the same JSON apart from ``run``, ``simulation.wall_s`` and
``simulation.workers``."""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
SPEC = ROOT / "tests" / "data" / "minimal.yaml"
# Long enough stages on two cores (about 1-3 s each) that a signal sent on a progress line
# lands inside the stage named.
ARGS = ["--quick", "--episodes", "2000", "--seed", "5", "--no-pdf", "--workers", "2"]
COMMAND = [str(Path(sys.executable).with_name("safetykit"))]

pytestmark = pytest.mark.slow


def comparable(path: Path) -> dict:
    """The results file without what the contract lets differ between runs."""
    data = json.loads(path.read_text())
    data.pop("run")
    simulation = data.get("simulation") or {}
    simulation.pop("wall_s", None)
    simulation.pop("workers", None)
    return data


def assess(spec: Path, out: Path, *extra: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [*COMMAND, "assess", str(spec), "--out", str(out), *ARGS, *extra],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )


def children(pid: int) -> list[int]:
    """The pids of a process's children (Linux /proc)."""
    found = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        found += [int(p) for p in text]
    return found


def stop_on(spec: Path, out: Path, pattern: str, act) -> tuple[int, str]:
    """Start an assessment, call ``act(process)`` once a standard-error line matches
    ``pattern``, and return its exit code and standard error."""
    process = subprocess.Popen(
        [*COMMAND, "assess", str(spec), "--out", str(out), *ARGS],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
        cwd=ROOT,
    )
    lines = []
    assert process.stderr is not None
    for line in process.stderr:
        lines.append(line)
        if re.search(pattern, line):
            act(process)
            break
    lines += process.stderr.readlines()
    return process.wait(timeout=120), "".join(lines)


@pytest.fixture(scope="module")
def undisturbed(tmp_path_factory) -> tuple[dict, int]:
    out = tmp_path_factory.mktemp("undisturbed")
    done = assess(SPEC, out)
    assert done.returncode in (0, 1, 4), done.stderr
    assert not (out / "minimal.run").exists()  # removed once the results are written
    return comparable(out / "minimal.json"), done.returncode


@pytest.mark.parametrize(
    "stage",
    [r"simulation \d+%", r"sensitivity 5\d%", r"perfect sensing \d+%"],
    ids=["simulation", "sensitivity", "perfect-sensing"],
)
def test_a_run_interrupted_at_a_stage_resumes_to_the_undisturbed_json(undisturbed, tmp_path, stage):
    expected, code = undisturbed
    interrupted, err = stop_on(SPEC, tmp_path, stage, lambda p: p.send_signal(signal.SIGINT))
    assert interrupted == 128 + signal.SIGINT, err
    assert "error: interrupted by SIGINT" in err
    kept = re.search(r"safetykit: ([\d,]+) finished chunks kept in (\S+);", err)
    assert kept and int(kept.group(1).replace(",", "")) > 0, err
    assert not (tmp_path / "minimal.json").exists()
    resumed = assess(SPEC, tmp_path, "--resume")
    assert resumed.returncode == code, resumed.stderr
    assert re.search(r"resuming from the [\d,]+ finished chunks", resumed.stderr)
    assert comparable(tmp_path / "minimal.json") == expected
    assert not (tmp_path / "minimal.run").exists()


def test_resuming_with_an_edited_spec_is_refused_and_keeps_the_checkpoints(tmp_path):
    spec = tmp_path / "minimal.yaml"
    shutil.copy(SPEC, spec)
    code, err = stop_on(spec, tmp_path, r"sensitivity 25%", lambda p: p.send_signal(signal.SIGINT))
    assert code == 128 + signal.SIGINT, err
    spec.write_text(spec.read_text().replace("sigma: 0.02", "sigma: 0.03"))
    refused = assess(spec, tmp_path, "--resume")
    errors = [line for line in refused.stderr.splitlines() if line.startswith("error:")]
    assert refused.returncode == 2 and len(errors) == 1, refused.stderr
    assert "cannot resume" in errors[0] and "spec_sha256" in errors[0]
    assert "Traceback" not in refused.stderr
    again = assess(spec, tmp_path)  # without --resume an unfinished run is not discarded
    assert again.returncode == 2 and "unfinished run" in again.stderr
    assert any((tmp_path / "minimal.run" / "units").glob("*.parquet"))


def test_a_worker_killed_mid_run_changes_nothing(undisturbed, tmp_path):
    expected, code = undisturbed

    def kill_a_worker(process):
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline:
            workers = children(process.pid)
            if workers:
                os.kill(workers[0], signal.SIGKILL)
                return
            time.sleep(0.05)
        raise AssertionError("no worker process to kill")

    finished, err = stop_on(SPEC, tmp_path, r"sensitivity 25%", kill_a_worker)
    assert finished == code, err
    assert comparable(tmp_path / "minimal.json") == expected


@pytest.fixture()
def small_disk(tmp_path):
    """A 160 KiB tmpfs at ``tmp_path / "disk"`` (root and a kernel that allows it, else the
    test is skipped); yields its path and a function that grows it."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if not sys.platform.startswith("linux") or os.geteuid() != 0:
        pytest.skip("mounting a tmpfs needs root on Linux")
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=160k", "tmpfs", str(disk)], capture_output=True
    )
    if mounted.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.decode().strip()}")

    def grow() -> None:
        subprocess.run(["mount", "-o", "remount,size=64m", str(disk)], check=True)

    try:
        yield disk, grow
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def test_a_full_disk_keeps_the_earlier_results_and_the_finished_checkpoints(
    undisturbed, small_disk
):
    # The run's checkpoints (about 0.4 MB) outgrow the 160 KiB disk part way through.
    expected, code = undisturbed
    disk, grow = small_disk
    (disk / "minimal.json").write_text("earlier results")
    full = assess(SPEC, disk)
    errors = [line for line in full.stderr.splitlines() if line.startswith("error:")]
    assert full.returncode == 2 and len(errors) == 1, full.stderr
    assert "cannot write a checkpoint" in errors[0] and "No space left on device" in errors[0]
    assert "Traceback" not in full.stderr
    assert (disk / "minimal.json").read_text() == "earlier results"
    units = sorted((disk / "minimal.run" / "units").iterdir())
    assert units and all(u.suffix == ".parquet" for u in units)  # no torn temporary left
    kept = re.search(r"the ([\d,]+) finished chunks kept there are intact", errors[0])
    assert kept and int(kept.group(1).replace(",", "")) > 0
    grow()
    resumed = assess(SPEC, disk, "--resume")
    assert resumed.returncode == code, resumed.stderr
    assert f"resuming from the {kept.group(1)} finished chunks" in resumed.stderr
    assert comparable(disk / "minimal.json") == expected
