"""The ``persistent`` model variant (docs/model.md, "The persistent variant").

The paper's model draws one fused error per encounter. The robot the spec declares decides
every duty cycle from several sensors whose errors last (``sensors[].error.correlation_time``).
Here a miss is the reading never entering the yellow zone during the approach window of
``m ~ b_Y / (v tau)`` cycles; each sensor's error is a stationary AR(1) process,
``phi = exp(-tau / T)``, cross-correlated by the spec's matrix. ``Pr(miss)`` is the upper
orthant probability ``P(e_ik > a_ik for every covering sensor i and cycle k)``, averaged over
the lateral offset of the obstacle; the thresholds ``a_ik = r_Y - reading_ik`` come from ray
casting the spec's beams against a disc obstacle of radius mu_R (coverage). False alarms per
cycle come from exposure (obstacles in range beyond the band) and cost time.

Modules: :mod:`~safetykit.model.persistence.window` (AR(1) window probabilities: scipy's
multivariate normal, closed-form limits, the grid recursion of long windows, the array form
``model.evaluate`` uses), :mod:`~safetykit.model.persistence.approach` (beams, coverage, one
approach, false alarms) and :mod:`~safetykit.model.persistence.mission` (the spec level: faults,
E[T], E[CC], exact local sensitivities, the :class:`~safetykit.results.ModelResult`).
"""

from safetykit.model.persistence.approach import (
    Errors,
    Geometry,
    approach_miss,
    approach_readings,
    false_alarm_probability,
    false_alarms,
    geometry_for_spec,
)
from safetykit.model.persistence.mission import (
    APPROACH_FIT_SIMULATOR_DIGEST,
    APPROACH_SPEED_FRACTION,
    ApproachTerms,
    PersistentMission,
    approach_speed_for_spec,
    approach_terms,
    errors_for_spec,
    evaluate_spec,
    fused_ar_coefficient,
    model_for_spec,
    speed_cap_bound,
)
from safetykit.model.persistence.window import (
    ar1_coefficient,
    ar1_correlation,
    channel_miss,
    channel_miss_dsigma,
    channel_recursion,
    orthant_probability,
    space_time_correlation,
    window_miss_probability,
)

__all__ = [
    "APPROACH_FIT_SIMULATOR_DIGEST",
    "APPROACH_SPEED_FRACTION",
    "ApproachTerms",
    "Errors",
    "Geometry",
    "PersistentMission",
    "approach_miss",
    "approach_readings",
    "approach_speed_for_spec",
    "approach_terms",
    "ar1_coefficient",
    "ar1_correlation",
    "channel_miss",
    "channel_miss_dsigma",
    "channel_recursion",
    "errors_for_spec",
    "evaluate_spec",
    "false_alarm_probability",
    "false_alarms",
    "fused_ar_coefficient",
    "geometry_for_spec",
    "model_for_spec",
    "orthant_probability",
    "space_time_correlation",
    "speed_cap_bound",
    "window_miss_probability",
]
