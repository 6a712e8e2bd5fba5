"""The assessment pipeline as one plain function: spec in, frozen :class:`Assessment` out.

:func:`assess` is the public entry (``safetykit.assess``: keywords, a spec or its path, name
or mapping); :func:`run` is the same pipeline over prepared :class:`Options` (the CLI's).

It reads as a recipe (docs/README.md, "The pipeline"): resolve the fused errors, evaluate
the model in both variants, simulate, analyse sensitivity, find the model's margins, judge
the criteria, and diagnose the failing rows by judging them again on the spec with perfect
sensing in the same worlds. All randomness comes from one seed: the simulator keys every
episode by (seed, mission, episode); the other stages get independent streams spawned from
``numpy.random.SeedSequence(seed)``.
"""

from __future__ import annotations

import logging
import operator
import os
import platform
import time
from collections.abc import Callable, Mapping
from dataclasses import replace
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from safetykit import __version__
from safetykit.budget import Options, check_budget, estimate_work
from safetykit.errors import OptionError
from safetykit.judge.criteria import judge, judge_dose_level
from safetykit.judge.diagnosis import diagnose
from safetykit.judge.validation import validate
from safetykit.model import ALL_VARIANTS, model_for_spec
from safetykit.model.fusion import resolve
from safetykit.rare.simulator import MAX_LEVELS, collision_rate
from safetykit.results import Assessment, RunInfo, SpecInfo, verdict_of
from safetykit.results.diagnosis import Diagnosis
from safetykit.sensitivity.analysis import analyse
from safetykit.sensitivity.criticality import criticality as criticality_of
from safetykit.sensitivity.criticality import ranking_stability, stability_runs
from safetykit.sensitivity.margins import margins as model_margins
from safetykit.sensitivity.ranking import rank_by_criticality
from safetykit.sensitivity.sweep import sigma_sweep
from safetykit.sim import simulate
from safetykit.spec import RobotSpec, builtin_robot_dir, load_spec
from safetykit.spec.variants import noisy_sensors, perfect_sensing

log = logging.getLogger(__name__)

#: A progress reporter: called with a stage name and its total, returns an ``advance(n)``.
ProgressFactory = Callable[[str, int], Callable[[int], None]]

DEPENDENCIES = ("numpy", "scipy", "pandas", "SALib", "pydantic", "jinja2", "weasyprint")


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


def _simulate(
    spec: RobotSpec,
    episodes_of: RobotSpec,
    options: Options,
    progress: ProgressFactory | None,
    stage: str,
):
    """Simulate ``spec`` with the run's seed, executor and the episodes ``episodes_of`` gets
    (the assessed spec's, so a perfect-sensing twin drives through the same worlds)."""
    episodes = options.episodes_for(episodes_of)
    advance = None
    if progress is not None:
        advance = progress(stage, episodes * len(spec.missions))
    return simulate(
        spec,
        seed=options.seed,
        episodes=episodes,
        workers=options.workers,
        scheduler=options.scheduler,
        checkpoints=options.checkpoints,
        progress=advance,
    )


