"""The ``safetykit`` command line: the only module that talks to the console.

It parses arguments, calls :func:`safetykit.pipeline.run` and the report renderer, and owns
the exit codes of docs/cli.md: 0 all criteria passed (or none given), 1 at least
one failed, 2 bad input or usage (one ``error:`` line, nothing written), 3 anything else,
4 inconclusive (no row failed, at least one neither passed nor failed),
130 / 143 interrupted by SIGINT / SIGTERM (:mod:`safetykit.interrupt`; nothing written).
A closed stdout (``safetykit assess ... | head -1``) changes no exit code.

Everything a spec supplies (names, descriptions, file names, warnings) is printed through
:func:`_literal`, on a console with rich markup and emoji codes off, so it shows as written.
Heavy modules are imported inside the commands, so ``safetykit --help`` starts fast.
"""

from __future__ import annotations

import json
import logging
import os
import shlex
import sys
from collections.abc import Iterator
from contextlib import contextmanager, nullcontext, suppress
from enum import StrEnum
from pathlib import Path
from typing import Annotated

from safetykit import interrupt

if os.path.basename(sys.argv[0]).removesuffix(".exe") == "safetykit":  # the console script
    interrupt.install_early()  # a signal while typer and rich import still exits cleanly

import typer  # noqa: E402 (after the early signal handlers)

from safetykit.errors import SafetykitError, UsageError  # noqa: E402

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

_SINGLE_LINE = str.maketrans({"\t": "\\t", "\n": "\\n"})


def _literal(text: object) -> str:
    r"""``text`` as the console shows it, on one line (docs/cli.md, "What the console shows").

    The report's rule (:func:`safetykit.report.text.literal`: controls, terminal escapes,
    bidirectional overrides and zero-width marks as visible escapes, an escape character as
    the four characters ``\x1b``) and, the console giving each item one line, tab and
    newline as ``\t`` and ``\n``. The console has markup off, so ``[bold]`` and ``:emoji:``
    codes also show as typed.
    """
    from safetykit.report.text import literal

    return literal(str(text)).translate(_SINGLE_LINE)


def _silence_stdout() -> None:
    """Stdout was closed (``| head``): send the rest to devnull, as the Python docs advise."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # no descriptor (closed, in-process caller)
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115 (lives as long as the process)
    finally:
        os.close(devnull)


@contextmanager
def _stdout_may_close() -> Iterator[None]:
    """A reader that stops reading is not a failure: the exit code stays the command's."""
    try:
        yield
    except BrokenPipeError:
        _silence_stdout()


def _console():
    """The stdout console: markup and emoji codes off, so spec text shows as written."""
    from rich.console import Console

    class Quiet(Console):
        def on_broken_pipe(self) -> None:  # rich exits 1 here: a closed stdout is no failure
            self.quiet = True
            _silence_stdout()

    def plain(width: int | None = None) -> Console:
        return Quiet(width=width, highlight=False, markup=False, emoji=False)

    console = plain()
    # A log or a pipe: wide enough that tables are not cut.
    return console if console.is_terminal else plain(120)


def _table(title: str, columns: list[tuple[str, bool]]):
    """A table whose ``True`` (number) columns never wrap; the others fold if narrow."""
    from rich.table import Table
    from rich.text import Text

    table = Table(title=Text(title))
    for name, number in columns:
        table.add_column(name, no_wrap=number, overflow="ellipsis" if number else "fold")
    return table


def _print_table(console, table) -> None:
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


def _number(value, digits: int = 4, *, floor: float | None = None) -> str:
    """The report's number format (:func:`safetykit.report.text.fmt`): magnitudes below
    :data:`~safetykit.report.text.DISPLAY_FLOOR` print as 0, ``floor=0.0`` for a spec's own
    number (a criterion's limit), which is never floored."""
    from safetykit.report.text import DISPLAY_FLOOR, fmt

    return fmt(value, digits, DISPLAY_FLOOR if floor is None else floor)


def _progress_factory(console):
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


