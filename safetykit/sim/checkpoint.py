"""Checkpoints: the finished chunks of a run kept on disk, so an interrupted run resumes.

Every campaign of an assessment (the simulation, the paired sensitivity worlds, the
dose-response levels, the fault campaigns, the sweep, the rare-event levels) runs as chunks
(:class:`~safetykit.sim.batch.ChunkTask`) through :func:`safetykit.sim.parallel.run_tasks`.
A :class:`ChunkStore` handed to it keeps the finished chunks in Parquet files
(``units/*.parquet``, several chunks to a file, each chunk under its key) and gives a chunk
back when it is asked for again: a chunk's result depends only on its task, so a resumed run
reproduces the undisturbed one bit for bit.

The key is the sha256 of the task's content (:func:`task_key`): the resolved spec, the
mission, the seed, the episode indices, the per-episode sigmas, the recorded episodes and the
latent points, hashed field by field in a fixed order (pickle is not used: its bytes depend on
the process, e.g. on the order of a set). A chunk of another spec, seed or setting has another
key and is never mistaken for this one.

A file is written to a temporary name in the same folder and renamed into place, so it is
either whole or absent; a file that cannot be read back (a crash of the machine between the
write and the rename reaching the disk) is deleted and its chunks run again. The folder's
``manifest.json`` (:func:`open_run`) records what the run was started with, and a resume
with other inputs is refused naming what differs (docs/campaigns.md).
"""

from __future__ import annotations

import contextlib
import dataclasses
import enum
import hashlib
import json
import os
import shutil
import struct
import time
from collections.abc import Mapping, Sequence
from pathlib import Path, PurePath
from typing import Any

import numpy as np
from pydantic import BaseModel

from safetykit.errors import UsageError
from safetykit.files import FileRefused, read_capped
from safetykit.sim.batch import ChunkOutput, ChunkTask
from safetykit.sim.world import EpisodeWorld

#: The format of a unit file (Parquet schema metadata) and of the manifest.
UNIT_FORMAT = "safetykit.chunk/1"
MANIFEST_FORMAT = "safetykit.checkpoints/1"
MANIFEST = "manifest.json"
#: The largest manifest read (one is a few hundred bytes).
MANIFEST_BYTES = 1 << 20
UNITS = "units"
#: A buffer of finished chunks is written once it holds this many episodes or chunks, or
#: has waited this long [s] (the most a killed command loses; an interrupt loses nothing).
FLUSH_EPISODES, FLUSH_CHUNKS, FLUSH_SECONDS = 1024, 64, 10.0
#: Per-episode columns every unit has, and those a chunk may leave out (``None``).
COLUMNS = ("episodes", "steps", "collisions", "contacts", "success", "travelled", "min_clearance")
OPTIONAL = ("collisions_moving", "impact_speed_sum", "impact_speed_max", "person_in_occupied_cells")
#: A recorded episode's trajectory and world as flat float64 lists, with their row widths.
TRAJECTORY = (("traj_xy", 2), ("traj_hits", 2), ("circles", 3), ("boxes", 4), ("waypoints", 2))


def feed(h: Any, value: Any) -> None:
    """Feed ``value`` into the hash ``h`` canonically: the same content gives the same bytes
    in every process (type tags, lengths, numbers as IEEE-754 or decimal digits, arrays as
    dtype, shape and C-order bytes; dataclass fields and model fields in declaration order,
    mapping items by sorted key). A type not listed is a :class:`TypeError`, not a guess."""
    if value is None:
        h.update(b"N")
    elif isinstance(value, bool | np.bool_):
        h.update(b"T" if value else b"F")
    elif isinstance(value, int | np.integer):
        h.update(b"i%d;" % int(value))
    elif isinstance(value, float | np.floating):
        h.update(b"f" + struct.pack("<d", float(value)))
    elif isinstance(value, str):
        data = value.encode("utf-8")
        h.update(b"s%d:" % len(data) + data)
    elif isinstance(value, bytes):
        h.update(b"b%d:" % len(value) + value)
    elif isinstance(value, np.ndarray):
        array = np.ascontiguousarray(value)
        h.update(f"a{array.dtype.str}{array.shape}:".encode())
        h.update(array.tobytes())
    elif isinstance(value, enum.Enum):
        h.update(b"e")
        feed(h, value.value)
    elif isinstance(value, PurePath):
        feed(h, str(value))
    elif isinstance(value, BaseModel):
        h.update(f"m{type(value).__qualname__}:".encode())
        for name in type(value).model_fields:
            feed(h, name)
            feed(h, getattr(value, name))
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        h.update(f"d{type(value).__qualname__}:".encode())
        for f in dataclasses.fields(value):
            feed(h, f.name)
            feed(h, getattr(value, f.name))
    elif isinstance(value, tuple | list):
        h.update(b"l%d:" % len(value))
        for item in value:
            feed(h, item)
    elif isinstance(value, Mapping):
        h.update(b"m%d:" % len(value))
        for key in sorted(value, key=repr):
            feed(h, key)
            feed(h, value[key])
    elif isinstance(value, set | frozenset):
        h.update(b"S%d:" % len(value))
        for item in sorted(value, key=repr):
            feed(h, item)
    else:
        raise TypeError(f"no canonical digest for {type(value).__qualname__}")


