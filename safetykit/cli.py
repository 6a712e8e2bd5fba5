"""The ``safetykit`` command line: the only module that talks to the console.

It parses arguments, calls :func:`safetykit.pipeline.assess` and the report renderer, and owns
the exit codes of docs/cli.md: 0 all criteria passed (or none given), 1 at least
one failed, 2 bad input or usage (one ``error:`` line, nothing written), 3 anything else.
Heavy modules are imported inside the commands, so ``safetykit --help`` starts fast.
"""

from __future__ import annotations

import json
import os
import shlex
import sys
from enum import StrEnum
from pathlib import Path
from typing import Annotated

import typer

from safetykit.errors import SafetykitError, UsageError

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


def _out_dir(path: Path) -> Path:
    """Create the output folder or fail with a usage error before any work is done."""
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"{path}: cannot create the output folder: {exc.strerror}") from None
    if not path.is_dir() or not os.access(path, os.W_OK | os.X_OK):
        raise UsageError(f"{path}: the output folder is not writable")
    return path


def _console(stderr: bool = False):
    from rich.console import Console

    console = Console(stderr=stderr, highlight=False)
    if not console.is_terminal:  # a log or a pipe: wide enough that tables are not cut
        console = Console(stderr=stderr, highlight=False, width=120)
    return console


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
        int | None, typer.Option(min=1, help="Simulated episodes per mission.")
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
    scheduler: Annotated[
        str | None, typer.Option(help="Address of a Dask scheduler to run the simulator on.")
    ] = None,
) -> None:
    """Assess robot specs: model, simulation, sensitivity, criteria, JSON and PDF."""
    from safetykit.pipeline import Options
    from safetykit.pipeline import assess as run_assessment
    from safetykit.results import assessment_json, write_files_atomic
    from safetykit.spec import load_spec

    loaded = [load_spec(s) for s in specs]  # every spec is checked before any work is done
    folder = _out_dir(out)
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
    )
    console = _console()
    progress, factory = _progress_factory(console)
    assessments = []
    with progress:
        for spec in loaded:
            assessments.append(run_assessment(spec, options, factory))
    outputs: dict[Path, bytes] = {}
    for assessment in assessments:
        stem = folder / Path(assessment.spec.source_file).stem
        outputs[stem.with_suffix(".json")] = assessment_json(assessment).encode()
        if not no_pdf or html:
            from safetykit.report import render_html, render_pdf

            page = render_html(assessment)
            if html:
                outputs[stem.with_suffix(".html")] = page.encode()
            if not no_pdf:
                outputs[stem.with_suffix(".pdf")] = render_pdf(page)
    if len(assessments) > 1 and not no_pdf:
        from safetykit.report import render_fleet_pdf

        outputs[folder / "fleet.pdf"] = render_fleet_pdf(assessments)
    try:
        write_files_atomic(outputs)
    except OSError as exc:
        where = exc.filename or folder
        raise UsageError(f"{where}: cannot write the results: {exc.strerror or exc}") from None
    _print_verdicts(console, assessments, sorted(outputs))
    failed = any(a.verdict == "fail" for a in assessments)
    raise typer.Exit(1 if failed else 0)


def _print_verdicts(console, assessments, written: list[Path]) -> None:
    from rich.table import Table

    for assessment in assessments:
        table = Table(title=f"{assessment.spec.name}: {assessment.verdict.upper()}")
        for column in ("metric", "source", "mission", "limit", "value", "bound", "result"):
            table.add_column(column)
        for c in assessment.criteria:
            table.add_row(
                c.metric,
                c.source,
                f"{c.mission} ({c.length_m:g} m)",
                f"{c.kind} {c.limit:g}",
                "-" if c.value is None else f"{c.value:.4g}",
                "-" if c.bound is None else f"{c.bound:.4g}",
                "pass" if c.passed else "FAIL",
            )
        console.print(table)
        for warning in assessment.warnings:
            console.print(f"warning: {warning}")
    for path in written:
        console.print(f"wrote {path}")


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
    console.print(f"{loaded.source_file}: {loaded.name} is a valid spec")
    rows = [
        ("obstacle density mu_O", f"{loaded.obstacle_density:.6g} 1/m^2"),
        ("obstacle mean radius mu_R", f"{loaded.obstacle_mean_radius:.6g} m"),
        ("region of interest R", f"{loaded.roi_radius:.6g} m"),
        ("yellow band b_Y", f"{loaded.yellow_band:.6g} m"),
        ("fused sigma", f"{fused.fused_sigma_m:.6g} m"),
        ("fused bias", f"{fused.fused_bias_m:.6g} m"),
        ("fusion weights sum", f"{fused.weight_sum:.6g}"),
        ("correlation min eigenvalue", f"{fused.correlation.min_eigenvalue:.6g}"),
        ("model variant", model.variant),
    ]
    for label, value in rows:
        console.print(f"  {label:<28} {value}")
    for i, mission in enumerate(model.missions):
        state = "valid" if mission.valid else "OUTSIDE the validity domain"
        console.print(f"  mission {i} ({mission.length_m:g} m): model {state}")
        for warning in mission.warnings:
            console.print(f"    - {warning}")
    for warning in dict.fromkeys(fused.warnings + model.warnings):
        console.print(f"warning: {warning}")