@app.command()
def assess(
    specs: Annotated[list[str], typer.Argument(help="Spec files or built-in robot names.")],
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("reports"),
    seed: Annotated[int, typer.Option(min=0, help="Seed of every random stream.")] = 0,
    episodes: Annotated[
        int | None,
        # The work budget refuses far less; the bound keeps its arithmetic in float range.
        typer.Option(min=1, max=2**63 - 1, help="Simulated episodes per mission."),
    ] = None,
    quick: Annotated[bool, typer.Option(help="Fewer episodes and samples: a fast look.")] = False,
    no_sim: Annotated[bool, typer.Option("--no-sim", help="Skip the simulator.")] = False,
    no_sensitivity: Annotated[
        bool, typer.Option("--no-sensitivity", help="Skip the sensitivity analysis.")
    ] = False,
    no_pdf: Annotated[bool, typer.Option("--no-pdf", help="Write the JSON only.")] = False,
    html: Annotated[bool, typer.Option("--html", help="Also write the report's HTML.")] = False,
    variant: Annotated[
        Variant | None, typer.Option(help="Model variant (default: the spec's).")
    ] = None,
    workers: Annotated[
        int | None, typer.Option(min=1, help="Simulator processes (default: all cores).")
    ] = None,
    scheduler: SchedulerOpt = None,
    max_robot_steps: MaxStepsOpt = None,
) -> None:
    """Assess robot specs: model, simulation, sensitivity, criteria, JSON and PDF."""
    from safetykit.budget import check_budget, estimate_work
    from safetykit.criteria import fleet_exit_code
    from safetykit.pipeline import Options
    from safetykit.pipeline import run as run_assessment
    from safetykit.results.io import ASSESS_SUFFIXES, FLEET_REPORT, assessment_json, created_folder
    from safetykit.sim.parallel import check_scheduler, scheduler_address
    from safetykit.spec import load_spec

    if scheduler is not None:  # it must look like a Dask address before anything is tried
        scheduler = scheduler_address(scheduler)
    loaded = [load_spec(s) for s in specs]  # every spec is checked before any work is done
    fleet = len(loaded) > 1 and not no_pdf
    stems = _output_stems(out, specs, loaded, ASSESS_SUFFIXES, fleet)
    options = Options(
        seed=seed,
        episodes=episodes,
        simulate=not no_sim,
        sensitivity=not no_sensitivity,
        variant=variant.value if variant else None,
        quick=quick,
        workers=workers,
        scheduler=scheduler,
        command=shlex.join(["safetykit", *sys.argv[1:]]),
        max_robot_steps=max_robot_steps,
    )
    # Every spec's budget before any spec's work (the pipeline checks its own spec again,
    # and logs the long-run estimate then, when that spec starts).
    budget_log = logging.getLogger("safetykit.budget")
    level = budget_log.level
    budget_log.setLevel(logging.ERROR)
    try:
        for spec in loaded:
            check_budget(estimate_work(spec, options), max_robot_steps)
    finally:
        budget_log.setLevel(level)
    if scheduler is not None and options.simulate:
        check_scheduler(scheduler)  # an address nothing answers on: exit 2 within 5 s
    console = _console()
    progress, factory = _progress_factory(console)
    with created_folder(out) as folder:
        assessments = []
        with progress:
            for spec in loaded:
                assessments.append(run_assessment(spec, options, factory))
        files: dict[str, bytes] = {}
        for assessment, stem in zip(assessments, stems, strict=True):
            files[f"{stem}.json"] = assessment_json(assessment).encode()
            if not no_pdf or html:
                from safetykit.report import render_html, render_pdf

                page = render_html(assessment)
                if html:
                    files[f"{stem}.html"] = page.encode()
                if not no_pdf:
                    files[f"{stem}.pdf"] = render_pdf(page)
        if fleet:
            from safetykit.report import render_fleet_pdf

            files[FLEET_REPORT] = render_fleet_pdf(assessments)
        # A spec's set is all of ASSESS_SUFFIXES: members this run does not write (an older
        # PDF beside a --no-pdf JSON) would describe another run, so they go.
        stale = [stem + suffix for stem in stems for suffix in ASSESS_SUFFIXES]
        written = _publish(folder, files, stale)
    with _stdout_may_close():
        _print_verdicts(console, assessments, written)
    raise typer.Exit(fleet_exit_code(a.verdict for a in assessments))


