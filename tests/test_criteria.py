"""Acceptance criteria: confidence bounds from closed forms, rows per metric and source."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from scipy import stats

from safetykit.criteria import (
    clopper_pearson_lower,
    exit_code,
    model_rows,
    passes,
    poisson_upper,
    simulation_rows,
)
from safetykit.fusion import resolve
from safetykit.model import model_for_spec
from safetykit.spec import parse_spec

MINIMAL = (Path(__file__).parent / "data" / "minimal.yaml").read_text()


def test_poisson_upper_bound_of_zero_events_is_minus_log_alpha():
    # Closed form: P(N = 0 | mu) = exp(-mu) = 1 - c  =>  mu = -ln(1 - c).
    assert poisson_upper(0, 0.95) == pytest.approx(-math.log(0.05))


def test_poisson_upper_bound_has_its_coverage():
    # The exact bound u(k) satisfies P(N <= k | u) = 1 - c.
    for k in (1, 5, 40):
        assert stats.poisson.cdf(k, poisson_upper(k, 0.9)) == pytest.approx(0.1)


def test_clopper_pearson_all_successes_closed_form():
    # With n successes in n trials the one-sided lower bound is (1 - c)^(1/n).
    assert clopper_pearson_lower(200, 200, 0.95) == pytest.approx(0.05 ** (1 / 200))
    assert clopper_pearson_lower(0, 10, 0.95) == 0.0


def test_clopper_pearson_is_exact():
    # P(X >= k | p_low) = 1 - c for the exact lower bound.
    low = clopper_pearson_lower(90, 100, 0.95)
    assert stats.binom.sf(89, 100, low) == pytest.approx(0.05)


def test_passes_uses_the_limit_side():
    assert passes("max", 1.0, 1.0) and not passes("max", 1.0, 1.01)
    assert passes("min", 0.9, 0.95) and not passes("min", 0.9, 0.89)
    assert not passes("max", 1.0, None)


def _spec(extra_acceptance: str):
    text = MINIMAL.replace("  - {metric: p_miss, max: 0.01}\n", extra_acceptance)
    return parse_spec(text, "t.yaml")


def test_model_time_overhead_is_the_eq3_closed_form_at_perfect_sensing():
    spec = _spec("  - {metric: time_overhead, max: 0.5}\n")
    spec = spec.with_values({"sensors[0].error.sigma": 0.0, "sensors[1].error.sigma": 0.0})
    rows = model_rows(spec, model_for_spec(spec, "corrected", resolve(spec)))
    expected = 1 / (1 - math.pi * spec.obstacle_density * spec.roi_radius**2) - 1  # Eq. 3
    assert len(rows) == 1
    assert rows[0].value == pytest.approx(expected)
    assert rows[0].bound == rows[0].value and rows[0].passed


def test_model_collisions_per_km_is_eq6_over_distance():
    spec = _spec("  - {metric: collisions_per_km, max: 0.1}\n")
    model = model_for_spec(spec, "corrected", resolve(spec))
    (row,) = model_rows(spec, model)
    mission = model.missions[0]
    assert row.value == pytest.approx(mission.expected_collisions / 0.003)
    assert row.passed == (row.value <= 0.1)


def test_switched_off_simulation_rows_do_not_pass():
    spec = _spec("  - {metric: success_rate, min: 0.9}\n  - {metric: p_miss, max: 1.0}\n")
    rows = simulation_rows(spec, None, np.random.default_rng(1))
    assert len(rows) == 1 and rows[0].source == "simulation"
    assert rows[0].value is None and not rows[0].passed
    assert "switched off" in rows[0].note
    assert exit_code(tuple(rows)) == 1
    assert exit_code(()) == 0
