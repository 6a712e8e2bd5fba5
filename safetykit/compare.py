"""Compare design options from their results files (``safetykit compare A.json B.json ...``).

Reads the JSON files ``safetykit assess`` wrote (docs/results.md) and recomputes nothing:
the first file is the baseline, and every other file is set against it.

- Criteria are matched by ``(metric, source, mission)`` (the k-th row of a key with the
  k-th, should a spec judge one metric twice), so files of different specs compare on the
  criteria they share; a key missing from a file is ``absent`` there. Per key and file:
  value, bound, status and ``episodes_needed``, and against the baseline the value and bound
  deltas (this file minus the baseline) and the status change.
- Rankings: the rank of every sensor in every file (sensors matched by name), and its change.
  A file holds one ranking (a list) or several named ones (an object of lists: the
  ``safety``, ``availability`` and ``efficiency`` rankings since ``safetykit.assessment/2``);
  each name is compared on its own. Files of ``safetykit.assessment/1`` (one ranking that
  averaged the model's and the simulator's shares) are refused like any other schema:
  their ranks do not compare with the simulator-based rankings; assess them again.
- Margins: every number under ``margins`` by its key path, with its change; files without
  ``margins`` (or with ``null``) leave the section empty with a note.

A file that is not a results file (not JSON, no ``schema``, another schema, rows without a
``status``) is refused with :class:`~safetykit.errors.OptionError` (exit 2) naming it.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from safetykit.errors import OptionError
from safetykit.results import ASSESSMENT_SCHEMA, STATUSES

COMPARE_REPORT = "compare.pdf"
#: The schemas compare reads: version 3 holds the keys of version 2 (with the version 2
#: names and meanings compare reads), so files written before version 3 still compare.
READS = (ASSESSMENT_SCHEMA, "safetykit.assessment/2")
#: Larger files are refused unread: a results file is a few megabytes at most.
MAX_FILE_BYTES = 256 * 2**20
LABELS = "ABCDEFGHIJKLMNOPQRSTUVWXYZ"
_NUMBER = (int, float, type(None))
#: The keys of a criteria row that compare reads, and their JSON types.
ROW_TYPES: dict[str, Any] = {
    "metric": str,
    "source": str,
    "mission": int,
    "kind": str,
    "limit": (int, float),
    "value": _NUMBER,
    "bound": _NUMBER,
}


@dataclass(frozen=True)
class OptionInfo:
    """One results file: its label (``A`` the baseline, ``B``, ...) and what it assessed."""

    label: str
    path: str
    spec_name: str
    spec_path: str
    sha256: str
    seed: int | None
    episodes: int | None
    verdict: str


@dataclass(frozen=True)
class CriterionCell:
    """A criterion row of one file, as written there."""

    kind: str
    limit: float
    confidence: float | None
    length_m: float | None
    value: float | None
    bound: float | None
    status: str
    episodes_needed: int | None


@dataclass(frozen=True)
class CriterionChange:
    """One criterion key across the files; tuples have one entry per file, baseline first.

    ``value_deltas`` and ``bound_deltas`` are this file's number minus the baseline's
    (``None`` for the baseline itself, or when either is missing); ``status_changes`` is
    ``"pass"`` when unchanged and ``"inconclusive -> pass"`` when changed (``absent`` for a
    file without the key).
    """

    metric: str
    source: str
    mission: int
    occurrence: int
    cells: tuple[CriterionCell | None, ...]
    value_deltas: tuple[float | None, ...]
    bound_deltas: tuple[float | None, ...]
    status_changes: tuple[str, ...]


@dataclass(frozen=True)
class RankChange:
    """One sensor's rank in one named ranking across the files (``None``: not ranked there)."""

    ranking: str
    sensor: str
    ranks: tuple[int | None, ...]
    rank_deltas: tuple[int | None, ...]


@dataclass(frozen=True)
class MarginChange:
    """One margin (a key path under ``margins``) across the files: numbers, intervals or
    ``None``; ``deltas`` only where both are numbers."""

    key: str
    values: tuple[Any, ...]
    deltas: tuple[float | None, ...]


@dataclass(frozen=True)
class Comparison:
    """Everything ``safetykit compare`` found; the terminal table and the PDF read only this."""

    options: tuple[OptionInfo, ...]
    criteria: tuple[CriterionChange, ...]
    ranking: tuple[RankChange, ...]
    margins: tuple[MarginChange, ...]
    notes: tuple[str, ...]


# ----------------------------------------------------------------------------- reading
def _refuse(path: Path, message: str) -> OptionError:
    return OptionError(f"{path}: {message}")