def _output_stems(out: Path, given: list[str], loaded, suffixes, fleet: bool) -> list[str]:
    """Each spec's output stem, its set (``stem + suffix``) checked before any work against
    the others, the fleet report and the inputs (docs/cli.md, "Output names")."""
    from safetykit.results.io import FLEET_REPORT, check_outputs, output_stem

    sets = [
        (_literal(name), [output_stem(spec.source_file) + suffix for suffix in suffixes])
        for name, spec in zip(given, loaded, strict=True)
    ]
    if fleet:
        sets.append(("the fleet report", [FLEET_REPORT]))
    inputs = [spec.source_file for spec in loaded if os.path.isfile(spec.source_file)]
    check_outputs(out, sets, inputs)  # OptionError: exit 2
    return [output_stem(spec.source_file) for spec in loaded]


def _publish(folder: Path, files: dict[str, bytes], stale: list[str]) -> list[Path]:
    """Publish the run's files together (:func:`safetykit.results.io.publish`)."""
    from safetykit.results.io import publish

    try:
        return publish(folder, files, stale=stale, commit=interrupt.committing)
    except OSError as exc:
        where = exc.filename or folder
        raise UsageError(f"{where}: cannot write the results: {exc.strerror or exc}") from None


#: How the verdict table shows a row's status (a failure stands out).
STATUS_TEXT = {"pass": "pass", "fail": "FAIL", "inconclusive": "inconclusive"}


def _episodes_needed(c) -> str:
    """An inconclusive row's episodes per mission to decide; ``-`` if more cannot decide."""
    if c.status != "inconclusive":
        return ""
    return "-" if c.episodes_needed is None else f"{c.episodes_needed:,}"


def _print_verdicts(console, assessments, written: list[Path]) -> None:
    for assessment in assessments:
        title = f"{_literal(assessment.spec.name)}: {assessment.verdict.upper()}"
        columns = [("metric", False), ("source", False), ("mission", False), ("limit", True),
                   ("value", True), ("bound", True), ("status", True),
                   ("episodes needed", True)]  # fmt: skip
        table = _table(title, columns)
        for c in assessment.criteria:
            table.add_row(
                _literal(c.metric),
                _literal(c.source),
                f"{c.mission} ({_number(c.length_m)} m)",
                f"{c.kind} {_number(c.limit, floor=0.0)}",
                _number(c.value),
                _number(c.bound),
                STATUS_TEXT[c.status],
                _episodes_needed(c),
            )
        _print_table(console, table)
        for warning in assessment.warnings:
            console.print(f"warning: {_literal(warning)}")
    for path in written:
        console.print(f"wrote {_literal(path)}")


@app.command()
def compare(
    files: Annotated[
        list[Path],
        typer.Argument(
            help="Results files written by assess (<stem>.json); the first is the baseline."
        ),
    ],
    out: Annotated[
        Path | None, typer.Option(help="Also write compare.pdf into this folder.")
    ] = None,
) -> None:
    """Compare design options from their results files: criteria, ranking and margin changes."""
    from safetykit.compare import COMPARE_REPORT, compare_files

    comparison = compare_files(files)  # every file is read and checked before anything else
    written: list[Path] = []
    if out is not None:
        from safetykit.report import render_compare_pdf
        from safetykit.results.io import check_outputs, created_folder

        check_outputs(out, [("the comparison", [COMPARE_REPORT])], files)
        pdf = render_compare_pdf(comparison)
        with created_folder(out) as folder:
            written = _publish(folder, {COMPARE_REPORT: pdf}, [])
    console = _console()
    with _stdout_may_close():
        _print_comparison(console, comparison)
        for path in written:
            console.print(f"wrote {_literal(path)}")


def _cell_status(cell) -> str:
    if cell is None:
        return "absent"
    text = STATUS_TEXT[cell.status]
    if cell.status == "inconclusive" and cell.episodes_needed is not None:
        text += f" ({cell.episodes_needed:,})"  # docs/cli.md: episodes needed
    return text


