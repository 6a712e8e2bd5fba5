"""The spec as the one gate (safetykit.spec.geometry): what validates, the simulator runs.

Sources of truth: docs/spec-reference.md (the physical ranges and cross-field checks),
docs/simulator.md "World" (the wall margin body radius + r_Y + 0.3 m, start and goal kept clear
of obstacles) and the contract's exit codes (docs/cli.md: bad input is exit 2 with one
``error:`` line naming file, line and key path).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from safetykit.cli import main
from safetykit.errors import SpecError
from safetykit.model import model_for_spec
from safetykit.model.fusion import resolve
from safetykit.sim import simulate
from safetykit.sim.params import params_from_spec
from safetykit.sim.world import random_endpoints
from safetykit.spec import builtin_robots, geometry, keypaths, load_spec, parse_spec

MARKER = 987654.321
"""A number no field holds, replaced in the YAML text by the literal under test."""


def khepera_data() -> dict:
    """robots/khepera3.yaml as plain data, with the fields these tests change set to the values
    these tests were written against (so that edits of the shipped file do not move them)."""
    data = load_spec("khepera3").model_dump(mode="json", by_alias=True, exclude_none=True)
    data["body"].update(radius=0.064, cruise_speed=0.21, max_speed=0.3, axle_track=0.0916)
    data["zones"] = {"red": 0.026, "yellow": 0.086}
    data["environment"] = {
        "arena": {"width": 5.0, "height": 5.0},
        "obstacles": {"count": 15, "shape": "box", "side": 0.4},
    }
    data["missions"] = [{"length": 3.0}, {"length": 4.0}]
    data["fusion"]["correlation"] = {"circulant": [1.0, 0.8, 0.6, 0.4, 0.2, 0.2, 0.4, 0.6, 0.8]}
    for sensor in data["sensors"]:
        sensor["weight"] = 0.1
    data.get("sensitivity", {}).pop("extra_factors", None)
    return data


def khepera_text(path: str | None = None, literal: str = "", drop: str | None = None) -> str:
    """The Khepera III spec as YAML with the number at ``path`` written as ``literal``
    (``drop``: a key of environment.obstacles removed first, for count -> density)."""
    data = khepera_data()
    if drop is not None:
        del data["environment"]["obstacles"][drop]
    if path is not None:
        keypaths.set_path(data, path, MARKER)
    text = yaml.safe_dump(data, sort_keys=False)
    assert text.count(str(MARKER)) == (path is not None)
    return text.replace(str(MARKER), literal)


KHEPERA = khepera_text()


def line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


# ----------------------------------------------------------------------------- the margins
def test_wall_margin_of_the_khepera_is_the_one_its_spec_comments_state():
    """robots/khepera3.yaml: 0.064 + 0.086 + 0.3 = 0.45 m, a 4.1 m square, diagonal 5.8 m."""
    assert geometry.wall_margin(0.064, 0.086) == pytest.approx(0.45)
    assert geometry.usable_rectangle(5.0, 5.0, 0.45) == pytest.approx((4.1, 4.1))
    longest = geometry.max_straight_length(5.0, 5.0, 0.45)
    assert longest == pytest.approx(0.999 * 4.1 * math.sqrt(2))
    assert 5.79 < longest < 5.8
    assert geometry.max_straight_length(5.0, 5.0, 2.5) == 0.0  # no usable rectangle left


def test_the_simulator_uses_the_specs_margin():
    """SimParams.wall_margin is geometry.wall_margin of the same numbers, for every robot."""
    for name in sorted(builtin_robots()):
        spec = load_spec(name)
        params = params_from_spec(spec)
        assert params.wall_margin == geometry.wall_margin(spec.body.radius, spec.zones.yellow)


def test_every_builtin_sensor_mount_is_on_its_body():
    """The Khepera III's infrared sensors protrude up to 5 % (ds3 at 0.0674 m of 0.064 m),
    the Pioneer 3-AT's lidar sits 0.136 m forward inside its 0.355 m disc."""
    worst = {}
    for name in sorted(builtin_robots()):
        spec = load_spec(name)
        worst[name] = max(math.hypot(s.x, s.y) for s in spec.sensors) / spec.body.radius
        assert worst[name] <= 1 + geometry.MOUNT_TOLERANCE
    assert worst["khepera3"] == pytest.approx(math.hypot(0.0656, 0.0155) / 0.064)
    assert worst["pioneer3at"] == pytest.approx(0.136 / 0.355)


