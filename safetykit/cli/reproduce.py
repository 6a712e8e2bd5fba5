"""``safetykit reproduce``: the paper's experiments, model against simulator, claim by claim."""

from __future__ import annotations

import shlex
import sys
from pathlib import Path
from typing import Annotated

import typer

from safetykit.cli import common as ui
from safetykit.errors import UsageError


@ui.app.command()
def reproduce(
    quick: Annotated[bool, typer.Option(help="Fewer episodes per point: a fast look.")] = False,
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("reports/validation"),
    seed: Annotated[int, typer.Option(min=0, help="Seed of every simulated episode.")] = 0,
    episodes: Annotated[
        int | None, typer.Option(help="Episodes per point (default 1000; 100 with --quick).")
    ] = None,
    workers: ui.WorkersOpt = None,
    scheduler: ui.SchedulerOpt = None,
    model_grid: Annotated[
        bool,
        typer.Option(
            "--model-grid",
            help="Also run the model-validation grid: re-fit the persistent variant's approach "
            "speed on its fitting half, every variant's errors on the held-out half.",
        ),
    ] = False,
) -> None:
    """Reproduce the paper's experiments (Sec. IV): model against simulator, claim by claim.

    Writes paper-validation.pdf, .csv (one row per point and source) and .md (the summary);
    with --model-grid also model-validation.md and .json (docs/model-validation.md).
    """
    from safetykit import paper as validation
    from safetykit.results.io import created_folder

    count = episodes or (validation.QUICK_EPISODES if quick else validation.FULL_EPISODES)
    if count < 2:
        raise UsageError(f"--episodes must be at least 2 (for confidence intervals), got {count}")
    if scheduler is not None:  # it must look like a Dask address and answer, before any work
        from safetykit.sim.parallel import check_scheduler, scheduler_address

        scheduler = scheduler_address(scheduler)
        check_scheduler(scheduler)
    console = ui.new_console()
    progress, factory = ui.progress_factory(console)
    with created_folder(out) as folder, progress:
        result = validation.run_validation(
            validation.paper_grid(),
            seed=seed,
            episodes=count,
            quick=quick,
            workers=workers,
            scheduler=scheduler,
            progress=factory,
            command=shlex.join(["safetykit", *sys.argv[1:]]),
        )
        grid = None
        if model_grid:
            from safetykit.paper import modelgrid

            grid = modelgrid.run_model_grid(
                seed=seed,
                episodes=modelgrid.QUICK_EPISODES if quick else modelgrid.EPISODES,
                quick=quick,
                workers=workers,
                progress=factory,
                command=shlex.join(["safetykit", *sys.argv[1:]]),
            )
        written = validation.write_outputs(result, folder, model_grid=grid)
    with ui.stdout_may_close():
        _print_claims(console, result, "quick" if quick else "full", count, written, grid)


def _print_claims(console, result, kind: str, count: int, written, grid=None) -> None:
    columns = [("#", True), ("claim", False), ("corrected", True), ("paper", True),
               ("Algorithm 1", True)]  # fmt: skip
    table = ui.new_table(f"The paper's claims ({kind} run, {count} episodes per point)", columns)
    for claim in result.claims:
        table.add_row(str(claim.number), claim.text, claim.verdict, claim.verdict_paper,
                      claim.verdict_algorithm1 or "-")  # fmt: skip
    ui.print_table(console, table)
    for e in result.errors:
        if e.scope == "all" and e.time_mape_pct is not None:
            console.print(
                f"{e.variant} ({e.evaluation}): mean |time error| {ui.number(e.time_mape_pct, 3)} "
                f"% over {e.points} points"
            )
    console.print(f"sweep constant: {result.calibration.note}")
    if grid is not None:
        console.print(f"model grid: {grid.fit.note}; default: {grid.default.reason}")
    for path in written:
        console.print(f"wrote {ui.literal(path)}")
