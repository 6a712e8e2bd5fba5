"""The paper's experiment grid (Sec. IV, Fig. 4-7) as data, with every reading of its ambiguities.

:func:`paper_grid` lists every point; :data:`DECISIONS` says how each ambiguity of the paper
is read, which reading is *reported* (used by the claims, the fit and the headline errors) and
why; ``paper-validation.md`` and the PDF print them under "How the paper's ambiguities are
read". A point is a built-in robot plus ``(path, value)`` updates of its spec
(:meth:`~safetykit.spec.RobotSpec.with_values`) and the readings that only the model sees
(the obstacle radius of a box). :mod:`safetykit.paper.run` runs it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import partial
from itertools import product
from typing import Any

import numpy as np

from safetykit import SpecError
from safetykit.spec import RobotSpec

KHEPERA_BAND = 0.086 - 0.026
"""Khepera III yellow band b_Y [m] (Table I)."""
RAW_IR_UNIT_M = (0.0945 - 0.0855) / (101 - 78)
"""One raw Khepera III infrared unit in metres at the yellow-zone edge (r_Y = 0.086 m): the
slope of the Webots lookup table between 0.0855 m -> 101 and 0.0945 m -> 78 (docs/robots.md),
about 0.39 mm. Reading "raw" of docs/model.md E14."""
SIGMA_READINGS = {"band": 2.0 * KHEPERA_BAND, "metres": 1.0, "raw": RAW_IR_UNIT_M}
"""The paper's Khepera III "sigma = 1" in metres under each reading (E14): ``band`` keeps the
severity of the Pioneer's Exp. II, sigma / b_Y = 1 m / 0.5 m = 2 (reported); ``metres`` is
literal; ``raw`` is one raw infrared unit."""
PERSISTENCE_S = 1.0
"""``sensors[i].error.correlation_time`` [s] of the ``persistent`` reading of Exp. III and IV,
on every sensor that has an error. The Khepera III (0.21 m/s) crosses its 60 mm yellow band
in about 0.3 s, so a 1 s error lasts the whole approach to an obstacle instead of averaging
out over ~9 duty cycles of 32 ms; and with 1 s the simulator's collision counts matched the
model's E[CC] at sigma 0.05 m. Fixed before the run."""


@dataclass(frozen=True)
class Decision:
    """How one ambiguity of the paper is read: the readings run and the one reported."""

    topic: str
    readings: tuple[str, ...]
    reported: str
    why: str


DECISIONS = (
    Decision(
        "arena (docs/model.md E12)",
        ("5x5 (25 m^2)", "25x25 (25 m x 25 m)"),
        "5x5 for Khepera III, 25x25 for the Pioneers",
        "At 25 m^2 every Pioneer setup is outside the model's domain (1 - pi mu_O R^2 < 0) and "
        "its missions do not fit the arena; at 25 m x 25 m the Khepera III meets almost no "
        "obstacle. The other reading is run side by side; Pioneer points at 5x5 are listed as "
        "outside the model's domain and not simulated.",
    ),
    Decision(
        "obstacle radius of a box (Exp. I)",
        ("half-side s/2", "half-diagonal s/sqrt(2)"),
        "half-side s/2",
        "safetykit's spec convention (docs/model.md mu_R). The circumscribed radius is the other "
        "reading; it changes only the model (the simulated boxes are the same), so both model "
        "readings are compared with one simulation.",
    ),
    Decision(
        "units of the Khepera III sigma = 1 (docs/model.md E14; Exp. III, IV)",
        tuple(f"{k} ({v:.3g} m)" for k, v in SIGMA_READINGS.items()),
        f"band (sigma = 2 b_Y = {SIGMA_READINGS['band']:.3g} m)",
        "Chosen before any run, on physical grounds: 1 m literally is twice the 0.5 m sensor "
        "range (readings saturate at 0 or the range), one raw infrared unit is 0.39 mm (far "
        "below the 60 mm yellow band, no effect possible); 2 b_Y gives the Khepera the "
        "severity sigma / b_Y = 2 of the Pioneer's Exp. II. All three are run.",
    ),
    Decision(
        "correlated injection (docs/model.md E11; Exp. IV)",
        ("scaling: e_j = C[p, j] eps", "cholesky: sigma_j = C[p, j] sigma, E_c = L E"),
        "scaling",
        "The paper's own worked description (ds1 gets 0.8 eps, ds2 0.6 eps, ...) is exactly "
        "safetykit's scaling injection with only the primary sensor noisy. The Cholesky "
        "reading gives sensor j the marginal sigma C[p, j] sigma and correlates the errors "
        "through L; it is run side by side.",
    ),
    Decision(
        "persistence of a faulty sensor's error (Exp. III, IV)",
        (
            "white: drawn afresh every 32 ms duty cycle",
            f"persistent: correlation_time {PERSISTENCE_S:g} s (AR(1), same N(bias, sigma^2))",
        ),
        "white (the verdicts of claims 5 and 6 stay reproducible)",
        "The paper does not say how long an error lasts. White errors average out: Algorithm "
        "1 turns red if any reading is below r_R, so a white error mostly raises false alarms "
        "that the next cycles clear, and the faulty sensor's cost is about false alarms, not "
        "missed detections. A dirty or misaligned sensor reads wrong for seconds. The "
        f"persistent reading puts correlation_time {PERSISTENCE_S:g} s on every sensor that "
        "has an error (with correlated errors, every sensor the primary drives): the "
        "Khepera III crosses its yellow band in about 0.3 s at 0.21 m/s, so the error lasts "
        "the whole approach, and 1 s matched the model's E[CC] in the simulator at sigma "
        "0.05 m. Run side by side at 5x5, sigma = 2 b_Y, both injections; claims 5 and 6 "
        "state what it gives.",
    ),
    Decision(
        "path lengths (Exp. I, II)",
        ("Khepera III 2, 3, 4, 5 m", "Pioneers 5, 10, 15, 20 m"),
        "as listed; Fig. 4b, 6 and 7 at the specs' first missions (3 m Khepera, 10 m Pioneer)",
        "The paper gives no lengths. A straight 5 m path is about the longest that fits the "
        "Khepera's 5 m x 5 m arena kept clear of the walls.",
    ),
)