# ----------------------------------------------------------------------------- former failures
FORMER_FAILURES = {
    # once validated, then the simulator raised "usable diagonal 5.8 m"
    "khepera mission 6.64 m": ("missions[1].length", "6.64", None, "at most 5.792 m"),
    # once passed validate and `assess --no-sim` (PASS, exit 0)
    "radius 10 m in a 5 m arena": (
        "body.radius",
        "10.0",
        None,
        "does not fit in the 5 x 5 m arena",
    ),
    # once exit 3: each is outside its physical range (docs/spec-reference.md)
    "density 1e300": (
        "environment.obstacles.density",
        "1e300",
        "count",
        "less than or equal to 10000",
    ),
    "clustering_k 1e308": (
        "environment.obstacles.clustering_k",
        "1e308",
        None,
        "less than or equal to 1000000",
    ),
    "clustering_k 1e-300": (
        "environment.obstacles.clustering_k",
        "1e-300",
        None,
        "greater than or equal to 0.05",
    ),
    "cruise_speed 1e-300": ("body.cruise_speed", "1e-300", None, "greater than or equal to 0.001"),
    "weight 1e308": ("sensors[0].weight", "1e308", None, "less than or equal to 1000000"),
    "5000-digit integer": (
        "environment.obstacles.count",
        "9" * 5000,
        None,
        "5000 characters) is out of range",
    ),
}


@pytest.mark.parametrize("case", sorted(FORMER_FAILURES))
def test_former_failures_are_spec_errors_at_their_key(case):
    key, literal, drop, words = FORMER_FAILURES[case]
    text = khepera_text(key, literal, drop)
    with pytest.raises(SpecError) as caught:
        parse_spec(text, "k.yaml")
    assert caught.value.key == key
    assert words in caught.value.message
    assert caught.value.line == line_of(text, ": " + literal[:20])


def test_weight_sum_overflow_is_refused_before_it_overflows():
    """All nine weights at 1e308 summed to inf and normalised to NaN (exit 3 before)."""
    data = khepera_data()
    for sensor in data["sensors"]:
        sensor["weight"] = 1e308
    with pytest.raises(SpecError, match="less than or equal to 1000000") as caught:
        load_spec(data)
    assert caught.value.key == "sensors[0].weight"


def test_tiny_positive_weights_are_refused_but_zero_is_allowed():
    """Squares of weights below 1e-6 underflow in the fused variance; 0 means not fused."""
    with pytest.raises(SpecError, match="0 or at least 1e-06") as caught:
        parse_spec(khepera_text("sensors[0].weight", "1e-300"), "k.yaml")
    assert caught.value.key == "sensors[0].weight"
    assert parse_spec(khepera_text("sensors[0].weight", "0")).sensors[0].weight == 0


@pytest.mark.parametrize("opening", ["[", "{a: "])
def test_500_levels_of_flow_nesting_are_a_spec_error(opening):
    closing = "]" if opening == "[" else "}"
    inner = "1" if opening != "[" else ""
    text = KHEPERA + "extra: " + opening * 500 + inner + closing * 500 + "\n"
    with pytest.raises(SpecError, match="nesting deeper than 32 levels") as caught:
        parse_spec(text, "k.yaml")
    assert caught.value.key.startswith("extra")
    assert caught.value.line == len(KHEPERA.splitlines()) + 1


def test_500_levels_of_block_nesting_are_a_spec_error():
    nested = "".join("  " * i + f"k{i}:\n" for i in range(1, 500)) + "  " * 500 + "v: 1\n"
    text = KHEPERA + "extra:\n" + nested
    with pytest.raises(SpecError, match="nesting deeper than 32 levels") as caught:
        parse_spec(text, "k.yaml")
    # the first node too deep: extra is level 1, k1 level 2, ..., k32 is level 33
    assert caught.value.key == "extra." + ".".join(f"k{i}" for i in range(1, 32))
    assert caught.value.line == line_of(text, "k32:")


