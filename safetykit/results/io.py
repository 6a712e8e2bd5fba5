"""The JSON results files (docs/results.md), output names, and publishing them as one set.

docs/cli.md, "Output names": every spec's outputs are ``<stem>.json``, ``.pdf``, ``.html``
(``<stem>.sensitivity.json`` for the sensitivity command), :func:`check_outputs` refuses
clashing names before any work, and :func:`publish` writes a run's files together.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import AbstractContextManager, contextmanager, nullcontext, suppress
from pathlib import Path
from typing import Any

from pydantic import ValidationError

from safetykit import __version__
from safetykit.errors import OptionError, SafetykitError
from safetykit.files import FileRefused, read_capped
from safetykit.results.assessment import ASSESSMENT_SCHEMA, Assessment, SpecInfo, site_provenance
from safetykit.results.indices import SensitivityResult
from safetykit.results.record import adapter, to_jsonable
from safetykit.spec import RobotSpec, builtin_robot_dir, load_spec, parse_spec

#: The ``schema`` of the file ``safetykit sensitivity --out`` writes.
SENSITIVITY_SCHEMA = "safetykit.sensitivity/2"


def assessment_json(assessment: Assessment) -> str:
    """The results file's text: stable key order, non-finite numbers as null and a warning."""
    notes: list[str] = []
    data = to_jsonable(assessment.to_dict(), "", notes)
    if notes:
        data["warnings"] = list(data.get("warnings", [])) + notes
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


def results_json_schema() -> dict[str, Any]:
    """The JSON Schema of the results file, generated from the types of the records
    (``safetykit schema --results``; a copy ships as docs/results-schema.json)."""
    schema = adapter(Assessment).json_schema(mode="serialization", by_alias=True)
    title = "safetykit results file"
    return {"$schema": "https://json-schema.org/draft/2020-12/schema", "title": title} | schema


#: Larger files are refused unread: a results file is a few megabytes at most.
MAX_RESULTS_BYTES = 256 * 2**20


#: The file's keys of the fields that the reader fills from elsewhere in the file.
FILE_KEYS = {"tool_version": "tool.version", "robot_spec": "spec"}


def load_results(path: str | os.PathLike[str]) -> Assessment:
    """The :class:`Assessment` a results file holds, equal (``==``) to the one written.

    The file must be a regular file of at most :data:`MAX_RESULTS_BYTES` (a FIFO or a
    device is refused unread). The spec is parsed from the text the file records
    (``spec.text``), which must still have the recorded sha256; a file written without the
    text reads its spec again from the recorded path (a built-in robot by its name). A site
    map is read from beside that path. Values the file does not hold (per-episode arrays,
    trajectories, the paired campaign's fitted surrogates) take no part in ``==`` and come
    back empty.

    Raises
    ------
    OptionError
        The file is missing, not a regular file, too large, not JSON, has another
        ``schema`` than :data:`ASSESSMENT_SCHEMA`, does not match the results schema, or its
        spec cannot be read again or has changed; the message names the file.
    """
    file = Path(path)
    data = _read_json(file)
    schema = data.get("schema") if isinstance(data, dict) else None
    if schema != ASSESSMENT_SCHEMA:
        raise OptionError(
            f"{file}: schema {schema!r} is not {ASSESSMENT_SCHEMA!r}; assess the spec again"
        )
    spec_block = data.get("spec")
    spec = _spec_of(file, spec_block) if isinstance(spec_block, dict) else None
    try:
        found: Assessment = adapter(Assessment).validate_python({**data, "robot_spec": spec})
    except ValidationError as exc:
        error = exc.errors()[0]
        parts = [str(p) for p in error["loc"] if p != "function-before[json_in(), ...]"]
        where = ".".join(FILE_KEYS.get(p, p) for p in parts)
        raise OptionError(
            f"{file}: does not match the results schema at {where or 'the top'}: {error['msg']}"
        ) from None
    return found


def _read_json(file: Path) -> Any:
    """The parsed JSON of a regular file of at most :data:`MAX_RESULTS_BYTES`."""
    try:
        raw = read_capped(file, MAX_RESULTS_BYTES, "results file")
    except FileRefused as exc:
        raise OptionError(f"{file}: {exc.reason}") from None
    try:
        return json.loads(raw)
    except (ValueError, RecursionError) as exc:  # bad UTF-8 or JSON, a huge integer, nesting
        raise OptionError(f"{file}: not a JSON results file ({exc})") from None