def digest(value: Any) -> str:
    """The canonical sha256 (hex) of ``value`` (:func:`feed`)."""
    h = hashlib.sha256()
    feed(h, value)
    return h.hexdigest()


def task_key(task: ChunkTask, params_digests: dict[int, str] | None = None) -> str:
    """The sha256 (hex) of a chunk's content (module docstring).

    ``params_digests`` caches the digest of each params object by ``id`` for the length of
    one call of :func:`~safetykit.sim.parallel.run_tasks` (the tasks hold the objects, so
    an id is not reused meanwhile): a campaign's chunks share a few params objects."""
    cache = {} if params_digests is None else params_digests
    pid = id(task.params)
    if pid not in cache:
        cache[pid] = digest(task.params)
    h = hashlib.sha256()
    feed(h, UNIT_FORMAT)
    feed(h, cache[pid])
    for name in ("mission", "seed", "episodes", "sigma", "record", "latent"):
        feed(h, name)
        value = getattr(task, name)
        feed(h, np.asarray(value) if name == "episodes" else value)
    return h.hexdigest()


class ChunkStore:
    """The finished chunks of one run, as Parquet files in ``folder/units`` (module
    docstring).

    Finished chunks are buffered and written together, one file per :data:`FLUSH_EPISODES`
    episodes, :data:`FLUSH_CHUNKS` chunks or :data:`FLUSH_SECONDS` seconds, whichever comes
    first, and at the end of every batch of work (:func:`~safetykit.sim.parallel.run_tasks`
    calls :meth:`flush`, also when the batch is interrupted): small chunks would otherwise
    cost a file each. ``reused`` and ``written`` count the chunks read back and kept by this
    object, ``seconds`` the time spent keying, reading and writing them (what checkpointing
    costs the run, benchmarks/checkpoints.py)."""

    def __init__(self, folder: Path) -> None:
        self.folder = Path(folder)
        self.units = self.folder / UNITS
        self.reused = 0
        self.written = 0
        self.seconds = 0.0
        self._made = False
        self._index: dict[str, Path] | None = None
        self._read: tuple[Path, dict[str, ChunkOutput]] | None = None
        self._pending: list[tuple[str, ChunkTask, ChunkOutput]] = []
        self._since = time.monotonic()

    def keys(self, tasks: Sequence[ChunkTask]) -> list[str]:
        start = time.perf_counter()
        cache: dict[int, str] = {}
        keys = [task_key(t, cache) for t in tasks]
        self.seconds += time.perf_counter() - start
        return keys

    def kept(self) -> int:
        """How many finished chunks the folder holds (written by this run or an earlier one)."""
        return len(self._keys_on_disk())

    def get(self, key: str) -> ChunkOutput | None:
        """The kept output of the chunk ``key``, or ``None`` (absent or unreadable)."""
        start = time.perf_counter()
        try:
            return self._get(key)
        finally:
            self.seconds += time.perf_counter() - start

    def _keys_on_disk(self) -> dict[str, Path]:
        if self._index is None:
            index: dict[str, Path] = {}
            for path in sorted(self.units.glob("*.parquet")) if self.units.is_dir() else []:
                try:
                    chunks = unit_chunks(path)
                except Exception:  # noqa: BLE001 - a torn or foreign file: rerun its chunks
                    with contextlib.suppress(OSError):
                        path.unlink()
                    continue
                index.update({c["key"]: path for c in chunks})
            self._index = index
        return self._index

    def _get(self, key: str) -> ChunkOutput | None:
        path = self._keys_on_disk().get(key)
        if path is None:
            return None
        if self._read is None or self._read[0] != path:
            try:
                self._read = (path, read_units(path))
            except Exception:  # noqa: BLE001 - torn since the index was read: rerun
                with contextlib.suppress(OSError):
                    path.unlink()
                self._index = {k: p for k, p in self._keys_on_disk().items() if p != path}
                return None
        output = self._read[1].get(key)
        if output is not None:
            self.reused += 1
        return output

    def put(self, key: str, task: ChunkTask, output: ChunkOutput) -> None:
        """Keep ``output`` as the chunk ``key`` (buffered; see the class docstring).

        Raises
        ------
        UsageError
            A flush cannot write (a full disk, a read-only folder): the run stops there,
            every file kept before stays and ``--resume`` continues from them.
        """
        start = time.perf_counter()
        try:
            if self._pending and _signature(self._pending[0][2]) != _signature(output):
                self._flush()
            self._pending.append((key, task, output))
            episodes = sum(len(o.episodes) for _, _, o in self._pending)
            if (
                episodes >= FLUSH_EPISODES
                or len(self._pending) >= FLUSH_CHUNKS
                or time.monotonic() - self._since >= FLUSH_SECONDS
            ):
                self._flush()
        finally:
            self.seconds += time.perf_counter() - start

    def flush(self) -> None:
        """Write the buffered chunks now (:meth:`put`'s errors)."""
        start = time.perf_counter()
        try:
            self._flush()
        finally:
            self.seconds += time.perf_counter() - start

    def _flush(self) -> None:
        self._since = time.monotonic()
        if not self._pending:
            return
        items, self._pending = self._pending, []
        name = hashlib.sha256("".join(k for k, _, _ in items).encode()).hexdigest()
        path = self.units / f"{name}.parquet"
        temporary = self.units / f".{name}.{os.getpid()}.tmp"
        try:
            if not self._made:
                self.units.mkdir(parents=True, exist_ok=True)
                self._made = True
            write_units(temporary, items)
            os.replace(temporary, path)
        except OSError as exc:
            with contextlib.suppress(OSError):
                temporary.unlink()
            raise UsageError(
                f"{self.folder}: cannot write a checkpoint: {exc.strerror or exc}; the "
                f"{self.kept():,} finished chunks kept there are intact and --resume "
                "continues from them"
            ) from None
        index = self._keys_on_disk()
        index.update({k: path for k, _, _ in items})
        self.written += len(items)


