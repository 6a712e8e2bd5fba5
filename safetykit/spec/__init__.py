"""The robot spec: schema (frozen pydantic models), loading, safe YAML and key paths.

Parse, then trust: a spec is validated once, here, and every error is one
:class:`~safetykit.errors.SpecError` naming the file, the key path and the YAML line.
The fields are documented in ``docs/spec-reference.md``.
"""

from safetykit.spec.config import Criterion
from safetykit.spec.environment import Mission
from safetykit.spec.fields import METRICS, SPEC_SCHEMA
from safetykit.spec.loading import (
    builtin_robot_dir,
    builtin_robots,
    load_spec,
    parse_spec,
    read_spec_text,
    resolve_spec_path,
)
from safetykit.spec.robot import Sensor
from safetykit.spec.schema import RobotSpec, spec_json_schema

__all__ = [
    "METRICS",
    "SPEC_SCHEMA",
    "Criterion",
    "Mission",
    "RobotSpec",
    "Sensor",
    "builtin_robot_dir",
    "builtin_robots",
    "load_spec",
    "parse_spec",
    "read_spec_text",
    "resolve_spec_path",
    "spec_json_schema",
]
