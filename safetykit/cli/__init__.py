"""The ``safetykit`` command line: the only module that talks to the console.

It parses arguments, calls :func:`safetykit.pipeline.run` and the report renderer, and owns
the exit codes of docs/cli.md: 0 all criteria passed (or none given), 1 at least
one failed, 2 bad input or usage (one ``error:`` line, nothing written), 3 anything else,
4 inconclusive (no row failed, at least one neither passed nor failed),
130 / 143 interrupted by SIGINT / SIGTERM (:mod:`safetykit.cli.interrupt`; nothing written).
A closed stdout (``safetykit assess ... | head -1``) changes no exit code.

The commands and their options are in :mod:`safetykit.cli.commands`, their work in
:mod:`safetykit.cli.actions` (imported when a command runs, so ``safetykit --help`` starts
fast), the console's layout in :mod:`safetykit.cli.console`. Everything a spec supplies
(names, descriptions, file names, warnings) is printed through
:func:`safetykit.cli.actions.literal`, on a console with rich markup and emoji codes off, so
it shows as written.
"""

from __future__ import annotations

import os
import sys
from contextlib import suppress

from safetykit.cli import interrupt

if os.path.basename(sys.argv[0]).removesuffix(".exe") == "safetykit":  # the console script
    interrupt.install_early()  # a signal while typer and rich import still exits cleanly

import typer  # noqa: E402

from safetykit.cli import console as ui  # noqa: E402
from safetykit.cli.commands import actions_module, app  # noqa: E402
from safetykit.errors import SafetykitError  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    """Console entry point: run the app and turn every error into one ``error:`` line.

    SIGINT, SIGTERM and SIGHUP stop the run (:mod:`safetykit.cli.interrupt`): exit 128 + the
    signal's number with one line. ``argv=None`` is the real process (``sys.argv``): its
    signal handling then lasts through the interpreter's shutdown.
    """
    with interrupt.handled(process=argv is None):
        try:
            code = _run_app(argv)
        except interrupt.Interrupted as exc:
            interrupt.report(exc)
            return exc.exit_code
        # A closed pipe is silenced; no stdout to flush (closed, or an in-process caller) is fine.
        with suppress(OSError, ValueError), ui.stdout_may_close():
            if sys.stdout is not None:
                sys.stdout.flush()
    return code


def _run_app(argv: list[str] | None) -> int:
    try:
        code = app(args=argv, standalone_mode=False)
    except typer.Exit as exc:
        return exc.exit_code
    except typer.Abort:
        _error("aborted")
        return 130
    except typer.TyperException as exc:  # click's usage errors, as typer vendors click
        if type(exc).__name__ == "NoArgsIsHelpError":
            with ui.stdout_may_close():
                print(exc.format_message())
            return 0
        _error((exc.format_message().strip().splitlines() or ["bad usage"])[0])
        return 2
    except SafetykitError as exc:
        _error(str(exc))
        return exc.exit_code
    except BrokenPipeError:  # stdout closed where no command expected it: not a failure
        ui.silence_stdout()
        return 0
    except Exception as exc:  # a bug, not the user's fault: one line, exit 3
        _error(f"internal error: {type(exc).__name__}: {exc}")
        return 3
    return code if isinstance(code, int) else 0


def _error(message: str) -> None:
    """The one ``error:`` line on stderr (control characters shown as escapes, one line)."""
    line = actions_module().literal(message)
    if len(line) > 2000:  # a 5,000-digit number in a message is not worth a screenful
        line = line[:1000] + " ... " + line[-200:]
    if sys.stderr is not None:  # with stderr closed the exit code alone tells
        with suppress(OSError, ValueError):
            print(f"error: {line}", file=sys.stderr, flush=True)


if __name__ == "__main__":
    sys.exit(main())
