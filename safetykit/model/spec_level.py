"""The model of a spec: its model inputs, its :class:`~safetykit.results.ModelResult` in
every variant, and the model of one mission for many sigma vectors.

Missions outside the validity domain are reported with ``valid: false`` and the reasons
(:func:`~safetykit.model.equations.validity_reasons`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

import numpy as np

from safetykit.model import fusion, persistence
from safetykit.model.derivatives import local_sensitivities
from safetykit.model.equations import (
    ArrayLike,
    ModelInputs,
    ModelOutputs,
    evaluate,
    validity_reasons,
)
from safetykit.model.variants import check_variant
from safetykit.results import MissionModel, ModelResult, SensorSensitivity
from safetykit.spec import RobotSpec


# ----------------------------------------------------------------------------- spec level
def _variant_fusion(fused: fusion.FusedErrors, variant: str) -> tuple[np.ndarray, float, float]:
    """Weights, fused sigma and fused bias as the variant uses them (raw weights in paper)."""
    if variant == "paper":
        return fused.weights_raw, fused.raw_fused_sigma_m, fused.raw_fused_bias_m
    return fused.weights_normalised, fused.fused_sigma_m, fused.fused_bias_m


def model_inputs_for_spec(
    spec: RobotSpec,
    variant: str | None = None,
    mission_index: int = 0,
    fused: fusion.FusedErrors | None = None,
) -> ModelInputs:
    """Scalar :class:`ModelInputs` of one mission of a spec (variant defaults to the spec's)."""
    variant = variant or spec.model.variant
    fused = fused or fusion.resolve(spec)
    _, sigma_f, mu_f = _variant_fusion(fused, variant)
    return ModelInputs(
        d=spec.missions[mission_index].length_m,
        v=spec.body.cruise_speed,
        tau=spec.duty_cycle,
        mu_O=spec.obstacle_density,
        mu_R=spec.obstacle_mean_radius,
        r_R=spec.zones.red,
        r_Y=spec.zones.yellow,
        mu_f=mu_f,
        sigma_f=sigma_f,
        k=spec.environment.obstacles.clustering_k,
        ar_coefficient=persistence.fused_ar_coefficient(spec, fused),
    )


def model_for_spec(
    spec: RobotSpec, variant: str | None = None, fused: fusion.FusedErrors | None = None
) -> ModelResult:
    """The closed-form model of every mission of a spec (docs/model.md), one variant.

    ``variant`` defaults to ``spec.model.variant``; ``fused`` (the spec's
    :func:`safetykit.model.fusion.resolve`) is computed if not given. Missions outside the validity
    domain have ``valid`` false, ``None`` times and collisions, no sensitivities and the
    reasons in their ``warnings``.
    """
    variant = variant or spec.model.variant
    check_variant(variant)
    fused = fused or fusion.resolve(spec)
    if variant == "persistent":  # per sensor, per cycle: docs/model.md, the persistent variant
        result = persistence.model_for_spec(spec, fused)
        extra = simulator_only_warnings(spec)
        return dataclasses.replace(result, warnings=result.warnings + extra) if extra else result
    _, sigma_f, mu_f = _variant_fusion(fused, variant)
    missions = tuple(
        _mission_model(spec, variant, index, fused) for index in range(len(spec.missions))
    )
    warnings = list(fused.warnings)
    if variant == "paper" and mu_f != 0:
        warnings.append(
            f"the paper variant assumes zero-mean errors (Eq. 8): fused bias {mu_f:.4g} m ignored"
        )
    warnings += simulator_only_warnings(spec)
    return ModelResult(
        variant=variant,
        fused_sigma_m=float(sigma_f),
        fused_bias_m=float(mu_f),
        weight_sum=fused.weight_sum,
        correlation_min_eigenvalue=fused.correlation.min_eigenvalue,
        correlation_repair_distance=fused.correlation.repair_distance,
        missions=missions,
        warnings=tuple(warnings),
    )


def simulator_only_warnings(spec: RobotSpec) -> tuple[str, ...]:
    """What the spec declares outside the model's domain, which only the simulator covers
    (docs/model.md assumes static obstacles, an instant stop and the fixed yellow band)."""
    found = []
    body, env = spec.body, spec.environment
    if body.reaction_time is not None or body.max_deceleration is not None:
        found.append(
            "body.reaction_time, body.max_deceleration: the model stops at once; braking is "
            "outside its domain, the simulator governs (docs/simulator.md)"
        )
    if spec.zones.protective_field.kind != "fixed":
        found.append(
            "zones.protective_field: the model uses the fixed yellow band; the speed-dependent "
            "field is outside its domain, the simulator governs (docs/simulator.md)"
        )
    if env.map is not None or env.polygons:
        found.append(
            "environment.map, environment.polygons: the model counts the random obstacles "
            "only; the site's racks and walls are outside its domain, the simulator governs "
            "(docs/sites.md)"
        )
    if body.footprint.kind != "disc":
        found.append(
            f"body.footprint: the model sweeps the {body.footprint.kind}'s circumscribed disc "
            "(conservative); the simulator uses the outline (docs/sites.md)"
        )
    if env.moving_obstacles:
        found.append(
            "environment.moving_obstacles: the model assumes static obstacles; moving ones "
            "are outside its domain, the simulator governs (docs/simulator.md)"
        )
    if spec.controller.kind == "path_follow":
        found.append(
            "controller.kind: the model describes the reactive zone controller (Algorithm 1); "
            "path following, its safety fields and replanning are outside its domain, the "
            "simulator governs (docs/simulator.md)"
        )
    r_y, left_out = float(spec.zones.yellow), {}
    for i, sensor in enumerate(spec.sensors):
        response = sensor.response
        if response.kind == "range_proportional" and (response.a or response.b or response.c):
            left_out[i] = response.a + response.b * r_y + response.c * r_y * r_y
    if left_out:
        which = ", ".join(f"sensors[{i}]" for i in left_out)
        low, high = min(left_out.values()), max(left_out.values())
        size = f"{low:.3g} m" if low == high else f"{low:.3g} to {high:.3g} m"
        found.append(
            f"{which}: the range-proportional noise of the response ({size} at r_Y) is not in "
            "the model's fused sigma, which holds error.sigma only; the simulator includes it "
            "(docs/sensors.md)"
        )
    return tuple(found)


def _mission_model(
    spec: RobotSpec, variant: str, index: int, fused: fusion.FusedErrors
) -> MissionModel:
    """One mission's :class:`MissionModel`; ``None`` values outside the validity domain."""
    weights, _, _ = _variant_fusion(fused, variant)
    inputs = model_inputs_for_spec(spec, variant, index, fused)
    out = evaluate(inputs, variant)
    validity = validity_reasons(out)
    valid, valid_perfect = bool(out.valid), bool(out.valid_perfect)
    sensitivity: dict[str, SensorSensitivity] = {}
    if valid:
        d_time, d_collisions = local_sensitivities(
            inputs, variant, weights, spec.sigmas, fused.correlation.matrix, spec.fusion.injection
        )
        sensitivity = {
            name: SensorSensitivity(float(t), float(c))
            for name, t, c in zip(spec.sensor_names, d_time, d_collisions, strict=True)
        }
    return MissionModel(
        length_m=float(spec.missions[index].length_m),
        expected_time_perfect_s=float(out.expected_time_perfect) if valid_perfect else None,
        expected_time_s=float(out.expected_time) if valid else None,
        expected_collisions=float(out.expected_collisions) if valid else None,
        p_obstacle_yellow=float(out.p_obstacle_yellow),
        p_miss=float(out.p_miss),
        p_miss_raw=float(out.p_miss_raw),
        valid=valid,
        warnings=validity.reasons + validity.warnings,
        sensitivity=sensitivity,
        domain={
            "one_minus_pi_mu_O_R2": float(out.one_minus_pi_mu_R2),
            "D": float(out.D),
            "p_encounter": float(out.p_encounter),
            "R_over_d": float(out.R_over_d),
        },
    )


def model_outputs_for_sigmas(
    spec: RobotSpec,
    sigmas: np.ndarray,
    variant: str | None = None,
    mission_index: int = 0,
    overrides: Mapping[str, ArrayLike] | None = None,
    fused: fusion.FusedErrors | None = None,
) -> ModelOutputs:
    """The model of one mission for many sensor-sigma vectors at once (for Sobol analysis).

    ``sigmas`` ``(m, n)`` [m] is one row per evaluation, fused with the spec's weights,
    correlation and injection; ``overrides`` are ``(m,)`` arrays (or scalars) replacing
    :class:`ModelInputs` fields other than ``sigma_f``, e.g. ``{"mu_O": counts /
    spec.arena_area}``; ``fused`` (the spec's resolved fusion) is computed if not given. The
    outputs are arrays of shape ``(m,)``.
    """
    variant = variant or spec.model.variant
    fused = fused or fusion.resolve(spec)
    overrides = dict(overrides or {})
    allowed = {f.name for f in dataclasses.fields(ModelInputs)} - {"sigma_f"}
    if unknown := sorted(set(overrides) - allowed):
        raise ValueError(f"cannot override {unknown}; overridable inputs: {sorted(allowed)}")
    weights, _, _ = _variant_fusion(fused, variant)
    sigma_f = fusion.fused_sigma(weights, sigmas, fused.correlation.matrix, spec.fusion.injection)
    inputs = model_inputs_for_spec(spec, variant, mission_index, fused)
    return evaluate(dataclasses.replace(inputs, sigma_f=sigma_f, **overrides), variant)
