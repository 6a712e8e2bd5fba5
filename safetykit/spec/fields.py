"""The spec's field types: physical ranges, bounded number types and the frozen base model.

Every number of a spec has a range (docs/spec-reference.md), so that no value that validates
can overflow, underflow or exhaust the model or the simulator (1e300 obstacles per m^2, a
speed of 1e-300 m/s, weights of 1e308 summing to inf).
"""

from __future__ import annotations

from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field

SPEC_SCHEMA = "safetykit.robot/1"
METRICS = ("collisions_per_km", "time_overhead", "p_miss", "success_rate", "impact_speed_mps")

MIN_LENGTH = 1e-3
"""Shortest length of a spec [m]: a millimetre, below what a proximity sensor resolves."""
MAX_LENGTH = 1e4
"""Longest length of a spec [m]: 10 km, far beyond any site, and far below the simulator's
padding coordinate (1e9 m), so that float arithmetic on positions keeps millimetres exact."""
MIN_SPEED, MAX_SPEED = 1e-3, 100.0
"""Speeds [m/s]: from 1 mm/s (slower than that, a mission's timeout is astronomically many
duty cycles) to 100 m/s (faster than any ground robot)."""
MAX_WEIGHT = 1e6
"""Largest raw fusion weight (before normalisation) [-]; the sum of 256 such weights, and its
square, stay far from overflow."""
MIN_WEIGHT = 1e-6
"""Smallest positive raw fusion weight [-]: with a few weights this small alone, squares in the
fused variance would underflow to 0 / 0. A weight may also be exactly 0 (sensor not fused)."""
MAX_STEERING = 1e9
"""Largest magnitude of a Braitenberg steering weight [-] (the Webots Khepera III controller
uses up to 7e4); differences of two stay finite."""
MIN_CLUSTERING_K, MAX_CLUSTERING_K = 0.05, 1e6
"""Gamma shape of obstacle clustering [-]. Below 0.05 the simulator's gamma cell weights
underflow to exactly 0 (half of all draws at k = 1e-3), so a one-cell arena has no cell to put
an obstacle in; above 1e6 the count variance factor 1 + 1/k differs from Poisson's 1 by less
than 1e-6 (use null), and the gamma draws lose precision."""
MAX_DENSITY = 1e4
"""Largest obstacle density [1/m^2]: one per square centimetre. The cross-field checks then
bound it by what fits side by side and by the count the world generator places
(safetykit.spec.geometry)."""
MAX_LIMIT = 1e6
"""Largest acceptance limit [metric unit]: a million collisions per km (one per mm) or a time
overhead of a million is no limit at all."""

# Finite floats (ints accepted, bools not) within their ranges. Steering weights and the bounds
# of a sensitivity factor (each bound is checked against its field when the factor is used):
Bounded = Annotated[
    float, Field(strict=True, allow_inf_nan=False, ge=-MAX_STEERING, le=MAX_STEERING)
]
Probability = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, lt=1)]
Length = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=MIN_LENGTH, le=MAX_LENGTH)]
Coordinate = Annotated[
    float, Field(strict=True, allow_inf_nan=False, ge=-MAX_LENGTH, le=MAX_LENGTH)
]
Speed = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=MIN_SPEED, le=MAX_SPEED)]
ErrorSize = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=MAX_LENGTH)]
# Up to about 11.6 days: longer than any mission, so effectively a constant error.
CorrelationTime = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=1e6)]
Angle = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=-360, le=360)]
FieldOfView = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=360)]
Weight = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=MAX_WEIGHT)]
Density = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=MAX_DENSITY)]
Spread = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, lt=1)]
ClusteringK = Annotated[
    float,
    Field(strict=True, allow_inf_nan=False, ge=MIN_CLUSTERING_K, le=MAX_CLUSTERING_K),
]
# Above 1 so a robot on a free path can arrive; 1000 times the free-path time is no limit.
TimeFactor = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=1, le=1000)]
Limit = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=MAX_LIMIT)]
# From 0.1 ms (a 10 kHz loop, faster than any mobile robot's avoidance) to 10 s.
DutyCycle = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=1e-4, le=10)]
Name = Annotated[str, Field(strict=True, min_length=1, max_length=200)]


class Frozen(BaseModel):
    """Base of every spec model: unknown keys rejected, instances immutable."""

    model_config = ConfigDict(extra="forbid", frozen=True)
