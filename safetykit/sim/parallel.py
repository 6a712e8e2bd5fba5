"""Running chunks of episodes: in-process, on local cores, or on a Dask cluster.

A chunk (:class:`~safetykit.sim.batch.ChunkTask`) is a plain picklable task and its result
depends only on its episodes, so where it runs changes nothing but the wall time. Locally the
chunks go to a :class:`concurrent.futures.ProcessPoolExecutor` (``workers=None`` uses every
core, ``workers=1`` runs in this process); with ``scheduler="tcp://host:port"`` they go to an
existing Dask distributed cluster (the optional ``dist`` extra, imported only then).

Interruption (docs/cli.md, "Interrupting a run"): at most :data:`LOOKAHEAD` chunks per worker
are queued at a time, so nothing waits behind a long queue. Any exception in the caller's
thread while chunks run (``KeyboardInterrupt``, the command line's signal exceptions, a chunk
that failed) cancels what is queued and kills the worker processes before it propagates;
on Dask it cancels the futures. Workers ignore SIGINT (the parent alone decides what an
interrupt means) and die with their parent: ``PR_SET_PDEATHSIG`` on Linux, and everywhere a
watchdog thread that exits once the parent is gone.
"""

from __future__ import annotations

import collections
import contextlib
import multiprocessing
import os
import re
import signal
import socket
import struct
import sys
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool

from safetykit.errors import OptionError, UsageError, WorkerError
from safetykit.sim.batch import ChunkOutput, ChunkTask
from safetykit.sim.checkpoint import ChunkStore
from safetykit.sim.compiled import run_chunk

#: Chunks queued per worker process beyond the one it runs (bounds the work an interrupt
#: has to throw away, and the memory of queued results).
LOOKAHEAD = 2
#: Times a chunk is started on local worker processes before a worker's death while it was
#: queued or running ends the run (a dead worker breaks the pool: every chunk it held is
#: rerun on a fresh pool, with the same seeds, so the results do not change).
MAX_ATTEMPTS = 3
#: Seconds to wait for a Dask scheduler to answer before the address is refused.
CONNECT_TIMEOUT_S = 5.0
#: Seconds the watchdog of a worker waits between checks that its parent is alive.
WATCHDOG_PERIOD_S = 0.5
_SCHEDULER = re.compile(r"^(tcp|tls|inproc|ucx|ws|wss)://[^\s/]\S*$")
#: The largest first message a Dask peer may announce on connecting: its handshake is a
#: few hundred bytes; a larger length is not a Dask peer (an HTTP server's bytes read as one).
HANDSHAKE_MAX_BYTES = 1 << 20
#: The most frames a handshake message may have.
HANDSHAKE_MAX_FRAMES = 64


def resolve_workers(workers: int | None) -> int:
    """``None`` -> every core (``os.cpu_count()``); otherwise at least 1."""
    return max(1, int(workers)) if workers is not None else max(1, os.cpu_count() or 1)


def run_tasks(
    tasks: Sequence[ChunkTask],
    workers: int,
    scheduler: str | None = None,
    progress: Callable[[int], None] | None = None,
    checkpoints: ChunkStore | None = None,
) -> list[ChunkOutput]:
    """Run every task; results come back in task order.

    ``progress`` is called after each chunk with the number of episodes it finished (an
    increment, as a progress bar's ``advance`` takes it). With ``checkpoints``, a chunk
    kept there by an earlier attempt of the run is read back instead of run (and counts as
    finished at once), and every chunk that finishes is kept there as it arrives
    (:mod:`safetykit.sim.checkpoint`): the results are the same either way.
    """
    keys: list[str] = []
    results: list[ChunkOutput | None] = [None] * len(tasks)
    if checkpoints is not None:
        keys = checkpoints.keys(tasks)
        results = [checkpoints.get(key) for key in keys]
    todo = [i for i, r in enumerate(results) if r is None]
    if progress:
        for i, r in enumerate(results):
            if r is not None:
                progress(len(tasks[i].episodes))

    def finished(j: int, output: ChunkOutput) -> None:
        i = todo[j]
        results[i] = output
        if checkpoints is not None:
            checkpoints.put(keys[i], tasks[i], output)
        if progress:
            progress(len(tasks[i].episodes))

    pending = [tasks[i] for i in todo]
    try:
        if not pending:
            pass
        elif scheduler is not None:
            _run_dask(pending, scheduler, finished)
        elif workers == 1 or len(pending) <= 1:
            for j, task in enumerate(pending):
                finished(j, run_chunk(task))
        else:
            _run_pool(pending, min(workers, len(pending)), finished)
    except BaseException:
        if checkpoints is not None:  # keep what finished; the first error is the one told
            with contextlib.suppress(UsageError):
                checkpoints.flush()
        raise
    if checkpoints is not None:
        checkpoints.flush()
    return results  # type: ignore[return-value]


