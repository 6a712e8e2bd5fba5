"""The assessment pipeline as one plain function: spec in, frozen :class:`Assessment` out.

It reads like the recipe of ARCHITECTURE.md: resolve the fused errors, evaluate the model in
both variants, simulate, analyse sensitivity, judge the criteria. All randomness comes from
one seed: the simulator keys every episode by (seed, mission, episode); the other stages get
independent streams spawned from ``numpy.random.SeedSequence(seed)``.
"""

from __future__ import annotations

import logging
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path

import numpy as np

from safetykit import __version__
from safetykit.criteria import judge
from safetykit.fusion import resolve
from safetykit.model import model_for_spec
from safetykit.results import Assessment, RunInfo, SpecInfo, verdict_of
from safetykit.sensitivity.sweep import sigma_sweep
from safetykit.spec import RobotSpec, builtin_robot_dir

log = logging.getLogger(__name__)

#: A progress reporter: called with a stage name and its total, returns an ``advance(n)``.
ProgressFactory = Callable[[str, int], Callable[[int], None]]

QUICK_EPISODES = 200
DEPENDENCIES = ("numpy", "scipy", "pandas", "SALib", "pydantic", "jinja2", "weasyprint")


@dataclass(frozen=True)
class Options:
    """What one assessment runs; every field has the command line's default."""

    seed: int = 0
    episodes: int | None = None
    simulate: bool = True
    sensitivity: bool = True
    variant: str | None = None
    quick: bool = False
    workers: int | None = None
    scheduler: str | None = None
    command: str = ""

    def episodes_for(self, spec: RobotSpec) -> int:
        """Episodes per mission: the option, else the spec's (capped in a quick run)."""
        if self.episodes is not None:
            return self.episodes
        if self.quick:
            return min(QUICK_EPISODES, spec.simulation.episodes)
        return spec.simulation.episodes


def versions() -> dict[str, str]:
    """Versions of Python, safetykit and its main dependencies (for provenance)."""
    found = {"python": platform.python_version(), "safetykit": __version__}
    for name in DEPENDENCIES:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = "not installed"
    return found


def display_path(spec: RobotSpec) -> str:
    """The spec's path as given, or ``robots/<name>.yaml`` for a built-in robot.

    Built-in robots live inside the installed package; their absolute path would make the
    results file depend on where safetykit is installed.
    """
    path = Path(spec.source_file)
    builtin = builtin_robot_dir()
    if path.is_absolute() and path.parent == builtin.resolve():
        return f"robots/{path.name}"
    return spec.source_file


def assess(
    spec: RobotSpec,
    options: Options | None = None,
    progress: ProgressFactory | None = None,
) -> Assessment:
    """Run the whole assessment of one robot spec.

    Parameters
    ----------
    spec
        A validated robot spec (:func:`safetykit.load_spec`).
    options
        What to run; defaults to everything with seed 0.
    progress
        Optional progress reporter for the long stages (simulation, sensitivity).

    Returns
    -------
    Assessment
        One frozen object holding every result; the report renders from it alone.
    """
    options = options or Options()
    started = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    clock = time.perf_counter()
    stage_s: dict[str, float] = {}
    criteria_stream, sensitivity_stream = np.random.SeedSequence(options.seed).spawn(2)

    def timed(name, fn, *args, **kwargs):
        start = time.perf_counter()
        value = fn(*args, **kwargs)
        stage_s[name] = round(time.perf_counter() - start, 3)
        log.info("%s took %.2f s", name, stage_s[name])
        return value

    fused = resolve(spec)
    variant = options.variant or spec.model.variant
    other = "paper" if variant == "corrected" else "corrected"
    model = timed("model", model_for_spec, spec, variant, fused)
    alternative = model_for_spec(spec, other, fused)

    simulation = None
    if options.simulate:
        from safetykit.sim import simulate

        episodes = options.episodes_for(spec)
        advance = None
        if progress is not None:
            advance = progress("simulation", episodes * len(spec.missions))
        simulation = timed(
            "simulation",
            simulate,
            spec,
            seed=options.seed,
            episodes=episodes,
            workers=options.workers,
            scheduler=options.scheduler,
            progress=advance,
        )

    sensitivity = ranking = None
    if options.sensitivity:
        from safetykit.sensitivity.analysis import analyse

        sensitivity = timed(
            "sensitivity",
            analyse,
            spec,
            fused=fused,
            variant=variant,
            seed=sensitivity_stream,
            with_simulation=options.simulate,
            quick=options.quick,
            workers=options.workers,
            progress=progress,
        )
        ranking = sensitivity.ranking

    sweep = timed(
        "sweep",
        sigma_sweep,
        spec,
        fused=fused,
        variant=variant,
        seed=options.seed,
        with_simulation=options.simulate,
        quick=options.quick,
        workers=options.workers,
        progress=progress,
    )
    criteria = timed(
        "criteria", judge, spec, model, simulation, np.random.default_rng(criteria_stream)
    )
    stage_warnings = sensitivity.warnings if sensitivity is not None else ()
    warnings = tuple(dict.fromkeys(fused.warnings + model.warnings + tuple(stage_warnings)))
    run = RunInfo(
        started=started,
        seed=options.seed,
        wall_s=round(time.perf_counter() - clock, 3),
        command=options.command,
        versions=versions(),
        stage_s=stage_s,
    )
    return Assessment(
        tool_version=__version__,
        run=run,
        spec_info=SpecInfo(
            name=spec.name, path=display_path(spec), sha256=spec.sha256, text=spec.source_text
        ),
        spec=spec,
        model=model,
        alternative_model=alternative,
        simulation=simulation,
        sensitivity=sensitivity,
        ranking=ranking,
        criteria=criteria,
        verdict=verdict_of(criteria),
        warnings=warnings,
        sweep=sweep,
    )
