"""``safetykit sensitivity``: the sensitivity stage alone, printed and optionally written."""

from __future__ import annotations

import shlex
import sys
from contextlib import nullcontext
from pathlib import Path
from typing import Annotated

import typer

from safetykit.cli import common as ui
from safetykit.errors import UsageError


@ui.app.command()
def sensitivity(
    spec: ui.SpecArg,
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
    workers: ui.WorkersOpt = None,
    scheduler: ui.SchedulerOpt = None,
    max_robot_steps: ui.MaxStepsOpt = None,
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
    if scheduler is not None:  # it must look like a Dask address and answer, before any work
        from safetykit.sim.parallel import check_scheduler, scheduler_address

        scheduler = scheduler_address(scheduler)
        check_scheduler(scheduler)
    stem = None
    if out is not None:
        from safetykit.results.io import SENSITIVITY_SUFFIXES

        (stem,) = ui.output_stems(out, [spec], [loaded], SENSITIVITY_SUFFIXES, fleet=False)
    console = ui.new_console()
    progress, factory = ui.progress_factory(console)
    sim = target == "sim"
    started = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    clock = time.perf_counter()
    from safetykit.budget import check_budget, estimate_sensitivity

    work = estimate_sensitivity(
        loaded,
        quick=False,
        with_simulation=sim,
        method=method,
        samples=None if sim else samples,
        sim_samples=samples if sim else None,
        workers=workers,
    )
    check_budget(work, max_robot_steps)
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
            scheduler=scheduler if sim else None,
        )
        written = []
        if folder is not None:
            wall_s = round(time.perf_counter() - clock, 3)
            run = {"started": started, "seed": seed, "wall_s": wall_s,
                   "command": shlex.join(["safetykit", *sys.argv[1:]])}  # fmt: skip
            written = _write_sensitivity(folder, f"{stem}.sensitivity.json", loaded, result, run)
    with ui.stdout_may_close():
        _print_sensitivity(console, loaded, result, method, sim)
        for path in written:
            console.print(f"wrote {ui.literal(path)}")


def _write_sensitivity(folder: Path, name: str, spec, result, run) -> list[Path]:
    from safetykit.pipeline import display_path
    from safetykit.results import SpecInfo
    from safetykit.results.io import sensitivity_json

    info = SpecInfo(name=spec.name, path=display_path(spec), sha256=spec.sha256,
                    text=spec.source_text)  # fmt: skip
    return ui.publish(folder, {name: sensitivity_json(result, info, run).encode()}, [])


def _print_sensitivity(console, spec, result, method: str, sim: bool) -> None:
    index, conf = ("ST", "ST_conf") if method == "sobol" else ("mu_star", "mu_star_conf")
    analyses = [result.global_model] + ([result.simulation] if sim else [])
    for analysis in [a for a in analyses if a is not None]:
        outputs = analysis.indices_dict()
        table = ui.new_table(f"{method} {index} on the {analysis.target}",
                       [("factor", False)] + [(name, True) for name in outputs])  # fmt: skip
        for factor in analysis.factors:
            cells = [outputs[name][factor] for name in outputs]
            text = [
                "-" if c[index] is None else f"{ui.number(c[index], 3)} +/- {ui.number(c[conf], 2)}"
                for c in cells
            ]
            table.add_row(ui.literal(factor), *text)
        ui.print_table(console, table)
    print_rankings(console, spec.name, result.ranking)
    for note in [a.text for a in result.agreement] + [f"warning: {w}" for w in result.warnings]:
        console.print(ui.literal(note))


def _side(side, missing: str) -> str:
    if side is None:
        return missing
    if side.share is None:
        return "did not vary"
    lo, hi = side.ci95
    return f"{ui.number(side.share, 3)} [{ui.number(lo, 3)}, {ui.number(hi, 3)}]"


def print_rankings(console, name: str, rankings) -> None:
    """The safety, availability and efficiency rankings, one table each: the score's
    source, the model's and the simulator's shares side by side, ``agree``; then the
    validation findings and the rules (docs/results.md, ``ranking``)."""
    columns = [("rank", True), ("sensor", False), ("share [95 % CI]", True), ("critical", True),
               ("model", True), ("simulator", True), ("agree", True)]  # fmt: skip
    agree = {True: "yes", False: "NO", None: "-"}
    for group in rankings.groups:
        flag = "" if group.converged else " (PROVISIONAL: not converged)"
        title = f"{name}: {group.group} ranking ({group.basis}){flag}"
        if not group.entries:
            console.print(ui.literal(f"{title}: {group.note}"))
            continue
        title = ui.literal(title)
        table = ui.new_table(title, columns)
        for e in group.entries:
            lo, hi = e.ci95
            share = f"{ui.number(e.score, 3)} [{ui.number(lo, 3)}, {ui.number(hi, 3)}]"
            table.add_row(str(e.rank), ui.literal(e.sensor), share, "yes" if e.critical else "",
                          _side(e.model, "not modelled"), _side(e.simulation, "not run"),
                          agree[e.agree])  # fmt: skip
        ui.print_table(console, table)
        if group.note:
            console.print(ui.literal(f"{group.group}: {group.note}"))
    for finding in rankings.findings:
        console.print(ui.literal(f"validation finding: {finding.text}"))
    console.print(ui.literal(f"ranking rule: {rankings.safety.rule}"))