def _run_pool(tasks, workers: int, finished) -> None:
    """Run ``tasks`` on ``workers`` local processes, keeping a bounded queue; each result
    goes to ``finished(index, output)`` as it arrives.

    A worker that dies (killed, out of memory) breaks the pool: the chunks it and the others
    held are run again on a fresh pool, each at most :data:`MAX_ATTEMPTS` times in all, then
    :class:`~safetykit.errors.WorkerError` names the chunk and the cause. A chunk's result
    depends only on its task, so a rerun changes nothing but the wall time.
    """
    attempts = [0] * len(tasks)
    todo = list(range(len(tasks)))  # chunks not finished yet, in submission order
    while todo:
        todo, cause = _pool_pass(tasks, todo, workers, attempts, finished)
        worst = max(todo, key=lambda i: attempts[i], default=None)
        if worst is not None and attempts[worst] >= MAX_ATTEMPTS:
            task = tasks[worst]
            first, last = int(task.episodes[0]), int(task.episodes[-1])
            raise WorkerError(
                f"worker processes died {attempts[worst]} times while chunk {worst} (mission "
                f"{task.mission}, episodes {first}-{last}) was queued or running: {cause}"
            )


def _pool_pass(tasks, todo, workers, attempts, finished) -> tuple[list[int], str]:
    """Run the chunks ``todo`` on one pool until they finish or the pool breaks; returns
    the chunks still to run (all of them that had started or were queued when it broke,
    and those not yet submitted) and why the pool broke."""
    # PR_SET_PDEATHSIG fires when the *thread* that forked a worker ends; only the main
    # thread lives as long as the process, so only then is it safe to ask for it.
    pdeathsig = threading.current_thread() is threading.main_thread()
    context = multiprocessing.get_context()
    # A forked worker's parent is this process; with spawn or forkserver it is not.
    creator = os.getpid() if context.get_start_method() == "fork" else None
    pool = ProcessPoolExecutor(
        min(workers, len(todo)),
        mp_context=context,
        initializer=_worker_init,
        initargs=(pdeathsig, creator),
    )
    pending: dict[Future[ChunkOutput], int] = {}
    queue = collections.deque(todo)
    try:
        while True:
            while queue and len(pending) < workers * (1 + LOOKAHEAD):
                future = pool.submit(run_chunk, tasks[queue[0]])  # raises on a broken pool
                i = queue.popleft()
                attempts[i] += 1
                pending[future] = i
            if not pending:
                break
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for future in done:
                output = future.result()
                finished(pending.pop(future), output)
        pool.shutdown(wait=True)
    except BrokenProcessPool:  # from a result, or from submitting to the broken pool
        cause = _exit_codes(pool)
        _kill_pool(pool, pending)
        return [*sorted(pending.values()), *queue], cause
    except BaseException:
        _kill_pool(pool, pending)
        raise
    return [], ""


def _exit_codes(pool: ProcessPoolExecutor) -> str:
    """How the pool's dead workers ended, e.g. ``"killed by signal SIGKILL"``."""
    causes = []
    for process in list((getattr(pool, "_processes", None) or {}).values()):
        with contextlib.suppress(OSError, ValueError, AssertionError):
            process.join(timeout=WATCHDOG_PERIOD_S)  # reap it: its exit code is known then
        code = process.exitcode
        if code is None or code == 0:
            continue
        if code < 0:
            name = signal.Signals(-code).name if -code in signal.valid_signals() else -code
            causes.append(f"killed by signal {name}")
        else:
            causes.append(f"exit code {code}")
    return ", ".join(sorted(set(causes))) or "the worker process ended abruptly"


def _kill_pool(pool: ProcessPoolExecutor, pending) -> None:
    """Cancel the queued chunks and kill the workers now (their work is thrown away)."""
    for future in pending:
        future.cancel()
    # No public way to stop running workers before Python 3.14 (kill_workers); the
    # executor's own process table is the one it joins, so kill exactly those.
    processes = list((getattr(pool, "_processes", None) or {}).values())
    for process in processes:
        with contextlib.suppress(OSError, ValueError):  # already gone or already closed
            process.kill()
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        with contextlib.suppress(OSError, ValueError, AssertionError):
            process.join(timeout=2.0)


