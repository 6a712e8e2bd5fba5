"""The work of each command (the signatures are in :mod:`safetykit.cli.commands`): load the
specs, run the stages, publish the files, print the tables, raise the exit code.

Everything a spec supplies (names, descriptions, file names, warnings) is printed through
:func:`literal`, on a console with rich markup and emoji codes off, so it shows as written.
"""

from __future__ import annotations

import json
import logging
import os
import shlex
import sys
import time
from contextlib import nullcontext
from dataclasses import replace
from datetime import UTC, datetime
from enum import StrEnum
from pathlib import Path
from typing import Any

import numpy as np
import typer

from safetykit import paper as validation
from safetykit.budget import Options, check_budget, estimate_sensitivity, estimate_work
from safetykit.cli import console as ui
from safetykit.cli import interrupt
from safetykit.cli.checkpoints import close_runs, open_runs
from safetykit.compare import COMPARE_REPORT, compare_files
from safetykit.errors import UsageError
from safetykit.judge.criteria import fleet_exit_code, judge_dose_level
from safetykit.model import model_for_spec
from safetykit.model.fusion import resolve
from safetykit.paper import modelgrid
from safetykit.pipeline import display_path
from safetykit.pipeline import run as run_assessment
from safetykit.report import render_compare_pdf, render_fleet_pdf, render_html, render_pdf
from safetykit.report.comparison import signed
from safetykit.report.text import DISPLAY_FLOOR, STATUS_LABELS, fmt
from safetykit.report.text import literal as report_literal
from safetykit.results import SpecInfo, results_json_schema
from safetykit.results.criteria import criterion_key, uncounted_criteria
from safetykit.results.io import (
    ASSESS_SUFFIXES,
    FLEET_REPORT,
    SENSITIVITY_SUFFIXES,
    assessment_json,
    check_outputs,
    created_folder,
    output_stem,
    sensitivity_json,
)
from safetykit.results.io import publish as publish_files
from safetykit.sensitivity.analysis import analyse, check_samples
from safetykit.sensitivity.criticality import criticality
from safetykit.sensitivity.margins import margins as model_margins
from safetykit.sensitivity.ranking import rank_by_criticality
from safetykit.sim.checkpoint import ChunkStore
from safetykit.sim.parallel import check_scheduler, scheduler_address
from safetykit.sim.params import params_from_spec
from safetykit.spec import builtin_robots, load_spec, spec_json_schema

_SINGLE_LINE = str.maketrans({"\t": "\\t", "\n": "\\n"})

FORECAST_FROM_S = 10.0
"""Shortest estimated run [s] (its typical end) that `assess` forecasts before the work."""


def literal(text: object) -> str:
    r"""``text`` as the console shows it, on one line (docs/cli.md, "What the console shows").

    The report's rule (:func:`safetykit.report.text.literal`: controls, terminal escapes,
    bidirectional overrides and zero-width marks as visible escapes, an escape character as
    the four characters ``\x1b``) and, the console giving each item one line, tab and
    newline as ``\t`` and ``\n``. The console has markup off, so ``[bold]`` and ``:emoji:``
    codes also show as typed.
    """
    return report_literal(str(text)).translate(_SINGLE_LINE)


def number(value, digits: int = 4, *, floor: float | None = None) -> str:
    """The report's number format (:func:`safetykit.report.text.fmt`): magnitudes below
    :data:`~safetykit.report.text.DISPLAY_FLOOR` print as 0, ``floor=0.0`` for a spec's own
    number (a criterion's limit), which is never floored."""
    return fmt(value, digits, DISPLAY_FLOOR if floor is None else floor)


def output_stems(out: Path, given: list[str], loaded, suffixes, fleet: bool) -> list[str]:
    """Each spec's output stem, its set (``stem + suffix``) checked before any work against
    the others, the fleet report and the inputs (docs/cli.md, "Output names")."""
    sets = [
        (literal(name), [output_stem(spec.source_file) + suffix for suffix in suffixes])
        for name, spec in zip(given, loaded, strict=True)
    ]
    if fleet:
        sets.append(("the fleet report", [FLEET_REPORT]))
    inputs = [spec.source_file for spec in loaded if os.path.isfile(spec.source_file)]
    check_outputs(out, sets, inputs)  # OptionError: exit 2
    return [output_stem(spec.source_file) for spec in loaded]


