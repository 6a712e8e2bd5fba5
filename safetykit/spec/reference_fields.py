"""The robot spec's key paths as the reference documents them, walked from the pydantic
schema (docs/spec-reference.md).

:func:`spec_fields` walks ``RobotSpec.model_json_schema(by_alias=True)`` (following
``$ref`` into ``$defs``) and returns one :class:`FieldDoc` per key path, e.g.
``sensors[].error.sigma``, with its type, unit, bounds, allowed values and examples in
words. :mod:`safetykit.spec.reference` renders them as Markdown.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from safetykit.spec.schema import RobotSpec

MISSING = "-"
"""What a cell shows when the schema says nothing (no unit, no bounds, no example)."""
TOP_LEVEL = "top level"
"""Section of the top-level keys that are not themselves sections (name, duty_cycle, ...)."""
_UNIT = re.compile(r"^\s*\[([^\]]*)\]\s*")
_PLAIN = re.compile(r"^[A-Za-z_./][A-Za-z0-9_.+/ -]*$")
_BOUND_WORDS = (
    ("minimum", ">="),
    ("exclusiveMinimum", ">"),
    ("maximum", "<="),
    ("exclusiveMaximum", "<"),
)


@dataclass(frozen=True)
class FieldDoc:
    """One key of the robot spec as the reference documents it.

    Attributes
    ----------
    path : key path, ``.`` between nested keys and ``[]`` for each item of a list.
    section : the top-level key the field belongs to, or :data:`TOP_LEVEL`.
    type : the field's type in words (``number``, ``list of objects``, ...).
    unit : the bracketed unit of the description, or :data:`MISSING`.
    required : the key must be present.
    default : the default rendered as YAML, ``""`` when required or without a default.
    bounds : numeric bounds and size limits, or :data:`MISSING`.
    allowed : allowed values (enum or literal), rendered as YAML.
    description : the description without its unit prefix (``""`` if there is none).
    examples : the examples rendered as YAML.
    container : the field holds nested keys (an object or a list of objects).
    """

    path: str
    section: str
    type: str
    unit: str
    required: bool
    default: str
    bounds: str
    allowed: tuple[str, ...]
    description: str
    examples: tuple[str, ...]
    container: bool


# ----------------------------------------------------------------------------- schema access
def _resolve(node: Mapping[str, Any], defs: Mapping[str, Any]) -> dict[str, Any]:
    """``node`` with a ``$ref`` (or a single-entry ``allOf``) replaced by its definition.

    Keys written next to the reference (description, default, examples) win over the
    definition's own.
    """
    merged = dict(node)
    target = merged.pop("$ref", None)
    if target is None and len(merged.get("allOf", ())) == 1:
        target = merged.pop("allOf")[0].get("$ref")
    if target is None:
        return merged
    name = str(target).rsplit("/", 1)[-1]
    resolved = _resolve(defs.get(name, {}), defs)
    resolved["_def"] = name
    for key, value in merged.items():
        if key != "title":
            resolved[key] = value
    return resolved


def _branches(node: Mapping[str, Any], defs: Mapping[str, Any]) -> tuple[list[dict], bool]:
    """The resolved non-null alternatives of ``node`` and whether ``null`` is allowed."""
    options = node.get("anyOf") or node.get("oneOf")
    if not options:
        return [_resolve(node, defs)], node.get("type") == "null"
    resolved = [_resolve(option, defs) for option in options]
    kept = [option for option in resolved if option.get("type") != "null"]
    return kept, len(kept) < len(resolved)


def _is_object(node: Mapping[str, Any]) -> bool:
    return "properties" in node or node.get("type") == "object"


# ----------------------------------------------------------------------------- rendering
def yaml_flow(value: Any) -> str:
    """``value`` as compact YAML flow text: ``[0.0, 0.05]``, ``{sigma: 0.0}``, ``box``."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        return repr(value)
    if isinstance(value, str):
        plain = _PLAIN.match(value) and value == value.strip()
        reserved = value.lower() in ("null", "true", "false", "yes", "no", "~")
        return value if plain and not reserved else json.dumps(value)
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k}: {yaml_flow(v)}" for k, v in value.items()) + "}"
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(yaml_flow(v) for v in value) + "]"
    return json.dumps(value, default=str)


