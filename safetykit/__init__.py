"""safetykit: pre-deployment safety assessment of autonomous mobile robots.

The public API: :func:`load_spec` reads a spec (a file, a built-in robot name or a mapping
shaped like the YAML), :func:`assess` runs the assessment, the frozen :class:`Assessment`
holds every result (``to_dict()`` is the JSON file, ``to_frames()`` pandas tables) and
:func:`load_results` reads a results file back into one. A what-if on the closed-form model
alone, in a fraction of a second:

>>> import safetykit
>>> spec = safetykit.load_spec("khepera3")
>>> data = spec.model_dump(mode="json", by_alias=True, exclude_none=True)
>>> data["sensors"][3]["error"]["sigma"] = 0.1  # ds3 reads with a 0.1 m error
>>> dirty = safetykit.load_spec(data)  # a mapping is validated as the YAML would be
>>> a = safetykit.assess(dirty, simulate=False, sensitivity=False)
>>> a.to_frames()["model"][["length_m", "p_miss", "expected_collisions"]].round(4).values.tolist()
[[3.0, 0.0052, 0.0063], [4.0, 0.0052, 0.0084], [7.6, 0.0052, 0.0159]]
>>> data["body"]["radus"] = 0.1
>>> safetykit.load_spec(data)  # errors name <dict> and the key path
Traceback (most recent call last):
...
safetykit.errors.SpecError: <dict>: body.radus: unknown key 'radus' (did you mean 'radius'?)
"""

from __future__ import annotations

import importlib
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
    "load_results",
    "load_spec",
]

# A library logs, the CLI prints: without a handler of the application's, log records are
# dropped instead of reaching stderr through logging's last-resort handler.
logging.getLogger(__name__).addHandler(logging.NullHandler())

if TYPE_CHECKING:
    from safetykit.pipeline import assess
    from safetykit.results import Assessment, load_results
    from safetykit.spec import load_spec

# Lazy: `safetykit --help` must not pay for numpy, scipy and pydantic. The names live in
# modules whose names differ from theirs (safetykit.pipeline, not safetykit.assess), so no
# submodule import can shadow them; once resolved they are cached in this module's globals.
_LAZY = {
    "assess": "safetykit.pipeline",
    "Assessment": "safetykit.results",
    "load_results": "safetykit.results",
    "load_spec": "safetykit.spec",
}


def __getattr__(name: str) -> Any:
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'safetykit' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