def command_line() -> str:
    """This run's command line as a shell would take it, for the results' provenance."""
    return shlex.join(["safetykit", *sys.argv[1:]])


def answering_scheduler(address: str | None) -> str | None:
    """The Dask scheduler's address, checked to look like one and to answer (else exit 2)."""
    if address is None:
        return None
    address = scheduler_address(address)
    check_scheduler(address)
    return address


def publish(folder: Path, files: dict[str, bytes], stale: list[str]) -> list[Path]:
    """Publish the run's files together (:func:`safetykit.results.io.publish`)."""
    try:
        return publish_files(folder, files, stale=stale, commit=interrupt.committing)
    except OSError as exc:
        where = exc.filename or folder
        raise UsageError(f"{where}: cannot write the results: {exc.strerror or exc}") from None


def assess(
    *,
    specs: list[str],
    out: Path,
    seed: int,
    episodes: int | None,
    quick: bool,
    no_sim: bool,
    no_sensitivity: bool,
    no_pdf: bool,
    html: bool,
    variant: StrEnum | None,
    workers: int | None,
    scheduler: str | None,
    max_robot_steps: int | None,
    rare_event: bool,
    resume: bool,
) -> None:
    """The work of ``safetykit assess``."""
    if scheduler is not None:  # it must look like a Dask address before anything is tried
        scheduler = scheduler_address(scheduler)
    loaded = [load_spec(s) for s in specs]  # every spec is checked before any work is done
    fleet = len(loaded) > 1 and not no_pdf
    stems = output_stems(out, specs, loaded, ASSESS_SUFFIXES, fleet)
    options = Options(
        seed=seed,
        episodes=episodes,
        simulate=not no_sim,
        sensitivity=not no_sensitivity,
        variant=variant.value if variant else None,
        quick=quick,
        workers=workers,
        scheduler=scheduler,
        command=command_line(),
        max_robot_steps=max_robot_steps,
        rare_event=rare_event,
    )
    # Every spec's budget before any spec's work (the pipeline checks its own spec again,
    # and logs the long-run estimate then, when that spec starts).
    budget_log = logging.getLogger("safetykit.budget")
    level = budget_log.level
    budget_log.setLevel(logging.ERROR)
    forecasts = []
    try:
        for spec in loaded:
            estimate = check_budget(estimate_work(spec, options), max_robot_steps)
            if estimate.wall_s_typical >= FORECAST_FROM_S:
                forecasts.append(f"safetykit: {spec.name}: {estimate.forecast()}")
    finally:
        budget_log.setLevel(level)
    if scheduler is not None and options.simulate:
        check_scheduler(scheduler)  # an address nothing answers on: exit 2 within 5 s
    console = ui.new_console()
    progress, factory = ui.progress_factory(console)
    for line in forecasts:  # before the work, on standard error (docs/cli.md, "Progress")
        print(line, file=sys.stderr, flush=True)
    with created_folder(out) as folder:
        # Each spec's finished chunks are kept in DIR/<stem>.run until its results are
        # written (docs/campaigns.md); an earlier run's are continued only with --resume.
        stores: list[ChunkStore] = []
        try:
            stores.extend(open_runs(folder, loaded, stems, options, resume))
            with progress:
                assessments = [
                    run_assessment(spec, replace(options, checkpoints=store), factory)
                    for spec, store in zip(loaded, stores, strict=True)
                ]
            files: dict[str, bytes] = {}
            for assessment, stem in zip(assessments, stems, strict=True):
                files[f"{stem}.json"] = assessment_json(assessment).encode()
                if not no_pdf or html:
                    page = render_html(assessment)
                    if html:
                        files[f"{stem}.html"] = page.encode()
                    if not no_pdf:
                        files[f"{stem}.pdf"] = render_pdf(page)
            if fleet:
                files[FLEET_REPORT] = render_fleet_pdf(assessments)
            # A spec's set is all of ASSESS_SUFFIXES: members this run does not write (an
            # older PDF beside a --no-pdf JSON) would describe another run, so they go.
            stale = [stem + suffix for stem in stems for suffix in ASSESS_SUFFIXES]
            written = publish(folder, files, stale)
        except BaseException as exc:
            close_runs(stores, exc)
            raise
        close_runs(stores, None)
    with ui.stdout_may_close():
        print_verdicts(console, assessments, written)
    raise typer.Exit(fleet_exit_code(a.verdict for a in assessments))