@pytest.mark.parametrize(("bad", "shown"), [("2", "2"), ("1.5", "1.5"), (".inf", "inf")])
def test_correlations_outside_minus_one_to_one_are_refused(bad, shown):
    text = khepera_text("fusion.correlation.circulant[1]", bad)
    with pytest.raises(SpecError, match=r"correlations in \[-1, 1\], found " + shown) as caught:
        parse_spec(text, "k.yaml")
    assert caught.value.key == "fusion.correlation"
    assert caught.value.line == line_of(text, "  correlation:")


def test_a_huge_integer_from_python_is_refused_before_it_overflows():
    """load_spec(dict): 10**300 in the circulant row would overflow float() (exit 3)."""
    data = khepera_data()
    data["fusion"]["correlation"]["circulant"][1] = 10**300
    with pytest.raises(SpecError, match="out of range") as caught:
        load_spec(data)
    assert caught.value.key == "fusion.correlation.circulant[1]"


CLI_PROBES = {case: khepera_text(*FORMER_FAILURES[case][:3]) for case in FORMER_FAILURES}
CLI_PROBES["nesting 500"] = KHEPERA + "extra: " + "[" * 500 + "]" * 500 + "\n"


@pytest.mark.parametrize("case", sorted(CLI_PROBES))
def test_cli_validate_gives_exit_2_and_one_error_line(case, tmp_path, capsys):
    """`safetykit validate` in-process (the console script's main): exit 2, one error line."""
    spec = tmp_path / "probe.yaml"
    spec.write_text(CLI_PROBES[case])
    code = main(["validate", str(spec)])
    err = capsys.readouterr().err
    assert code == 2, err
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"error: {spec}:")


# ----------------------------------------------------------------------------- the sampler
def test_random_endpoints_near_the_usable_diagonal_are_fast_and_exact():
    """At 0.999 of the diagonal the redraws alone needed ~1e8 tries; the direct sampler
    places start and goal exactly d apart inside the wall margin."""
    params = params_from_spec(load_spec("khepera3"))
    m = params.wall_margin
    length = geometry.max_straight_length(5.0, 5.0, m)
    rng = np.random.default_rng(11)
    for _ in range(20):
        start, goal = random_endpoints(params, length, rng)
        assert math.dist(start, goal) == pytest.approx(length, abs=1e-9)
        for point in (start, goal):
            assert m <= point[0] <= 5 - m and m <= point[1] <= 5 - m


def test_direct_endpoint_sampler_has_the_density_of_fitting_placements():
    """The direction's density is proportional to the room it leaves for the start,
    (w - d |cos a|)(h - d |sin a|): its mean |cos a| agrees with the integral within 5 SE."""
    from safetykit.sim.world import _fitting_endpoints

    w, h, d = 4.0, 2.0, 4.2
    rng = np.random.default_rng(5)
    cosines = []
    for _ in range(4000):
        start, goal = _fitting_endpoints(0.0, w, h, d, rng)
        assert math.dist(start, goal) == pytest.approx(d, abs=1e-9)
        assert min(start[0], goal[0]) >= 0 and max(start[0], goal[0]) <= w
        assert min(start[1], goal[1]) >= 0 and max(start[1], goal[1]) <= h
        cosines.append(abs(goal[0] - start[0]) / d)
    a = np.linspace(0, math.pi / 2, 200_001)
    room = np.clip(w - d * np.cos(a), 0, None) * np.clip(h - d * np.sin(a), 0, None)
    expected = float(np.sum(np.cos(a) * room) / np.sum(room))
    spread = float(np.std(cosines)) / math.sqrt(len(cosines))
    assert abs(np.mean(cosines) - expected) < 5 * spread


# ----------------------------------------------------------------------------- property
def _between(draw, low: float, high: float) -> float:
    """A float in [low, high], or ``low`` when the range is empty (the arena is too small)."""
    return low if low >= high else draw(st.floats(low, high))


