"""Loading a robot spec: built-in names, files read safely, YAML parsed with line numbers,
and mappings built in Python.

Every failure is one :class:`~safetykit.errors.SpecError` naming the file (``<dict>`` for a
mapping), the key path and, for YAML, the line; validation itself is
:mod:`safetykit.spec.schema`'s. The file is read through :func:`safetykit.files.read_capped`
(regular files only, at most :data:`~safetykit.spec.yamlsafe.MAX_SPEC_BYTES`), so nothing
blocks or reads without end. Errors about a file's content never quote it.
"""

from __future__ import annotations

import difflib
import json
import numbers
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from safetykit.errors import SpecError
from safetykit.files import FileRefused, os_reason, read_capped
from safetykit.spec.schema import RobotSpec, validate_data
from safetykit.spec.yamlsafe import (
    MAX_DEPTH,
    MAX_INTEGER,
    MAX_SPEC_BYTES,
    YamlError,
    join_path,
    parse_yaml,
)

#: The file name errors and ``source_file`` give a spec built from a mapping.
DICT_SOURCE = "<dict>"

# What PyYAML refuses to read (its Reader.NON_PRINTABLE): C0 and C1 controls but tab, line
# feed, carriage return and NEL, DEL, surrogates and the non-characters U+FFFE and U+FFFF.
_NOT_TEXT = re.compile("[^\t\n\r\x20-\x7e\x85\xa0-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")


def builtin_robot_dir() -> Path:
    """The folder of the built-in robots, in an installed wheel or a source checkout."""
    here = Path(__file__).resolve().parent.parent
    for candidate in (here / "robots", here.parent / "robots"):
        if candidate.is_dir():
            return candidate
    return here / "robots"


def builtin_robots() -> dict[str, Path]:
    """Built-in robot names (file stems) and their spec files."""
    return {p.stem: p for p in sorted(builtin_robot_dir().glob("*.yaml"))}


def resolve_spec_path(spec: str | os.PathLike[str]) -> Path:
    """A spec path, or the file of a built-in robot named instead of a path."""
    name = os.fspath(spec)
    if isinstance(name, str) and "\0" in name:
        raise SpecError("the path contains a NUL character", file=repr(name))
    path = Path(spec)
    try:
        exists = path.exists()
    except OSError as exc:  # e.g. a name too long for the file system
        raise SpecError(os_reason(exc, "spec file"), file=str(path)) from None
    if exists or path.suffix in (".yaml", ".yml") or len(path.parts) > 1:
        return path
    robots = builtin_robots()
    if str(spec) in robots:
        return robots[str(spec)]
    hint = difflib.get_close_matches(str(spec), list(robots), n=1)
    known = ", ".join(robots) or "none"
    raise SpecError(
        "no such file, and no built-in robot of that name"
        + (f" (did you mean {hint[0]!r}?)" if hint else f" (built-in robots: {known})"),
        file=str(spec),
    )


def read_spec_text(spec: str | os.PathLike[str]) -> tuple[Path, str]:
    """Resolve a spec argument and read its text (checked with ``stat`` before the open and
    again on the descriptor): UTF-8 without the control characters YAML refuses."""
    path = resolve_spec_path(spec)
    file = str(path)
    try:
        raw = read_capped(path, MAX_SPEC_BYTES, "spec file")
    except FileRefused as exc:
        raise SpecError(exc.reason, file=file) from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(f"the file is not UTF-8 text (byte {exc.start})", file=file) from None
    bad = _NOT_TEXT.search(text)
    if bad is not None:
        offset = len(text[: bad.start()].encode("utf-8"))
        raise SpecError(
            f"the file is binary, not YAML text (control character "
            f"U+{ord(bad.group()):04X} at byte {offset})",
            file=file,
        )
    return path, text


def parse_spec(text: str, file: str = "<spec>") -> RobotSpec:
    """Validate a spec given as YAML text; errors name ``file``."""
    try:
        parsed = parse_yaml(text)
    except YamlError as exc:
        raise SpecError(exc.message, file=file, key=exc.key or None, line=exc.line) from None
    spec = validate_data(parsed.data, file, parsed.lines)
    spec._text = text
    return spec


def spec_from_mapping(data: Mapping[str, Any], file: str = DICT_SOURCE) -> RobotSpec:
    """Validate a spec given as a mapping shaped like the YAML (what the YAML would parse to).

    The values must be plain data: mappings with string keys, lists or tuples, strings,
    booleans, integers, real numbers and ``None`` (numpy scalars count as numbers). The
    spec's text (``source_text``, hashed by ``sha256`` and listed in the report) is the
    canonical JSON of that data: sorted keys, two-space indents, so equal mappings give equal
    digests; it is also a YAML document that loads back to the same spec.
    """
    plain = _plain(data, "", 0, file)
    text = json.dumps(plain, indent=2, sort_keys=True, ensure_ascii=False) + "\n"
    if len(text.encode("utf-8")) > MAX_SPEC_BYTES:
        raise SpecError(f"the spec is larger than {MAX_SPEC_BYTES // 1024} KiB", file=file)
    spec = validate_data(plain, file, {})
    spec._text = text
    return spec


def _plain(value: Any, path: str, depth: int, file: str) -> Any:
    """``value`` as the plain data the YAML layer produces, or a :class:`SpecError` at ``path``."""
    if depth > MAX_DEPTH:
        raise SpecError(f"nesting deeper than {MAX_DEPTH} levels", file=file, key=path or None)
    if value is None or isinstance(value, (str, bool)):
        return value
    if isinstance(value, numbers.Integral):
        if abs(int(value)) > MAX_INTEGER:  # as the YAML layer: never a field's, nor printable
            message = (
                f"the integer is out of range for any field of a spec (at most {MAX_INTEGER:.0e})"
            )
            raise SpecError(message, file=file, key=path or None)
        return int(value)
    if isinstance(value, numbers.Real):
        try:
            return float(value)
        except (OverflowError, ValueError):  # a Fraction beyond any float
            raise SpecError("the number is out of range", file=file, key=path or None) from None
    if isinstance(value, Mapping):
        out: dict[str, Any] = {}
        for key, item in value.items():
            if not isinstance(key, str):
                found = f"found a key of type {type(key).__name__}"
                raise SpecError(f"keys must be strings, {found}", file=file, key=path or None)
            out[key] = _plain(item, join_path(path, key), depth + 1, file)
        return out
    if isinstance(value, (list, tuple)):
        return [_plain(item, join_path(path, i), depth + 1, file) for i, item in enumerate(value)]
    raise SpecError(
        f"a value of type {type(value).__name__} is not spec data (use a mapping, list, "
        "string, number, bool or None)",
        file=file,
        key=path or None,
    )


def load_spec(spec: str | os.PathLike[str] | Mapping[str, Any] | RobotSpec) -> RobotSpec:
    """Load and validate a robot spec from a path, a built-in robot name or a mapping.

    A mapping is validated exactly as the parsed YAML would be; its errors name ``<dict>`` as
    the file and the key path (there is no line). A :class:`RobotSpec` is returned as it is.
    Every failure (a missing, unreadable, special or binary file, malformed or hostile YAML,
    a spec that does not validate) is a :class:`SpecError`.
    """
    if isinstance(spec, RobotSpec):
        return spec
    if isinstance(spec, Mapping):
        return spec_from_mapping(spec)
    if not isinstance(spec, (str, os.PathLike)):
        raise TypeError(
            f"load_spec takes a path, a built-in robot name or a mapping, not {type(spec).__name__}"
        )
    path, text = read_spec_text(spec)
    return parse_spec(text, str(path))
