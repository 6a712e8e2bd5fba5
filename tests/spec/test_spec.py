"""The spec loader: docs/spec-reference.md and the brief's bad-input rules.

Every bad input must raise one SpecError naming the file, the key path and the line; the
property-based tests feed the loader arbitrary YAML and accept only a RobotSpec or a SpecError.
"""

from __future__ import annotations

import contextlib
import json
import math
import re
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pydantic import BaseModel

from safetykit.cli import main
from safetykit.errors import SpecError
from safetykit.spec import (
    RobotSpec,
    builtin_robots,
    load_spec,
    parse_spec,
    spec_json_schema,
)
from safetykit.spec import config as config_module
from safetykit.spec import environment as environment_module
from safetykit.spec import robot as robot_module
from safetykit.spec import schema as schema_module
from safetykit.spec.yamlsafe import MAX_SPEC_BYTES

DATA = Path(__file__).resolve().parents[1] / "data"
MINIMAL = (DATA / "minimal.yaml").read_text()


def replace(old: str, new: str, text: str = MINIMAL) -> str:
    assert old in text, old
    return text.replace(old, new, 1)


def line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


def test_minimal_spec_derived_values():
    spec = parse_spec(MINIMAL, "minimal.yaml")
    # docs/model.md: mu_O = count / area, mu_R = diameter / 2, R = mu_R + r_Y, b_Y = r_Y - r_R
    assert spec.obstacle_density == pytest.approx(10 / 25)
    assert spec.obstacle_mean_radius == pytest.approx(0.15)
    assert spec.roi_radius == pytest.approx(0.25)
    assert spec.yellow_band == pytest.approx(0.07)
    assert spec.fusion.correlation_kind == "matrix"
    assert spec.sensor_names == ("front", "left")
    assert spec.missions[0].length_m == 3.0
    assert spec.locate("sensors[1].error.sigma") == line_of(MINIMAL, "sigma: 0.02")


def test_waypoint_length_is_the_polyline_length():
    text = replace("  - length: 3.0", "  - waypoints: [[0.5, 0.5], [3.5, 0.5], [3.5, 4.5]]")
    assert parse_spec(text).missions[0].length_m == pytest.approx(3 + 4)


def test_box_side_gives_half_side_radius_and_density_is_used_as_given():
    text = replace("{count: 10, shape: cylinder, diameter: 0.3}", "{density: 0.5, side: 0.4}")
    spec = parse_spec(text)
    assert spec.obstacle_mean_radius == pytest.approx(0.2)
    assert spec.obstacle_density == 0.5
    assert spec.obstacle_count == pytest.approx(12.5)


def test_yaml_12_exponent_floats_are_numbers():
    spec = parse_spec(replace("sigma: 0.01", "sigma: 1e-2"))
    assert spec.sensors[0].error.sigma == pytest.approx(0.01)


