"""What makes a result class a record of the results file: one writer, one reader, one schema.

Every result class is a frozen dataclass that derives from :class:`Record`. Pydantic reads its
annotations (``pydantic.TypeAdapter``, as in pydantic's ``type_adapter.py``): the field types
are the file's types, ``Field(alias=...)`` renames a key, ``Field(exclude=True)`` keeps a
working value (per-episode arrays, the parsed spec) out of the file. A class whose file entry
is not its fields one for one says how in two hooks: :meth:`Record.json_out` adds the keys
derived from the fields (a count, a mean, a reshaped mapping) and ``json_in`` (a classmethod)
turns such an entry back into the fields. :meth:`Record.to_dict` is the one writer; the
reader and the JSON Schema (:mod:`safetykit.results.io`) come from the same types.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Annotated, Any, ClassVar

import numpy as np
from pydantic import (
    BeforeValidator,
    GetCoreSchemaHandler,
    PlainSerializer,
    PlainValidator,
    TypeAdapter,
    WithJsonSchema,
)
from pydantic_core import core_schema


def _array(value: Any) -> np.ndarray:
    return np.asarray(value, dtype=float)


#: A float array kept in memory; written (where it is written at all) as nested lists.
Array = Annotated[
    np.ndarray,
    PlainValidator(_array),
    PlainSerializer(lambda a: np.asarray(a).tolist()),
    WithJsonSchema({"type": "array"}),
]


def to_jsonable(value: Any, path: str = "", warnings: list[str] | None = None) -> Any:
    """``value`` as plain JSON types: numpy scalars and arrays to Python, tuples to lists.

    With ``warnings`` given, a non-finite number becomes ``None`` and adds a warning naming
    its key path (the results file never holds ``NaN``); without, it stays as it is.
    """
    if isinstance(value, Mapping):
        return {
            str(k): to_jsonable(v, f"{path}.{k}" if path else str(k), warnings)
            for k, v in value.items()
        }
    if isinstance(value, (list, tuple)):
        return [to_jsonable(v, f"{path}[{i}]", warnings) for i, v in enumerate(value)]
    if isinstance(value, np.ndarray):
        return to_jsonable(value.tolist(), path, warnings)
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        number = float(value)
        if warnings is not None and not math.isfinite(number):
            warnings.append(f"{path} was not finite ({number}) and is written as null")
            return None
        return number
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return to_jsonable(
            {f.name: getattr(value, f.name) for f in dataclasses.fields(value)}, path, warnings
        )
    return value


def _finite_or_none(value: Any) -> Any:
    """Floats (or nested lists of them) with every non-finite number as ``None``."""
    if isinstance(value, list):
        return [_finite_or_none(v) for v in value]
    return float(value) if math.isfinite(value) else None


def _nan_for_none(value: Any) -> Any:
    return math.nan if value is None else value


#: A fitted statistic that is NaN or infinite where it is undefined (no dof left, a fit that
#: could not run): written as ``null`` without a warning, read back as NaN.
Measured = Annotated[
    float,
    BeforeValidator(_nan_for_none),
    PlainSerializer(_finite_or_none),
    WithJsonSchema({"type": ["number", "null"]}),
]
#: An array of such statistics, written as nested lists with ``null`` for NaN.
MeasuredArray = Annotated[
    np.ndarray,
    PlainValidator(lambda v: np.asarray(v if v is not None else [], dtype=float)),
    PlainSerializer(lambda a: _finite_or_none(np.asarray(a, dtype=float).tolist())),
    WithJsonSchema({"type": "array"}),
]


#: Resolves a ``$ref`` of the schema being generated to the schema it names.
Resolve = Callable[[dict[str, Any]], dict[str, Any]]


class Record:
    """Base of the result dataclasses: :meth:`to_dict` is the file's entry of any record."""

    #: Set by a subclass whose file entry is the value of this one field (a list of rows).
    JSON_AS: ClassVar[str | None] = None
    #: Set by a subclass whose :meth:`json_out` only adds keys to its fields' entry.
    JSON_ADDS_KEYS: ClassVar[bool] = False

    def json_out(self, data: dict[str, Any]) -> Any:
        """The file entry from the fields' entry ``data`` (the default: ``data`` itself)."""
        return data if self.JSON_AS is None else data[self.JSON_AS]

    @classmethod
    def json_schema(cls, fields: dict[str, Any], resolve: Resolve) -> dict[str, Any]:
        """The JSON Schema of the file entry, from the schema of the fields' entry.

        By default the fields' schema; an entry reshaped by :meth:`json_out` is an object
        described by the class (a subclass may state its shape exactly).
        """
        if cls.JSON_AS is not None:
            return dict(fields["properties"][cls.JSON_AS])
        if cls.json_out is Record.json_out or cls.JSON_ADDS_KEYS:
            return fields
        doc = (cls.__doc__ or "").strip().split("\n\n")[0]
        return {"type": "object", "title": cls.__name__, "description": " ".join(doc.split())}

    @classmethod
    def __get_pydantic_core_schema__(
        cls, source: type[Any], handler: GetCoreSchemaHandler
    ) -> core_schema.CoreSchema:
        schema: dict[str, Any] = dict(handler(source))
        if cls.json_out is not Record.json_out or cls.JSON_AS is not None:
            schema["serialization"] = core_schema.wrap_serializer_function_ser_schema(
                lambda value, fields: value.json_out(fields(value)), schema=dict(schema)
            )
        schema.setdefault("metadata", {})["pydantic_js_functions"] = [
            lambda core, js: cls.json_schema(
                dict(js.resolve_ref_schema(js(core))), js.resolve_ref_schema
            )
        ]
        reader: Callable[[Any], Any] | None = getattr(cls, "json_in", None)
        if cls.JSON_AS is not None:
            name = cls.JSON_AS
            reader = lambda data: {name: data} if isinstance(data, list) else data  # noqa: E731
        if reader is not None:  # the reference moves out, so every use of it reads the file
            ref = schema.pop("ref", None)
            inner: Any = schema
            schema = dict(core_schema.no_info_before_validator_function(reader, inner, ref=ref))
        found: Any = schema
        return found

    def to_dict(self) -> Any:
        """This record's entry in the results file, as plain JSON types (``NaN`` kept)."""
        return to_jsonable(adapter(type(self)).dump_python(self, by_alias=True, warnings=False))


def adapter(kind: Any) -> TypeAdapter[Any]:
    """The pydantic adapter of a record type (built once per type)."""
    found = _ADAPTERS.get(kind)
    if found is None:
        found = _ADAPTERS[kind] = TypeAdapter(kind)
    return found


_ADAPTERS: dict[Any, TypeAdapter[Any]] = {}