ARENAS = {"5x5": (5.0, 5.0), "25x25": (25.0, 25.0)}
RADIUS_FACTORS = {"half-side": 0.5, "half-diagonal": math.sqrt(0.5)}
"""Obstacle mean radius of a box of side s, as a multiple of s, under each reading."""
CIRCULANT_ROW = (1.0, 0.8, 0.6, 0.4, 0.2, 0.2, 0.4, 0.6, 0.8)
"""The paper's Khepera III correlation, first row of the circulant matrix (docs/model.md)."""
KHEPERA_SENSORS = tuple(f"ds{i}" for i in range(9))


# ----------------------------------------------------------------------------- the grid
@dataclass(frozen=True)
class GridPoint:
    """One point of the experiment grid: a robot configuration and how it is read.

    Attributes
    ----------
    key : unique id, e.g. ``I-a/pioneer3dx/d=10/arena=25x25/r=half-side``.
    experiment : ``I``, ``II``, ``III`` or ``IV``. figure : ``4a``, ``4b``, ``5``, ``6``,
        ``7ab`` (Exp. IV) or ``7c`` (Exp. III).
    robot : built-in robot name. updates : ``(path, value)`` pairs for
        :meth:`RobotSpec.with_values`.
    group, x_label, x_value : where the point sits in its figure (a cluster, an axis).
    arena, radius, sigma_reading, injection, persistence : the readings (``none`` where not
        applicable; persistence ``white`` or ``persistent`` where a sensor errs).
    controller : ``addons`` (the built-in robot's controller, reported) or ``algorithm1``
        (the declared Algorithm 1 without add-ons, ``controller.addons: []``; Exp. III, IV).
    faulty : the faulty (primary) sensor, or ``None``.
    box_side_m : box side s [m]; the model's mu_R is ``RADIUS_FACTORS[radius] * s``.
    baseline : key of the fault-free point whose time the extra time is measured from.
    reported : every reading of this point is the reported one.
    """

    key: str
    experiment: str
    figure: str
    robot: str
    updates: tuple[tuple[str, Any], ...]
    group: str
    x_label: str
    x_value: float
    arena: str
    radius: str
    sigma_reading: str
    injection: str
    persistence: str
    faulty: str | None
    box_side_m: float
    baseline: str | None
    reported: bool
    controller: str = "addons"

    @property
    def perfect(self) -> bool:
        """Perfect sensing (Exp. I): the model's time is Eq. 3's T0 in every variant."""
        return self.faulty is None and self.sigma_reading == "none"

    @property
    def density(self) -> float:
        """mu_O of the point's own arena [1/m^2] (the model's input)."""
        updates = dict(self.updates)
        arena = updates["environment.arena"]
        return updates["environment.obstacles.count"] / (arena["width"] * arena["height"])

    @property
    def sim_key(self) -> str:
        """Identity of the simulated configuration (the radius reading is the model's only)."""
        return f"{self.robot}|{self.updates!r}"