def read_results(path: Path) -> dict[str, Any]:
    """A results file of a schema in :data:`READS`, parsed; :class:`OptionError` otherwise."""
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise _refuse(path, f"{size:,} bytes is too large for a safetykit results file")
        with path.open("rb") as handle:
            data = json.loads(handle.read())
    except OSError as exc:
        raise _refuse(path, f"cannot read the results file: {exc.strerror or exc}") from None
    except (ValueError, RecursionError) as exc:  # JSONDecodeError, bad UTF-8, deep nesting
        raise _refuse(path, f"not a safetykit results file (not JSON: {exc})") from None
    if not isinstance(data, dict) or "schema" not in data:
        raise _refuse(path, "not a safetykit results file (no 'schema' key)")
    schema = data["schema"]
    if schema not in READS:
        family = ASSESSMENT_SCHEMA.rpartition("/")[0] + "/"
        older = isinstance(schema, str) and schema.startswith(family)
        hint = "assess it again with this safetykit" if older else "give the JSON of assess"
        raise _refuse(
            path, f"schema {schema!r} is not the one compare reads ({ASSESSMENT_SCHEMA}); {hint}"
        )
    _check_rows(path, data.get("criteria"))
    return data


def _check_rows(path: Path, rows: Any) -> None:
    if not isinstance(rows, list):
        raise _refuse(path, "criteria: not a list: not a results file of this safetykit")
    for i, row in enumerate(rows):
        if not isinstance(row, dict):
            raise _refuse(path, f"criteria[{i}]: not an object")
        if row.get("status") not in STATUSES:
            raise _refuse(
                path,
                f"criteria[{i}].status: missing or not one of {', '.join(STATUSES)} (a file "
                "written before three-valued criteria?); assess it again",
            )
        for key, kinds in ROW_TYPES.items():
            if not isinstance(row.get(key), kinds) or isinstance(row.get(key), bool):
                raise _refuse(path, f"criteria[{i}].{key}: missing or of the wrong type")


def _section(data: Mapping[str, Any], key: str) -> dict[str, Any]:
    value = data.get(key)
    return value if isinstance(value, dict) else {}


def _info(label: str, path: Path, data: Mapping[str, Any]) -> OptionInfo:
    spec, run, sim = (_section(data, key) for key in ("spec", "run", "simulation"))
    seed, episodes = run.get("seed"), sim.get("episodes")
    return OptionInfo(
        label=label,
        path=str(path),
        spec_name=str(spec.get("name", "?")),
        spec_path=str(spec.get("path", "?")),
        sha256=str(spec.get("sha256", "")),
        seed=seed if isinstance(seed, int) else None,
        episodes=episodes if isinstance(episodes, int) else None,
        verdict=str(data.get("verdict", "?")),
    )


# ----------------------------------------------------------------------------- criteria
def _cell(row: Mapping[str, Any]) -> CriterionCell:
    needed = row.get("episodes_needed")
    confidence, length = row.get("confidence"), row.get("length_m")
    return CriterionCell(
        kind=row["kind"],
        limit=float(row["limit"]),
        confidence=float(confidence) if isinstance(confidence, (int, float)) else None,
        length_m=float(length) if isinstance(length, (int, float)) else None,
        value=None if row["value"] is None else float(row["value"]),
        bound=None if row["bound"] is None else float(row["bound"]),
        status=row["status"],
        episodes_needed=needed if isinstance(needed, int) else None,
    )


def _keyed(rows: Iterable[Mapping[str, Any]]) -> dict[tuple[str, str, int, int], CriterionCell]:
    keyed: dict[tuple[str, str, int, int], CriterionCell] = {}
    for row in rows:
        base = (row["metric"], row["source"], row["mission"])
        occurrence = sum(key[:3] == base for key in keyed)
        keyed[(*base, occurrence)] = _cell(row)
    return keyed


def _delta(new: float | None, old: float | None) -> float | None:
    if new is None or old is None or not (math.isfinite(new) and math.isfinite(old)):
        return None
    return new - old


def _status_change(old: CriterionCell | None, new: CriterionCell | None) -> str:
    before = "absent" if old is None else old.status
    after = "absent" if new is None else new.status
    return after if before == after else f"{before} -> {after}"


def criteria_changes(files: Sequence[Mapping[str, Any]]) -> tuple[CriterionChange, ...]:
    """Every criterion key of any file (baseline's order first), across every file."""
    keyed = [_keyed(data["criteria"]) for data in files]
    keys = list(dict.fromkeys(key for table in keyed for key in table))
    changes = []
    for key in keys:
        cells = tuple(table.get(key) for table in keyed)
        base = cells[0]
        values = [None if c is None else c.value for c in cells]
        bounds = [None if c is None else c.bound for c in cells]
        changes.append(
            CriterionChange(
                metric=key[0],
                source=key[1],
                mission=key[2],
                occurrence=key[3],
                cells=cells,
                value_deltas=(None, *(_delta(v, values[0]) for v in values[1:])),
                bound_deltas=(None, *(_delta(b, bounds[0]) for b in bounds[1:])),
                status_changes=tuple(_status_change(base, c) for c in cells),
            )
        )
    return tuple(changes)