def _episodes_needed(c) -> str:
    """An inconclusive row's episodes per mission to decide; ``-`` if more cannot decide."""
    if c.status != "inconclusive":
        return ""
    return "-" if c.episodes_needed is None else f"{c.episodes_needed:,}"


def print_verdicts(console, assessments, written: list[Path]) -> None:
    for assessment in assessments:
        table = ui.new_table(
            f"{literal(assessment.spec.name)}: {assessment.verdict.upper()}",
            ["metric", "source", "mission", "limit", "value", "bound", "status", "episodes needed"],
            text=("metric", "source", "mission"),
        )
        for c in assessment.criteria:
            table.add_row(
                literal(c.metric),
                literal(c.source),
                f"{c.mission} ({number(c.length_m)} m)",
                f"{c.kind} {number(c.limit, floor=0.0)}",
                number(c.value),
                number(c.bound),
                STATUS_LABELS[c.status] + ("" if c.counts_in_verdict else " *"),
                _episodes_needed(c),
            )
        ui.print_table(console, table)
        for line in _uncounted_lines(assessment.criteria):
            console.print(literal(line))
        for warning in assessment.warnings:
            console.print(f"warning: {literal(warning)}")
    for path in written:
        console.print(f"wrote {literal(path)}")


def _uncounted_lines(criteria) -> list[str]:
    """Under the verdict table: what ``*`` means, each criterion without a counting row
    (the verdict cannot pass then) and why its rows do not count (docs/results.md, "Which
    rows count")."""
    lines = []
    if any(not c.counts_in_verdict for c in criteria):
        lines.append(
            "* not counted in the verdict: a model row the simulator does not corroborate "
            "(docs/results.md, 'Which rows count')"
        )
    for metric, kind, limit, mission in uncounted_criteria(criteria):
        why = sorted(
            {
                c.note.split("not counted in the verdict: ", 1)[-1]
                for c in criteria
                if criterion_key(c) == (metric, kind, limit, mission) and not c.counts_in_verdict
            }
        )
        lines.append(
            f"no counting row judges {metric} {kind} {number(limit, floor=0.0)} on mission "
            f"{mission}, so the verdict cannot be pass ({'; '.join(why)})"
        )
    return lines


def compare(*, files: list[Path], out: Path | None) -> None:
    """The work of ``safetykit compare``."""
    comparison = compare_files(files)  # every file is read and checked before anything else
    written: list[Path] = []
    if out is not None:
        check_outputs(out, [("the comparison", [COMPARE_REPORT])], files)
        pdf = render_compare_pdf(comparison)
        with created_folder(out) as folder:
            written = publish(folder, {COMPARE_REPORT: pdf}, [])
    console = ui.new_console()
    with ui.stdout_may_close():
        _print_comparison(console, comparison)
        for path in written:
            console.print(f"wrote {literal(path)}")


def _cell_status(cell) -> str:
    if cell is None:
        return "absent"
    text = STATUS_LABELS[cell.status]
    if cell.status == "inconclusive" and cell.episodes_needed is not None:
        text += f" ({cell.episodes_needed:,})"  # docs/cli.md: episodes needed
    return text if cell.counts_in_verdict else f"{text} *"  # * not counted, as assess shows


