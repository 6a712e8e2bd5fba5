"""Key paths of a spec (``sensors[3].error.sigma``): the notation (joining, splitting),
setting a value at one, finding its YAML line, and turning a pydantic validation error into
one readable message with a did-you-mean hint. The safe YAML reader records lines by these
paths and every :class:`~safetykit.errors.SpecError` names one; this module knows nothing of
the spec's fields but what pydantic models say about themselves.
"""

from __future__ import annotations

import difflib
import re
from collections.abc import Mapping
from typing import Any

from pydantic import BaseModel

_PART = re.compile(r"([^.\[\]]+)|\[(\d+)\]")


def join_path(parent: str, key: str | int) -> str:
    """Key path notation of the error messages: ``a.b[3].c``."""
    if isinstance(key, int):
        return f"{parent}[{key}]"
    return f"{parent}.{key}" if parent else str(key)


def split_path(path: str) -> list[str | int]:
    """``"sensors[3].error.sigma"`` -> ``["sensors", 3, "error", "sigma"]``."""
    return [int(index) if index else name for name, index in _PART.findall(path)]


def set_path(data: Any, path: str, value: Any) -> None:
    """Set the value at a key path inside nested dicts and lists, in place."""
    parts = split_path(path)
    node = data
    for part in parts[:-1]:
        node = node[part]
    node[parts[-1]] = value


def locate(lines: Mapping[str, int], key_path: str) -> int | None:
    """The YAML line of ``key_path``, or of its nearest parent that has one."""
    path = key_path
    while path:
        if path in lines:
            return lines[path]
        cut = max(path.rfind("."), path.rfind("["))
        path = path[:cut] if cut > 0 else ""
    return None


def loc_to_path(loc: tuple[Any, ...]) -> str:
    """A pydantic error location as a key path (validator-internal parts dropped: wrapper
    validators and the labels of a plain union's members, such as ``constrained-float`` or
    ``tuple[float, float]``, which no spec key is spelled like)."""
    path = ""
    for part in loc:
        if isinstance(part, str) and (
            part.startswith(("function-", "tagged-union", "constrained-")) or "[" in part
        ):
            continue
        path = join_path(path, part if isinstance(part, int) else str(part))
    return path


def _allowed_keys(root: type[BaseModel], loc: tuple[Any, ...]) -> list[str]:
    """The keys allowed at the mapping that ``loc`` (ending in the unknown key) is in."""
    model: Any = root
    for part in loc[:-1]:
        if isinstance(part, int):
            continue
        fields = model.model_fields
        name = next((n for n, f in fields.items() if (f.alias or n) == part), None)
        if name is None:
            return []
        model = _model_in(fields[name].annotation)
        if model is None:
            return []
    return [(f.alias or n) for n, f in model.model_fields.items()]


def _model_in(annotation: Any) -> Any:
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return annotation
    for arg in getattr(annotation, "__args__", ()) or getattr(annotation, "__metadata__", ()):
        found = _model_in(arg)
        if found is not None:
            return found
    origin = getattr(annotation, "__origin__", None)
    return _model_in(origin) if origin is not None and origin is not annotation else None


def message(root: type[BaseModel], error: Mapping[str, Any]) -> str:
    """One readable message for one pydantic error of a spec validated against ``root``."""
    kind = error["type"]
    loc = tuple(error["loc"])
    if kind == "extra_forbidden":
        key = str(loc[-1])
        hint = difflib.get_close_matches(key, _allowed_keys(root, loc), n=1)
        return f"unknown key {key!r}" + (f" (did you mean {hint[0]!r}?)" if hint else "")
    if kind == "missing":
        return "required key is missing"
    message = str(error["msg"])
    for prefix in ("Value error, ", "Assertion failed, "):
        message = message.removeprefix(prefix)
    if kind != "value_error" and "input" in error and not isinstance(error["input"], dict):
        found = _shown(error["input"])
        message += f" (found {found if len(found) <= 60 else found[:57] + '...'})"
    return message


def _shown(value: Any) -> str:
    """``repr`` of an input, or a description where Python refuses one (an int of more than
    4300 digits, from :meth:`RobotSpec.with_values` or a mapping; YAML refuses it earlier)."""
    try:
        return repr(value)
    except ValueError:
        if isinstance(value, int):
            return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
        return "a value holding an integer too long to show"