@app.command()
def robots() -> None:
    """List the built-in robots."""
    from safetykit.spec import builtin_robots, load_spec

    console = _console()
    for name, path in builtin_robots().items():
        spec = load_spec(path)
        console.print(f"{name:<12} {spec.name}: {spec.description.strip().splitlines()[0]}")


@app.command()
def schema() -> None:
    """Print the JSON Schema of the robot spec."""
    from safetykit.spec import spec_json_schema

    typer.echo(json.dumps(spec_json_schema(), indent=2))


@app.command()
def sensitivity(
    spec: SpecArg,
    method: Annotated[str, typer.Option(help="sobol (with Morris screening) or morris.")] = "sobol",
    target: Annotated[str, typer.Option(help="model, or sim: also the simulator.")] = "model",
    samples: Annotated[
        int | None, typer.Option(help="Base sample N (Morris: trajectories) of the target.")
    ] = None,
    seed: Annotated[int, typer.Option(min=0, help="Seed (the same streams as assess).")] = 0,
) -> None:
    """Rank the sensors by how much their errors matter: local, Morris, Sobol, faults."""
    import numpy as np
    from rich.markup import escape
    from rich.table import Table

    from safetykit.sensitivity.analysis import analyse, check_samples
    from safetykit.spec import load_spec

    if method not in ("sobol", "morris") or target not in ("model", "sim"):
        raise UsageError("--method must be sobol or morris, and --target model or sim")
    if samples is not None:
        check_samples(samples, "--samples")
    loaded = load_spec(spec)
    console = _console()
    progress, factory = _progress_factory(console)
    sim = target == "sim"
    with progress:
        result = analyse(
            loaded,
            seed=np.random.SeedSequence(seed).spawn(2)[1],  # the stream assess gives this stage
            with_simulation=sim,
            method=method,
            samples=None if sim else samples,
            sim_samples=samples if sim else None,
            progress=factory if sim else None,
        )
    index, conf = ("ST", "ST_conf") if method == "sobol" else ("mu_star", "mu_star_conf")
    for analysis in [result.global_model] + ([result.simulation] if sim else []):
        outputs = analysis.indices_dict()
        table = Table(title=f"{method} {index} on the {analysis.target}")
        for column in ("factor", *outputs):
            table.add_column(column)
        for factor in analysis.factors:
            cells = [outputs[name][factor] for name in outputs]
            text = ["-" if c[index] is None else f"{c[index]:.3g} +/- {c[conf]:.2g}" for c in cells]
            table.add_row(escape(factor), *text)
        console.print(table)
    ranking = Table(title=f"{loaded.name}: sensor ranking")
    for column in ("rank", "sensor", "score", "critical", "evidence"):
        ranking.add_column(column)
    for entry in result.ranking:
        tie = f" (tied with {', '.join(entry.tied_with)})" if entry.tied_with else ""
        critical = "yes" if entry.critical else ""
        ranking.add_row(str(entry.rank), entry.sensor, f"{entry.score:.3f}", critical,
                        escape(entry.evidence + tie))  # fmt: skip
    console.print(ranking)
    console.print(escape(f"ranking rule: {result.ranking_rule}"))
    for note in [a.text for a in result.agreement] + [f"warning: {w}" for w in result.warnings]:
        console.print(escape(note))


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
    from rich.table import Table

    from safetykit.paper import run as validation

    count = episodes or (validation.QUICK_EPISODES if quick else validation.FULL_EPISODES)
    if count < 2:
        raise UsageError(f"--episodes must be at least 2 (for confidence intervals), got {count}")
    folder = _out_dir(out)
    console = _console()
    progress, factory = _progress_factory(console)
    with progress:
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
    kind = "quick" if quick else "full"
    table = Table(title=f"The paper's claims ({kind} run, {count} episodes per point)")
    for column in ("#", "claim", "corrected", "paper"):
        table.add_column(column)
    for claim in result.claims:
        table.add_row(str(claim.number), claim.text, claim.verdict, claim.verdict_paper)
    console.print(table)
    for e in result.errors:
        if e.scope == "all" and e.time_mape_pct is not None:
            console.print(
                f"{e.variant} ({e.evaluation}): mean |time error| {e.time_mape_pct:.3g} % over "
                f"{e.points} points"
            )
    console.print(f"sweep constant: {result.calibration.note}")
    for path in written:
        console.print(f"wrote {path}")


def main(argv: list[str] | None = None) -> int:
    """Console entry point: run the app and turn every error into one ``error:`` line."""
    try:
        code = app(args=argv, standalone_mode=False)
    except typer.Exit as exc:
        return exc.exit_code
    except typer.Abort:
        print("error: aborted", file=sys.stderr)
        return 130
    except typer.TyperException as exc:  # click's usage errors, as typer vendors click
        if type(exc).__name__ == "NoArgsIsHelpError":
            print(exc.format_message())
            return 0
        first = exc.format_message().strip().splitlines()[0]
        print(f"error: {first}", file=sys.stderr)
        return 2
    except SafetykitError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return exc.exit_code
    except Exception as exc:  # a bug, not the user's fault: one line, exit 3
        print(f"error: internal error: {type(exc).__name__}: {exc}", file=sys.stderr)
        return 3
    return code if isinstance(code, int) else 0


if __name__ == "__main__":
    sys.exit(main())
