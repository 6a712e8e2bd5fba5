"""Signals as exceptions for the command line: SIGINT, SIGTERM and SIGHUP stop a run cleanly.

docs/cli.md, "Interrupting a run": the first signal raises :class:`Interrupted` in the main
thread, wherever it is (the local process pool, the Dask client, the PDF renderer); the
code it unwinds through cancels queued work, kills worker processes and removes staged
files, and the command line exits ``128 + signal`` (130 for SIGINT, 143 for SIGTERM) with one
line on stderr. Later signals are ignored while that cleanup runs, and a deadline
(:data:`GRACE_S`) ends the process if the cleanup ever hangs. From :func:`committing` on
(the renames that publish a complete set of results, then printing the verdict) signals are
ignored: the run is past the point where stopping would leave less behind, and it ends
with its own exit code.

:class:`Interrupted` derives from ``BaseException`` so that no ``except Exception`` in the
library (or in click, which turns ``KeyboardInterrupt`` into its own abort) swallows it.
"""

from __future__ import annotations

import os
import signal
import sys
import threading
from collections.abc import Iterator
from concurrent.futures import InvalidStateError
from contextlib import contextmanager, suppress

#: Seconds from the first signal until the process ends even if its cleanup has not.
GRACE_S = 4.0
SIGNALS = tuple(
    getattr(signal, name) for name in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, name)
)


class Interrupted(BaseException):
    """A signal asked the run to stop; the exit code is ``128 + signum``."""

    def __init__(self, signum: int) -> None:
        self.signum = int(signum)
        super().__init__(signal.Signals(self.signum).name)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum

    @property
    def line(self) -> str:
        """The one stderr line the command line prints."""
        return f"error: interrupted by {self}: stopped, no results written"


class _State:
    pid = 0
    interrupted: Interrupted | None = None
    committed = False
    finished = False
    reported = False
    deadline: threading.Timer | None = None


_state = _State()


def _handler(signum: int, frame: object) -> None:
    if os.getpid() != _state.pid:
        # A worker forked from this process before its own initializer ran: the parent
        # alone decides about SIGINT; other signals end the worker as they would by default.
        if signum != signal.SIGINT:
            os._exit(128 + signum)
        return
    if _state.committed or _state.finished or _state.interrupted is not None:
        return
    _state.interrupted = Interrupted(signum)
    threading.excepthook = _quiet_stopping_threads
    _state.deadline = threading.Timer(GRACE_S, _hard_exit, (_state.interrupted,))
    _state.deadline.daemon = True
    _state.deadline.start()
    raise _state.interrupted


def _quiet_stopping_threads(args: threading.ExceptHookArgs) -> None:
    """After a signal, drop the process pool's ``InvalidStateError``; pass on the rest.

    When the stopping run kills its workers, CPython 3.11's executor manager thread marks
    the pool broken and sets an exception on every pending future, including the ones just
    cancelled, which raises ``InvalidStateError`` in that thread: a traceback on stderr
    beside the one line, about nothing (every future is accounted for).
    """
    if args.exc_type is not None and issubclass(args.exc_type, InvalidStateError):
        return
    _PREVIOUS_EXCEPTHOOK(args)


_PREVIOUS_EXCEPTHOOK = threading.excepthook


def _hard_exit(interrupted: Interrupted) -> None:
    """The cleanup took longer than :data:`GRACE_S`: say so once and end the process."""
    if not _state.reported:
        _state.reported = True
        with suppress(OSError):  # stderr closed: the exit code alone tells
            os.write(2, (interrupted.line + "\n").encode())
    os._exit(interrupted.exit_code)


def report(interrupted: Interrupted) -> None:
    """Print the interruption's one line on stderr (once)."""
    if not _state.reported and sys.stderr is not None:
        _state.reported = True
        with suppress(OSError, ValueError):
            print(interrupted.line, file=sys.stderr, flush=True)


def _early_handler(signum: int, frame: object) -> None:
    _hard_exit(Interrupted(signum))


def install_early() -> None:
    """While the command line is still importing (nothing started, nothing to clean up), a
    signal prints the one line and exits at once; :func:`handled` takes over from there."""
    if threading.current_thread() is threading.main_thread():
        for signum in SIGNALS:
            signal.signal(signum, _early_handler)


@contextmanager
def handled(*, process: bool = False) -> Iterator[None]:
    """Turn :data:`SIGNALS` into :class:`Interrupted` inside the block (main thread only).

    ``process``: the block is the whole process (the console script). Signals are then
    ignored after the block, so one arriving while the interpreter shuts down cannot change
    the exit code, and an armed deadline still ends a shutdown that hangs. Otherwise (an
    in-process caller, the tests) the previous handlers come back and the deadline is
    cancelled.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    _state.pid, _state.interrupted, _state.reported = os.getpid(), None, False
    _state.committed = _state.finished = False
    previous = {signum: signal.getsignal(signum) for signum in SIGNALS}
    for signum in SIGNALS:
        signal.signal(signum, _handler)
    try:
        yield
    finally:
        _state.finished = True
        for signum, old in previous.items():
            # SIG_IGN, not our handler: the interpreter's finalisation resets Python-level
            # handlers to the default action (a signal then would kill it), but not SIG_IGN.
            signal.signal(signum, signal.SIG_IGN if process else old)
        if _state.deadline is not None and not process:
            _state.deadline.cancel()
            _state.deadline = None


@contextmanager
def committing() -> Iterator[None]:
    """From here on signals are ignored: the run's results are being published."""
    _state.committed = True
    yield