def _environment(
    arena: str, count: int, side: float, d: float, controller: str = "addons"
) -> tuple[tuple[str, Any], ...]:
    """The spec updates of an arena with ``count`` boxes of side ``side`` [m], one mission of
    ``d`` [m] and a controller reading (``algorithm1``: ``controller.addons: []``, the sensors
    keeping their Webots lookup-table model, docs/sensors.md)."""
    width, height = ARENAS[arena]
    updates: tuple[tuple[str, Any], ...] = (
        ("environment.arena", {"width": width, "height": height}),
        ("environment.obstacles.count", count),
        ("environment.obstacles.side", side),
        ("missions", [{"length": float(d)}]),
    )
    return updates if controller == "addons" else updates + (("controller.addons", []),)


_READINGS: dict[str, Any] = {
    "radius": "half-side",
    "sigma_reading": "none",
    "injection": "independent",
    "persistence": "none",
    "faulty": None,
    "baseline": None,
    "controller": "addons",
}
"""The :class:`GridPoint` fields a point leaves at their default (no reading applies)."""


def _point(
    experiment,
    figure,
    robot,
    updates,
    *,
    x_value,
    side,
    reported_arena,
    reported_sigma="band",
    **fields,
) -> GridPoint:
    """One grid point; ``fields`` are :class:`GridPoint`'s (``group``, ``x_label``, ``arena``
    and every reading not at its :data:`_READINGS` default). Its key and ``reported`` follow."""
    p = GridPoint(
        key="",
        experiment=experiment,
        figure=figure,
        robot=robot,
        updates=tuple(updates),
        x_value=float(x_value),
        box_side_m=side,
        reported=False,
        **(_READINGS | fields),
    )
    reported = (
        p.controller == "addons"
        and p.arena == reported_arena
        and p.radius == "half-side"
        and p.sigma_reading in ("none", reported_sigma)
        and p.injection in ("independent", "scaling")
        and p.persistence in ("none", "white")
    )
    what = p.faulty if p.x_label == "faulty" and p.faulty else f"{p.x_label}={p.x_value:g}"
    label = "" if p.group in ("", robot) else p.group
    parts = [f"fig{figure}", robot, label, what, f"arena={p.arena}", f"r={p.radius}"]
    if p.sigma_reading != "none":
        parts.append(f"sigma={p.sigma_reading}")
    if p.injection != "independent":
        parts.append(f"inj={p.injection}")
    if p.persistence == "persistent":
        parts.append("err=persistent")
    if p.controller != "addons":
        parts.append(f"ctrl={p.controller}")
    return replace(p, key="/".join(part for part in parts if part), reported=reported)


def _experiment_1() -> list[GridPoint]:
    """Fig. 4a (three robots, 20 boxes of 0.6 m, path lengths) and 4b (Khepera III sizes)."""
    points = []
    robots = {
        "khepera3": ("5x5", (2.0, 3.0, 4.0, 5.0)),
        "pioneer3dx": ("25x25", (5.0, 10.0, 15.0, 20.0)),
        "pioneer3at": ("25x25", (5.0, 10.0, 15.0, 20.0)),
    }
    for robot, (home, lengths) in robots.items():
        fig4a = partial(_point, "I", "4a", robot, group=robot, x_label="d", reported_arena=home)
        for arena, radius, d in product(ARENAS, RADIUS_FACTORS, lengths):
            updates = _environment(arena, 20, 0.6, d)
            points.append(fig4a(updates, x_value=d, arena=arena, side=0.6, radius=radius))
    fig4b = partial(_point, "I", "4b", "khepera3", x_label="n", reported_arena="5x5")
    for arena, radius, side, n in product(
        ARENAS, RADIUS_FACTORS, (0.2, 0.4, 0.6, 0.8), (5, 10, 15, 20)
    ):
        updates = _environment(arena, n, side, 3.0)
        points.append(
            fig4b(updates, group=f"s={side:g}", x_value=n, arena=arena, side=side, radius=radius)
        )
    return points


