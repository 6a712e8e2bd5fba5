"""The command line's commands and options: what ``safetykit --help`` shows (docs/cli.md).

Each command's signature is here and its work in :mod:`safetykit.cli.actions`, which this
module imports when a command runs (:func:`actions_module`), so the help of every command
answers without loading numpy, scipy, pydantic or the report.
"""

from __future__ import annotations

from enum import StrEnum
from pathlib import Path
from types import ModuleType
from typing import Annotated

import typer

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
VariantOpt = Annotated[Variant | None, typer.Option(help="Model variant (default: the spec's).")]
WorkersOpt = Annotated[
    int | None, typer.Option(min=1, help="Simulator processes (default: all cores).")
]


def actions_module() -> ModuleType:
    """The commands' work, imported on first use (the command line's one deferred import:
    it holds the whole numeric stack, which ``--help`` must not pay for)."""
    from safetykit.cli import actions as work

    return work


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
    variant: VariantOpt = None,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    max_robot_steps: MaxStepsOpt = None,
    rare_event: Annotated[
        bool,
        typer.Option(
            "--rare-event",
            help="Also estimate each mission's collisions by rare-event sampling "
            "(importance sampling of lasting sensor errors, else subset simulation).",
        ),
    ] = False,
    resume: Annotated[
        bool,
        typer.Option(
            "--resume",
            help="Continue an interrupted run from its checkpoints in OUT/<stem>.run/.",
        ),
    ] = False,
) -> None:
    """Assess robot specs: model, simulation, sensitivity, criteria, JSON and PDF."""
    actions_module().assess(**locals())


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
    actions_module().compare(**locals())


@app.command()
def margins(spec: SpecArg, variant: VariantOpt = None) -> None:
    """Print each sensor's model margins: the largest sigma and bias at which every model
    criterion still passes (docs/margins.md)."""
    actions_module().margins(**locals())


@app.command()
def reproduce(
    quick: Annotated[bool, typer.Option(help="Fewer episodes per point: a fast look.")] = False,
    out: Annotated[Path, typer.Option(help="Output folder.")] = Path("reports/validation"),
    seed: Annotated[int, typer.Option(min=0, help="Seed of every simulated episode.")] = 0,
    episodes: Annotated[
        int | None, typer.Option(help="Episodes per point (default 1000; 100 with --quick).")
    ] = None,
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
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
    actions_module().reproduce(**locals())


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
    workers: WorkersOpt = None,
    scheduler: SchedulerOpt = None,
    max_robot_steps: MaxStepsOpt = None,
) -> None:
    """Rank the sensors by how much their errors matter: local, Morris, Sobol, faults."""
    actions_module().sensitivity(**locals())


@app.command()
def validate(spec: SpecArg) -> None:
    """Check a spec and print what it resolves to (derived values, validity checks)."""
    actions_module().validate(**locals())


@app.command()
def robots() -> None:
    """List the built-in robots."""
    actions_module().robots(**locals())


@app.command()
def schema(
    results: Annotated[
        bool, typer.Option("--results", help="The results file's schema instead.")
    ] = False,
) -> None:
    """Print the JSON Schema of the robot spec (or, with --results, of the results file)."""
    actions_module().schema(**locals())
