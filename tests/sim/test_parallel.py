"""The Dask scheduler check has one deadline whatever the peer does (docs/cli.md, "Running on
a Dask cluster"): a real scheduler answers with its worker count; a silent peer, an HTTP
server and a peer sending other bytes are each one OptionError before the deadline. A local
worker that dies is replaced and its chunks rerun (docs/cli.md, "Worker loss")."""

from __future__ import annotations

import http.server
import os
import signal
import socket
import struct
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np
import pytest

from safetykit import load_spec
from safetykit.errors import OptionError, WorkerError
from safetykit.sim import parallel
from safetykit.sim.batch import ChunkTask
from safetykit.sim.compiled import run_chunk
from safetykit.sim.parallel import check_scheduler, run_tasks
from safetykit.sim.params import params_from_spec

TIMEOUT_S = 1.0
"""The check's deadline in these tests [s]."""
SLACK_S = 3.0
"""Time beyond the deadline the check may take to give up: thread start-up and the error's
formatting, never another connect attempt (dask's own default is 30 s)."""


@contextmanager
def peer(behaviour: Callable[[socket.socket], None]) -> Iterator[str]:
    """A TCP server on a free local port whose every accepted connection gets ``behaviour``;
    yields its ``tcp://`` address."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()
    stop = threading.Event()
    conns: list[socket.socket] = []

    def serve() -> None:
        server.settimeout(0.1)
        while not stop.is_set():
            try:
                conn, _ = server.accept()
            except TimeoutError:
                continue
            conns.append(conn)
            behaviour(conn)

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    try:
        yield f"tcp://127.0.0.1:{server.getsockname()[1]}"
    finally:
        stop.set()
        thread.join(2)
        for conn in conns:
            conn.close()
        server.close()


def refused_quickly(address: str, match: str) -> float:
    start = time.monotonic()
    with pytest.raises(OptionError, match=match):
        check_scheduler(address, timeout=TIMEOUT_S)
    return time.monotonic() - start


def test_a_peer_that_accepts_and_never_answers_meets_the_deadline():
    with peer(lambda conn: None) as address:
        took = refused_quickly(address, "no Dask scheduler answered")
    assert TIMEOUT_S * 0.9 <= took < TIMEOUT_S + SLACK_S


def test_a_peer_that_announces_a_huge_message_is_not_dask():
    # An HTTP status line read as Dask's 8-byte length is about 5e18 bytes: the check reads
    # only the header and refuses it, it never allocates what the bytes announce.
    with peer(lambda conn: conn.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n")) as address:
        took = refused_quickly(address, "does not speak the Dask protocol")
    assert took < SLACK_S


def test_a_plausible_header_then_silence_meets_the_deadline():
    header = struct.pack("Q", 64) + struct.pack("QQ", 1, 48)[:12]  # 4 bytes short
    with peer(lambda conn: conn.sendall(header)) as address:
        took = refused_quickly(address, "no Dask scheduler answered")
    assert took < TIMEOUT_S + SLACK_S


def test_an_http_server_waits_for_a_request_and_meets_the_deadline():
    server = http.server.HTTPServer(("127.0.0.1", 0), http.server.BaseHTTPRequestHandler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    try:
        took = refused_quickly(f"tcp://127.0.0.1:{server.server_port}", "no Dask scheduler")
    finally:
        server.shutdown()
        server.server_close()
    assert took < TIMEOUT_S + SLACK_S


def test_a_real_scheduler_passes_the_probe_and_reports_its_threads():
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, protocol="tcp", dashboard_address=None
    ) as cluster:
        assert cluster.scheduler_address.startswith("tcp://")
        assert check_scheduler(cluster.scheduler_address, timeout=10) == 2


# ----------------------------------------------------------------------------- worker loss
#: The chunk index a worker dies on, and a marker file: with a path, the worker dies only
#: while the file does not exist yet (it creates it first); without, every time. Set before
#: the pool forks, so the workers inherit them.
DOOMED: dict[str, object] = {"chunk": None, "once": None}


def dying_run_chunk(task):
    """``run_chunk``, except that the worker running the doomed chunk kills itself."""
    if task.seed == DOOMED["chunk"]:
        once = DOOMED["once"]
        if once is None or not once.exists():  # type: ignore[union-attr]
            if once is not None:
                once.touch()  # type: ignore[union-attr]
            os.kill(os.getpid(), signal.SIGKILL)
    return run_chunk(task)


@pytest.fixture()
def chunks():
    """Six two-episode chunks of the Khepera III's first mission, seeds 0-5."""
    params = params_from_spec(load_spec("khepera3"))
    return [ChunkTask(params, 0, seed, np.arange(2), None) for seed in range(6)]


def test_a_killed_worker_is_replaced_and_the_results_do_not_change(chunks, monkeypatch, tmp_path):
    # docs/cli.md, "Worker loss": the chunks a dead worker broke the pool for are rerun on
    # a fresh pool; each chunk's result depends only on its task, so they equal a
    # sequential run, and progress counts every episode once.
    sequential = run_tasks(chunks, workers=1)
    monkeypatch.setattr(parallel, "run_chunk", dying_run_chunk)
    monkeypatch.setitem(DOOMED, "chunk", 2)
    monkeypatch.setitem(DOOMED, "once", tmp_path / "died")
    done: list[int] = []
    rerun = run_tasks(chunks, workers=2, progress=done.append)
    assert (tmp_path / "died").exists()  # the worker did die once
    assert sum(done) == sum(len(c.episodes) for c in chunks)
    for a, b in zip(sequential, rerun, strict=True):
        for name in ("steps", "collisions", "success"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))


def test_a_chunk_that_always_kills_its_worker_ends_the_run_naming_it(chunks, monkeypatch):
    monkeypatch.setattr(parallel, "run_chunk", dying_run_chunk)
    monkeypatch.setitem(DOOMED, "chunk", 4)
    monkeypatch.setitem(DOOMED, "once", None)
    with pytest.raises(WorkerError) as caught:
        run_tasks(chunks, workers=2)
    message = str(caught.value)
    assert f"died {parallel.MAX_ATTEMPTS} times" in message
    # How the workers ended, when the pool still knows it (under some schedulers the table
    # of its processes is gone by then and the message says so).
    assert "killed by signal SIGKILL" in message or "ended abruptly" in message
    assert "mission 0, episodes 0-1" in message


@pytest.mark.slow
def test_a_dask_worker_killed_mid_campaign_leaves_the_results_unchanged():
    # docs/campaigns.md, "What is retried": the scheduler reruns a lost worker's chunks on
    # the other (and on the worker the nanny restarts); each chunk's result depends only on
    # its task, so the campaign equals a sequential run.
    distributed = pytest.importorskip("dask.distributed")
    params = params_from_spec(load_spec("khepera3"))
    tasks = [ChunkTask(params, 0, 11, np.arange(8 * i, 8 * i + 8), None) for i in range(12)]
    sequential = run_tasks(tasks, workers=1)
    with (
        distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            protocol="tcp",
            dashboard_address=None,
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        pids = sorted(client.run(os.getpid).values())
        assert len(pids) == 2
        done: list[int] = []

        def kill_one(episodes: int) -> None:  # after the first chunk comes back
            if not done:
                os.kill(pids[0], signal.SIGKILL)
            done.append(episodes)

        on_dask = run_tasks(tasks, 2, cluster.scheduler_address, progress=kill_one)
        assert sum(done) == 96 and done[0] < 96  # killed with 11 of 12 chunks to come
    for a, b in zip(sequential, on_dask, strict=True):
        for name in ("steps", "collisions", "contacts", "success", "travelled", "min_clearance"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