def _worker_init(pdeathsig: bool, creator: int | None) -> None:
    """Set up a worker: ignore SIGINT, die on SIGTERM, die with the parent.

    ``creator`` is the pid of the process that forked this one (``None`` when the worker
    was not forked from it); a different parent by now means the creator is already gone.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    if hasattr(signal, "SIGHUP"):
        signal.signal(signal.SIGHUP, signal.SIG_DFL)
    parent = os.getppid()
    if pdeathsig and sys.platform.startswith("linux"):
        try:
            import ctypes

            ctypes.CDLL(None, use_errno=True).prctl(1, int(signal.SIGKILL))  # PR_SET_PDEATHSIG
        except (OSError, AttributeError):
            pass
    if os.getppid() != parent or (creator is not None and parent != creator):
        os._exit(1)  # the parent died before the request held
    threading.Thread(target=_watchdog, args=(parent,), name="parent-watchdog", daemon=True).start()


def _watchdog(parent: int) -> None:
    """Exit this worker once ``parent`` is gone (it is re-parented and the pid changes)."""
    stop = threading.Event()
    while not stop.wait(WATCHDOG_PERIOD_S):
        if os.getppid() != parent:
            os._exit(1)


def scheduler_address(scheduler: str) -> str:
    """``scheduler`` without surrounding blanks if it looks like a Dask address
    (``tcp://host:port``, also ``tls``, ``inproc``, ``ucx``, ``ws``, ``wss``), else
    :class:`OptionError`; nothing is contacted."""
    address = scheduler.strip()
    if not _SCHEDULER.match(address):
        shown = scheduler if len(scheduler) <= 80 else scheduler[:77] + "..."
        raise OptionError(
            f"scheduler {shown!r} is not a Dask scheduler address such as tcp://host:8786"
        )
    return address


def check_scheduler(scheduler: str, timeout: float = CONNECT_TIMEOUT_S) -> int:
    """Connect to the Dask scheduler at ``scheduler`` and return its worker thread count.

    The whole check has one deadline, ``timeout`` seconds from the call, whatever the peer
    does (docs/cli.md, "Running on a Dask cluster"). A ``tcp://`` address is first probed
    with a plain socket (:func:`probe_handshake`): a Dask peer sends its handshake as soon
    as it accepts, so a peer that accepts and stays silent (or an HTTP server, which waits
    for a request) runs into the deadline, and one that sends other bytes is refused before
    dask.distributed reads them. The client itself then runs on a daemon thread that is
    abandoned at the deadline.

    Raises
    ------
    OptionError
        The address is not a scheduler URL (``tcp://host:port``), dask.distributed is not
        installed, nothing answers as a Dask scheduler within ``timeout`` seconds, or the
        cluster has no workers.
    """
    address = scheduler_address(scheduler)
    Client = _dask_client(address)
    deadline = time.monotonic() + timeout
    if address.startswith("tcp://"):
        probe_handshake(address, deadline)
    answer: list[int | Exception] = []

    def connect() -> None:
        try:
            client = Client(
                address, timeout=max(0.1, deadline - time.monotonic()), set_as_default=False
            )
            try:
                answer.append(int(sum(client.nthreads().values())))
            finally:
                client.close(timeout=max(0.1, deadline - time.monotonic()))
        except Exception as exc:  # whatever a broken peer makes the client raise
            answer.append(exc)

    thread = threading.Thread(target=connect, name="safetykit-scheduler-check", daemon=True)
    thread.start()
    thread.join(max(0.0, deadline - time.monotonic()))
    if not answer:
        raise OptionError(f"scheduler {address}: no Dask scheduler answered within {timeout:g} s")
    (result,) = answer
    if isinstance(result, Exception):
        reason = str(result).splitlines()[0] if str(result) else type(result).__name__
        raise OptionError(
            f"scheduler {address}: no Dask scheduler answered within {timeout:g} s ({reason})"
        )
    threads = result
    if threads < 1:
        raise OptionError(f"scheduler {address}: the cluster has no workers")
    return threads


def probe_handshake(address: str, deadline: float) -> None:
    """Check that the peer at ``tcp://host:port`` speaks first as a Dask comm does, before
    ``deadline`` (:func:`time.monotonic`), else :class:`OptionError`.

    A Dask TCP comm frames every message as an 8-byte length, then the frame count and one
    8-byte length per frame (``distributed.comm.tcp``; native byte order, as Dask writes
    it); the peer writes its handshake on accepting. Only that header is read: a length
    beyond :data:`HANDSHAKE_MAX_BYTES`, a frame count beyond :data:`HANDSHAKE_MAX_FRAMES` or
    frames longer than the message is not Dask."""
    host, _, port = address.removeprefix("tcp://").rpartition(":")
    host = host.strip("[]")  # an IPv6 literal
    if not port.isdigit() or not host:
        raise OptionError(f"scheduler {address}: expected tcp://host:port")

    def left() -> float:
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            raise TimeoutError("no answer")
        return remaining

    def exactly(sock: socket.socket, n: int) -> bytes:
        data = b""
        while len(data) < n:
            sock.settimeout(left())
            chunk = sock.recv(n - len(data))
            if not chunk:
                raise ConnectionError("the peer closed the connection")
            data += chunk
        return data

    try:
        with socket.create_connection((host, int(port)), timeout=left()) as sock:
            (nbytes,) = struct.unpack("Q", exactly(sock, 8))
            if not 16 <= nbytes <= HANDSHAKE_MAX_BYTES:
                raise ValueError(f"a first message of {nbytes} bytes")
            body = exactly(sock, min(nbytes, 8 * (HANDSHAKE_MAX_FRAMES + 1)))
            (frames,) = struct.unpack_from("Q", body)
            if not 1 <= frames <= min(HANDSHAKE_MAX_FRAMES, (nbytes - 8) // 8):
                raise ValueError(f"{frames} frames")
            lengths = struct.unpack_from(f"{frames}Q", body, 8)
            if sum(lengths) > nbytes - 8 * (frames + 1):
                raise ValueError("frames longer than the message")
    except (OSError, TimeoutError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise OptionError(
            f"scheduler {address}: no Dask scheduler answered within the deadline ({reason})"
        ) from None
    except ValueError as exc:
        raise OptionError(
            f"scheduler {address}: the peer does not speak the Dask protocol ({exc})"
        ) from None


def _dask_client(scheduler: str):
    try:
        from dask.distributed import Client
    except ImportError as exc:  # the optional extra is missing
        raise OptionError(
            f"scheduler {scheduler!r} needs dask.distributed: pip install 'safetykit[dist]'"
        ) from exc
    return Client


def _run_dask(tasks, scheduler: str, finished) -> None:
    """Submit the tasks to an existing Dask cluster at ``scheduler``.

    A lost worker's chunks are rerun by the scheduler on another worker (the chunk's result
    depends only on its task, so nothing changes); past the scheduler's
    ``allowed-failures`` the run ends with :class:`~safetykit.errors.WorkerError` naming the
    chunk. Each result goes to ``finished(index, output)`` as it arrives. An exception while
    waiting (an interrupt) cancels every future before it propagates.
    """
    scheduler = scheduler_address(scheduler)
    Client = _dask_client(scheduler)
    from dask.distributed import KilledWorker
    from dask.distributed import as_completed as dask_completed

    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT_S)
    except (OSError, TimeoutError, ValueError) as exc:
        raise OptionError(f"scheduler {scheduler}: cannot connect ({exc})") from None
    futures = []
    try:
        futures = client.map(run_chunk, list(tasks), pure=False)
        index = {f.key: i for i, f in enumerate(futures)}
        for future in dask_completed(futures):
            i = index[future.key]
            try:
                output = future.result()
            except KilledWorker as exc:  # the scheduler's retries are used up
                task = tasks[i]
                first, last = int(task.episodes[0]), int(task.episodes[-1])
                raise WorkerError(
                    f"scheduler {scheduler}: workers died while running chunk {i} (mission "
                    f"{task.mission}, episodes {first}-{last}) more often than the scheduler "
                    f"retries it (distributed.scheduler.allowed-failures): {exc}"
                ) from None
            finished(i, output)
    except BaseException:
        try:
            client.cancel(futures, force=True)
        finally:
            client.close(timeout=1)
        raise
    client.close(timeout=CONNECT_TIMEOUT_S)


def cluster_workers(scheduler: str) -> int:
    """Number of worker threads of the Dask cluster at ``scheduler`` (for the report)."""
    return check_scheduler(scheduler)
