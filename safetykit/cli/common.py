"""Console helpers shared by the commands: the app, argument types, literal text, tables,
numbers, progress, and publishing a run's files (docs/cli.md).

Everything a spec supplies (names, descriptions, file names, warnings) is printed through
:func:`literal`, on a console with rich markup and emoji codes off, so it shows as written.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator
from contextlib import contextmanager
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from safetykit.cli import interrupt
from safetykit.errors import UsageError

app = typer.Typer(
    name="safetykit",
    help="Pre-deployment safety assessment of autonomous mobile robots under imperfect sensing.",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


class Variant(StrEnum):
    corrected = "corrected"
    paper = "paper"
    calibrated = "calibrated"
    persistent = "persistent"


SpecArg = Annotated[str, typer.Argument(help="A spec file, or the name of a built-in robot.")]
MaxStepsOpt = Annotated[
    int | None,
    typer.Option(
        "--max-robot-steps",
        min=1,
        help="Work budget: weighted robot-steps accepted (default: safetykit.budget's).",
    ),
]
SchedulerOpt = Annotated[
    str | None, typer.Option(help="Address of a Dask scheduler to run the simulator on.")
]
WorkersOpt = Annotated[
    int | None, typer.Option(min=1, help="Simulator processes (default: all cores).")
]

_SINGLE_LINE = str.maketrans({"\t": "\\t", "\n": "\\n"})


def literal(text: object) -> str:
    r"""``text`` as the console shows it, on one line (docs/cli.md, "What the console shows").

    The report's rule (:func:`safetykit.report.text.literal`: controls, terminal escapes,
    bidirectional overrides and zero-width marks as visible escapes, an escape character as
    the four characters ``\x1b``) and, the console giving each item one line, tab and
    newline as ``\t`` and ``\n``. The console has markup off, so ``[bold]`` and ``:emoji:``
    codes also show as typed.
    """
    from safetykit.report.text import literal as report_literal

    return report_literal(str(text)).translate(_SINGLE_LINE)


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
    from rich.console import Console

    class Quiet(Console):
        def on_broken_pipe(self) -> None:  # rich exits 1 here: a closed stdout is no failure
            self.quiet = True
            silence_stdout()

    def plain(width: int | None = None) -> Console:
        return Quiet(width=width, highlight=False, markup=False, emoji=False)

    console = plain()
    # A log or a pipe: wide enough that tables are not cut.
    return console if console.is_terminal else plain(120)


def new_table(title: str, columns: list[tuple[str, bool]]):
    """A table whose ``True`` (number) columns never wrap; the others fold if narrow."""
    from rich.table import Table
    from rich.text import Text

    table = Table(title=Text(title))
    for name, number in columns:
        table.add_column(name, no_wrap=number, overflow="ellipsis" if number else "fold")
    return table


def print_table(console, table) -> None:
    """Print ``table`` at least as wide as its number columns need, so none is ever cut.

    Text columns fold to fit the console; if the number columns alone are wider than it,
    the table is drawn wider and the terminal wraps its lines rather than cut a number.
    """
    from rich.measure import Measurement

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


def number(value, digits: int = 4, *, floor: float | None = None) -> str:
    """The report's number format (:func:`safetykit.report.text.fmt`): magnitudes below
    :data:`~safetykit.report.text.DISPLAY_FLOOR` print as 0, ``floor=0.0`` for a spec's own
    number (a criterion's limit), which is never floored."""
    from safetykit.report.text import DISPLAY_FLOOR, fmt

    return fmt(value, digits, DISPLAY_FLOOR if floor is None else floor)


def progress_factory(console):
    """A rich progress display for the long stages, shown only on a terminal."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeRemainingColumn

    progress = Progress(
        "[progress.description]{task.description}",
        BarColumn(),
        MofNCompleteColumn(),
        TimeRemainingColumn(),
        console=console,
        transient=True,
        disable=not console.is_terminal,
    )

    def factory(stage: str, total: int):
        task = progress.add_task(stage, total=total)
        return lambda n=1: progress.advance(task, n)

    return progress, factory


def output_stems(out: Path, given: list[str], loaded, suffixes, fleet: bool) -> list[str]:
    """Each spec's output stem, its set (``stem + suffix``) checked before any work against
    the others, the fleet report and the inputs (docs/cli.md, "Output names")."""
    from safetykit.results.io import FLEET_REPORT, check_outputs, output_stem

    sets = [
        (literal(name), [output_stem(spec.source_file) + suffix for suffix in suffixes])
        for name, spec in zip(given, loaded, strict=True)
    ]
    if fleet:
        sets.append(("the fleet report", [FLEET_REPORT]))
    inputs = [spec.source_file for spec in loaded if os.path.isfile(spec.source_file)]
    check_outputs(out, sets, inputs)  # OptionError: exit 2
    return [output_stem(spec.source_file) for spec in loaded]


def publish(folder: Path, files: dict[str, bytes], stale: list[str]) -> list[Path]:
    """Publish the run's files together (:func:`safetykit.results.io.publish`)."""
    from safetykit.results.io import publish

    try:
        return publish(folder, files, stale=stale, commit=interrupt.committing)
    except OSError as exc:
        where = exc.filename or folder
        raise UsageError(f"{where}: cannot write the results: {exc.strerror or exc}") from None


#: How the verdict table shows a row's status (a failure stands out).
STATUS_TEXT = {"pass": "pass", "fail": "FAIL", "inconclusive": "inconclusive"}
