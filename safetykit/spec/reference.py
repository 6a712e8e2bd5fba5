"""The spec reference, docs/spec-reference.md, generated from the pydantic schema.

:func:`spec_fields` walks ``RobotSpec.model_json_schema(by_alias=True)`` (following
``$ref`` into ``$defs``) and returns one :class:`FieldDoc` per key path, e.g.
``sensors[].error.sigma``; :func:`spec_reference_markdown` renders them as Markdown, one table
per top-level section. A field's unit is the bracketed prefix of its pydantic
``description`` (``"[m] Body radius ..."``, ``"[-]"`` for a dimensionless number); its
examples come from ``Field(examples=[...])``. A field without a description is rendered
with ``-`` in place of what is missing. The output depends on the schema alone, so
``scripts/spec_reference.py`` writes the same file every time and ``tests/test_docs.py``
checks that the committed file is current.

This module holds the cross-field rules and the Markdown; the schema walk (:class:`FieldDoc`,
:func:`spec_fields`, :func:`yaml_flow`, :func:`split_unit`, :data:`MISSING`,
:data:`TOP_LEVEL`) is :mod:`safetykit.spec.reference_fields`, re-exported here.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from safetykit.spec import geometry
from safetykit.spec.fields import MIN_WEIGHT, SPEC_SCHEMA
from safetykit.spec.reference_fields import MISSING, TOP_LEVEL, FieldDoc, spec_fields
from safetykit.spec.reference_fields import split_unit as split_unit
from safetykit.spec.reference_fields import yaml_flow as yaml_flow
from safetykit.spec.schema import RobotSpec


def cross_field_rules() -> tuple[str, ...]:
    """The checks that span several keys, which a JSON Schema cannot express.

    They are the validators of :mod:`safetykit.spec.schema`, :mod:`safetykit.spec.geometry`
    (shared with the simulator) and :mod:`safetykit.spec.sensors`; the numbers come from
    their constants, so the list states today's limits.
    """
    g = geometry
    return (
        'Unknown keys are errors, with a "did you mean" hint; every number must be finite '
        "and within the bounds of its table row.",
        "`zones.red` must be smaller than `zones.yellow`.",
        "`body.cruise_speed` must not exceed `body.max_speed`; a `differential` drive needs "
        "`body.wheel_radius` and `body.axle_track`, and the axle track must not exceed the "
        "body's diameter. The body and its yellow zone must fit between opposite walls: "
        "2 (`body.radius` + `zones.yellow`) at most the arena's shorter side.",
        "Sensor names must be unique. A mount (`x`, `y`) must lie on the body: at most "
        f"{1 + g.MOUNT_TOLERANCE:g} `body.radius` from the centre. Every `sensors[].range` "
        "must exceed `zones.yellow`. `fov_deg: 0` is a single ray, so `rays` must be 1. A "
        f"fusion weight is 0 or at least {MIN_WEIGHT:g}, and the weights must not all be 0.",
        "`fusion.correlation` is `independent`, a full n x n matrix, `{circulant: [row]}` or "
        "`{toeplitz: [row]}` with one entry per sensor; the matrix must be symmetric, have a "
        "unit diagonal and entries in [-1, 1], and be positive semi-definite unless "
        '`fusion.repair: nearest` (see [docs/model.md](model.md), "Sensor fusion").',
        "`units: raw` (in `error` or a fault) needs a `lookup_table` response, whose "
        "distances must increase and whose values must be strictly monotone; "
        "`response.min_range` must be smaller than the range; a `stuck` value in metres "
        "must not be negative. A lookup-table sensor with `steering` needs "
        "`controller.braitenberg`, which needs a differential drive and such a sensor; an "
        "add-on may be listed once (see [docs/sensors.md](sensors.md)).",
        "`environment.obstacles` takes exactly one of `count` and `density`, and exactly one "
        "of `side` (boxes), `diameter` (cylinders) and `mean_radius`. The largest obstacle "
        f"(mean radius x (1 + `size_spread`)) must fit: at most {g.OBSTACLE_FIT:g} of the "
        f"arena's shorter side; at most {g.MAX_OBSTACLES:,} obstacles may be expected in the "
        "arena, and they must fit on the floor side by side.",
        "Each mission takes exactly one of `length` and `waypoints`; the waypoints must not "
        "all coincide and each must keep `body.radius` + `zones.yellow` from the walls. A "
        f"straight mission may be at most {g.ENDPOINT_FIT:g} of the diagonal of the arena "
        f"shrunk by the wall margin `body.radius` + `zones.yellow` + {g.WALL_MARGIN_EXTRA:g} "
        "m, which the simulator keeps between the walls and random starts and goals.",
        "`sensitivity.sigma_bounds` and every `extra_factors[].bounds` must be `[low, high]` "
        "with low < high; `sensitivity.samples` must be a power of 2; an extra factor's "
        "`path` must name a number of the robot or its environment (not `sensitivity` or "
        "`acceptance`).",
        "An acceptance criterion takes exactly one of `max` and `min`; the limit of `p_miss` "
        "and `success_rate` lies within [0, 1].",
    )


def _markdown_text(text: str) -> str:
    """reST inline literals (````x````) as Markdown code, and no table-breaking pipes."""
    return text.replace("``", "`").replace("|", "\\|")


# ----------------------------------------------------------------------------- markdown
_COLUMNS = ("key", "type", "unit", "default", "bounds", "allowed values", "description", "example")
_INTRO = """\
# Spec reference