def _print_comparison(console, comparison) -> None:
    """The files, then per design option its criteria against the baseline, the ranking and
    the margin changes (docs/cli.md, ``safetykit compare``)."""
    from safetykit.report.compare_section import signed

    labels = [o.label for o in comparison.options]
    files = _table("Results files", [("file", False), ("path", False), ("robot", False),
                   ("seed", True), ("episodes", True), ("verdict", True)])  # fmt: skip
    for o in comparison.options:
        files.add_row(o.label, _literal(o.path), _literal(o.spec_name), _number(o.seed),
                      _number(o.episodes), o.verdict)  # fmt: skip
    _print_table(console, files)
    base = labels[0]
    for k, label in enumerate(labels[1:], start=1):
        # No column folds: a metric name or a status cut in pieces reads as another word.
        columns = [("metric", True), ("source", True), ("mission", True), ("limit", True),
                   (f"value {base}", True), (f"value {label}", True), ("change", True),
                   (f"bound {base}", True), (f"bound {label}", True), ("change", True),
                   ("status", True)]  # fmt: skip
        table = _table(f"Criteria: {label} against {base}", columns)
        for change in comparison.criteria:
            old, new = change.cells[0], change.cells[k]
            present = [c for c in (old, new) if c is not None]
            limits = dict.fromkeys(f"{c.kind} {_number(c.limit, floor=0.0)}" for c in present)
            length = next((c.length_m for c in present if c.length_m is not None), None)
            status = _cell_status(new)
            if "->" in change.status_changes[k]:
                status = f"{_cell_status(old)} -> {status}"
            table.add_row(
                _literal(change.metric)
                + (f" #{change.occurrence + 1}" if change.occurrence else ""),
                _literal(change.source),
                f"{change.mission}" + ("" if length is None else f" ({_number(length)} m)"),
                " / ".join(limits),
                _number(None if old is None else old.value),
                _number(None if new is None else new.value),
                signed(change.value_deltas[k]),
                _number(None if old is None else old.bound),
                _number(None if new is None else new.bound),
                signed(change.bound_deltas[k]),
                status,
            )
        _print_table(console, table)
    _print_rank_changes(console, comparison, labels)
    if comparison.margins:
        table = _table("Margins", [("margin", False)] + [(x, True) for x in labels]
                       + [(f"change {x}", True) for x in labels[1:]])  # fmt: skip
        for m in comparison.margins:
            values = [_number(v) if not isinstance(v, list) else
                      "[" + ", ".join(_number(x) for x in v) + "]" for v in m.values]  # fmt: skip
            table.add_row(_literal(m.key), *values, *(signed(d) for d in m.deltas[1:]))
        _print_table(console, table)
    notes = list(comparison.notes)
    if not comparison.ranking:
        notes.append("no file has a sensor ranking (assessed with --no-sensitivity)")
    if not comparison.margins:
        notes.append("no file has margins: there are no margin changes to show")
    for note in notes:
        console.print(f"note: {_literal(note)}")


def _print_rank_changes(console, comparison, labels: list[str]) -> None:
    from safetykit.report.compare_section import signed

    names = list(dict.fromkeys(change.ranking for change in comparison.ranking))
    for name in names:
        columns = [("sensor", False)] + [(f"rank {x}", True) for x in labels]
        columns += [(f"change {x}", True) for x in labels[1:]]
        table = _table(f"Sensor ranking ({_literal(name)})", columns)
        for change in comparison.ranking:
            if change.ranking == name:
                ranks = [_number(r) for r in change.ranks]
                deltas = [signed(d) for d in change.rank_deltas[1:]]
                table.add_row(_literal(change.sensor), *ranks, *deltas)
        _print_table(console, table)