def _print_comparison(console, comparison) -> None:
    """The files, then per design option its criteria against the baseline, the ranking and
    the margin changes (docs/cli.md, ``safetykit compare``)."""
    labels = [o.label for o in comparison.options]
    files = ui.new_table(
        "Results files",
        ["file", "path", "robot", "seed", "episodes", "verdict"],
        text=("file", "path", "robot"),
    )
    for o in comparison.options:
        files.add_row(
            o.label,
            literal(o.path),
            literal(o.spec_name),
            number(o.seed),
            number(o.episodes),
            o.verdict,
        )
    ui.print_table(console, files)
    base = labels[0]
    for k, label in enumerate(labels[1:], start=1):
        # No column folds: a metric name or a status cut in pieces reads as another word.
        columns = ["metric", "source", "mission", "limit", f"value {base}", f"value {label}"]
        columns += ["change", f"bound {base}", f"bound {label}", "change", "status"]
        table = ui.new_table(f"Criteria: {label} against {base}", columns)
        for change in comparison.criteria:
            old, new = change.cells[0], change.cells[k]
            present = [c for c in (old, new) if c is not None]
            limits = dict.fromkeys(f"{c.kind} {number(c.limit, floor=0.0)}" for c in present)
            length = next((c.length_m for c in present if c.length_m is not None), None)
            status = _cell_status(new)
            if "->" in change.status_changes[k]:
                status = f"{_cell_status(old)} -> {status}"
            table.add_row(
                literal(change.metric)
                + (f" #{change.occurrence + 1}" if change.occurrence else ""),
                literal(change.source),
                f"{change.mission}" + ("" if length is None else f" ({number(length)} m)"),
                " / ".join(limits),
                number(None if old is None else old.value),
                number(None if new is None else new.value),
                signed(change.value_deltas[k]),
                number(None if old is None else old.bound),
                number(None if new is None else new.bound),
                signed(change.bound_deltas[k]),
                status,
            )
        ui.print_table(console, table)
    _print_rank_changes(console, comparison, labels)
    if comparison.margins:
        changes = [f"change {x}" for x in labels[1:]]
        table = ui.new_table("Margins", ["margin", *labels, *changes], text=("margin",))
        for m in comparison.margins:
            values = [
                number(v)
                if not isinstance(v, list)
                else "[" + ", ".join(number(x) for x in v) + "]"
                for v in m.values
            ]
            table.add_row(literal(m.key), *values, *(signed(d) for d in m.deltas[1:]))
        ui.print_table(console, table)
    notes = list(comparison.notes)
    if not comparison.ranking:
        notes.append("no file has a sensor ranking (assessed with --no-sensitivity)")
    if not comparison.margins:
        notes.append("no file has margins: there are no margin changes to show")
    for note in notes:
        console.print(f"note: {literal(note)}")


def _print_rank_changes(console, comparison, labels: list[str]) -> None:
    columns = ["sensor", *(f"rank {x}" for x in labels), *(f"change {x}" for x in labels[1:])]
    for name in dict.fromkeys(change.ranking for change in comparison.ranking):
        table = ui.new_table(f"Sensor ranking ({literal(name)})", columns, text=("sensor",))
        for change in comparison.ranking:
            if change.ranking == name:
                ranks = [number(r) for r in change.ranks]
                deltas = [signed(d) for d in change.rank_deltas[1:]]
                table.add_row(literal(change.sensor), *ranks, *deltas)
        ui.print_table(console, table)


def margins(*, spec: str, variant: StrEnum | None) -> None:
    """The work of ``safetykit margins``."""
    loaded = load_spec(spec)
    result = model_margins(loaded, None if variant is None else variant.value)
    table = ui.new_table(
        f"Model margins ({result.variant} variant, others nominal)",
        ["sensor", "nominal sigma m", "sigma_max m", "bias_max m", "limiting criterion"],
        text=("sensor", "limiting criterion"),
    )

    def cell(value) -> str:
        return "null" if value is None else number(value)

    for m in result.model:
        limiting = m.limiting_criterion or m.bias_limiting_criterion or "-"
        if m.bias_limiting_criterion and m.bias_limiting_criterion != limiting:
            limiting += f" (bias: {m.bias_limiting_criterion})"
        table.add_row(
            literal(m.sensor),
            number(m.sigma_nominal_m),
            cell(m.sigma_max_m),
            cell(m.bias_max_m),
            limiting,
        )
    f = result.fused
    table.add_row(
        "all (fused)",
        number(f.sigma_nominal_m),
        cell(f.sigma_max_m),
        "",
        f.limiting_criterion or "-",
    )
    console = ui.new_console()
    with ui.stdout_may_close():
        ui.print_table(console, table)
        console.print("null: no margin in the searched range (sensor range; fused: 10 b_Y)")
        for m in result.model:
            for note in m.notes:
                console.print(f"  {literal(m.sensor)}: {literal(note)}")
        for note in (*result.fused.notes, *result.notes):
            console.print(f"note: {literal(note)}")