def _signature(output: ChunkOutput) -> tuple[bool, ...]:
    """Which optional columns a chunk has, and whether it recorded paths: the chunks of one
    file share it."""
    return (*(getattr(output, n) is not None for n in OPTIONAL), bool(output.trajectories))


def write_units(path: Path, items: Sequence[tuple[str, ChunkTask, ChunkOutput]]) -> None:
    """Chunks' outcomes as one Parquet table, one row per episode (module docstring).

    The ``chunk`` column numbers the rows' chunk; the schema metadata lists, per chunk, its
    key, seed and mission (the episode's random streams are ``SeedSequence([seed, mission,
    episode])``, :mod:`safetykit.sim.batch`) and whether latent points replaced them."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    outputs = [o for _, _, o in items]
    sizes = [len(o.episodes) for o in outputs]
    columns: dict[str, Any] = {"chunk": np.repeat(np.arange(len(items)), sizes)}
    for name in COLUMNS + OPTIONAL:
        if getattr(outputs[0], name) is not None:
            columns[name] = np.concatenate([np.asarray(getattr(o, name)) for o in outputs])
    rows = sum(sizes)
    for index, (name, _) in enumerate(TRAJECTORY):
        if not outputs[0].trajectories:  # most chunks record no path: typed nulls
            columns[name] = pa.nulls(rows, type=pa.list_(pa.float64()))
            continue
        cells: list[list[float] | None] = []
        for o in outputs:
            for e in o.episodes:
                kept = o.trajectories.get(int(e))
                if kept is None:
                    cells.append(None)
                    continue
                xy, hits, world = kept
                array = (xy, hits, world.circles, world.boxes, world.waypoints)[index]
                cells.append(np.asarray(array, dtype=float).ravel().tolist())
        columns[name] = pa.array(cells, type=pa.list_(pa.float64()))
    chunks = [
        {
            "key": key,
            "seed": int(task.seed),
            "mission": int(task.mission),
            "streams": "latent"
            if task.latent is not None
            else "SeedSequence([seed, mission, episode])",
        }
        for key, task, _ in items
    ]
    metadata = {"format": UNIT_FORMAT, "chunks": json.dumps(chunks)}
    table = pa.table(columns, metadata=metadata)
    # Encoded in memory and written with one call (no file-system layer per unit); for
    # per-episode numbers, dictionaries, statistics and a page index only cost time and bytes.
    sink = pa.BufferOutputStream()
    pq.write_table(
        table,
        sink,
        compression="zstd",
        use_dictionary=False,
        write_statistics=False,
        write_page_index=False,
    )
    with open(path, "wb") as handle:
        handle.write(sink.getvalue())


def unit_chunks(path: Path) -> list[dict[str, Any]]:
    """The chunk list of a unit file's metadata (ValueError if it is not a unit file)."""
    import pyarrow.parquet as pq

    metadata = pq.read_schema(path).metadata or {}
    if metadata.get(b"format") != UNIT_FORMAT.encode():
        raise ValueError(f"{path} is not a checkpoint unit")
    chunks = json.loads(metadata[b"chunks"])
    if not isinstance(chunks, list) or not all(isinstance(c, dict) for c in chunks):
        raise ValueError(f"{path} lists no chunks")
    return chunks


