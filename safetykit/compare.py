"""Compare design options from their results files (``safetykit compare A.json B.json ...``).

Every file is read through :func:`safetykit.results.load_results` (the results schema and the
spec's digest are checked there) and nothing is recomputed: the first file is the baseline,
and every other file is set against it.

- Criteria are matched by ``(metric, source, mission)`` (the k-th row of a key with the
  k-th, should a spec judge one metric twice), so files of different specs compare on the
  criteria they share; a key missing from a file is ``absent`` there. Per key and file:
  value, bound, status and ``episodes_needed``, and against the baseline the value and bound
  deltas (this file minus the baseline) and the status change; a row that does not count in
  its file's verdict shows its status with ``(not counted)`` (docs/results.md, "Which rows
  count"), and the files' verdicts, from the counting rows alone, head the comparison.
- Rankings: the rank of every sensor in each of the three rankings (``safety``,
  ``availability``, ``efficiency``; sensors matched by name), and its change.
- Margins: every number under ``margins`` by its key path, with its change; files without
  margins leave the section empty with a note.

A file that :func:`~safetykit.results.load_results` refuses (not a results file of this
schema, a changed spec) is an :class:`~safetykit.errors.OptionError` (exit 2) naming it.
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from safetykit.errors import OptionError
from safetykit.results import Assessment, CriterionResult, Rankings, load_results

COMPARE_REPORT = "compare.pdf"
LABELS = "ABCDEFGHIJKLMNOPQRSTUVWXYZ"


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
    cells: tuple[CriterionResult | None, ...]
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
def _info(label: str, path: Path, a: Assessment) -> OptionInfo:
    return OptionInfo(
        label=label,
        path=str(path),
        spec_name=a.spec_info.name,
        spec_path=a.spec_info.path,
        sha256=a.spec_info.sha256,
        seed=a.run.seed,
        episodes=None if a.simulation is None else a.simulation.episodes,
        verdict=a.verdict,
    )


# ----------------------------------------------------------------------------- criteria
def _keyed(
    rows: Sequence[CriterionResult],
) -> dict[tuple[str, str, int, int], CriterionResult]:
    seen: Counter[tuple[str, str, int]] = Counter()
    keyed = {}
    for row in rows:
        base = (row.metric, row.source, row.mission)
        keyed[(*base, seen[base])] = row
        seen[base] += 1
    return keyed


def _delta(new: float | None, old: float | None) -> float | None:
    if new is None or old is None or not (math.isfinite(new) and math.isfinite(old)):
        return None
    return new - old


def status_label(row: CriterionResult | None) -> str:
    """A row's status as compared: ``absent`` without the row, ``(not counted)`` appended for
    a row that does not count in its file's verdict (docs/results.md, "Which rows count"), so
    a model row that stops or starts counting shows as a change."""
    if row is None:
        return "absent"
    return row.status if row.counts_in_verdict else f"{row.status} (not counted)"


def _status_change(old: CriterionResult | None, new: CriterionResult | None) -> str:
    before, after = status_label(old), status_label(new)
    return after if before == after else f"{before} -> {after}"


def criteria_changes(
    files: Sequence[Sequence[CriterionResult]],
) -> tuple[CriterionChange, ...]:
    """Every criterion key of any file's rows (baseline's order first), across every file."""
    keyed = [_keyed(rows) for rows in files]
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
def rank_table(rankings: Rankings | None) -> dict[str, dict[str, int]]:
    """``{ranking name: {sensor: rank}}`` of one file; empty without a sensitivity stage."""
    if rankings is None:
        return {}
    return {g.group: {e.sensor: e.rank for e in g.entries} for g in rankings.groups}


def ranking_changes(tables: Sequence[Mapping[str, Mapping[str, int]]]) -> tuple[RankChange, ...]:
    """Every sensor of every named ranking (:func:`rank_table` per file), its rank per file
    and change from the baseline."""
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
    if (
        isinstance(value, list)
        and value
        and all(isinstance(v, (int, float, type(None))) for v in value)
    ):
        return {path: list(value)}
    return {}  # text (a note, a limiting criterion's name) is not a margin


def margin_changes(files: Sequence[Mapping[str, Any] | None]) -> tuple[MarginChange, ...]:
    """Every margin of any file (its ``margins`` entry, as in the file), by key path, with
    its change from the baseline."""
    tables = [_leaves(margins or {}, "") for margins in files]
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
        Fewer than two files, more than 26, or a file :func:`load_results` refuses.
    """
    if not 2 <= len(paths) <= len(LABELS):
        raise OptionError(f"compare needs 2 to {len(LABELS)} results files, got {len(paths)}")
    files = [load_results(p) for p in paths]
    options = tuple(
        _info(LABELS[i], Path(p), d) for i, (p, d) in enumerate(zip(paths, files, strict=True))
    )
    notes = []
    if len({o.sha256 for o in options}) > 1:
        notes.append(
            "the files assess different specs: criteria are matched by metric, source and mission"
        )
    ranking = ranking_changes([rank_table(a.ranking) for a in files])
    margins = margin_changes([None if a.margins is None else a.margins.to_dict() for a in files])
    criteria = criteria_changes([a.criteria for a in files])
    for change in criteria:
        lengths = {c.length_m for c in change.cells if c is not None}
        if len(lengths) > 1:
            notes.append(f"mission {change.mission} has different lengths in the files")
            break
    return Comparison(options, criteria, ranking, margins, tuple(notes))