<!-- Generated by scripts/spec_reference.py from safetykit.spec.RobotSpec; do not edit. -->

Every key of a robot spec (schema `{schema_id}`), generated from the pydantic models in
`safetykit/spec/` (`schema.py`, `robot.py`, `environment.py`, `config.py`). Regenerate with
`.venv/bin/python scripts/spec_reference.py`; `tests/test_docs.py` fails when this page is out
of date. `safetykit schema` prints the same schema as JSON Schema. [docs/guide.md](guide.md)
walks through writing a spec.

How to read the tables:

- **key**: the key path. `a.b` is key `b` inside `a`; `a[]` is every item of the list `a`,
  so `sensors[].error.sigma` is the `error.sigma` of each sensor. Error messages name the
  concrete path, e.g. `sensors[3].error.sigma`.
- **unit**: SI units throughout (m, s, m/s, deg for angles); `-` is dimensionless or not a
  number.
- **default**: *required* keys must be given (a required key inside an optional object only
  when that object is given); any other key may be left out and takes the default shown.
  `null` means "not set".
- **bounds**: `>` / `>=` / `<` / `<=` limits, sizes of strings and lists. Rules that involve
  several keys are listed at the end.
"""


def _cell(text: str) -> str:
    return _markdown_text(text) if text else MISSING


def _row(field: FieldDoc) -> str:
    default = "*required*" if field.required else (field.default or MISSING)
    examples = "; ".join(f"`{e}`" for e in field.examples) or MISSING
    cells = (
        f"`{field.path}`",
        _cell(field.type),
        _cell(field.unit),
        default,
        _cell(field.bounds),
        ", ".join(f"`{value}`" for value in field.allowed) or MISSING,
        _cell(field.description),
        examples.replace("|", "\\|"),
    )
    return "| " + " | ".join(cells) + " |"


def _section_markdown(name: str, fields: list[FieldDoc]) -> list[str]:
    title = "Top-level keys" if name == TOP_LEVEL else f"`{name}`"
    lines = [f"## {title}", ""]
    lines += ["| " + " | ".join(_COLUMNS) + " |", "|" + "---|" * len(_COLUMNS)]
    lines += [_row(field) for field in fields]
    return lines + [""]


def spec_reference_markdown(schema: Mapping[str, Any] | None = None) -> str:
    """docs/spec-reference.md: every key of the robot spec, as Markdown tables.

    ``schema`` defaults to ``RobotSpec.model_json_schema(by_alias=True)``; the text depends
    on it alone (same schema, same bytes).
    """
    if schema is None:
        schema = RobotSpec.model_json_schema(by_alias=True)
    sections: dict[str, list[FieldDoc]] = {TOP_LEVEL: []}
    for field in spec_fields(schema):
        sections.setdefault(field.section, []).append(field)
    sections = {name: members for name, members in sections.items() if members}
    lines = [_INTRO.format(schema_id=schema.get("$id", SPEC_SCHEMA)), "Sections:", ""]
    lines += [f"- {'top-level keys' if name == TOP_LEVEL else f'`{name}`'}" for name in sections]
    lines.append("")
    for name, members in sections.items():
        lines += _section_markdown(name, members)
    lines += ["## Rules that span several keys", ""]
    lines += [f"- {rule}" for rule in cross_field_rules()]
    return "\n".join(lines).rstrip("\n") + "\n"