def _experiment_2() -> list[GridPoint]:
    """Fig. 5 (Pioneer 3-DX, sigma 1 m, path lengths) and Fig. 6 (sigma 0.1 to 0.5 m)."""
    points = []
    kinect = partial(
        _point,
        "II",
        group="",
        sigma_reading="metres",
        faulty="kinect",
        persistence="white",
        reported_sigma="metres",
        reported_arena="25x25",
    )
    for arena in ARENAS:
        fig5 = partial(kinect, "5", "pioneer3dx", x_label="d", arena=arena, side=0.6)
        for d in (5.0, 10.0, 15.0, 20.0):
            sigma = (("sensors[0].error.sigma", 1.0),)
            points.append(fig5(_environment(arena, 20, 0.6, d) + sigma, x_value=d))
        fig6 = partial(kinect, "6", "pioneer3dx", x_label="sigma", arena=arena, side=0.4)
        for s in (0.1, 0.2, 0.3, 0.4, 0.5):
            sigma = (("sensors[0].error.sigma", s),)
            points.append(fig6(_environment(arena, 15, 0.4, 10.0) + sigma, x_value=s))
    return points


FAULT_RUNS = (("III", "7c", "independent"), ("IV", "7ab", "scaling"), ("IV", "7ab", "cholesky"))
"""Experiment, figure and error injection of the faulty-sensor runs (Fig. 7c, Fig. 7a, b)."""


def _khepera(experiment, figure, arena, controller, updates=(), **fields) -> GridPoint:
    """A Khepera III point of Exp. III or IV (15 boxes of 0.4 m, d = 3 m): the fault-free
    baseline, or with ``updates`` and ``fields`` a faulty sensor's (:func:`_khepera_fault`)."""
    updates = _environment(arena, 15, 0.4, 3.0, controller) + tuple(updates)
    fields |= {"x_label": "faulty", "arena": arena, "side": 0.4, "controller": controller}
    return _point(experiment, figure, "khepera3", updates, reported_arena="5x5", **fields)


def _khepera_fault(
    experiment, figure, arena, reading, injection, primary, baseline, persistence, controller
) -> GridPoint:
    sigma = SIGMA_READINGS[reading]
    p = KHEPERA_SENSORS.index(primary)
    if injection == "cholesky":  # sensor j's marginal sigma fades with its correlation to p
        sigmas = [sigma * CIRCULANT_ROW[(j - p) % 9] for j in range(9)]
    else:
        sigmas = [sigma if i == p else 0.0 for i in range(9)]
    if injection == "independent":
        updates: tuple[tuple[str, Any], ...] = (("fusion.correlation", "independent"),)
    else:
        updates = (("fusion.injection", injection),)
    updates += tuple((f"sensors[{i}].error.sigma", float(s)) for i, s in enumerate(sigmas))
    if persistence == "persistent":  # every sensor that errs: with correlation, all nine
        erring = [p] if injection == "independent" else range(9)
        updates += tuple((f"sensors[{i}].error.correlation_time", PERSISTENCE_S) for i in erring)
    return _khepera(
        experiment,
        figure,
        arena,
        controller,
        updates,
        group=injection,
        x_value=p,
        sigma_reading=reading,
        injection=injection,
        faulty=primary,
        persistence=persistence,
        baseline=baseline,
    )


FAULT_READINGS = (
    ("5x5", "addons", (*((r, "white") for r in SIGMA_READINGS), ("band", "persistent"))),
    ("25x25", "addons", (("band", "white"),)),
    ("5x5", "algorithm1", (("band", "white"),)),
)
"""Arena, controller and ``(sigma reading, persistence)`` pairs of the faulty-sensor runs, each
arena and controller with its own fault-free baseline. The last runs Fig. 7c and 7a, b again
under the declared Algorithm 1 without add-ons (the Webots sensor model): claims 5 and 6 are
judged on both."""


def _experiments_3_4() -> list[GridPoint]:
    """Fig. 7c (one faulty sensor at a time) and Fig. 7a, b (correlated errors), Khepera III."""
    points = []
    for arena, controller, readings in FAULT_READINGS:
        base = _khepera("III", "7c", arena, controller, group="baseline", x_value=-1)
        points.append(base)
        for (reading, persistence), (e, f, inj), sensor in product(
            readings, FAULT_RUNS, KHEPERA_SENSORS
        ):
            fault = (e, f, arena, reading, inj, sensor, base.key, persistence, controller)
            points.append(_khepera_fault(*fault))
    return points