def _spec_of(file: Path, block: Mapping[str, Any]) -> RobotSpec:
    """The spec a results file was made from, checked against its recorded digest."""
    recorded = str(block.get("path"))
    builtin = builtin_robot_dir() / Path(recorded).name
    source = str(builtin if recorded.startswith("robots/") and builtin.exists() else recorded)
    text = block.get("text")
    try:
        spec = load_spec(source) if not isinstance(text, str) else parse_spec(text, source)
    except SafetykitError as exc:
        raise OptionError(f"{file}: its spec cannot be read again: {exc}") from None
    if spec.sha256 != block.get("sha256"):
        what = "spec text" if isinstance(text, str) else f"spec {recorded}"
        raise OptionError(f"{file}: its {what} does not have the recorded sha256")
    site = block.get("site")
    recorded_map = site.get("map_sha256") if isinstance(site, dict) else None
    if recorded_map is not None and (site_provenance(spec) or {}).get("map_sha256") != recorded_map:
        raise OptionError(f"{file}: the site map of its spec has changed since (sha256 differs)")
    return spec


#: The longest file name (bytes) most file systems take (POSIX NAME_MAX on Linux and macOS).
NAME_MAX = 255
#: Prefix of the staging folders and temporary files: short, so that any legal output name
#: fits beside them (temporary names never derive from an output's name).
TEMP_PREFIX = ".sk-"
#: What a spec's outputs are called: ``<stem><suffix>`` in the output folder (docs/cli.md).
ASSESS_SUFFIXES = (".json", ".pdf", ".html")
SENSITIVITY_SUFFIXES = (".sensitivity.json",)
FLEET_REPORT = "fleet.pdf"


def output_stem(source_file: str) -> str:
    """The name a spec's outputs share: the spec file's name without its last extension.

    ``dir/robot.v1.yaml`` -> ``robot.v1``; ``robot`` -> ``robot``; a built-in robot's
    ``robots/khepera3.yaml`` -> ``khepera3`` (docs/cli.md, "Output names").
    """
    name = Path(source_file).name
    stem, dot, _ = name.rpartition(".")
    return stem if dot and stem else name


def check_outputs(
    folder: Path, sets: Sequence[tuple[str, Sequence[str]]], inputs: Sequence[str | Path]
) -> None:
    """Refuse output names that collide, do not fit or would replace an input.

    Parameters
    ----------
    folder
        The output folder (it may not exist yet).
    sets
        For each spec, in order, how the user named it and the file names of its output set
        (the same spec given twice is two sets, and clashes).
    inputs
        The files the run reads (spec files); no output may replace one.

    Raises
    ------
    OptionError
        Two specs share an output name (compared case-insensitively, as some file systems
        do), a name is longer than :data:`NAME_MAX` bytes, an output would replace an input
        or a path that is not a regular file.
    """
    owner: dict[str, tuple[int, str, str]] = {}
    for index, (spec, names) in enumerate(sets):
        for name in names:
            if len(os.fsencode(name)) > NAME_MAX:
                raise OptionError(
                    f"{spec}: its output name {name[:40]}... is longer than {NAME_MAX} bytes; "
                    "rename the spec file"
                )
            key = name.casefold()
            if key in owner and owner[key][0] != index:
                _, first, taken = owner[key]
                hint = (
                    f"'{Path(FLEET_REPORT).stem}' is the fleet report's name when several "
                    "specs are assessed: rename the spec file"
                    if name == FLEET_REPORT
                    else "give the spec files different names (or use different --out folders)"
                )
                raise OptionError(f"{first} and {spec} would both write {folder / taken}; {hint}")
            owner[key] = (index, spec, name)
    sources = {_identity(Path(p)) for p in inputs}
    for _, spec, name in owner.values():
        target = folder / name
        if _identity(target) in sources:
            raise OptionError(
                f"{target}: the results of {spec} would replace an input file; choose another "
                "--out folder or rename the spec"
            )
        if target.exists() and not target.is_file():
            raise OptionError(f"{target}: an output path that is not a regular file is in the way")


def _identity(path: Path) -> tuple[int, int] | str:
    """(device, inode) of an existing file, else its absolute normalised path."""
    try:
        info = path.stat()
    except OSError:
        return os.path.normcase(os.path.abspath(path))
    return (info.st_dev, info.st_ino)


