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

MAX_SPEC_BYTES = 1 << 20
MAX_DEPTH = 32

_STANDARD_TAGS = {
    "tag:yaml.org,2002:str",
    "tag:yaml.org,2002:int",
    "tag:yaml.org,2002:float",
    "tag:yaml.org,2002:bool",
    "tag:yaml.org,2002:null",
    "tag:yaml.org,2002:map",
    "tag:yaml.org,2002:seq",
}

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


def join_path(parent: str, key: str | int) -> str:
    """Key path notation of the error messages: ``a.b[3].c``."""
    if isinstance(key, int):
        return f"{parent}[{key}]"
    return f"{parent}.{key}" if parent else str(key)


class _Loader(yaml.SafeLoader):
    """SafeLoader that rejects anchors and aliases as they are composed."""

    def compose_node(self, parent, index):  # type: ignore[no-untyped-def]
        if self.check_event(yaml.AliasEvent):
            event = self.peek_event()
            raise YamlError(
                "YAML aliases (*name) are not allowed in a robot spec", event.start_mark.line + 1
            )
        event = self.peek_event()
        anchor = getattr(event, "anchor", None)
        if anchor is not None:
            raise YamlError(
                f"YAML anchors (&{anchor}) are not allowed in a robot spec",
                event.start_mark.line + 1,
            )
        return super().compose_node(parent, index)


class _Converter:
    def __init__(self) -> None:
        self.lines: dict[str, int] = {}
        self._constructor = SafeConstructor()

    def convert(self, node: Node, path: str, depth: int) -> object:
        line = node.start_mark.line + 1
        if depth > MAX_DEPTH:
            raise YamlError(f"nesting deeper than {MAX_DEPTH} levels", line, path)
        if node.tag not in _STANDARD_TAGS:
            raise YamlError(f"YAML tag {node.tag!r} is not allowed in a robot spec", line, path)
        if isinstance(node, MappingNode):
            return self._mapping(node, path, depth)
        if isinstance(node, SequenceNode):
            out = []
            for i, item in enumerate(node.value):
                item_path = join_path(path, i)
                self.lines[item_path] = item.start_mark.line + 1
                out.append(self.convert(item, item_path, depth + 1))
            return out
        assert isinstance(node, ScalarNode)
        plain = node.tag == "tag:yaml.org,2002:str" and node.style is None
        if plain and _FLOAT_12.match(node.value):
            return float(node.value)
        try:
            return self._constructor.construct_object(node, deep=True)
        except yaml.YAMLError as exc:
            raise YamlError(f"cannot read the value {node.value!r}: {exc}", line, path) from None

    def _mapping(self, node: MappingNode, path: str, depth: int) -> dict[str, object]:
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
            out[key] = self.convert(value_node, key_path, depth + 1)
        return out


def parse_yaml(text: str) -> ParsedYaml:
    """Parse one YAML document safely into plain data and a key-path -> line map.

    Raises
    ------
    YamlError
        For malformed YAML, more than one document, anchors, aliases, merge keys, custom
        tags, duplicate keys, nesting deeper than ``MAX_DEPTH`` or text over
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
    data = converter.convert(root, "", 0)
    return ParsedYaml(data=data, lines=converter.lines)