def paper_grid() -> tuple[GridPoint, ...]:
    """Every point of the paper's Sec. IV experiments, under every reading (:data:`DECISIONS`).

    Exp. I: Fig. 4a, three robots x path lengths, 20 boxes of 0.6 m; Fig. 4b, Khepera III x box
    sides 0.2-0.8 m x counts 5-20 at d = 3 m. Exp. II: Pioneer 3-DX, Kinect sigma 1 m x path
    lengths (Fig. 5, 20 boxes of 0.6 m) and sigma 0.1-0.5 m at d = 10 m (Fig. 6, 15 boxes of
    0.4 m). Exp. III: Khepera III, each sensor faulty in turn (Fig. 7c). Exp. IV: each sensor
    primary with correlated errors, both injections (Fig. 7a, b). Exp. III and IV: 15 boxes of
    0.4 m, d = 3 m; white errors, and persistent ones at 5x5 and sigma = 2 b_Y. Returns the
    points in a fixed order; keys are unique.
    """
    points = _experiment_1() + _experiment_2() + _experiments_3_4()
    keys = [p.key for p in points]
    if len(set(keys)) != len(keys):  # a programming error in the grid, not user input
        raise RuntimeError("duplicate keys in the experiment grid")
    return tuple(points)


def model_spec(point: GridPoint, base: RobotSpec) -> tuple[RobotSpec | None, RobotSpec]:
    """``(spec to simulate or None, spec to model)`` of a point.

    A point whose mission does not fit its arena (a Pioneer at 25 m^2) cannot be simulated;
    the model still is: its spec then keeps the robot's own arena, and the model's mu_O is
    set from the point's arena (:attr:`GridPoint.density`).
    """
    try:
        spec = base.with_values(dict(point.updates))
        return spec, spec
    except SpecError:
        updates = dict(point.updates)
        updates["environment.arena"] = base.environment.arena.model_dump()
        return None, base.with_values(updates)


# ----------------------------------------------------------------------------- readings
EXPERIMENTS = ("I", "II", "III", "IV")
"""The paper's four experiments (Sec. IV-A to IV-D)."""


@dataclass(frozen=True)
class ReadingError:
    """How one reading of an ambiguity fares (points, domain, simulated, corrected error)."""

    topic: str
    reading: str
    reported: bool
    points: int
    model_invalid: int
    simulated: int
    censored: int
    corrected_mape_pct: float | None
    paper_mape_pct: float | None


READING_FIELDS = {
    # topic: (the GridPoint field that holds its reading, the experiments it is read in)
    "arena": ("arena", EXPERIMENTS),
    "radius": ("radius", ("I",)),
    "sigma units": ("sigma_reading", ("III", "IV")),
    "injection": ("injection", ("IV",)),
    "persistence": ("persistence", ("III", "IV")),
    "controller": ("controller", ("III", "IV")),
}


def reported_reading(p: GridPoint, field: str) -> str:
    """The reported value of one reading ``field`` for point ``p`` (:data:`DECISIONS`)."""
    if field == "arena":
        return "5x5" if p.robot == "khepera3" else "25x25"
    if field == "radius":
        return "half-side"
    if field == "controller":
        return "addons"
    if field == "persistence":
        return "none" if p.faulty is None else "white"
    if field == "sigma_reading":
        return (
            "none" if p.sigma_reading == "none" else "band" if p.robot == "khepera3" else "metres"
        )
    return "independent" if p.injection == "independent" else "scaling"


def reading_errors(points, rows, sims) -> tuple[ReadingError, ...]:
    """Each reading of each ambiguity, with every other reading held at the reported one."""
    out = []
    for topic, (field, scope) in READING_FIELDS.items():
        groups: dict[str, list[GridPoint]] = {}
        others = [f for f, _ in READING_FIELDS.values() if f != field]
        for p in points:
            if (
                p.experiment not in scope
                or p.sigma_reading == "none"
                and topic in ("sigma units", "persistence")
            ):
                continue
            if all(getattr(p, f) == reported_reading(p, f) for f in others):
                reading = getattr(p, field)
                if topic == "arena":
                    family = "Khepera III" if p.robot == "khepera3" else "Pioneers"
                    reading = f"{family} {reading}"
                groups.setdefault(reading, []).append(p)
        for reading, chosen in groups.items():
            out.append(_reading(topic, reading, chosen, rows, sims))
    return tuple(out)


def _reading(topic, reading, chosen, rows, sims) -> ReadingError:
    def mape(source: str) -> float | None:
        e = [rows[p.key, source].time_error_pct for p in chosen]
        e = [abs(x) for x in e if x is not None]
        return float(np.mean(e)) if e else None

    return ReadingError(
        topic=topic,
        reading=reading,
        reported=all(p.reported for p in chosen),
        points=len(chosen),
        model_invalid=sum(not rows[p.key, "corrected"].valid for p in chosen),
        simulated=sum(sims[p.key].valid for p in chosen),
        censored=sum(sims[p.key].censored for p in chosen),
        corrected_mape_pct=mape("corrected"),
        paper_mape_pct=mape("paper"),
    )