def sensitivity(
    *,
    spec: str,
    method: str,
    target: str,
    samples: int | None,
    seed: int,
    out: Path | None,
    workers: int | None,
    scheduler: str | None,
    max_robot_steps: int | None,
) -> None:
    """The work of ``safetykit sensitivity``."""
    if method not in ("sobol", "morris") or target not in ("model", "sim"):
        raise UsageError("--method must be sobol or morris, and --target model or sim")
    if samples is not None:
        check_samples(samples, "--samples")
    loaded = load_spec(spec)
    scheduler = answering_scheduler(scheduler)  # before any work
    stem = None
    if out is not None:
        (stem,) = output_stems(out, [spec], [loaded], SENSITIVITY_SUFFIXES, fleet=False)
    console = ui.new_console()
    progress, factory = ui.progress_factory(console)
    sim = target == "sim"
    started = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    clock = time.perf_counter()
    shared: dict[str, Any] = {  # the same analysis for the budget and for the run
        "with_simulation": sim,
        "method": method,
        "samples": None if sim else samples,
        "sim_samples": samples if sim else None,
        "workers": workers,
    }
    check_budget(estimate_sensitivity(loaded, quick=False, **shared), max_robot_steps)
    with created_folder(out) if out is not None else nullcontext() as folder, progress:
        result = analyse(
            loaded,
            seed=np.random.SeedSequence(seed).spawn(2)[1],  # the stream assess gives this stage
            progress=factory if sim else None,
            scheduler=scheduler if sim else None,
            judge=judge_dose_level,
            **shared,
        )
        if result.paired is not None:  # the safety ranking by criticality, as assess ranks it
            found = criticality(result.paired)
            result = replace(result, ranking=rank_by_criticality(result.ranking, found))
        written = []
        if folder is not None:
            wall_s = round(time.perf_counter() - clock, 3)
            run = {"started": started, "seed": seed, "wall_s": wall_s, "command": command_line()}
            written = _write_sensitivity(folder, f"{stem}.sensitivity.json", loaded, result, run)
    with ui.stdout_may_close():
        _print_sensitivity(console, loaded, result, method, sim)
        for path in written:
            console.print(f"wrote {literal(path)}")


def _write_sensitivity(folder: Path, name: str, spec, result, run) -> list[Path]:
    info = SpecInfo(
        name=spec.name, path=display_path(spec), sha256=spec.sha256, text=spec.source_text
    )
    return publish(folder, {name: sensitivity_json(result, info, run).encode()}, [])


def _print_sensitivity(console, spec, result, method: str, sim: bool) -> None:
    index, conf = ("ST", "ST_conf") if method == "sobol" else ("mu_star", "mu_star_conf")
    analyses = [result.global_model] + ([result.simulation] if sim else [])
    for analysis in [a for a in analyses if a is not None]:
        outputs = analysis.indices_dict()
        title = f"{method} {index} on the {analysis.target}"
        table = ui.new_table(title, ["factor", *outputs], text=("factor",))
        for factor in analysis.factors:
            cells = [outputs[name][factor] for name in outputs]
            text = [
                "-" if c[index] is None else f"{number(c[index], 3)} +/- {number(c[conf], 2)}"
                for c in cells
            ]
            table.add_row(literal(factor), *text)
        ui.print_table(console, table)
    print_rankings(console, spec.name, result.ranking)
    for note in [a.text for a in result.agreement] + [f"warning: {w}" for w in result.warnings]:
        console.print(literal(note))


def _share(share, ci95) -> str:
    lo, hi = ci95
    return f"{number(share, 3)} [{number(lo, 3)}, {number(hi, 3)}]"


def _side(side, missing: str) -> str:
    if side is None:
        return missing
    return "did not vary" if side.share is None else _share(side.share, side.ci95)


def print_rankings(console, name: str, rankings) -> None:
    """The safety, availability and efficiency rankings, one table each: the score's
    source, the model's and the simulator's shares side by side, ``agree``; then the
    validation findings and the rules (docs/results.md, ``ranking``)."""
    columns = ["rank", "sensor", "share [95 % CI]", "critical", "model", "simulator", "agree"]
    agree = {True: "yes", False: "NO", None: "-"}
    for group in rankings.groups:
        flag = "" if group.converged else " (PROVISIONAL: not converged)"
        title = f"{name}: {group.group} ranking ({group.basis}){flag}"
        if not group.entries:
            console.print(literal(f"{title}: {group.note}"))
            continue
        table = ui.new_table(literal(title), columns, text=("sensor",))
        for e in group.entries:
            table.add_row(
                str(e.rank),
                literal(e.sensor),
                _share(e.score, e.ci95),
                "yes" if e.critical else "",
                _side(e.model, "not modelled"),
                _side(e.simulation, "not run"),
                agree[e.agree],
            )
        ui.print_table(console, table)
        if group.note:
            console.print(literal(f"{group.group}: {group.note}"))
    for finding in rankings.findings:
        console.print(literal(f"validation finding: {finding.text}"))
    console.print(literal(f"ranking rule: {rankings.safety.rule}"))


