"""``safetykit compare``: criteria, ranking and margin changes between results files."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from safetykit.cli import common as ui


@ui.app.command()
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
            written = ui.publish(folder, {COMPARE_REPORT: pdf}, [])
    console = ui.new_console()
    with ui.stdout_may_close():
        _print_comparison(console, comparison)
        for path in written:
            console.print(f"wrote {ui.literal(path)}")


def _cell_status(cell) -> str:
    if cell is None:
        return "absent"
    text = ui.STATUS_TEXT[cell.status]
    if cell.status == "inconclusive" and cell.episodes_needed is not None:
        text += f" ({cell.episodes_needed:,})"  # docs/cli.md: episodes needed
    return text


def _print_comparison(console, comparison) -> None:
    """The files, then per design option its criteria against the baseline, the ranking and
    the margin changes (docs/cli.md, ``safetykit compare``)."""
    from safetykit.report.comparison import signed

    labels = [o.label for o in comparison.options]
    files = ui.new_table("Results files", [("file", False), ("path", False), ("robot", False),
                   ("seed", True), ("episodes", True), ("verdict", True)])  # fmt: skip
    for o in comparison.options:
        files.add_row(o.label, ui.literal(o.path), ui.literal(o.spec_name), ui.number(o.seed),
                      ui.number(o.episodes), o.verdict)  # fmt: skip
    ui.print_table(console, files)
    base = labels[0]
    for k, label in enumerate(labels[1:], start=1):
        # No column folds: a metric name or a status cut in pieces reads as another word.
        columns = [("metric", True), ("source", True), ("mission", True), ("limit", True),
                   (f"value {base}", True), (f"value {label}", True), ("change", True),
                   (f"bound {base}", True), (f"bound {label}", True), ("change", True),
                   ("status", True)]  # fmt: skip
        table = ui.new_table(f"Criteria: {label} against {base}", columns)
        for change in comparison.criteria:
            old, new = change.cells[0], change.cells[k]
            present = [c for c in (old, new) if c is not None]
            limits = dict.fromkeys(f"{c.kind} {ui.number(c.limit, floor=0.0)}" for c in present)
            length = next((c.length_m for c in present if c.length_m is not None), None)
            status = _cell_status(new)
            if "->" in change.status_changes[k]:
                status = f"{_cell_status(old)} -> {status}"
            table.add_row(
                ui.literal(change.metric)
                + (f" #{change.occurrence + 1}" if change.occurrence else ""),
                ui.literal(change.source),
                f"{change.mission}" + ("" if length is None else f" ({ui.number(length)} m)"),
                " / ".join(limits),
                ui.number(None if old is None else old.value),
                ui.number(None if new is None else new.value),
                signed(change.value_deltas[k]),
                ui.number(None if old is None else old.bound),
                ui.number(None if new is None else new.bound),
                signed(change.bound_deltas[k]),
                status,
            )
        ui.print_table(console, table)
    _print_rank_changes(console, comparison, labels)
    if comparison.margins:
        table = ui.new_table("Margins", [("margin", False)] + [(x, True) for x in labels]
                       + [(f"change {x}", True) for x in labels[1:]])  # fmt: skip
        for m in comparison.margins:
            values = [ui.number(v) if not isinstance(v, list) else
                      "[" + ", ".join(ui.number(x) for x in v) + "]" for v in m.values]  # fmt: skip
            table.add_row(ui.literal(m.key), *values, *(signed(d) for d in m.deltas[1:]))
        ui.print_table(console, table)
    notes = list(comparison.notes)
    if not comparison.ranking:
        notes.append("no file has a sensor ranking (assessed with --no-sensitivity)")
    if not comparison.margins:
        notes.append("no file has margins: there are no margin changes to show")
    for note in notes:
        console.print(f"note: {ui.literal(note)}")


def _print_rank_changes(console, comparison, labels: list[str]) -> None:
    from safetykit.report.comparison import signed

    names = list(dict.fromkeys(change.ranking for change in comparison.ranking))
    for name in names:
        columns = [("sensor", False)] + [(f"rank {x}", True) for x in labels]
        columns += [(f"change {x}", True) for x in labels[1:]]
        table = ui.new_table(f"Sensor ranking ({ui.literal(name)})", columns)
        for change in comparison.ranking:
            if change.ranking == name:
                ranks = [ui.number(r) for r in change.ranks]
                deltas = [signed(d) for d in change.rank_deltas[1:]]
                table.add_row(ui.literal(change.sensor), *ranks, *deltas)
        ui.print_table(console, table)