def read_units(path: Path) -> dict[str, ChunkOutput]:
    """Every chunk a unit file holds, by key."""
    import pyarrow.parquet as pq

    chunks = unit_chunks(path)
    table = pq.read_table(path)
    chunk = table.column("chunk").to_numpy()
    present = [n for n in COLUMNS + OPTIONAL if n in table.schema.names]
    arrays = {n: table.column(n).to_numpy() for n in present}
    cells = [table.column(name).to_pylist() for name, _ in TRAJECTORY]
    found: dict[str, ChunkOutput] = {}
    for number, entry in enumerate(chunks):
        rows = np.flatnonzero(chunk == number)
        values = {n: np.array(arrays[n][rows]) for n in present}
        trajectories: dict[int, tuple[np.ndarray, np.ndarray, EpisodeWorld]] = {}
        for row, e in zip(rows, values["episodes"], strict=True):
            if cells[0][row] is None:
                continue
            xy, hits, circles, boxes, waypoints = (
                np.asarray(cells[i][row], dtype=float).reshape(-1, width)
                for i, (_, width) in enumerate(TRAJECTORY)
            )
            trajectories[int(e)] = (xy, hits, EpisodeWorld(circles, boxes, waypoints))
        found[str(entry["key"])] = ChunkOutput(trajectories=trajectories, **values)
    return found


def open_run(folder: Path, identity: Mapping[str, Any], resume: bool) -> ChunkStore:
    """The checkpoint store of a run in ``folder`` (``DIR/<stem>.run``), made or resumed.

    ``identity`` is what the results depend on besides the chunks' own content (the spec's
    sha256, the options, the simulator digest, the code): it is written to the manifest of
    a new folder and compared with that of a folder being resumed.

    Raises
    ------
    UsageError
        Without ``resume``, the folder holds an unfinished run (it is never discarded
        silently); with it, the folder was made with another identity (the message names
        each entry that differs), or its manifest is unreadable.
    """
    folder = Path(folder)
    manifest = folder / MANIFEST
    if os.path.lexists(folder):
        if not resume:
            raise UsageError(
                f"{folder}: the checkpoints of an unfinished run are there; continue it with "
                "--resume, or remove the folder to start afresh"
            )
        try:
            recorded = json.loads(read_capped(manifest, MANIFEST_BYTES, "checkpoint manifest"))
        except FileRefused as exc:
            raise UsageError(f"{manifest}: {exc.reason}") from None
        except (ValueError, RecursionError) as exc:
            raise UsageError(f"{manifest}: not a checkpoint manifest ({exc})") from None
        wanted = {"format": MANIFEST_FORMAT, **_plain(identity)}
        differ = [
            f"{name} {_short(recorded.get(name))} there, {_short(wanted.get(name))} now"
            for name in sorted(
                set(wanted) | set(recorded) if isinstance(recorded, dict) else wanted
            )
            if not isinstance(recorded, dict) or recorded.get(name) != wanted.get(name)
        ]
        if differ:
            raise UsageError(
                f"{folder}: cannot resume: the checkpoints were made with other inputs ("
                + "; ".join(differ)
                + "); remove the folder to start afresh"
            )
        return ChunkStore(folder)
    try:
        (folder / UNITS).mkdir(parents=True)
        text = json.dumps({"format": MANIFEST_FORMAT, **_plain(identity)}, indent=1, sort_keys=True)
        temporary = folder / f".{MANIFEST}.tmp"
        temporary.write_text(text + "\n", encoding="utf-8")
        os.replace(temporary, manifest)
    except OSError as exc:
        shutil.rmtree(folder, ignore_errors=True)
        raise UsageError(
            f"{folder}: cannot keep checkpoints there: {exc.strerror or exc}"
        ) from None
    return ChunkStore(folder)


def code_digest() -> str:
    """sha256 (hex) of this package's Python sources, by relative path: a resume is refused
    across any change of the code (stricter than the simulator's behaviour digest, which a
    change outside the simulator keeps)."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        feed(h, path.relative_to(root).as_posix())
        feed(h, path.read_bytes())
    return h.hexdigest()


def remove_run(store: ChunkStore) -> None:
    """Remove a finished run's checkpoint folder (its results are written)."""
    shutil.rmtree(store.folder, ignore_errors=True)


def _plain(identity: Mapping[str, Any]) -> dict[str, Any]:
    """``identity`` as JSON values (what the manifest holds and is compared as)."""
    return json.loads(json.dumps(dict(identity), sort_keys=True))


def _short(value: Any) -> str:
    text = json.dumps(value, sort_keys=True)
    return text if len(text) <= 80 else text[:77] + "..."