@app.command()
def validate(spec: SpecArg) -> None:
    """Check a spec and print what it resolves to (derived values, validity checks)."""
    from safetykit.fusion import resolve
    from safetykit.model import model_for_spec
    from safetykit.spec import load_spec

    loaded = load_spec(spec)
    fused = resolve(loaded)
    model = model_for_spec(loaded, None, fused)
    console = _console()
    rows = [
        ("obstacle density mu_O", f"{_number(loaded.obstacle_density, 6)} 1/m^2"),
        ("obstacle mean radius mu_R", f"{_number(loaded.obstacle_mean_radius, 6)} m"),
        ("region of interest R", f"{_number(loaded.roi_radius, 6)} m"),
        ("yellow band b_Y", f"{_number(loaded.yellow_band, 6)} m"),
        ("fused sigma", f"{_number(fused.fused_sigma_m, 6)} m"),
        ("fused bias", f"{_number(fused.fused_bias_m, 6)} m"),
        ("fusion weights sum", _number(fused.weight_sum, 6)),
        ("correlation min eigenvalue", _number(fused.correlation.min_eigenvalue, 6)),
        ("model variant", model.variant),
    ]
    with _stdout_may_close():
        console.print(f"{_literal(loaded.source_file)}: {_literal(loaded.name)} is a valid spec")
        for label, value in rows:
            console.print(f"  {label:<28} {value}")
        for i, mission in enumerate(model.missions):
            state = "valid" if mission.valid else "OUTSIDE the validity domain"
            console.print(f"  mission {i} ({_number(mission.length_m)} m): model {state}")
            for warning in mission.warnings:
                console.print(f"    - {_literal(warning)}")
        for warning in dict.fromkeys(fused.warnings + model.warnings):
            console.print(f"warning: {_literal(warning)}")


@app.command()
def robots() -> None:
    """List the built-in robots."""
    from safetykit.spec import builtin_robots, load_spec

    console = _console()
    with _stdout_may_close():
        for name, path in builtin_robots().items():
            spec = load_spec(path)
            first = (spec.description.strip().splitlines() or [""])[0]
            console.print(f"{name:<12} {_literal(spec.name)}: {_literal(first)}")


@app.command()
def schema() -> None:
    """Print the JSON Schema of the robot spec."""
    from safetykit.spec import spec_json_schema

    with _stdout_may_close():
        typer.echo(json.dumps(spec_json_schema(), indent=2))


@app.command()
def margins(
    spec: SpecArg,
    variant: Annotated[
        Variant | None, typer.Option(help="Model variant (default: the spec's).")
    ] = None,
) -> None:
    """Print each sensor's model margins: the largest sigma and bias at which every model
    criterion still passes (docs/margins.md)."""
    from safetykit.sensitivity.margins import margins as model_margins
    from safetykit.spec import load_spec

    loaded = load_spec(spec)
    result = model_margins(loaded, None if variant is None else variant.value)
    columns = [
        ("sensor", False),
        ("nominal sigma m", True),
        ("sigma_max m", True),
        ("bias_max m", True),
        ("limiting criterion", False),
    ]
    table = _table(f"Model margins ({result.variant} variant, others nominal)", columns)

    def cell(value) -> str:
        return "null" if value is None else _number(value)

    for m in result.model:
        limiting = m.limiting_criterion or m.bias_limiting_criterion or "-"
        if m.bias_limiting_criterion and m.bias_limiting_criterion != limiting:
            limiting += f" (bias: {m.bias_limiting_criterion})"
        table.add_row(
            _literal(m.sensor),
            _number(m.sigma_nominal_m),
            cell(m.sigma_max_m),
            cell(m.bias_max_m),
            limiting,
        )
    f = result.fused
    table.add_row(
        "all (fused)",
        _number(f.sigma_nominal_m),
        cell(f.sigma_max_m),
        "",
        f.limiting_criterion or "-",
    )
    console = _console()
    with _stdout_may_close():
        _print_table(console, table)
        console.print("null: no margin in the searched range (sensor range; fused: 10 b_Y)")
        for m in result.model:
            for note in m.notes:
                console.print(f"  {_literal(m.sensor)}: {_literal(note)}")
        for note in (*result.fused.notes, *result.notes):
            console.print(f"note: {_literal(note)}")