@pytest.mark.parametrize(
    ("old", "new", "key", "needle", "words"),
    [
        (
            "    weight: 0.6",
            "    wieght: 0.6",
            "sensors[0].wieght",
            "wieght",
            "did you mean 'weight'",
        ),
        (
            "    weight: 0.6",
            "    weight: -0.6",
            "sensors[0].weight",
            "weight: -0.6",
            "greater than",
        ),
        ("    weight: 0.6", "    weight: .nan", "sensors[0].weight", "weight: .nan", "finite"),
        ("    weight: 0.6", "    weight: .inf", "sensors[0].weight", "weight: .inf", "finite"),
        ("    weight: 0.6", "    weight: heavy", "sensors[0].weight", "weight: heavy", "number"),
        ("    weight: 0.6", "    weight: true", "sensors[0].weight", "weight: true", "number"),
        ("sigma: 0.02}", "sigma: -0.02}", "sensors[1].error.sigma", "sigma: -0.02", "greater"),
        ("{red: 0.03, yellow: 0.1}", "{red: 0.1, yellow: 0.03}", "zones", "zones:", "smaller"),
        ("radius: 0.1", "radius: 0", "body.radius", "radius: 0", "greater than or equal to 0.001"),
        ("cruise_speed: 0.25", "cruise_speed: 0.9", "body", "body:", "exceeds max_speed"),
        ("count: 10,", "count: 10.5,", "environment.obstacles.count", "count: 10.5", "integer"),
        ("count: 10,", 'count: "10",', "environment.obstacles.count", 'count: "10"', "integer"),
        ("count: 10,", "count: 10, density: 1.0,", "environment.obstacles", "obstacles:", "one of"),
        ("diameter: 0.3", "side: 0.3", "environment.obstacles", "obstacles:", "cylinder"),
        ("  - length: 3.0", "  - length: 30.0", "missions[0].length", "length: 30", "fit"),
        ("  - length: 3.0", "  - {}", "missions[0]", "- {}", "exactly one"),
        ("missions:\n  - length: 3.0", "missions: []", "missions", "missions: []", "at least 1"),
        ("duty_cycle: 0.05", "duty_cycle: 0.05\nextra: 1", "extra", "extra: 1", "unknown key"),
        ("name: Test robot\n", "", "name", None, "missing"),
        (
            "    range: 0.5\n    weight: 0.6",
            "    range: 0.05\n    weight: 0.6",
            "sensors[0].range",
            "range: 0.05",
            "yellow zone",
        ),
        ("name: left", "name: front", "sensors[1].name", None, "duplicate"),
        (
            "[[1.0, 0.5], [0.5, 1.0]]",
            "[[1.0, 0.5, 0], [0.5, 1.0, 0], [0, 0, 1]]",
            "fusion.correlation",
            "correlation:",
            "2 x 2",
        ),
        (
            "[[1.0, 0.5], [0.5, 1.0]]",
            "{circulant: [1.0]}",
            "fusion.correlation.circulant",
            "correlation:",
            "1 entries",
        ),
        (
            "[[1.0, 0.5], [0.5, 1.0]]",
            "{banded: [1.0, 0.2]}",
            "fusion.correlation",
            "correlation:",
            "circulant",
        ),
        (
            "{metric: p_miss, max: 0.01}",
            "{metric: p_mis, max: 0.01}",
            "acceptance[0].metric",
            "p_mis,",
            "Input should be",
        ),
        (
            "{metric: p_miss, max: 0.01}",
            "{metric: p_miss, max: 0.01, min: 0.0}",
            "acceptance[0]",
            "p_miss, max",
            "exactly one",
        ),
        (
            "{metric: p_miss, max: 0.01}",
            "{metric: p_miss, max: 0.01, confidence: 1.0}",
            "acceptance[0].confidence",
            "confidence",
            "less than 1",
        ),
    ],
)
def test_bad_values_name_file_key_and_line(old, new, key, needle, words):
    text = replace(old, new)
    with pytest.raises(SpecError) as caught:
        parse_spec(text, "robot.yaml")
    error = caught.value
    assert error.file == "robot.yaml"
    assert error.key == key
    assert words in error.message
    if needle is not None:
        assert error.line == line_of(text, needle)
    assert str(error).startswith("robot.yaml:")


def test_sensitivity_samples_must_be_a_power_of_two():
    text = MINIMAL + "sensitivity: {samples: 1000}\n"
    with pytest.raises(SpecError, match="power of 2"):
        parse_spec(text)


def test_extra_factor_path_must_name_a_number():
    bad = MINIMAL + "sensitivity:\n  extra_factors:\n    - {path: body.drive, bounds: [0, 1]}\n"
    with pytest.raises(SpecError, match="not a number") as caught:
        parse_spec(bad)
    assert caught.value.key == "sensitivity.extra_factors[0].path"
    good = (
        MINIMAL + "sensitivity:\n  extra_factors:\n    - {path: body.radius, bounds: [0.05, 0.2]}\n"
    )
    assert parse_spec(good).sensitivity.extra_factors[0].path == "body.radius"


HOSTILE = {
    "alias": ("a: &x [1, 2]\nb: *x\n", "anchors"),
    "billion laughs": (
        'a: &a ["lol","lol"]\nb: &b [*a,*a,*a]\nc: &c [*b,*b,*b]\nd: [*c,*c,*c]\n',
        "anchors",
    ),
    "python tag": ('name: !!python/object/apply:os.system ["true"]\n', "tag"),
    "custom tag": ("name: !robot x\n", "tag"),
    "merge key": ("base: {a: 1}\nother:\n  <<: {a: 2}\n", "merge"),
    "duplicate key": ("name: a\nname: b\n", "duplicate key 'name'"),
    "malformed": ("name: [a\n", "malformed YAML"),
    "tab indent": ("body:\n\tradius: 1\n", "malformed YAML"),
    "two documents": ("name: a\n---\nname: b\n", "malformed YAML"),
    "empty": ("", "empty"),
    "a list": ("- 1\n- 2\n", "mapping"),
    "a scalar": ("just text\n", "mapping"),
    "deep nesting": ("a: " + "[" * 100 + "]" * 100 + "\n", "nesting"),
}


