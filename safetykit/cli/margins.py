"""``safetykit margins``: each sensor's model margins (docs/margins.md)."""

from __future__ import annotations

from typing import Annotated

import typer

from safetykit.cli import common as ui


@ui.app.command()
def margins(
    spec: ui.SpecArg,
    variant: Annotated[
        ui.Variant | None, typer.Option(help="Model variant (default: the spec's).")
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
    table = ui.new_table(f"Model margins ({result.variant} variant, others nominal)", columns)

    def cell(value) -> str:
        return "null" if value is None else ui.number(value)

    for m in result.model:
        limiting = m.limiting_criterion or m.bias_limiting_criterion or "-"
        if m.bias_limiting_criterion and m.bias_limiting_criterion != limiting:
            limiting += f" (bias: {m.bias_limiting_criterion})"
        table.add_row(
            ui.literal(m.sensor),
            ui.number(m.sigma_nominal_m),
            cell(m.sigma_max_m),
            cell(m.bias_max_m),
            limiting,
        )
    f = result.fused
    table.add_row(
        "all (fused)",
        ui.number(f.sigma_nominal_m),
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
                console.print(f"  {ui.literal(m.sensor)}: {ui.literal(note)}")
        for note in (*result.fused.notes, *result.notes):
            console.print(f"note: {ui.literal(note)}")
