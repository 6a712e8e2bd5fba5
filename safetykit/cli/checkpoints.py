"""The checkpoint folders of ``safetykit assess`` (docs/campaigns.md).

Each assessed spec keeps its finished chunks in ``DIR/<stem>.run/`` while it runs
(:mod:`safetykit.sim.checkpoint`). The folder is removed once the results are written; a run
that ends any other way (an interrupt, a killed machine, a full disk, an internal error)
leaves it, and ``--resume`` continues from it. Only what changes the results is compared on
resuming: the spec's text and its site map's files, the options that
change the numbers, the simulator's behaviour digest and the package's code. The worker count,
the Dask scheduler, ``--no-pdf`` and ``--html`` may differ.
"""

from __future__ import annotations

import sys
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

from safetykit import __version__
from safetykit.budget import Options
from safetykit.errors import SpecError
from safetykit.sim.checkpoint import (
    ChunkStore,
    code_digest,
    open_run,
    remove_run,
)
from safetykit.sim.digest import behaviour_digest
from safetykit.spec import RobotSpec

#: The suffix of a spec's checkpoint folder beside its results.
RUN_SUFFIX = ".run"
#: The options that change the numbers of an assessment (the others change where it runs
#: or what is rendered).
RESULT_OPTIONS = ("seed", "episodes", "simulate", "sensitivity", "variant", "quick", "rare_event")


def identity(spec: RobotSpec, options: Options, code: str, simulator: str | None) -> dict[str, Any]:
    """What an assessment's results depend on besides its chunks (the manifest's entries):
    ``code`` and ``simulator`` are the run's :func:`~safetykit.sim.checkpoint.code_digest`
    and behaviour digest, the same for every spec of it."""
    site = spec.site
    return {
        "safetykit": __version__,
        "code_sha256": code,
        "simulator_digest": simulator,
        "spec_sha256": spec.sha256,
        "map_sha256": None if site is None else site.map.sha256,
        "options": {name: getattr(options, name) for name in RESULT_OPTIONS},
    }


def open_runs(
    folder: Path,
    specs: Sequence[RobotSpec],
    stems: Sequence[str],
    options: Options,
    resume: bool,
) -> Iterator[ChunkStore]:
    """One checkpoint store per spec, in ``folder``, each yielded as soon as it exists (so a
    failure at the next leaves none unaccounted for); with ``resume`` each existing one is
    checked against this run (:func:`~safetykit.sim.checkpoint.open_run`) and what it holds
    is said on standard error."""
    code = code_digest()
    simulator = behaviour_digest() if options.simulate else None
    for spec, stem in zip(specs, stems, strict=True):
        run_folder = folder / f"{stem}{RUN_SUFFIX}"
        existed = run_folder.exists()
        store = open_run(run_folder, identity(spec, options, code, simulator), resume)
        if resume:
            said = (
                f"resuming from the {store.kept():,} finished chunks in {run_folder}"
                if existed
                else f"no checkpoints in {run_folder}; the run starts from the beginning"
            )
            print(f"safetykit: {spec.name}: {said}", file=sys.stderr, flush=True)
        yield store


def close_runs(stores: Sequence[ChunkStore], error: BaseException | None) -> None:
    """After the run: remove every folder once the results are written (``error`` None);
    else keep each folder that holds finished chunks and say so on standard error (a spec
    error found late, which a resume cannot mend, removes them too)."""
    for store in stores:
        chunks = store.kept()
        if error is None or isinstance(error, SpecError) or chunks == 0:
            remove_run(store)
        else:
            print(
                f"safetykit: {chunks:,} finished chunks kept in {store.folder}; the same command "
                "with --resume continues the run",
                file=sys.stderr,
                flush=True,
            )