def reproduce(
    *,
    quick: bool,
    out: Path,
    seed: int,
    episodes: int | None,
    workers: int | None,
    scheduler: str | None,
    model_grid: bool,
) -> None:
    """The work of ``safetykit reproduce``."""
    count = episodes or (validation.QUICK_EPISODES if quick else validation.FULL_EPISODES)
    if count < 2:
        raise UsageError(f"--episodes must be at least 2 (for confidence intervals), got {count}")
    scheduler = answering_scheduler(scheduler)  # before any work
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
            command=command_line(),
        )
        grid = None
        if model_grid:
            grid = modelgrid.run_model_grid(
                seed=seed,
                episodes=modelgrid.QUICK_EPISODES if quick else modelgrid.EPISODES,
                quick=quick,
                workers=workers,
                progress=factory,
                command=command_line(),
            )
        written = validation.write_outputs(result, folder, model_grid=grid)
    with ui.stdout_may_close():
        _print_claims(console, result, "quick" if quick else "full", count, written, grid)


def _print_claims(console, result, kind: str, count: int, written, grid=None) -> None:
    table = ui.new_table(
        f"The paper's claims ({kind} run, {count} episodes per point)",
        ["#", "claim", "corrected", "paper", "Algorithm 1"],
        text=("claim",),
    )
    for claim in result.claims:
        table.add_row(
            str(claim.number),
            claim.text,
            claim.verdict,
            claim.verdict_paper,
            claim.verdict_algorithm1 or "-",
        )
    ui.print_table(console, table)
    for e in result.errors:
        if e.scope == "all" and e.time_mape_pct is not None:
            console.print(
                f"{e.variant} ({e.evaluation}): mean |time error| {number(e.time_mape_pct, 3)} "
                f"% over {e.points} points"
            )
    console.print(f"sweep constant: {result.calibration.note}")
    if grid is not None:
        console.print(f"model grid: {grid.fit.note}; default: {grid.default.reason}")
    for path in written:
        console.print(f"wrote {literal(path)}")


def validate(*, spec: str) -> None:
    """The work of ``safetykit validate``."""
    loaded = load_spec(spec)
    if loaded.controller.kind == "path_follow":
        params_from_spec(loaded)  # plans the routes: a mission without one is a spec error
    fused = resolve(loaded)
    model = model_for_spec(loaded, None, fused)
    console = ui.new_console()
    rows = [
        ("obstacle density mu_O", f"{number(loaded.obstacle_density, 6)} 1/m^2"),
        ("obstacle mean radius mu_R", f"{number(loaded.obstacle_mean_radius, 6)} m"),
        ("region of interest R", f"{number(loaded.roi_radius, 6)} m"),
        ("yellow band b_Y", f"{number(loaded.yellow_band, 6)} m"),
        ("fused sigma", f"{number(fused.fused_sigma_m, 6)} m"),
        ("fused bias", f"{number(fused.fused_bias_m, 6)} m"),
        ("fusion weights sum", number(fused.weight_sum, 6)),
        ("correlation min eigenvalue", number(fused.correlation.min_eigenvalue, 6)),
        ("model variant", model.variant),
    ]
    with ui.stdout_may_close():
        console.print(f"{literal(loaded.source_file)}: {literal(loaded.name)} is a valid spec")
        for label, value in rows:
            console.print(f"  {label:<28} {value}")
        for i, mission in enumerate(model.missions):
            state = "valid" if mission.valid else "OUTSIDE the validity domain"
            console.print(f"  mission {i} ({number(mission.length_m)} m): model {state}")
            for warning in mission.warnings:
                console.print(f"    - {literal(warning)}")
        for warning in dict.fromkeys(loaded.warnings + fused.warnings + model.warnings):
            console.print(f"warning: {literal(warning)}")


def robots() -> None:
    """The work of ``safetykit robots``."""
    console = ui.new_console()
    with ui.stdout_may_close():
        for name, path in builtin_robots().items():
            spec = load_spec(path)
            first = (spec.description.strip().splitlines() or [""])[0]
            console.print(f"{name:<12} {literal(spec.name)}: {literal(first)}")


def schema(*, results: bool) -> None:
    """The work of ``safetykit schema``."""
    with ui.stdout_may_close():
        typer.echo(json.dumps(results_json_schema() if results else spec_json_schema(), indent=2))