def _spec_text(draw) -> str:
    """A spec drawn around the boundaries of the geometric checks (docs/spec-reference.md)."""
    radius = draw(st.floats(0.02, 0.5))
    red = draw(st.floats(0.005, 0.3))
    yellow = red * draw(st.floats(1.05, 4.0))
    inner = geometry.waypoint_margin(radius, yellow)
    outer = geometry.wall_margin(radius, yellow)
    # Arena sides from just below what the body and its yellow zone need to a roomy site.
    side = 2 * inner * draw(st.sampled_from([0.95, 1.0, 1.02, 1.5])) + draw(st.floats(0, 8))
    width, height = side, side * draw(st.sampled_from([1.0, 0.7, 1.4]))
    longest = geometry.max_straight_length(width, height, outer)
    missions = []
    for _ in range(draw(st.integers(1, 2))):
        if draw(st.booleans()) or longest <= 0:
            n = draw(st.integers(2, 4))
            slack = draw(st.sampled_from([-0.01, 0.0, 0.01, 0.3]))
            points = [
                [
                    _between(draw, inner - slack, width - inner + slack),
                    _between(draw, inner - slack, height - inner + slack),
                ]
                for _ in range(n)
            ]
            missions.append({"waypoints": points})
        else:
            fraction = draw(st.sampled_from([0.05, 0.5, 0.9, 0.999, 1.0, 1.001]))
            missions.append({"length": max(fraction * longest, 1e-3)})
    cylinders = draw(st.booleans())
    spread = draw(st.sampled_from([0.0, 0.5, 0.99]))
    fraction = draw(st.sampled_from([0.02, 0.1, 0.5, 1.0, 1.01]))
    rho = geometry.max_obstacle_radius(width, height) * fraction / (1 + spread)
    rho = max(rho, 1e-3)
    footprint = geometry.obstacle_footprint(rho, cylinders)
    full = width * height / footprint  # obstacles that fit side by side
    obstacles: dict = {"shape": "cylinder" if cylinders else "box"}
    obstacles["diameter" if cylinders else "side"] = 2 * rho
    fill = draw(st.sampled_from([0.0, 0.05, 0.3, 1.0, 1.05]))
    if draw(st.booleans()):
        obstacles["count"] = min(int(fill * full), 200)
    else:
        obstacles["density"] = min(fill * full, 200) / (width * height)
        obstacles["clustering_k"] = draw(st.sampled_from([None, 0.05, 1.0, 1e6]))
    obstacles["size_spread"] = spread
    sensors = []
    for i in range(draw(st.integers(1, 3))):
        mount = radius * draw(st.sampled_from([0.0, 0.5, 1.0, 1.1, 1.1, 1.11]))
        angle = draw(st.floats(-math.pi, math.pi))
        fov = draw(st.sampled_from([0.0, 90.0, 360.0]))
        sensors.append(
            {
                "name": f"s{i}",
                "x": mount * math.cos(angle),
                "y": mount * math.sin(angle),
                "heading_deg": math.degrees(angle),
                "range": yellow * draw(st.sampled_from([1.01, 3.0, 20.0])),
                "fov_deg": fov,
                "rays": 1 if fov == 0 else 9,
                "weight": 1.0,
                "error": {"sigma": draw(st.sampled_from([0.0, 0.5 * (yellow - red)]))},
            }
        )
    spec = {
        "name": "generated",
        "body": {
            "radius": radius,
            "drive": "differential",
            "wheel_radius": 0.3 * radius,
            "axle_track": 1.6 * radius,
            "max_speed": 1.0,
            "cruise_speed": 0.5,
        },
        "duty_cycle": 0.05,
        "zones": {"red": red, "yellow": yellow},
        "sensors": sensors,
        "environment": {"arena": {"width": width, "height": height}, "obstacles": obstacles},
        "missions": missions,
        # Short timeouts keep the few episodes cheap; the run must only not raise.
        "simulation": {"episodes": 3, "max_time_factor": 1.5},
    }
    return yaml.safe_dump(spec, sort_keys=False)


@st.composite
def spec_texts(draw) -> str:
    return _spec_text(draw)


@pytest.mark.slow
@settings(max_examples=60, suppress_health_check=[HealthCheck.too_slow])
@given(spec_texts())
def test_every_spec_that_validates_is_modelled_and_simulated(text):
    """validate's acceptance implies the model and the simulator run (docs/spec-reference.md):
    what `safetykit assess --quick --no-sensitivity` would run, with 3 episodes."""
    try:
        spec = parse_spec(text, "generated.yaml")
        fused = resolve(spec)
    except SpecError as error:
        assert error.key  # a refusal names the key it blames
        return
    model = model_for_spec(spec, None, fused)
    assert len(model.missions) == len(spec.missions)
    result = simulate(spec, seed=0, episodes=3, workers=1, keep_trajectories=0)
    assert [m.episodes for m in result.missions] == [3] * len(spec.missions)
