"""Interrupting a run (docs/cli.md, "Interrupting a run"; safetykit/cli/interrupt.py).

Probes on a real process pool and a real Dask LocalCluster: SIGINT or SIGTERM while chunks
run stops the command within 5 s with one line and exit 130 or 143 (docs/cli.md), writes
nothing (no output folder, no temporary file) and leaves no process behind; two Ctrl-C in a
row do not deadlock; workers die with a parent that is killed outright. The PDF renderer,
the in-process simulator and the publishing step are interrupted in-process.

The time bound is 5 s from the signal to the exit (docs/cli.md: the cleanup is cut off after
4 s), plus :data:`SLACK` for two shared cores; processes are found through /proc (Linux), by
the run's process group.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager, suppress
from pathlib import Path

import pytest

from safetykit.cli import main

pytestmark = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")

DATA = Path(__file__).resolve().parents[1] / "data"
EXE = Path(sys.executable).with_name("safetykit")
STOP_S = 5.0  # from the signal to the exit: docs/cli.md's 4 s cleanup cap plus 1 s
SLACK = 2.0  # scheduling on two shared cores
# About 20 s of simulation on 2 workers (3 missions x 20,000 episodes of the Khepera III).
LONG_RUN = [
    "assess",
    "khepera3",
    "--workers",
    "2",
    "--episodes",
    "20000",
    "--no-sensitivity",
    "--no-pdf",
]


def errors(err: str) -> list[str]:
    """Standard error without the progress lines of a non-terminal run (docs/cli.md)."""
    return [line for line in err.splitlines() if not line.startswith("safetykit: ")]


def _stat(pid: str) -> tuple[str, int, int] | None:
    """(state, parent pid, process group) of a process, from /proc/<pid>/stat."""
    try:
        with open(f"/proc/{pid}/stat") as handle:
            fields = handle.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return fields[0], int(fields[1]), int(fields[2])


def _alive(*, parent: int | None = None, group: int | None = None) -> list[int]:
    """Live (not zombie) processes with this parent or in this process group."""
    found = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        info = _stat(pid)
        if info and info[0] != "Z" and (info[1] == parent or info[2] == group):
            found.append(int(pid))
    return found


def _wait_for(condition, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out waiting for {what}")
        time.sleep(0.05)


@contextmanager
def _cli(tmp_path: Path, *argv: str) -> Iterator[subprocess.Popen[bytes]]:
    """The CLI in its own session (its pid is its process group), its temp files in tmp/;
    whatever happens in the test, nothing of it outlives the block."""
    for name in ("cwd", "tmp"):
        (tmp_path / name).mkdir(exist_ok=True)
    env = {**os.environ, "TMPDIR": str(tmp_path / "tmp")}
    child = subprocess.Popen(
        [str(EXE), *argv, "--out", str(tmp_path / "cwd" / "out")],
        cwd=tmp_path / "cwd",
        env=env,
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    try:
        yield child
    finally:
        if child.poll() is None or _alive(group=child.pid):
            with suppress(ProcessLookupError):
                os.killpg(child.pid, signal.SIGKILL)
            child.communicate()


def _stop(
    child: subprocess.Popen[bytes], signals: list[tuple[float, int]], *, group: bool = False
) -> tuple[float, str]:
    """Send ``(delay, signal)`` in turn, to the process or (as a terminal's Ctrl-C does) its
    whole process group; the seconds from the first signal to the exit."""
    start = time.monotonic()
    for delay, signum in signals:
        time.sleep(delay)
        with suppress(ProcessLookupError):  # the group may be gone by the second one
            if group:
                os.killpg(child.pid, signum)
            else:
                os.kill(child.pid, signum)  # an exited but unreaped child ignores it
    _, err = child.communicate(timeout=STOP_S + SLACK + 30)
    return time.monotonic() - start, err.decode()


def _assert_clean(tmp_path: Path, child: subprocess.Popen[bytes]) -> None:
    """Nothing written (no output folder, no temporary file) and no process left."""
    assert sorted(os.listdir(tmp_path / "cwd")) == []
    assert sorted(os.listdir(tmp_path / "tmp")) == []
    _wait_for(lambda: not _alive(group=child.pid), 3.0, "the run's processes to end")


def _running_workers(child: subprocess.Popen[bytes], count: int) -> None:
    """Wait until ``count`` pool workers are busy (so chunks are queued and running)."""

    def started() -> bool:
        if child.poll() is not None:
            raise AssertionError(f"the run ended first: {child.returncode}")
        return len(_alive(parent=child.pid)) >= count

    _wait_for(started, 90.0, "the worker processes")
    time.sleep(1.0)


# ----------------------------------------------------------------------------- local pool
@pytest.mark.slow
@pytest.mark.parametrize(
    ("signum", "code", "group"),
    [(signal.SIGINT, 130, True), (signal.SIGTERM, 143, False), (signal.SIGTERM, 143, True)],
    ids=["ctrl-c to the group", "kill", "kill the group"],
)
def test_a_signal_stops_the_process_pool_cleanly(tmp_path, signum, code, group):
    with _cli(tmp_path, *LONG_RUN) as child:
        _running_workers(child, 2)
        elapsed, err = _stop(child, [(0.0, signum)], group=group)
        assert child.returncode == code and elapsed < STOP_S + SLACK
        name = signal.Signals(signum).name
        assert errors(err) == [f"error: interrupted by {name}: stopped, no results written"]
        _assert_clean(tmp_path, child)


@pytest.mark.slow
@pytest.mark.parametrize("gap", [0.05, 1.0])
def test_two_interrupts_in_a_row_do_not_deadlock(tmp_path, gap):
    # The second Ctrl-C lands during the cleanup of the first (0.05 s) or after it (1 s).
    with _cli(tmp_path, *LONG_RUN) as child:
        _running_workers(child, 2)
        elapsed, err = _stop(child, [(0.0, signal.SIGINT), (gap, signal.SIGINT)], group=True)
        assert child.returncode == 130 and elapsed < STOP_S + SLACK + gap
        lines = errors(err)
        assert len(lines) == 1 and lines[0].startswith("error: interrupted by SIGINT")
        _assert_clean(tmp_path, child)


@pytest.mark.slow
def test_workers_die_with_a_parent_killed_outright(tmp_path):
    # SIGKILL leaves the parent no cleanup: PR_SET_PDEATHSIG (and the watchdog) end the workers.
    with _cli(tmp_path, *LONG_RUN) as child:
        _running_workers(child, 2)
        _stop(child, [(0.0, signal.SIGKILL)])
        assert child.returncode == -signal.SIGKILL
        _wait_for(lambda: not _alive(group=child.pid), STOP_S, "orphaned workers to end")


# ----------------------------------------------------------------------------- Dask
@pytest.mark.slow
def test_an_interrupt_cancels_the_dask_futures(tmp_path):
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None
    )
    client = distributed.Client(cluster)
    try:

        def tasks() -> int:
            return client.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks))

        argv = [*LONG_RUN[:2], "--scheduler", cluster.scheduler_address, *LONG_RUN[4:]]
        with _cli(tmp_path, *argv) as child:
            _wait_for(lambda: tasks() > 0, 90.0, "chunks on the scheduler")
            time.sleep(0.5)
            elapsed, err = _stop(child, [(0.0, signal.SIGINT)], group=True)
            assert child.returncode == 130 and elapsed < STOP_S + SLACK
            assert errors(err) == ["error: interrupted by SIGINT: stopped, no results written"]
            _assert_clean(tmp_path, child)
        _wait_for(lambda: tasks() == 0, 10.0, "the scheduler to forget the cancelled chunks")
    finally:
        client.close()
        cluster.close()


# ----------------------------------------------------------------------------- in-process
def _write_spec(tmp_path: Path) -> Path:
    spec = tmp_path / "robot.yaml"
    spec.write_text((DATA / "minimal.yaml").read_text())
    return spec


def _raise_signal(signum: int):
    def handler(*args, **kwargs):
        os.kill(os.getpid(), signum)
        time.sleep(30)  # never reached: the handler raises at once
        raise AssertionError("the signal did not interrupt")

    return handler


@pytest.mark.slow
def test_an_interrupt_while_the_pdf_renders(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr("safetykit.cli.actions.render_pdf", _raise_signal(signal.SIGINT))
    spec = _write_spec(tmp_path)
    before = signal.getsignal(signal.SIGINT)  # pytest's, or what an earlier test left
    start = time.monotonic()
    code = main(["assess", str(spec), "--no-sim", "--no-sensitivity", "--out", str(tmp_path / "o")])
    out, err = capsys.readouterr()
    assert code == 130 and time.monotonic() - start < 25  # the run itself, and no 30 s sleep
    assert errors(err) == ["error: interrupted by SIGINT: stopped, no results written"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["robot.yaml"]
    assert signal.getsignal(signal.SIGINT) is before  # the caller's handler is back


def test_sigterm_in_the_in_process_simulator(tmp_path, capsys, monkeypatch):
    from safetykit.sim import parallel

    real, calls = parallel.run_chunk, []

    def third_chunk_is_interrupted(task):
        calls.append(task)
        if len(calls) == 3:
            _raise_signal(signal.SIGTERM)()
        return real(task)

    monkeypatch.setattr(parallel, "run_chunk", third_chunk_is_interrupted)
    spec = _write_spec(tmp_path)
    code = main(
        [
            "assess",
            str(spec),
            "--workers",
            "1",
            "--episodes",
            "2000",
            "--no-sensitivity",
            "--no-pdf",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    _, err = capsys.readouterr()
    assert code == 143 and len(calls) == 3
    assert errors(err) == ["error: interrupted by SIGTERM: stopped, no results written"]
    # The two chunks that finished are kept for --resume (docs/campaigns.md), nothing else.
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["robot.run"]
    assert "2 finished chunks kept in" in err


def test_a_signal_while_publishing_lets_the_run_finish(tmp_path, capsys, monkeypatch):
    # Past the commit point stopping would leave less, not more: the set is published whole
    # and the verdict's exit code stands.
    from safetykit.results import io

    real = io._fsync_folder

    def fsync_then_signal(folder):
        real(folder)
        os.kill(os.getpid(), signal.SIGINT)

    monkeypatch.setattr(io, "_fsync_folder", fsync_then_signal)
    spec = _write_spec(tmp_path)
    code = main(
        [
            "assess",
            str(spec),
            "--no-sim",
            "--no-sensitivity",
            "--no-pdf",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    out, err = capsys.readouterr()
    # MINIMAL's model row does not count without a simulation: inconclusive (test_cli.py)
    assert code == 4 and errors(err) == [] and "wrote" in out
    assert sorted(p.name for p in (tmp_path / "o").iterdir()) == ["robot.json"]
