"""Test-suite settings shared by every test module.

Hypothesis runs derandomised (the same examples on every run and machine, so a property test
passes or fails by the code, not by the draw) with no example database, and keeps its caches
(unicode tables, collected constants) outside the working tree: nothing is written to
``.hypothesis/``. ``HYPOTHESIS_STORAGE_DIRECTORY``, if set, still chooses where they go. A test's
own ``@settings(max_examples=...)`` overrides the profile's budget.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from hypothesis import settings
from hypothesis.configuration import set_hypothesis_home_dir

HYPOTHESIS_HOME = Path(tempfile.gettempdir()) / "safetykit-hypothesis"
"""Hypothesis' storage (caches only: the profile has no database), outside the tree."""

if not os.environ.get("HYPOTHESIS_STORAGE_DIRECTORY"):
    set_hypothesis_home_dir(HYPOTHESIS_HOME)

settings.register_profile(
    "safetykit", derandomize=True, database=None, max_examples=100, deadline=None
)
settings.load_profile("safetykit")