def _compact(number: Any) -> str:
    """A bound as short as it reads: ``10000`` for 10000.0, ``1e+09``, ``0.0001``."""
    if isinstance(number, bool) or not isinstance(number, (int, float)):
        return yaml_flow(number)
    if float(number).is_integer() and abs(number) < 1e7:
        return str(int(number))
    return f"{number:g}"


def _type_name(node: Mapping[str, Any], defs: Mapping[str, Any]) -> str:
    """The type of a schema node in words."""
    options, nullable = _branches(node, defs)
    names = list(dict.fromkeys(_single_type(option, defs) for option in options))
    text = " or ".join(names) if names else "null"
    return f"{text} or null" if nullable and names else text


def _single_type(node: Mapping[str, Any], defs: Mapping[str, Any]) -> str:
    if "prefixItems" in node:
        return "[" + ", ".join(_type_name(item, defs) for item in node["prefixItems"]) + "]"
    kind = node.get("type")
    if kind == "array":
        inner = _type_name(node.get("items", {}), defs)
        plural = {"object": "objects", "string": "strings", "number": "numbers"}
        return f"list of {plural.get(inner, inner)}"
    if _is_object(node):
        return "object"
    if "const" in node and kind is None:
        return "string" if isinstance(node["const"], str) else "any"
    return str(kind) if kind else "any"


def _bounds(node: Mapping[str, Any], defs: Mapping[str, Any]) -> str:
    """Numeric bounds, string lengths and list sizes of a node, e.g. ``> 0``, ``<= 360``."""
    parts: list[str] = []
    options, _ = _branches(node, defs)
    for option in options:
        parts += [f"{word} {_compact(option[key])}" for key, word in _BOUND_WORDS if key in option]
        parts += _sizes(option, "minLength", "maxLength", "characters")
        if "prefixItems" not in option:
            parts += _sizes(option, "minItems", "maxItems", "items")
        else:
            inner = {_bounds(item, defs) for item in option["prefixItems"]} - {MISSING}
            parts += [f"each {text}" for text in sorted(inner)] if len(inner) == 1 else []
    return ", ".join(dict.fromkeys(parts)) or MISSING


def _sizes(node: Mapping[str, Any], low_key: str, high_key: str, unit: str) -> list[str]:
    low, high = node.get(low_key), node.get(high_key)
    if low is not None and high is not None:
        return [f"{low} to {high} {unit}"]
    if low is not None:
        return [f"at least {low} {unit if low != 1 else unit[:-1]}"]
    if high is not None:
        return [f"at most {high} {unit if high != 1 else unit[:-1]}"]
    return []


def _allowed(node: Mapping[str, Any], defs: Mapping[str, Any]) -> tuple[str, ...]:
    """Enum and literal values of a node (of its items, for a list), rendered as YAML."""
    values: list[Any] = []
    options, nullable = _branches(node, defs)
    for option in options:
        if option.get("type") == "array" and "items" in option:
            return _allowed(option["items"], defs)
        values += list(option.get("enum", ()))
        values += [option["const"]] if "const" in option else []
    if values and nullable:
        values.append(None)
    return tuple(dict.fromkeys(yaml_flow(v) for v in values))


def split_unit(description: str) -> tuple[str, str]:
    """``(unit, text)`` of a description that starts with ``[unit]``; unit ``-`` if none."""
    text = " ".join(str(description).split())
    match = _UNIT.match(text)
    if match is None:
        return MISSING, text
    return match.group(1).strip() or MISSING, text[match.end() :]


# ----------------------------------------------------------------------------- the walk
def spec_fields(schema: Mapping[str, Any] | None = None) -> tuple[FieldDoc, ...]:
    """Every key path of the robot spec, depth first in the schema's order.

    ``schema`` defaults to ``RobotSpec.model_json_schema(by_alias=True)``.
    """
    if schema is None:
        schema = RobotSpec.model_json_schema(by_alias=True)
    defs = schema.get("$defs", {})
    return tuple(_walk(schema, defs, "", None, frozenset()))


def _walk(
    node: Mapping[str, Any],
    defs: Mapping[str, Any],
    prefix: str,
    section: str | None,
    seen: frozenset[str],
) -> Iterator[FieldDoc]:
    """Field docs of the properties of the object ``node`` and of their nested keys."""
    required = set(node.get("required", ()))
    for key, raw in node.get("properties", {}).items():
        path = f"{prefix}.{key}" if prefix else key
        branches = _containers(raw, defs)
        owner = section or (key if branches else TOP_LEVEL)
        yield _field_doc(raw, defs, path, owner, key in required, branches)
        yield from _walk_branches(branches, defs, path, owner, seen)


