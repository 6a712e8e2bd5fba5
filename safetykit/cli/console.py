"""The console of the command line: where its output goes and how it is laid out (rich
tables that never cut a number, a progress display on a terminal and progress lines on
standard error elsewhere, a closed stdout that is not a failure). Only the command line
writes to the console (docs/cli.md).
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Collection, Iterator
from contextlib import contextmanager

from rich.console import Console
from rich.measure import Measurement
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn
from rich.table import Table
from rich.text import Text


def silence_stdout() -> None:
    """Stdout was closed (``| head``): send the rest to devnull, as the Python docs advise."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # no descriptor (closed, in-process caller)
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (lives as long as the process)
    finally:
        os.close(devnull)


@contextmanager
def stdout_may_close() -> Iterator[None]:
    """A reader that stops reading is not a failure: the exit code stays the command's."""
    try:
        yield
    except BrokenPipeError:
        silence_stdout()


def new_console():
    """The stdout console: markup and emoji codes off, so spec text shows as written."""

    class Quiet(Console):
        def on_broken_pipe(self) -> None:  # rich exits 1 here: a closed stdout is no failure
            self.quiet = True
            silence_stdout()

    def plain(width: int | None = None) -> Console:
        return Quiet(width=width, highlight=False, markup=False, emoji=False)

    console = plain()
    # A log or a pipe: wide enough that tables are not cut.
    return console if console.is_terminal else plain(120)


def new_table(title: str, columns: list[str], text: Collection[str] = ()):
    """A table whose number columns never wrap; the ``text`` columns fold if narrow."""
    table = Table(title=Text(title))
    for name in columns:
        number = name not in text
        table.add_column(name, no_wrap=number, overflow="ellipsis" if number else "fold")
    return table


def print_table(console, table) -> None:
    """Print ``table`` at least as wide as its number columns need, so none is ever cut.

    Text columns fold to fit the console; if the number columns alone are wider than it,
    the table is drawn wider and the terminal wraps its lines rather than cut a number.
    """
    need = 1
    for column in table.columns:
        cells = list(column.cells) + [column.header]
        widest = max(Measurement.get(console, console.options, c).maximum for c in cells)
        need += 3 + (widest if column.no_wrap else min(widest, 8))
    width = console.width
    if need > width:  # console.print(width=) can only narrow; widen for this table alone
        console.width = need
    try:
        console.print(table)
    finally:
        console.width = width


#: The shares of a stage's work at which a non-terminal run reports it (one line each).
REPORT_AT = (0.25, 0.5, 0.75, 1.0)


class LineProgress:
    """Progress of the long stages as plain lines, for output that is not a terminal.

    Each stage writes one line to ``stream`` as it passes a quarter of its work, and one when
    it is done: ``safetykit: sensitivity 50 % (2,048 of 4,096 episodes), 31 s elapsed, about
    31 s left``, the time left extrapolated from the rate so far. ``clock`` returns seconds
    (``time.monotonic``; a test passes its own).
    """

    def __init__(self, stream, clock=time.monotonic):
        self.stream, self.clock = stream, clock

    def __enter__(self) -> LineProgress:
        return self

    def __exit__(self, *exc) -> None:
        return None

    def stage(self, name: str, total: int):
        """``advance(n)`` for a stage of ``total`` units."""
        start, state = self.clock(), {"done": 0, "next": 0}

        def advance(n: int = 1) -> None:
            state["done"] += n
            done, total_ = state["done"], max(total, 1)
            share = done / total_
            if state["next"] >= len(REPORT_AT) or share < REPORT_AT[state["next"]]:
                return
            while state["next"] < len(REPORT_AT) and share >= REPORT_AT[state["next"]]:
                state["next"] += 1
            elapsed = self.clock() - start
            if done >= total_:
                line = f"safetykit: {name} done ({total:,} episodes) in {elapsed:.0f} s"
            else:
                left = elapsed * (total_ - done) / done
                line = (
                    f"safetykit: {name} {share:.0%} ({done:,} of {total:,} episodes), "
                    f"{elapsed:.0f} s elapsed, about {left:.0f} s left"
                )
            print(line, file=self.stream, flush=True)

        return advance


def progress_factory(console, stream=None):
    """The progress of the long stages: a rich display on a terminal, else
    :class:`LineProgress` lines on ``stream`` (standard error by default)."""
    if not console.is_terminal:
        lines = LineProgress(stream if stream is not None else sys.stderr)
        return lines, lines.stage
    progress = Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        console=console,
        transient=True,
    )

    def factory(stage: str, total: int):
        task = progress.add_task(stage, total=total)
        return lambda n=1: progress.advance(task, n)

    return progress, factory
