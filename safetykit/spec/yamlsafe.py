"""Safe YAML reading with a line for every key path.

The spec loader must hold against hostile files: no object construction from tags, a size
limit, no anchors or aliases (and so no alias explosions), and no silently accepted duplicate
keys. PyYAML's composer gives the node tree with positions; this module turns it into plain
Python data (dicts, lists, str, int, float, bool, None) and a map from key path
(``sensors[3].error.sigma``) to its 1-based line.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import yaml
from yaml.constructor import SafeConstructor
from yaml.nodes import MappingNode, Node, ScalarNode, SequenceNode

from safetykit.spec.keypaths import join_path

MAX_SPEC_BYTES = 1 << 20
MAX_DEPTH = 32
MAX_INTEGER = 10**15
"""Largest integer magnitude read from a spec: far above every integer field's bound (at most
1e7 episodes) and exact as a float, so no integer can overflow a float or an int64 array, or
be too long to print (Python's int-to-str limit is 4300 digits)."""

_STANDARD_TAGS = {
    f"tag:yaml.org,2002:{kind}" for kind in ("str", "int", "float", "bool", "null", "map", "seq")
}

_TOO_LONG = object()
"""Marks an integer too long for Python to convert (see :data:`MAX_INTEGER`)."""

# YAML 1.1 (PyYAML) reads ``1e-3`` as a string; YAML 1.2 and every engineer read a number.
_FLOAT_12 = re.compile(r"^[-+]?(\d+(\.\d*)?|\.\d+)[eE][-+]?\d+$")


class YamlError(ValueError):
    """A YAML text that cannot be read safely; ``line`` is 1-based where known."""

    def __init__(self, message: str, line: int | None = None, key: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.line = line
        self.key = key


@dataclass(frozen=True)
class ParsedYaml:
    """Plain data of a YAML document and the line of each key path in it."""

    data: object
    lines: dict[str, int]


def _short(text: str, limit: int = 60) -> str:
    """``repr`` of a scalar's text, cut to ``limit`` characters."""
    shown = repr(text)
    return shown if len(shown) <= limit else shown[: limit - 3] + "..."


class _Loader(yaml.SafeLoader):
    """SafeLoader that rejects anchors, aliases and deep nesting as they are composed.

    PyYAML's composer recurses once per nesting level (a few Python frames each), so 500
    levels of ``[[[...]]]`` would end in a RecursionError; the depth is checked here, before
    the recursion goes deeper than :data:`MAX_DEPTH`, with the key path of the offending node.
    """

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self._paths: list[str] = []

    def compose_node(self, parent, index):  # type: ignore[no-untyped-def]
        event = self.peek_event()
        line = event.start_mark.line + 1
        if self.check_event(yaml.AliasEvent):
            raise YamlError("YAML aliases (*name) are not allowed in a robot spec", line)
        anchor = getattr(event, "anchor", None)
        if anchor is not None:
            raise YamlError(f"YAML anchors (&{anchor}) are not allowed in a robot spec", line)
        path = self._child_path(parent, index)
        if len(self._paths) > MAX_DEPTH:
            raise YamlError(f"nesting deeper than {MAX_DEPTH} levels", line, path)
        self._paths.append(path)
        try:
            return super().compose_node(parent, index)
        finally:
            self._paths.pop()

    def _child_path(self, parent: Node | None, index: object) -> str:
        """Key path of the node composed as ``index`` of ``parent`` (a key: its mapping's)."""
        if parent is None:
            return ""
        here = self._paths[-1]
        if isinstance(index, int):
            return join_path(here, index)
        if isinstance(index, ScalarNode):
            return join_path(here, str(index.value))
        return here


class _Converter:
    def __init__(self) -> None:
        self.lines: dict[str, int] = {}
        self._constructor = SafeConstructor()

    def convert(self, node: Node, path: str) -> object:
        # The composer has bounded the depth (_Loader), so this recursion is at most
        # MAX_DEPTH deep.
        line = node.start_mark.line + 1
        if node.tag not in _STANDARD_TAGS:
            raise YamlError(f"YAML tag {node.tag!r} is not allowed in a robot spec", line, path)
        if isinstance(node, MappingNode):
            return self._mapping(node, path)
        if isinstance(node, SequenceNode):
            out = []
            for i, item in enumerate(node.value):
                item_path = join_path(path, i)
                self.lines[item_path] = item.start_mark.line + 1
                out.append(self.convert(item, item_path))
            return out
        assert isinstance(node, ScalarNode)
        plain = node.tag == "tag:yaml.org,2002:str" and node.style is None
        if plain and _FLOAT_12.match(node.value):
            return float(node.value)
        try:
            value = self._constructor.construct_object(node, deep=True)
        except yaml.YAMLError as exc:
            message = f"cannot read the value {_short(node.value)}: {exc}"
            raise YamlError(message, line, path) from None
        except ValueError:
            # Python refuses int() of more than 4300 digits (sys.get_int_max_str_digits()).
            value = _TOO_LONG
        if value is _TOO_LONG or (type(value) is int and abs(value) > MAX_INTEGER):
            raise YamlError(
                f"the integer {_short(node.value, 40)} ({len(node.value)} characters) is out "
                f"of range for any field of a spec (magnitude at most {MAX_INTEGER:.0e})",
                line,
                path,
            )
        return value

    def _mapping(self, node: MappingNode, path: str) -> dict[str, object]:
        out: dict[str, object] = {}
        for key_node, value_node in node.value:
            line = key_node.start_mark.line + 1
            if key_node.tag == "tag:yaml.org,2002:merge":
                raise YamlError("YAML merge keys (<<) are not allowed in a robot spec", line, path)
            if not isinstance(key_node, ScalarNode):
                raise YamlError("mapping keys must be plain names", line, path)
            key = str(key_node.value)
            key_path = join_path(path, key)
            if key in out:
                raise YamlError(
                    f"duplicate key {key!r} (first on line {self.lines.get(key_path)})",
                    line,
                    key_path,
                )
            self.lines[key_path] = line
            out[key] = self.convert(value_node, key_path)
        return out


def parse_yaml(text: str) -> ParsedYaml:
    """Parse one YAML document safely into plain data and a key-path -> line map.

    A :class:`YamlError` for malformed YAML, more than one document, anchors, aliases, merge
    keys, custom tags, duplicate keys, nesting deeper than ``MAX_DEPTH`` or text over
    ``MAX_SPEC_BYTES``.
    """
    if len(text.encode("utf-8")) > MAX_SPEC_BYTES:
        raise YamlError(f"the file is larger than {MAX_SPEC_BYTES // 1024} KiB")
    loader = None
    try:
        loader = _Loader(text)
        root = loader.get_single_node()
    except YamlError:
        raise
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark is not None else None
        problem = exc.problem or exc.context or "malformed YAML"
        raise YamlError(f"malformed YAML: {problem}", line) from None
    except yaml.YAMLError as exc:
        raise YamlError(f"malformed YAML: {exc}") from None
    finally:
        if loader is not None:
            loader.dispose()
    if root is None:
        raise YamlError("the file is empty", 1)
    converter = _Converter()
    data = converter.convert(root, "")
    return ParsedYaml(data=data, lines=converter.lines)
