"""Sourced fault envelopes (docs/sensors.md, "Fault envelopes"): the ``source`` of a fault,
the kinds' default envelopes and where the paired design takes its ranges from; and the
Khepera III infrared noise at r_Y derived from its lookup table (the Webots definition:
noise standard deviation = relative noise x value, both columns interpolated linearly)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from safetykit.errors import SpecError
from safetykit.sensitivity.dose import default_noise
from safetykit.sensitivity.paired import paired_factors
from safetykit.spec import load_spec
from safetykit.spec.sensors import (
    KIND_ENVELOPES,
    SOURCE_KINDS,
    UNSTATED_SOURCE,
    envelope_faults,
    fault_source,
    table_slope,
    table_value,
    yellow_distance,
)

DOCS = Path(__file__).resolve().parents[2] / "docs"
MINIMAL = Path(__file__).resolve().parents[1] / "data" / "minimal.yaml"


def _minimal() -> dict:
    return yaml.safe_load(MINIMAL.read_text(encoding="utf-8"))


def test_a_source_must_say_where_the_size_comes_from():
    data = _minimal()
    data["sensors"][0]["faults"] = [{"mode": "noise", "sigma": 0.1, "source": "a guess"}]
    with pytest.raises(SpecError, match=r"sensors\[0\]\.faults\[0\].*source.*datasheet:"):
        load_spec(data)
    data["sensors"][0]["faults"] = [{"mode": "noise", "sigma": 0.1, "source": "measured: log 7"}]
    assert fault_source(load_spec(data).sensors[0].faults[0]) == "measured: log 7"


def test_a_fault_without_source_stays_valid_and_is_reported_as_an_unstated_choice():
    data = _minimal()
    data["sensors"][0]["faults"] = [{"mode": "bias", "value": 0.02}]
    fault = load_spec(data).sensors[0].faults[0]
    assert fault.source is None and fault_source(fault) == UNSTATED_SOURCE
    assert UNSTATED_SOURCE.startswith("choice:")


def test_a_sensor_of_another_kind_must_declare_its_faults():
    data = _minimal()
    data["sensors"][1]["kind"] = "bumper"
    with pytest.raises(SpecError, match=r"sensors\[1\]\.faults: .*'bumper' lists no faults"):
        load_spec(data)
    data["sensors"][1]["faults"] = [{"mode": "stuck", "value": 0.0, "source": "choice: pressed"}]
    assert envelope_faults(load_spec(data).sensors[1])[0].mode == "stuck"


def test_every_kind_has_a_sourced_noise_and_dropout_documented_in_sensors_md():
    """The table in the code and the one in docs/sensors.md are the same figures."""
    assert set(KIND_ENVELOPES) == {"lidar", "sonar", "infrared", "tof", "depth_camera"}
    doc = (DOCS / "sensors.md").read_text(encoding="utf-8")
    for kind, faults in KIND_ENVELOPES.items():
        noise, dropout = faults
        assert noise.mode == "noise" and noise.source.startswith("datasheet:")
        assert dropout.mode == "dropout" and dropout.source.startswith("choice:")
        line = next(x for x in doc.splitlines() if x.startswith(f"| `{kind}` |"))
        assert f"| {noise.sigma:g} |" in line and f"| {dropout.p:g} |" in line
        assert noise.source.removeprefix("datasheet: ") in line


def test_a_sensor_without_faults_gets_its_kinds_envelope_not_the_global_ceiling():
    """warehouse_amr lists no faults and a 0.3 m sigma_bounds top: its lidars' noise factor is
    the datasheet 0.02 m, its sonars' 0.02 m; every factor has a source."""
    spec = load_spec("warehouse_amr")
    factors, notes = paired_factors(spec)
    by_name = {f.name: f for f in factors}
    assert by_name["scanner_fl.noise"].fault.sigma == 0.02
    assert by_name["us_front_l.dropout"].fault.p == 0.1
    assert {f.fault.sigma for f in factors if f.mode == "noise"} == {0.02}
    assert float(spec.sensitivity.sigma_bounds[1]) == 0.3  # not used for any factor
    assert all(fault_source(f.fault).startswith(SOURCE_KINDS) for f in factors)
    assert default_noise(spec, 0).sigma == 0.02
    assert any("kind's envelope" in n for n in notes)


@pytest.mark.parametrize(
    "name", ["khepera3", "pioneer3at", "pioneer3dx", "double3", "warehouse_amr"]
)
def test_every_shipped_fault_states_its_source(name):
    spec = load_spec(name)
    for sensor in spec.sensors:
        for fault in envelope_faults(sensor):
            assert fault.source is not None and fault.source.startswith(SOURCE_KINDS)


def test_khepera_ir_noise_at_the_yellow_threshold_is_about_4_7_mm():
    """Relative noise x value at r_Y over the table's slope there: 0.121 x 99.7 raw / 2,556 raw
    per metre = 4.7 mm (docs/sensors.md states the figure and the arithmetic)."""
    spec = load_spec("khepera3")
    sensor = spec.sensors[3]
    table = sensor.response.table
    d = yellow_distance(sensor, spec.body.radius, spec.zones.yellow)
    rel = float(np.interp(d, [r[0] for r in table], [r[2] for r in table]))
    sigma_raw = rel * table_value(table, d)
    slope = abs(table_slope(table, d))
    assert d == pytest.approx(0.086)
    assert (rel, sigma_raw, slope) == pytest.approx((0.121, 12.07, 2555.6), rel=1e-3)
    assert sigma_raw / slope == pytest.approx(4.72e-3, rel=1e-3)
    doc = (DOCS / "sensors.md").read_text(encoding="utf-8")
    assert "about 4.7 mm in range terms" in doc and "12.1 / 2,556 = 4.7" in doc
    assert not re.search(r"\(0\.3 mm in range terms\)", doc)
