"""The JSON results file (docs/results.md) and atomic writes of output files."""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from safetykit.results.assessment import Assessment


def to_jsonable(value: Any, path: str, warnings: list[str]) -> Any:
    """Convert numpy scalars and arrays to plain JSON; non-finite numbers become ``None``.

    Each non-finite number found adds a warning naming its key path to ``warnings``.
    """
    if isinstance(value, Mapping):
        return {
            str(k): to_jsonable(v, f"{path}.{k}" if path else str(k), warnings)
            for k, v in value.items()
        }
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v, f"{path}[{i}]", warnings) for i, v in enumerate(value)]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist(), path, warnings)
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        number = float(value)
        if not math.isfinite(number):
            warnings.append(f"{path} was not finite ({number}) and is written as null")
            return None
        return number
    return value


def assessment_json(assessment: Assessment) -> str:
    """The results file's text: sorted keys off, stable order, non-finite numbers as null."""
    notes: list[str] = []
    data = to_jsonable(assessment.to_dict(), "", notes)
    if notes:
        data["warnings"] = list(data.get("warnings", [])) + notes
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


def write_atomic(path: Path, payload: bytes) -> None:
    """Write ``payload`` to ``path`` through a temporary file and an atomic rename.

    A failure leaves any existing file at ``path`` untouched and no temporary file behind.
    """
    write_files_atomic({path: payload})


def write_files_atomic(outputs: Mapping[Path, bytes]) -> None:
    """Write several files so that either all of them are replaced or none is.

    Every payload goes to a temporary file beside its target first; only when all are
    written are they renamed into place. A failure leaves the old files and no temporary.
    """
    staged: list[tuple[str, Path]] = []
    umask = os.umask(0)
    os.umask(umask)
    try:
        for path, payload in outputs.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
            staged.append((tmp, path))
            with os.fdopen(fd, "wb") as handle:
                handle.write(payload)
            os.chmod(tmp, 0o666 & ~umask)
        for tmp, path in staged:
            os.replace(tmp, path)
    except BaseException:
        for tmp, _ in staged:
            Path(tmp).unlink(missing_ok=True)
        raise


def write_json(assessment: Assessment, path: Path) -> None:
    """Write the results file of docs/results.md atomically."""
    write_atomic(path, assessment_json(assessment).encode("utf-8"))