@app.command()
def sensitivity(
    spec: SpecArg,
    method: Annotated[str, typer.Option(help="sobol (with Morris screening) or morris.")] = "sobol",
    target: Annotated[str, typer.Option(help="model, or sim: also the simulator.")] = "model",
    samples: Annotated[
        int | None, typer.Option(help="Base sample N (Morris: trajectories) of the target.")
    ] = None,
    seed: Annotated[int, typer.Option(min=0, help="Seed (the same streams as assess).")] = 0,
    out: Annotated[
        Path | None,
        typer.Option(help="Also write <stem>.sensitivity.json into this folder."),
    ] = None,
    workers: Annotated[
        int | None, typer.Option(min=1, help="Simulator processes (default: all cores).")
    ] = None,
    max_robot_steps: MaxStepsOpt = None,
) -> None:
    """Rank the sensors by how much their errors matter: local, Morris, Sobol, faults."""
    import time
    from datetime import UTC, datetime

    import numpy as np

    from safetykit.results.io import created_folder
    from safetykit.sensitivity.analysis import analyse, check_samples
    from safetykit.spec import load_spec

    if method not in ("sobol", "morris") or target not in ("model", "sim"):
        raise UsageError("--method must be sobol or morris, and --target model or sim")
    if samples is not None:
        check_samples(samples, "--samples")
    loaded = load_spec(spec)
    stem = None
    if out is not None:
        from safetykit.results.io import SENSITIVITY_SUFFIXES

        (stem,) = _output_stems(out, [spec], [loaded], SENSITIVITY_SUFFIXES, fleet=False)
    console = _console()
    progress, factory = _progress_factory(console)
    sim = target == "sim"
    started = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    clock = time.perf_counter()
    with created_folder(out) if out is not None else nullcontext() as folder, progress:
        result = analyse(
            loaded,
            seed=np.random.SeedSequence(seed).spawn(2)[1],  # the stream assess gives this stage
            with_simulation=sim,
            method=method,
            samples=None if sim else samples,
            sim_samples=samples if sim else None,
            progress=factory if sim else None,
            workers=workers,
            max_robot_steps=max_robot_steps,
        )
        written = []
        if folder is not None:
            wall_s = round(time.perf_counter() - clock, 3)
            run = {"started": started, "seed": seed, "wall_s": wall_s,
                   "command": shlex.join(["safetykit", *sys.argv[1:]])}  # fmt: skip
            written = _write_sensitivity(folder, f"{stem}.sensitivity.json", loaded, result, run)
    with _stdout_may_close():
        _print_sensitivity(console, loaded, result, method, sim)
        for path in written:
            console.print(f"wrote {_literal(path)}")


def _write_sensitivity(folder: Path, name: str, spec, result, run) -> list[Path]:
    from safetykit.pipeline import display_path
    from safetykit.results import SpecInfo
    from safetykit.results.io import sensitivity_json

    info = SpecInfo(name=spec.name, path=display_path(spec), sha256=spec.sha256,
                    text=spec.source_text)  # fmt: skip
    return _publish(folder, {name: sensitivity_json(result, info, run).encode()}, [])


def _print_sensitivity(console, spec, result, method: str, sim: bool) -> None:
    index, conf = ("ST", "ST_conf") if method == "sobol" else ("mu_star", "mu_star_conf")
    analyses = [result.global_model] + ([result.simulation] if sim else [])
    for analysis in [a for a in analyses if a is not None]:
        outputs = analysis.indices_dict()
        table = _table(f"{method} {index} on the {analysis.target}",
                       [("factor", False)] + [(name, True) for name in outputs])  # fmt: skip
        for factor in analysis.factors:
            cells = [outputs[name][factor] for name in outputs]
            text = [
                "-" if c[index] is None else f"{_number(c[index], 3)} +/- {_number(c[conf], 2)}"
                for c in cells
            ]
            table.add_row(_literal(factor), *text)
        _print_table(console, table)
    ranking = _table(f"{_literal(spec.name)}: sensor ranking", [("rank", True), ("sensor", False),
                     ("score", True), ("critical", True), ("evidence", False)])  # fmt: skip
    for entry in result.ranking:
        tie = f" (tied with {', '.join(entry.tied_with)})" if entry.tied_with else ""
        critical = "yes" if entry.critical else ""
        ranking.add_row(str(entry.rank), _literal(entry.sensor), _number(entry.score, 3),
                        critical, _literal(entry.evidence + tie))  # fmt: skip
    _print_table(console, ranking)
    console.print(_literal(f"ranking rule: {result.ranking_rule}"))
    for note in [a.text for a in result.agreement] + [f"warning: {w}" for w in result.warnings]:
        console.print(_literal(note))