@pytest.mark.parametrize("case", sorted(HOSTILE))
def test_hostile_yaml_is_refused(case):
    text, words = HOSTILE[case]
    with pytest.raises(SpecError) as caught:
        parse_spec(text, "evil.yaml")
    assert words in caught.value.message
    assert caught.value.file == "evil.yaml"


def test_oversized_file_is_refused(tmp_path):
    big = tmp_path / "big.yaml"
    big.write_text("# " + "x" * MAX_SPEC_BYTES + "\nname: a\n")
    with pytest.raises(SpecError, match="larger than"):
        load_spec(big)


def test_missing_unreadable_and_binary_files(tmp_path):
    with pytest.raises(SpecError, match="no such spec file") as caught:
        load_spec(tmp_path / "nope.yaml")
    assert caught.value.file == str(tmp_path / "nope.yaml")
    with pytest.raises(SpecError, match="folder"):
        load_spec(tmp_path)
    binary = tmp_path / "binary.yaml"
    binary.write_bytes(b"\xff\xfe\x00name")
    with pytest.raises(SpecError, match="UTF-8"):
        load_spec(binary)
    link = tmp_path / "dangling.yaml"
    link.symlink_to(tmp_path / "gone.yaml")
    with pytest.raises(SpecError, match="no such spec file"):
        load_spec(link)


def test_unknown_builtin_name_suggests_the_nearest():
    with pytest.raises(SpecError, match="did you mean 'khepera3'"):
        load_spec("khepra3")


@pytest.mark.parametrize("name", sorted(builtin_robots()))
def test_every_builtin_robot_loads(name):
    spec = load_spec(name)
    assert isinstance(spec, RobotSpec)
    # The model's validity domain (docs/model.md) holds for every shipped default environment.
    assert 1 - math.pi * spec.obstacle_density * spec.roi_radius**2 > 0
    assert spec.sha256 == __import__("hashlib").sha256(spec.source_text.encode()).hexdigest()


def test_builtins_include_the_papers_robots():
    assert {"khepera3", "pioneer3dx", "pioneer3at", "double3"} <= set(builtin_robots())


def test_with_values_revalidates_and_keeps_the_source():
    spec = parse_spec(MINIMAL, "minimal.yaml")
    changed = spec.with_values({"sensors[1].error.sigma": 0.05, "environment.obstacles.count": 3})
    assert changed.sigmas.tolist() == [0.01, 0.05]
    assert changed.obstacle_density == pytest.approx(3 / 25)
    assert changed.source_file == "minimal.yaml"
    # Provenance: the changed spec's text is its own (canonical JSON), hashed as such, and it
    # reads back to the same spec; no updates keep the text.
    assert changed.sha256 != spec.sha256
    assert json.loads(changed.source_text)["sensors"][1]["error"]["sigma"] == 0.05
    assert load_spec(json.loads(changed.source_text)).sigmas.tolist() == [0.01, 0.05]
    assert spec.with_values({}).sha256 == spec.sha256
    with pytest.raises(SpecError, match="greater than or equal to 0"):
        spec.with_values({"sensors[0].error.sigma": -1.0})


def test_json_schema_names_the_contract_keys():
    schema = spec_json_schema()
    assert schema["$id"] == "safetykit.robot/1"
    for key in ("schema", "body", "zones", "sensors", "fusion", "environment", "missions"):
        assert key in schema["properties"]


SCHEMA_MODULES = (robot_module, environment_module, config_module, schema_module)
SCHEMA_MODELS = sorted(
    (name, model)
    for module in SCHEMA_MODULES
    for name, model in vars(module).items()
    if isinstance(model, type)
    and issubclass(model, BaseModel)
    and model.__module__ == module.__name__
    and not name.startswith("_")
)


@pytest.mark.parametrize(("name", "model"), SCHEMA_MODELS, ids=[n for n, _ in SCHEMA_MODELS])
def test_every_field_has_a_description_starting_with_its_unit(name, model):
    """The generated reference (docs/spec-reference.md) reads the unit from "[unit] ..."."""
    for field, info in model.model_fields.items():
        assert re.match(r"^\[[^\]]+\] [A-Z`]", info.description or ""), f"{name}.{field}"


