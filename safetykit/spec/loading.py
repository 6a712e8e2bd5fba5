"""Loading a robot spec: built-in names, files read safely, YAML parsed with line numbers.

Every failure is one :class:`~safetykit.errors.SpecError` naming the file, the key path and
the YAML line; validation itself is :mod:`safetykit.spec.schema`'s.
"""

from __future__ import annotations

import difflib
from pathlib import Path

from safetykit.errors import SpecError
from safetykit.spec.schema import RobotSpec, _validate
from safetykit.spec.yamlsafe import YamlError, parse_yaml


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


def resolve_spec_path(spec: str | Path) -> Path:
    """A spec path, or the file of a built-in robot named instead of a path."""
    path = Path(spec)
    if path.exists() or path.suffix in (".yaml", ".yml") or len(path.parts) > 1:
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


def read_spec_text(spec: str | Path) -> tuple[Path, str]:
    """Resolve a spec argument and read its text, as a :class:`SpecError` on failure."""
    path = resolve_spec_path(spec)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise SpecError("no such file", file=str(path)) from None
    except IsADirectoryError:
        raise SpecError("is a folder, not a spec file", file=str(path)) from None
    except OSError as exc:
        raise SpecError(f"cannot read the file: {exc.strerror or exc}", file=str(path)) from None
    try:
        return path, raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise SpecError(f"the file is not UTF-8 text (byte {exc.start})", file=str(path)) from None


def parse_spec(text: str, file: str = "<spec>") -> RobotSpec:
    """Validate a spec given as YAML text; errors name ``file``."""
    try:
        parsed = parse_yaml(text)
    except YamlError as exc:
        raise SpecError(exc.message, file=file, key=exc.key or None, line=exc.line) from None
    spec = _validate(parsed.data, file, parsed.lines)
    spec._text = text
    return spec


def load_spec(spec: str | Path) -> RobotSpec:
    """Load and validate a robot spec from a path or a built-in robot name.

    Raises
    ------
    SpecError
        For a missing or unreadable file, malformed or hostile YAML, or a spec that does not
        validate; the message names the file, the key path and the line.
    """
    path, text = read_spec_text(spec)
    return parse_spec(text, str(path))