def run(
    spec: RobotSpec,
    options: Options | None = None,
    progress: ProgressFactory | None = None,
) -> Assessment:
    """Run the whole assessment of one robot spec with prepared :class:`Options` (the CLI's
    entry; from Python, :func:`assess` takes the options as keywords).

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
    # Refuse what cannot finish (or fit) before any work: closed form, milliseconds.
    check_budget(estimate_work(spec, options), options.max_robot_steps)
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
        simulation = timed("simulation", _simulate, spec, spec, options, progress, "simulation")
    # Model against simulator per mission and metric (None with --no-sim).
    validation = validate(model, simulation, spec.model.validation_tolerance, spec.duty_cycle)

    sensitivity = ranking = None
    if options.sensitivity:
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
            scheduler=options.scheduler,
            checkpoints=options.checkpoints,
            progress=progress,
            judge=judge_dose_level,
        )
        ranking = sensitivity.ranking
    criticality = stability = None
    if sensitivity is not None and sensitivity.paired is not None:
        criticality, stability, sensitivity = timed(
            "criticality", _criticality, spec, options, sensitivity, progress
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
        scheduler=options.scheduler,
        checkpoints=options.checkpoints,
        progress=progress,
    )
    margins = timed("margins", model_margins, spec, variant, fused)
    paired = None if sensitivity is None else sensitivity.paired
    if paired is not None and paired.dose is not None:
        margins = replace(margins, simulation=paired.dose.simulation_margins())
    rare_event = None
    if simulation is not None and wants_rare_event(spec, options):
        rare_event = timed("rare event", _rare_event, spec, options, progress)
    criteria = timed(
        "criteria",
        judge,
        spec,
        model,
        simulation,
        np.random.default_rng(criteria_stream),
        rare_event,
        validation,
    )
    diagnosis = timed(
        "perfect sensing",
        _diagnose,
        spec,
        options,
        variant,
        criteria,
        sensitivity,
        np.random.default_rng(criteria_stream),
        progress,
    )
    stage_warnings = tuple(sensitivity.warnings) if sensitivity is not None else ()
    spec_warnings = spec.warnings
    warnings = tuple(
        dict.fromkeys(spec_warnings + fused.warnings + model.warnings + stage_warnings)
    )
    run_info = RunInfo(
        started=started,
        seed=options.seed,
        wall_s=round(time.perf_counter() - clock, 3),
        command=options.command,
        versions=versions(),
        stage_s=stage_s,
    )
    return Assessment(
        tool_version=__version__,
        run=run_info,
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
        diagnosis=diagnosis,
        margins=margins,
        validation=validation,
        rare_event=rare_event,
        criticality=criticality,
        ranking_stability=stability,
    )


def _criticality(spec: RobotSpec, options: Options, sensitivity, progress):
    """Each sensor's fault modes against their envelopes (from the dose-response), the
    safety ranking ordered by them, and that ranking's critical set on fresh seeds
    (docs/sensitivity-paired.md, "Criticality"): ``(criticality, stability, sensitivity)``."""
    paired = sensitivity.paired
    found = criticality_of(paired)
    if found is None:
        return None, None, sensitivity
    ranking = rank_by_criticality(sensitivity.ranking, found)
    advance = None
    if progress is not None:
        advance = progress("ranking stability", stability_runs(spec, options.quick))
    stability = ranking_stability(
        spec,
        paired,
        found,
        judge=judge_dose_level,
        quick=options.quick,
        workers=options.workers,
        scheduler=options.scheduler,
        checkpoints=options.checkpoints,
        progress=advance,
    )
    return found, stability, replace(sensitivity, ranking=ranking)


def wants_rare_event(spec: RobotSpec, options: Options) -> bool:
    """``--rare-event`` (``rare_event=True``) or a criterion with ``method: rare_event``."""
    return options.rare_event or any(c.method == "rare_event" for c in spec.acceptance)


def _rare_event(spec: RobotSpec, options: Options, progress: ProgressFactory | None):
    """Every mission's collision probability by the rare-event estimator its spec calls for
    (``collision_rate``'s ``auto``: importance sampling of calibration errors, else subset
    simulation; docs/rare-events.md), seeded by the run's seed, on the run's executor;
    progress advances once per level, up to ``MAX_LEVELS`` per mission."""
    advance = None if progress is None else progress("rare event", MAX_LEVELS * len(spec.missions))
    results = []
    for mission in range(len(spec.missions)):
        done = [0]

        def step(level, record, done=done):
            done[0] += 1
            if advance is not None and done[0] <= MAX_LEVELS:
                advance(1)

        results.append(
            collision_rate(
                spec,
                seed=options.seed,
                mission=mission,
                workers=options.workers,
                scheduler=options.scheduler,
                checkpoints=options.checkpoints,
                progress=step,
            )
        )
        if advance is not None and done[0] < MAX_LEVELS:
            advance(MAX_LEVELS - done[0])
    return tuple(results)


def _diagnose(spec, options, variant, criteria, sensitivity, rng, progress) -> Diagnosis:
    """Judge the criteria on the spec with perfect sensing, in the same worlds (the same seed
    and episodes: paired evidence; not simulated with ``--no-sim``), and diagnose each row
    (:mod:`safetykit.results.diagnosis`)."""
    perfect = perfect_sensing(spec)
    model = model_for_spec(perfect, variant, resolve(perfect))
    simulation = None
    if options.simulate:
        simulation = _simulate(perfect, spec, options, progress, "perfect sensing")
    noisy = noisy_sensors(spec)
    weights = dict(zip(spec.sensor_names, spec.weights, strict=True))
    # The twin's model rows count where the simulator corroborates the twin's model.
    validation = validate(model, simulation, perfect.model.validation_tolerance, perfect.duty_cycle)
    return diagnose(
        criteria,
        judge(perfect, model, simulation, rng, validation=validation),
        simulated=simulation is not None,
        campaign=None if sensitivity is None else sensitivity.single_fault,
        noisy=noisy,
        weighted=tuple(n for n in noisy if weights[n] > 0),
    )


def assess(
    spec: RobotSpec | str | os.PathLike[str] | Mapping[str, Any],
    *,
    seed: int = 0,
    simulate: bool = True,
    sensitivity: bool = True,
    episodes: int | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: ProgressFactory | None = None,
    quick: bool = False,
    variant: str | None = None,
    max_robot_steps: int | None = None,
    rare_event: bool = False,
) -> Assessment:
    """Assess one robot spec: model, simulation, sensitivity and criteria (``safetykit.assess``).

    Parameters
    ----------
    spec
        A :class:`~safetykit.spec.RobotSpec`, or anything :func:`safetykit.load_spec` takes:
        a spec file, a built-in robot name or a mapping shaped like the YAML.
    seed
        Root of every random stream; the same spec and seed give the same results.
    simulate, sensitivity
        Run the Monte Carlo simulator, the sensitivity analysis (both on by default).
    episodes
        Simulated episodes per mission [-]; default the spec's ``simulation.episodes``
        (at most 200 with ``quick``).
    workers, scheduler
        Simulator processes (default every core; 1 runs in this process), or the address
        of a Dask scheduler (``tcp://host:port``) to run on instead.
    progress
        Optional reporter: called with a stage name and its total, returns ``advance(n)``.
    quick
        Fewer episodes and samples: a fast look, not evidence.
    variant
        Model variant the criteria are judged on (default the spec's ``model.variant``).
    max_robot_steps
        Work budget: the weighted robot-steps accepted (default :mod:`safetykit.budget`'s);
        a larger estimated run raises :class:`~safetykit.errors.BudgetError` before any work.
    rare_event
        Also estimate every mission's collision probability by rare-event sampling
        (docs/rare-events.md: importance sampling of lasting sensor errors, else subset
        simulation); a criterion with ``method: rare_event`` asks for it too.

    Returns
    -------
    Assessment
        The frozen result; ``to_dict()`` is the JSON, ``to_frames()`` pandas tables.

    Raises
    ------
    SpecError
        The spec cannot be read or does not validate.
    OptionError
        A keyword outside what it accepts (negative seed, zero episodes, unknown variant),
        or a run above the work budget (:class:`~safetykit.errors.BudgetError`).
    """
    loaded = spec if isinstance(spec, RobotSpec) else load_spec(spec)
    chosen: dict[str, Any] = {
        "seed": _count("seed", seed, minimum=0),
        "episodes": None if episodes is None else _count("episodes", episodes, minimum=1),
        "simulate": bool(simulate),
        "sensitivity": bool(sensitivity),
        "variant": _variant(variant),
        "quick": bool(quick),
        "workers": None if workers is None else _count("workers", workers, minimum=1),
        "scheduler": scheduler,
        "max_robot_steps": None
        if max_robot_steps is None
        else _count("max_robot_steps", max_robot_steps, minimum=1),
        "rare_event": bool(rare_event),
    }
    # Provenance for the results file's run section: the call, with its non-default keywords.
    default = Options()
    keywords = [f"{k}={v!r}" for k, v in chosen.items() if v != getattr(default, k)]
    command = f"safetykit.assess({', '.join([repr(display_path(loaded)), *keywords])})"
    return run(loaded, Options(**chosen, command=command), progress)


def _count(name: str, value: Any, *, minimum: int) -> int:
    """``value`` as an int of at least ``minimum``, else :class:`OptionError`."""
    try:
        if isinstance(value, bool):
            raise TypeError
        number = operator.index(value)
    except TypeError:
        raise OptionError(f"{name} must be an integer, got {value!r}") from None
    if number < minimum:
        raise OptionError(f"{name} must be at least {minimum}, got {number}")
    return number


def _variant(variant: str | None) -> str | None:
    if variant is not None and variant not in ALL_VARIANTS:
        raise OptionError(f"unknown model variant {variant!r}; use one of {ALL_VARIANTS}")
    return variant