def test_safetykit_schema_prints_the_json_schema(capsys):
    assert main(["schema"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert printed == json.loads(json.dumps(spec_json_schema()))
    radius = printed["$defs"]["Body"]["properties"]["radius"]
    assert radius["description"].startswith("[m] ")
    assert (radius["minimum"], radius["maximum"]) == (1e-3, 1e4)
    assert radius["examples"] == [0.064, 0.308]


@pytest.mark.parametrize(
    ("old", "new", "key", "words"),
    [
        # docs/spec-reference.md: every number has a physical range
        ("duty_cycle: 0.05", "duty_cycle: 1e-5", "duty_cycle", "greater than or equal to 0.0001"),
        ("width: 5.0", "width: 1e5", "environment.arena.width", "less than or equal to 10000"),
        ("max_speed: 0.5", "max_speed: 1000", "body.max_speed", "less than or equal to 100"),
        ("sigma: 0.01", "sigma: 1e300", "sensors[0].error.sigma", "less than or equal to 10000"),
        ("[[1.0, 0.5], [0.5, 1.0]]", "[[1.0, 1.5], [1.5, 1.0]]", "fusion.correlation", "[-1, 1]"),
        ("    x: 0.1\n", "    x: 0.2\n", "sensors[0].x", "outside the body"),
        ("    x: 0.1\n", "    x: 0.11\n", None, None),  # 10 % outside the outline: allowed
        ("axle_track: 0.1", "axle_track: 0.3", "body.axle_track", "outside the disc footprint"),
        ("diameter: 0.3}", "diameter: 4.95}", "environment.obstacles.diameter", "does not fit"),
        ("count: 10,", "count: 400,", "environment.obstacles.count", "do not fit side by side"),
        ("yellow: 0.1}", "yellow: 2.45}", "zones.yellow", "yellow zone everywhere"),
    ],
)
def test_numbers_outside_their_physical_range_are_refused(old, new, key, words):
    text = replace(old, new)
    if key is None:
        assert isinstance(parse_spec(text), RobotSpec)
        return
    with pytest.raises(SpecError) as caught:
        parse_spec(text, "robot.yaml")
    assert caught.value.key == key
    assert words in caught.value.message
    assert caught.value.line == line_of(text, new.strip()[:12])


def test_with_values_reports_an_integer_too_long_to_print():
    """Python refuses repr() of an int over 4300 digits; the message must not need it."""
    spec = parse_spec(MINIMAL, "minimal.yaml")
    with pytest.raises(SpecError, match="found an integer of about 5000 digits") as caught:
        spec.with_values({"environment.obstacles.count": 10**4999})
    assert caught.value.key == "environment.obstacles.count"


def test_schema_version_mismatch_is_refused():
    with pytest.raises(SpecError, match="safetykit.robot/1") as caught:
        parse_spec("schema: safetykit.robot/2\n" + MINIMAL)
    assert caught.value.key == "schema"
    assert caught.value.line == 1


# ---------------------------------------------------------------------- property-based
yaml_scalars = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**6), 10**6),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=20),
)
yaml_values = st.recursive(
    yaml_scalars,
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=12), inner, max_size=5)
    ),
    max_leaves=30,
)


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(yaml_values)
def test_arbitrary_yaml_gives_a_spec_or_a_spec_error(value):
    text = yaml.safe_dump(value)
    try:
        result = parse_spec(text, "fuzz.yaml")
    except SpecError as error:
        assert str(error).startswith("fuzz.yaml")
    else:
        assert isinstance(result, RobotSpec)


@settings(max_examples=300, deadline=None)
@given(st.text(max_size=200))
def test_arbitrary_text_gives_a_spec_or_a_spec_error(text):
    with contextlib.suppress(SpecError):
        parse_spec(text, "fuzz.yaml")


@settings(max_examples=200, deadline=None)
@given(
    st.sampled_from(sorted({"weight: 0.6", "sigma: 0.01", "radius: 0.1", "count: 10"})),
    yaml_scalars,
)
def test_mutated_valid_spec_gives_a_spec_or_a_located_error(field, value):
    key = field.split(":")[0]
    text = replace(field, f"{key}: {yaml.safe_dump(value, default_flow_style=True).strip()}")
    text = text.replace("\n...", "")
    try:
        parse_spec(text, "mut.yaml")
    except SpecError as error:
        assert error.file == "mut.yaml"
        assert error.line is not None
