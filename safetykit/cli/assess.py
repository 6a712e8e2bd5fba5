"""``safetykit assess``: assess specs, write their JSON and PDF, print the verdicts."""

from __future__ import annotations

import logging
import shlex
import sys
from pathlib import Path
from typing import Annotated

import typer

from safetykit.cli import common as ui


@ui.app.command()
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
        ui.Variant | None, typer.Option(help="Model variant (default: the spec's).")
    ] = None,
    workers: ui.WorkersOpt = None,
    scheduler: ui.SchedulerOpt = None,
    max_robot_steps: ui.MaxStepsOpt = None,
    rare_event: Annotated[
        bool,
        typer.Option(
            "--rare-event",
            help="Also estimate each mission's collisions by rare-event sampling "
            "(importance sampling of lasting sensor errors, else subset simulation).",
        ),
    ] = False,
) -> None:
    """Assess robot specs: model, simulation, sensitivity, criteria, JSON and PDF."""
    from safetykit.budget import check_budget, estimate_work
    from safetykit.judge.criteria import fleet_exit_code
    from safetykit.pipeline import Options
    from safetykit.pipeline import run as run_assessment
    from safetykit.results.io import ASSESS_SUFFIXES, FLEET_REPORT, assessment_json, created_folder
    from safetykit.sim.parallel import check_scheduler, scheduler_address
    from safetykit.spec import load_spec

    if scheduler is not None:  # it must look like a Dask address before anything is tried
        scheduler = scheduler_address(scheduler)
    loaded = [load_spec(s) for s in specs]  # every spec is checked before any work is done
    fleet = len(loaded) > 1 and not no_pdf
    stems = ui.output_stems(out, specs, loaded, ASSESS_SUFFIXES, fleet)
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
        rare_event=rare_event,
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
    console = ui.new_console()
    progress, factory = ui.progress_factory(console)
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
        written = ui.publish(folder, files, stale)
    with ui.stdout_may_close():
        _print_verdicts(console, assessments, written)
    raise typer.Exit(fleet_exit_code(a.verdict for a in assessments))


def _episodes_needed(c) -> str:
    """An inconclusive row's episodes per mission to decide; ``-`` if more cannot decide."""
    if c.status != "inconclusive":
        return ""
    return "-" if c.episodes_needed is None else f"{c.episodes_needed:,}"


def _print_verdicts(console, assessments, written: list[Path]) -> None:
    for assessment in assessments:
        title = f"{ui.literal(assessment.spec.name)}: {assessment.verdict.upper()}"
        columns = [("metric", False), ("source", False), ("mission", False), ("limit", True),
                   ("value", True), ("bound", True), ("status", True),
                   ("episodes needed", True)]  # fmt: skip
        table = ui.new_table(title, columns)
        for c in assessment.criteria:
            table.add_row(
                ui.literal(c.metric),
                ui.literal(c.source),
                f"{c.mission} ({ui.number(c.length_m)} m)",
                f"{c.kind} {ui.number(c.limit, floor=0.0)}",
                ui.number(c.value),
                ui.number(c.bound),
                ui.STATUS_TEXT[c.status],
                _episodes_needed(c),
            )
        ui.print_table(console, table)
        for warning in assessment.warnings:
            console.print(f"warning: {ui.literal(warning)}")
    for path in written:
        console.print(f"wrote {ui.literal(path)}")