@app.command()
def reproduce(
    quick: Annotated[bool, typer.Option(help="Fewer episodes per point: a fast look.")] = False,
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("reports/validation"),
    seed: Annotated[int, typer.Option(min=0, help="Seed of every simulated episode.")] = 0,
    episodes: Annotated[
        int | None, typer.Option(help="Episodes per point (default 1000; 100 with --quick).")
    ] = None,
    workers: Annotated[
        int | None, typer.Option(min=1, help="Simulator processes (default: all cores).")
    ] = None,
) -> None:
    """Reproduce the paper's experiments (Sec. IV): model against simulator, claim by claim.

    Writes paper-validation.pdf, .csv (one row per point and source) and .md (the summary).
    """
    from safetykit.paper import run as validation
    from safetykit.results.io import created_folder

    count = episodes or (validation.QUICK_EPISODES if quick else validation.FULL_EPISODES)
    if count < 2:
        raise UsageError(f"--episodes must be at least 2 (for confidence intervals), got {count}")
    console = _console()
    progress, factory = _progress_factory(console)
    with created_folder(out) as folder, progress:
        result = validation.run_validation(
            validation.paper_grid(),
            seed=seed,
            episodes=count,
            quick=quick,
            workers=workers,
            progress=factory,
            command=shlex.join(["safetykit", *sys.argv[1:]]),
        )
        written = validation.write_outputs(result, folder)
    with _stdout_may_close():
        _print_claims(console, result, "quick" if quick else "full", count, written)


def _print_claims(console, result, kind: str, count: int, written) -> None:
    columns = [("#", True), ("claim", False), ("corrected", True), ("paper", True)]
    table = _table(f"The paper's claims ({kind} run, {count} episodes per point)", columns)
    for claim in result.claims:
        table.add_row(str(claim.number), claim.text, claim.verdict, claim.verdict_paper)
    _print_table(console, table)
    for e in result.errors:
        if e.scope == "all" and e.time_mape_pct is not None:
            console.print(
                f"{e.variant} ({e.evaluation}): mean |time error| {_number(e.time_mape_pct, 3)} "
                f"% over {e.points} points"
            )
    console.print(f"sweep constant: {result.calibration.note}")
    for path in written:
        console.print(f"wrote {_literal(path)}")


def main(argv: list[str] | None = None) -> int:
    """Console entry point: run the app and turn every error into one ``error:`` line.

    SIGINT, SIGTERM and SIGHUP stop the run (:mod:`safetykit.interrupt`): exit 128 + the
    signal's number with one line. ``argv=None`` is the real process (``sys.argv``): its
    signal handling then lasts through the interpreter's shutdown.
    """
    with interrupt.handled(process=argv is None):
        try:
            code = _run_app(argv)
        except interrupt.Interrupted as exc:
            interrupt.report(exc)
            return exc.exit_code
        try:
            if sys.stdout is not None:
                sys.stdout.flush()
        except BrokenPipeError:
            _silence_stdout()
        except (OSError, ValueError):  # no stdout to flush (closed, or an in-process caller)
            pass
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
            with _stdout_may_close():
                print(exc.format_message())
            return 0
        _error((exc.format_message().strip().splitlines() or ["bad usage"])[0])
        return 2
    except SafetykitError as exc:
        _error(str(exc))
        return exc.exit_code
    except BrokenPipeError:  # stdout closed where no command expected it: not a failure
        _silence_stdout()
        return 0
    except Exception as exc:  # a bug, not the user's fault: one line, exit 3
        _error(f"internal error: {type(exc).__name__}: {exc}")
        return 3
    return code if isinstance(code, int) else 0


def _error(message: str) -> None:
    """The one ``error:`` line on stderr (control characters shown as escapes, one line)."""
    line = _literal(message)
    if len(line) > 2000:  # a 5,000-digit number in a message is not worth a screenful
        line = line[:1000] + " ... " + line[-200:]
    if sys.stderr is not None:  # with stderr closed the exit code alone tells
        with suppress(OSError, ValueError):
            print(f"error: {line}", file=sys.stderr, flush=True)


if __name__ == "__main__":
    sys.exit(main())
