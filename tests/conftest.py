"""Test-suite settings and the shared robot assessments used by every test module.

Hypothesis runs derandomised (the same examples on every run and machine, so a property test
passes or fails by the code, not by the draw) with no example database, and keeps its caches
(unicode tables, collected constants) outside the working tree: nothing is written to
``.hypothesis/``. ``HYPOTHESIS_STORAGE_DIRECTORY``, if set, still chooses where they go. A test's
own ``@settings(max_examples=...)`` overrides the profile's budget.

BLAS and OpenMP run one thread per test process (``OPENBLAS_NUM_THREADS`` and friends, set
before numpy loads; a value already in the environment is kept). The suite runs one process
per core (``-n 2``), and a threaded OpenBLAS spins its idle threads: on two busy cores a
surrogate fit's bootstrap QR decompositions took 30 times the CPU with its default threads,
for the same numbers. Subprocesses and worker processes inherit the setting.

Shared robots load once per session: the fixture :func:`robots` runs each built-in robot's
assessments at most once per process and every test reads the same frozen ``Assessment``.
Under pytest-xdist a session is one worker, so the tests that read a robot's quick assessment
carry that robot's ``xdist_group`` mark (:func:`robot_group`) and ``--dist loadgroup``
(pyproject.toml) sends them to one worker: each quick assessment runs once per suite run.
"""

from __future__ import annotations

import functools
import io
import os
import re
import tempfile
from pathlib import Path
from types import SimpleNamespace

import pytest
from hypothesis import settings
from hypothesis.configuration import set_hypothesis_home_dir

for _threads in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_threads, "1")  # before numpy loads (pypdf and safetykit load it)

from pypdf import PdfReader  # noqa: E402

import safetykit  # noqa: E402
from safetykit.report import render_html, render_pdf  # noqa: E402

HYPOTHESIS_HOME = Path(tempfile.gettempdir()) / "safetykit-hypothesis"
"""Hypothesis' storage (caches only: the profile has no database), outside the tree."""

if not os.environ.get("HYPOTHESIS_STORAGE_DIRECTORY"):
    set_hypothesis_home_dir(HYPOTHESIS_HOME)

settings.register_profile(
    "safetykit", derandomize=True, database=None, max_examples=100, deadline=None
)
settings.load_profile("safetykit")

QUICK = {"seed": 3, "episodes": 16, "quick": True, "workers": 1}
"""The shared quick assessment's keywords: every stage on (simulator, sensitivity, sweep,
dose-response margins), 16 episodes per mission, in-process. The golden check's seed."""


def robot_group(name: str) -> pytest.MarkDecorator:
    """The xdist group of the tests that read robot ``name``'s quick assessment."""
    return pytest.mark.xdist_group(f"robot-{name}")


@functools.cache
def quick(name: str):
    """``safetykit.assess(name, **QUICK)``: the whole pipeline on a small budget."""
    return safetykit.assess(name, **QUICK)


@functools.cache
def model_only(name: str):
    """``safetykit.assess(name, simulate=False, sensitivity=False)``: the model, its sweep and
    margins, the criteria it can decide (seed 0)."""
    return safetykit.assess(name, simulate=False, sensitivity=False)


@functools.cache
def quick_pdf(name: str) -> tuple[str, int]:
    """The PDF safety case of :func:`quick`, read back with pypdf: (text with runs of spaces
    and tabs made one space, page count)."""
    reader = PdfReader(io.BytesIO(render_pdf(render_html(quick(name)))))
    text = "\n".join(page.extract_text() for page in reader.pages)
    return re.sub(r"[ \t]+", " ", text), len(reader.pages)


@pytest.fixture(scope="session")
def robots() -> SimpleNamespace:
    """The session's shared robot assessments, each run on first use: ``robots.quick(name)``,
    ``robots.model_only(name)``, ``robots.quick_pdf(name)`` (read them, never change them:
    the assessments are frozen)."""
    return SimpleNamespace(quick=quick, model_only=model_only, quick_pdf=quick_pdf)


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The tests of the robot groups first (their quick assessments are the suite's longest
    units of work): with ``-n`` the scheduler hands the groups out before the single tests,
    which then fill the other worker, instead of a group arriving last on a worker alone.
    Stable otherwise: within the groups and among the rest, collection order is kept."""
    items.sort(key=lambda item: item.get_closest_marker("xdist_group") is None)