def _walk_branches(branches, defs, path: str, section: str, seen) -> Iterator[FieldDoc]:
    """The nested keys of a field; those of a union of objects merged by key path."""
    rows: dict[str, list[tuple[str | None, FieldDoc]]] = {}
    for child, suffix, tag in branches:
        name = child.get("_def") or path
        if name not in seen:
            for doc in _walk(child, defs, path + suffix, section, seen | {name}):
                rows.setdefault(doc.path, []).append((tag, doc))
    for variants in rows.values():
        yield variants[0][1] if len(branches) == 1 else _merge(variants, len(branches))


def _containers(raw: Mapping[str, Any], defs: Mapping[str, Any]) -> list[tuple[dict, str, Any]]:
    """``(object schema, suffix, tag)`` of every object a field holds.

    The suffix is ``"[]"`` for a list of objects; the tag (e.g. ``kind: lookup_table``) names
    the branch of a discriminated union, ``None`` otherwise.
    """
    found = []
    for option in _branches(raw, defs)[0]:
        suffix, discriminator, targets = "", raw.get("discriminator"), [option]
        if option.get("type") == "array" and "items" in option:
            items = option["items"]
            suffix, discriminator = "[]", items.get("discriminator")
            targets = _branches(items, defs)[0]
        found += [
            (target, suffix, _tag(target, discriminator))
            for target in targets
            if _is_object(target) and target.get("properties")
        ]
    return found


def _tag(branch: Mapping[str, Any], discriminator: Mapping[str, Any] | None) -> str | None:
    """``"kind: lookup_table"`` for a branch of a union discriminated by ``kind``."""
    if not discriminator:
        return None
    key = discriminator.get("propertyName", "")
    prop = branch.get("properties", {}).get(key, {})
    value = prop.get("const", (prop.get("enum") or [None])[0])
    return f"{key}: {yaml_flow(value)}"


def _merge(variants: list[tuple[str | None, FieldDoc]], total: int) -> FieldDoc:
    """One field doc for a key that several branches of a union define."""
    docs = [doc for _, doc in variants]
    tags = [tag for tag, _ in variants if tag]
    texts = list(dict.fromkeys(doc.description for doc in docs if doc.description))
    if len(texts) > 1 and len(tags) == len(docs):
        texts = [f"(`{tag}`) {doc.description}" for tag, doc in variants if doc.description]
    description = " ".join(texts)
    if len(docs) < total and tags:
        description = f"Only with {', '.join(f'`{t}`' for t in tags)}. {description}".strip()
    required = len(docs) == total and all(doc.required for doc in docs)
    return FieldDoc(
        path=docs[0].path,
        section=docs[0].section,
        type=" or ".join(dict.fromkeys(doc.type for doc in docs)),
        unit=next((doc.unit for doc in docs if doc.unit != MISSING), MISSING),
        required=required,
        default="" if required else next((doc.default for doc in docs if doc.default), ""),
        bounds="; ".join(dict.fromkeys(d.bounds for d in docs if d.bounds != MISSING)) or MISSING,
        allowed=tuple(dict.fromkeys(value for doc in docs for value in doc.allowed)),
        description=description,
        examples=tuple(dict.fromkeys(example for doc in docs for example in doc.examples)),
        container=any(doc.container for doc in docs),
    )


def _field_doc(raw, defs, path: str, section: str, required: bool, branches) -> FieldDoc:
    """One field's :class:`FieldDoc`; ``branches`` are the objects it holds, if any."""
    node = _resolve(raw, defs)
    fallback = branches[0][0].get("description", "") if len(branches) == 1 else ""
    unit, text = split_unit(node.get("description") or fallback)
    if branches:
        unit = MISSING  # a model's docstring may name several units; its fields carry them
    default, value = "", node.get("default")
    if "default" in node and not required:
        default = "(see its keys)" if isinstance(value, Mapping) else f"`{yaml_flow(value)}`"
    return FieldDoc(
        path=path,
        section=section,
        type=_type_name(raw, defs),
        unit=unit,
        required=required,
        default=default,
        bounds=_bounds(raw, defs),
        allowed=_allowed(raw, defs),
        description=text,
        examples=tuple(yaml_flow(example) for example in node.get("examples", ())),
        container=bool(branches),
    )
