"""Variants of a spec that the pipeline assesses beside it (docs/results.md, ``diagnosis``).

:func:`perfect_sensing` is the spec's robot with ideal instruments: every sensor's nominal
error zero (``error.sigma`` and ``error.bias``) and no measurement noise in its response
model (a lookup table's relative-noise column 0, a ``range_proportional`` response's
``a``, ``b`` and ``c`` 0). Everything else (geometry, ranges, fields of view, quantisation,
minimum range, the fault modes the campaigns inject, the controller, the worlds) is kept, so
the variant simulated with the same seed drives through the same worlds: its outcome is what
the environment and the controller give on their own.
"""

from __future__ import annotations

from typing import Any

from safetykit.spec.schema import RobotSpec


def noise_free_updates(spec: RobotSpec) -> dict[str, Any]:
    """The key-path updates that make every sensor of ``spec`` ideal (see the module)."""
    updates: dict[str, Any] = {}
    for i, sensor in enumerate(spec.sensors):
        updates[f"sensors[{i}].error.sigma"] = 0.0
        updates[f"sensors[{i}].error.bias"] = 0.0
        response = sensor.response
        if response.kind == "lookup_table":
            table = [[d, v, 0.0] for d, v, _ in response.table]  # type: ignore[union-attr]
            updates[f"sensors[{i}].response.table"] = table
        elif response.kind == "range_proportional":
            for field in ("a", "b", "c"):
                updates[f"sensors[{i}].response.{field}"] = 0.0
    return updates


def noisy_sensors(spec: RobotSpec) -> tuple[str, ...]:
    """Names of the sensors with any nominal error: a nonzero sigma or bias, or response
    noise (what :func:`perfect_sensing` removes), in the spec's order."""
    names = []
    for sensor in spec.sensors:
        response = sensor.response
        noise = (
            any(row[2] for row in response.table)  # type: ignore[union-attr]
            if response.kind == "lookup_table"
            else any((response.a, response.b, response.c))  # type: ignore[union-attr]
            if response.kind == "range_proportional"
            else False
        )
        if sensor.error.sigma or sensor.error.bias or noise:
            names.append(sensor.name)
    return tuple(names)


def perfect_sensing(spec: RobotSpec) -> RobotSpec:
    """The spec with perfect sensing: every sensor's error and response noise zero.

    A validated copy (:meth:`RobotSpec.with_values`) keeping the spec's source; for the
    closed-form model it is Eq. 3 (fused sigma 0, ``p_miss`` 0).
    """
    return spec.with_values(noise_free_updates(spec))