@contextmanager
def created_folder(path: Path) -> Iterator[Path]:
    """The output folder ``path``, created (with its parents) for the block.

    If the block fails (any exception: a bad input found late, an internal error, an
    interrupt), the folders this call created are removed again, deepest first, as long as
    they are empty; a folder that was there before is never removed.

    Raises
    ------
    OptionError
        ``path`` cannot be created or is not a writable folder (before any work is done).
    """
    missing: list[Path] = []
    parent = path
    while not os.path.lexists(parent) and parent != parent.parent:
        missing.append(parent)
        parent = parent.parent
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        _remove_empty(missing)
        raise OptionError(f"{path}: cannot create the output folder: {exc.strerror}") from None
    if not path.is_dir() or not os.access(path, os.W_OK | os.X_OK):
        _remove_empty(missing)
        raise OptionError(f"{path}: the output folder is not writable")
    try:
        yield path
    except BaseException:
        _remove_empty(missing)
        raise


def _remove_empty(folders: list[Path]) -> None:
    """Remove ``folders`` (deepest first) while they are empty."""
    for folder in folders:
        try:
            folder.rmdir()
        except OSError:  # not empty (another run wrote there) or already gone
            return


def publish(
    folder: Path,
    files: Mapping[str, bytes],
    *,
    stale: Sequence[str] = (),
    commit: Callable[[], AbstractContextManager[object]] = nullcontext,
) -> list[Path]:
    """Write ``files`` (name -> bytes) into ``folder`` as one set, under a lock on the folder.

    Every payload is written and flushed into a staging folder inside ``folder`` first; then,
    holding an exclusive lock on ``folder`` (``flock``), the staged files are renamed into
    place and the ``stale`` names (members of the same sets that this run does not write,
    e.g. an older PDF beside a ``--no-pdf`` JSON) are removed. Two runs publishing into one
    folder therefore never leave a mix of both; a failure before the renames leaves the
    folder as it was and no staging folder behind. ``commit`` wraps the renames (the command
    line defers signals there).

    Returns
    -------
    list of Path
        The files written, in the order of ``files``.
    """
    folder.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=TEMP_PREFIX, dir=folder))
    try:
        for name, payload in files.items():
            _write_staged(stage / name, payload)
        with _folder_lock(folder), commit():
            for name in files:
                os.replace(stage / name, folder / name)
            for name in stale:
                if name not in files:
                    with suppress(IsADirectoryError):  # made a folder since the names' check
                        (folder / name).unlink(missing_ok=True)
            _fsync_folder(folder)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return [folder / name for name in files]


def _write_staged(path: Path, payload: bytes) -> None:
    """Write one staged file and flush it to disk (mode as for a new file under the umask)."""
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    with os.fdopen(fd, "wb") as handle:
        handle.write(payload)
        handle.flush()
        os.fsync(handle.fileno())


def _fsync_folder(folder: Path) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:  # some file systems do not sync folders; the renames are done anyway
        pass
    finally:
        os.close(fd)


@contextmanager
def _folder_lock(folder: Path) -> Iterator[None]:
    """An exclusive ``flock`` on the folder itself (no lock file is left behind).

    Where a file system refuses locks on folders, a ``.safetykit.lock`` file in it is
    locked instead (and stays, as lock files must to be safe).
    """
    try:
        import fcntl
    except ImportError:  # no flock on this platform: publish without a lock
        yield
        return
    fd = os.open(folder, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError:
            os.close(fd)
            fd = os.open(folder / ".safetykit.lock", os.O_RDWR | os.O_CREAT, 0o666)
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing the descriptor releases the lock


def write_atomic(path: Path, payload: bytes) -> None:
    """Write ``payload`` to ``path`` as a set of one file (:func:`publish`): a failure leaves
    any existing file at ``path`` untouched and no temporary file behind."""
    publish(path.parent, {path.name: payload})


def sensitivity_json(result: SensitivityResult, spec: SpecInfo, run: Mapping[str, Any]) -> str:
    """The ``sensitivity --out`` file (docs/results.md): the analysis and its three rankings.

    Non-finite numbers become null with a warning, as in :func:`assessment_json`.
    """
    notes: list[str] = []
    body = {
        "schema": SENSITIVITY_SCHEMA,
        "tool": {"name": "safetykit", "version": __version__},
        "run": dict(run),
        "spec": spec.to_dict(),
        "sensitivity": result.to_dict(),
        "ranking": result.ranking.to_dict(),
        "ranking_converged": result.ranking.converged,
        "ranking_findings": [f.to_dict() for f in result.ranking.findings],
    }
    data = to_jsonable(body, "", notes)
    if notes:
        data["warnings"] = notes
    return json.dumps(data, indent=2, allow_nan=False) + "\n"


def write_json(assessment: Assessment, path: Path) -> None:
    """Write the results file of docs/results.md atomically."""
    write_atomic(path, assessment_json(assessment).encode("utf-8"))
