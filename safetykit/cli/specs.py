"""``safetykit validate``, ``robots`` and ``schema``: a spec, the built-ins, the schema."""

from __future__ import annotations

import json

import typer

from safetykit.cli import common as ui


@ui.app.command()
def validate(spec: ui.SpecArg) -> None:
    """Check a spec and print what it resolves to (derived values, validity checks)."""
    from safetykit.model import model_for_spec
    from safetykit.model.fusion import resolve
    from safetykit.spec import load_spec

    loaded = load_spec(spec)
    fused = resolve(loaded)
    model = model_for_spec(loaded, None, fused)
    console = ui.new_console()
    rows = [
        ("obstacle density mu_O", f"{ui.number(loaded.obstacle_density, 6)} 1/m^2"),
        ("obstacle mean radius mu_R", f"{ui.number(loaded.obstacle_mean_radius, 6)} m"),
        ("region of interest R", f"{ui.number(loaded.roi_radius, 6)} m"),
        ("yellow band b_Y", f"{ui.number(loaded.yellow_band, 6)} m"),
        ("fused sigma", f"{ui.number(fused.fused_sigma_m, 6)} m"),
        ("fused bias", f"{ui.number(fused.fused_bias_m, 6)} m"),
        ("fusion weights sum", ui.number(fused.weight_sum, 6)),
        ("correlation min eigenvalue", ui.number(fused.correlation.min_eigenvalue, 6)),
        ("model variant", model.variant),
    ]
    with ui.stdout_may_close():
        console.print(
            f"{ui.literal(loaded.source_file)}: {ui.literal(loaded.name)} is a valid spec"
        )
        for label, value in rows:
            console.print(f"  {label:<28} {value}")
        for i, mission in enumerate(model.missions):
            state = "valid" if mission.valid else "OUTSIDE the validity domain"
            console.print(f"  mission {i} ({ui.number(mission.length_m)} m): model {state}")
            for warning in mission.warnings:
                console.print(f"    - {ui.literal(warning)}")
        for warning in dict.fromkeys(loaded.warnings + fused.warnings + model.warnings):
            console.print(f"warning: {ui.literal(warning)}")


@ui.app.command()
def robots() -> None:
    """List the built-in robots."""
    from safetykit.spec import builtin_robots, load_spec

    console = ui.new_console()
    with ui.stdout_may_close():
        for name, path in builtin_robots().items():
            spec = load_spec(path)
            first = (spec.description.strip().splitlines() or [""])[0]
            console.print(f"{name:<12} {ui.literal(spec.name)}: {ui.literal(first)}")


@ui.app.command()
def schema(
    results: bool = typer.Option(False, "--results", help="The results file's schema instead."),
) -> None:
    """Print the JSON Schema of the robot spec (or, with --results, of the results file)."""
    from safetykit.results import results_json_schema
    from safetykit.spec import spec_json_schema

    with ui.stdout_may_close():
        typer.echo(json.dumps(results_json_schema() if results else spec_json_schema(), indent=2))
