"""safetykit: pre-deployment safety assessment of autonomous mobile robots.

The public API: load a spec, run the assessment, read the frozen result.

>>> from safetykit import load_spec, assess
>>> assessment = assess(load_spec("khepera3"), seed=0)  # doctest: +SKIP
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING, Any

from safetykit.errors import (
    BudgetError,
    DomainError,
    OptionError,
    ReportError,
    SafetykitError,
    SpecError,
    UsageError,
)

__version__ = "0.1.0"

__all__ = [
    "Assessment",
    "BudgetError",
    "DomainError",
    "OptionError",
    "ReportError",
    "SafetykitError",
    "SpecError",
    "UsageError",
    "__version__",
    "assess",
    "load_spec",
]

# A library logs, the CLI prints: without a handler of the application's, log records are
# dropped instead of reaching stderr through logging's last-resort handler.
logging.getLogger(__name__).addHandler(logging.NullHandler())

if TYPE_CHECKING:
    from safetykit.pipeline import assess
    from safetykit.results import Assessment
    from safetykit.spec import load_spec


def __getattr__(name: str) -> Any:
    # Lazy: `safetykit --help` must not pay for numpy, scipy and pydantic.
    if name == "load_spec":
        from safetykit.spec import load_spec

        return load_spec
    if name == "assess":
        from safetykit.pipeline import assess

        return assess
    if name == "Assessment":
        from safetykit.results import Assessment

        return Assessment
    raise AttributeError(f"module 'safetykit' has no attribute {name!r}")