# ----------------------------------------------------------------------------- ranking
def _rankings(path: str, data: Mapping[str, Any]) -> dict[str, dict[str, int]]:
    """``{ranking name: {sensor: rank}}``: one list is named ``ranking``."""
    ranking = data.get("ranking")
    if ranking is None:
        return {}
    named = {"ranking": ranking} if isinstance(ranking, list) else ranking
    if not isinstance(named, dict):
        raise OptionError(f"{path}: ranking: neither a list nor an object of lists")
    out: dict[str, dict[str, int]] = {}
    for name, entries in named.items():
        if not isinstance(entries, list):
            continue  # e.g. a flag beside the rankings
        ranks = {}
        for entry in entries:
            sensor, rank = (
                (entry.get("sensor"), entry.get("rank"))
                if isinstance(entry, dict)
                else (None, None)
            )
            if not isinstance(sensor, str) or not isinstance(rank, int):
                raise OptionError(f"{path}: ranking.{name}: entries need 'sensor' and 'rank'")
            ranks[sensor] = rank
        out[str(name)] = ranks
    return out


def ranking_changes(
    options: Sequence[OptionInfo], files: Sequence[Mapping[str, Any]]
) -> tuple[RankChange, ...]:
    """Every sensor of every named ranking, its rank per file and change from the baseline."""
    tables = [_rankings(o.path, data) for o, data in zip(options, files, strict=True)]
    names = list(dict.fromkeys(name for table in tables for name in table))
    changes = []
    for name in names:
        per_file = [table.get(name, {}) for table in tables]
        sensors = list(dict.fromkeys(s for ranks in per_file for s in ranks))
        for sensor in sensors:
            ranks = tuple(r.get(sensor) for r in per_file)
            base = ranks[0]
            deltas = (None,) + tuple(
                None if r is None or base is None else r - base for r in ranks[1:]
            )
            changes.append(RankChange(name, sensor, ranks, deltas))
    return tuple(changes)


# ----------------------------------------------------------------------------- margins
def _leaves(value: Any, path: str) -> dict[str, Any]:
    """Numbers, ``[lo, hi]`` intervals and nulls under ``value`` by dotted key path."""
    if isinstance(value, dict):
        out: dict[str, Any] = {}
        for key, item in value.items():
            out.update(_leaves(item, f"{path}.{key}" if path else str(key)))
        return out
    if value is None or isinstance(value, (int, float)) and not isinstance(value, bool):
        return {path: value}
    if isinstance(value, list) and all(isinstance(v, (int, float, type(None))) for v in value):
        return {path: list(value)}
    return {}  # text (a note, a limiting criterion's name) is not a margin


def margin_changes(files: Sequence[Mapping[str, Any]]) -> tuple[MarginChange, ...]:
    """Every margin of any file, by key path, with its change from the baseline."""
    tables = [_leaves(data.get("margins") or {}, "") for data in files]
    keys = list(dict.fromkeys(key for table in tables for key in table))
    changes = []
    for key in keys:
        values = tuple(table.get(key) for table in tables)
        base = values[0]
        deltas = (None,) + tuple(
            _delta(float(v), float(base))
            if isinstance(v, (int, float)) and isinstance(base, (int, float))
            else None
            for v in values[1:]
        )
        changes.append(MarginChange(key, values, deltas))
    return tuple(changes)


# ----------------------------------------------------------------------------- whole
def compare_files(paths: Sequence[Path]) -> Comparison:
    """Compare the results files ``paths`` (the first the baseline).

    Raises
    ------
    OptionError
        Fewer than two files, more than 26, or a file that is not a results file of the
        current schema.
    """
    if not 2 <= len(paths) <= len(LABELS):
        raise OptionError(f"compare needs 2 to {len(LABELS)} results files, got {len(paths)}")
    files = [read_results(Path(p)) for p in paths]
    options = tuple(
        _info(LABELS[i], Path(p), d) for i, (p, d) in enumerate(zip(paths, files, strict=True))
    )
    notes = []
    if len({o.sha256 for o in options}) > 1:
        notes.append(
            "the files assess different specs: criteria are matched by metric, source and mission"
        )
    ranking = ranking_changes(options, files)
    margins = margin_changes(files)
    criteria = criteria_changes(files)
    for change in criteria:
        lengths = {c.length_m for c in change.cells if c is not None}
        if len(lengths) > 1:
            notes.append(f"mission {change.mission} has different lengths in the files")
            break
    return Comparison(options, criteria, ranking, margins, tuple(notes))
