"""The hazard log of the safety case, in the vocabulary of ISO 3691-4 and ISO 13849.

Hazards of a driverless industrial truck (ISO 3691-4) that the assessment can speak to: a
person (or another moving obstacle) in the path, a collision with the fixed structure (racks,
walls, pallets and other static obstacles), and per sensor its loss or degradation. For each
(docs/guide.md, "The hazard log"):

- the **causes**: what the spec puts in the path, the red-zone entries the simulation
  counted, the fault modes the criticality study found critical, and the diagnosis;
- the **mitigations** the spec declares (:func:`declared_mitigations`: the protective field,
  the zones, the speed limitation, the stopping distance, the controller and its add-ons,
  the sensors that cover the same directions);
- the **evidence**: the results' rows that bear on it (criterion rows with their status and
  whether they count in the verdict, the simulated collisions and impact speeds per mission,
  the criticality entries and the fault campaigns' effects);
- the **residual risk** in words derived from that evidence alone.

ISO 13849-1 performance levels (PL a-e) are the user's to claim: :func:`hazard_log` names
the safety functions the assessment exercised, and what it does not cover (hardware faults
and their diagnostic coverage, common cause failure, software). Pure functions of the
validated spec and the frozen :class:`~safetykit.results.Assessment`; nothing is re-run.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from safetykit.judge.intervals import burst_rate_bounds
from safetykit.report.text import fmt, limit_text, mission_label
from safetykit.results import Assessment, CriterionResult, Criticality, MissionSimulation
from safetykit.spec import RobotSpec
from safetykit.spec.environment import Crossing, MovingObstacle
from safetykit.spec.footprint import braking_distance, protective_band

HazardKind = Literal["person_in_path", "fixed_structure", "sensor_loss"]
CauseSource = Literal["spec", "simulation", "criticality", "diagnosis"]
EvidenceSource = Literal["criterion", "simulation", "criticality", "fault_campaign"]
EvidenceStatus = Literal["pass", "fail", "inconclusive", "critical", "not_critical", "observed"]
Residual = Literal["not_assessed", "occurs", "inconclusive", "not_observed", "bounded"]

RESIDUAL_LABELS: dict[str, str] = {
    "not_assessed": "not assessed",
    "occurs": "occurs",
    "inconclusive": "inconclusive",
    "not_observed": "not observed",
    "bounded": "bounded",
}
"""How a hazard's residual-risk status is shown: ``occurs`` (the evidence shows the hazard:
collisions of its kind, a critical fault mode, a failing row), ``inconclusive`` (not seen,
but the evidence cannot bound it within the spec's limit), ``not_observed`` (not seen; no
limit to judge a bound against), ``bounded`` (not seen, the bound meets the limit; every
fault mode not critical), ``not_assessed`` (no evidence in this run)."""

CONFIDENCE = 0.95
"""The confidence of a bound the log states where no collision criterion gives one."""
COLLISION_METRICS = ("collisions_per_km",)
"""The criterion metrics that judge collisions (the evidence rows of the collision hazards)."""
DEGREE = 1.0
"""Resolution [deg] of the sensor sectors compared for redundancy."""


# ----------------------------------------------------------------------------- records
@dataclass(frozen=True)
class Mitigation:
    """A risk-reduction measure the spec declares.

    Attributes
    ----------
    id : ``M1``, ``M2``, ... in declaration order.
    name : the measure in ISO 3691-4 / ISO 13849 words (``protective field``, ...).
    declared : what the spec declares, with its numbers.
    against : the hazard kinds it reduces.
    sensors : for a sensor's loss, the sensors whose loss it covers (empty: every hazard of
        the kinds in ``against``).
    """

    id: str
    name: str
    declared: str
    against: tuple[HazardKind, ...]
    sensors: tuple[str, ...] = ()


@dataclass(frozen=True)
class Cause:
    """A cause of a hazard, and where the log found it."""

    text: str
    source: CauseSource
    sensor: str | None = None
    mode: str | None = None


@dataclass(frozen=True)
class Evidence:
    """One row of the results that bears on a hazard.

    Attributes
    ----------
    source : the kind of row: a criterion row, a simulated mission, a criticality entry or a
        fault campaign's effect.
    what : which row (metric, source and mission; sensor and mode).
    finding : what it shows, with its numbers.
    status : the row's own status (criterion: pass / fail / inconclusive; criticality:
        critical / not_critical / inconclusive; otherwise ``observed``).
    counts_in_verdict : for a criterion row, whether it counts in the verdict; else None.
    """

    source: EvidenceSource
    what: str
    finding: str
    status: EvidenceStatus
    counts_in_verdict: bool | None = None


@dataclass(frozen=True)
class Hazard:
    """One entry of the hazard log.

    Attributes
    ----------
    id : ``H1``, ``H2``, ... (person, fixed structure, then one per sensor in spec order).
    kind : the hazard's kind.
    title : the hazard in a few words.
    description : the hazardous situation in ISO 3691-4 words.
    sensor : the sensor of a ``sensor_loss`` hazard, else None.
    causes, mitigations, evidence : as found (:class:`Cause`, :class:`Mitigation`,
        :class:`Evidence`).
    residual : the residual-risk status (:data:`RESIDUAL_LABELS`).
    residual_text : the residual risk in words, from the evidence.
    """

    id: str
    kind: HazardKind
    title: str
    description: str
    sensor: str | None
    causes: tuple[Cause, ...]
    mitigations: tuple[Mitigation, ...]
    evidence: tuple[Evidence, ...]
    residual: Residual
    residual_text: str


@dataclass(frozen=True)
class SafetyFunction:
    """A safety function (ISO 13849-1) and how far this assessment exercised it."""

    name: str
    mitigations: tuple[str, ...]
    exercised: str


@dataclass(frozen=True)
class HazardLog:
    """The hazard log of one assessment.

    Attributes
    ----------
    hazards : the hazards, persons and fixed structure first.
    mitigations : every declared mitigation (:func:`declared_mitigations`).
    stopping_distance_m : v t_r + v^2 / (2 a) at cruise speed [m].
    safety_functions : the safety functions and what exercised them.
    supports : what the evidence supports for a performance-level claim.
    not_covered : what it does not (hardware faults, common cause failure, software, ...).
    """

    hazards: tuple[Hazard, ...]
    mitigations: tuple[Mitigation, ...]
    stopping_distance_m: float
    safety_functions: tuple[SafetyFunction, ...]
    supports: str
    not_covered: tuple[str, ...]


# ----------------------------------------------------------------------------- mitigations
def stopping_distance(spec: RobotSpec) -> float:
    """Stopping distance at cruise speed [m]: ``v t_r + v^2 / (2 a)`` (docs/sites.md,
    "Braking"); no deceleration declared is an instant stop, no reaction time no delay."""
    body = spec.body
    return float(braking_distance(body.cruise_speed, body.max_deceleration, body.reaction_time))


def _protective_band(spec: RobotSpec) -> float:
    """The yellow band b_Y the robot has at cruise speed [m]: the speed-dependent field's
    b_Y(v) (at most r_Y - r_R), or the fixed band."""
    field = spec.zones.protective_field
    if field.kind == "fixed":
        return spec.yellow_band
    body = spec.body
    band = protective_band(
        body.cruise_speed, body.max_deceleration, body.reaction_time, field.margin
    )
    return min(float(band), spec.yellow_band)


def _field(spec: RobotSpec) -> Mitigation:
    zones, field = spec.zones, spec.zones.protective_field
    if field.kind == "fixed":
        text = (
            f"the yellow zone, r_Y = {fmt(zones.yellow)} m from the outline at every speed "
            f"(protective band b_Y = {fmt(spec.yellow_band)} m beyond the red zone)"
        )
    else:
        text = (
            "switched with the speed: b_Y(v) = v t_r + v^2 / (2 a) + "
            f"{fmt(field.margin)} m (margin), at most r_Y - r_R = {fmt(spec.yellow_band)} m; "
            f"{fmt(_protective_band(spec), 3)} m at cruise speed"
        )
    text += (
        "; an obstacle inside it makes the controller stop driving towards it and avoid it "
        "(personnel and obstacle detection by the sensors, no separate safety controller)"
    )
    return Mitigation("", "protective field", text, ("person_in_path", "fixed_structure"))


def _zones(spec: RobotSpec) -> Mitigation:
    z = spec.zones
    text = (
        f"red zone r_R = {fmt(z.red)} m from the outline (an obstacle inside it counts as a "
        f"collision), yellow zone r_Y = {fmt(z.yellow)} m (the controller avoids what it sees "
        "inside it)"
    )
    return Mitigation("", "hazard zones", text, ("person_in_path", "fixed_structure"))


def _speed(spec: RobotSpec) -> Mitigation:
    body = spec.body
    text = (
        f"cruise speed {fmt(body.cruise_speed)} m/s (the speed the robot drives its "
        f"missions at), maximum speed {fmt(body.max_speed)} m/s"
    )
    return Mitigation("", "speed limitation", text, ("person_in_path", "fixed_structure"))


def _stopping(spec: RobotSpec) -> Mitigation:
    body = spec.body
    v, a, t_r = body.cruise_speed, body.max_deceleration, body.reaction_time or 0.0
    s, band = stopping_distance(spec), _protective_band(spec)
    reaction = (
        "no reaction time declared (taken as none)"
        if body.reaction_time is None
        else f"reaction time t_r = {fmt(t_r)} s"
    )
    if a is None:
        text = (
            f"{reaction}, no deceleration declared (taken as an instant stop): stopping "
            f"distance v t_r = {fmt(s, 3)} m at cruise"
        )
    else:
        text = (
            f"{reaction}, maximum deceleration a = {fmt(a)} m/s^2: stopping distance at "
            f"cruise v^2 / (2 a) + v t_r = {fmt(v)}^2 / (2 x {fmt(a)}) + {fmt(v)} x "
            f"{fmt(t_r)} = {fmt(s, 3)} m"
        )
    spare = band - s
    text += (
        f", {'within' if spare >= 0 else 'BEYOND'} the protective band b_Y = {fmt(band, 3)} m "
        f"at cruise ({fmt(abs(spare), 3)} m {'to spare' if spare >= 0 else 'short'})"
    )
    return Mitigation("", "stopping distance", text, ("person_in_path", "fixed_structure"))


ADDON_ROLES = {
    "memory": "an obstacle memory stands in for what the sensors cannot see now",
    "speed_cap": "slows so that nothing seen is approached faster than it can turn away (in "
    "the role of a warning field's slow-down)",
    "turn_commit": "commits to one side of an obstacle in its path",
    "progress_escape": "escapes traps where it makes no progress",
    "protective_stop": "stops (protective stop) on any reading inside a protective field",
    "warning_slow": "slows to the warning speed on any reading inside a warning field",
    "field_switching": "switches each scanner's field case with the speed",
    "replan": "replans the route around what it sees after standing blocked",
}
"""What each controller add-on does for safety, in a few words (docs/simulator.md)."""


def _controller(spec: RobotSpec) -> Mitigation:
    c = spec.controller
    perception = {
        "nearest": "reacts to the nearest reading of any sensor",
        "fused": "reacts to the weighted fused reading",
    }[c.perception]
    addons = "; ".join(f"{name}: {ADDON_ROLES[name]}" for name in c.addons)
    if c.kind == "path_follow":
        t = c.tracking
        text = (
            "path following: a route planned on the map, tracked by pure pursuit at cruise "
            f"speed (look-ahead {'default' if t.lookahead is None else fmt(t.lookahead) + ' m'}"
            f", warning speed {fmt(t.warning_speed)} m/s, replan after "
            f"{fmt(t.blocked_wait)} s blocked); "
            + (f"mechanisms {addons}" if addons else "no field mechanism (ablation)")
        )
    else:
        text = f"zone controller (Algorithm 1), {perception}; " + (
            f"add-ons {addons}" if addons else "no add-ons (Algorithm 1 exactly)"
        )
    return Mitigation("", "controller", text, ("person_in_path", "fixed_structure"))


def _reach(polygon) -> float:
    """How far a field polygon reaches from its frame's origin [m]."""
    return max(math.hypot(x, y) for x, y in polygon)


def _field_sets(spec: RobotSpec) -> list[Mitigation]:
    """Per sensor with a field set (read by path_follow): its protective and warning fields
    and their speed cases, and the sensors that are not part of the safety function."""
    if spec.controller.kind != "path_follow":
        return []
    out = []
    declared = [(s, s.field_set) for s in spec.sensors if s.field_set is not None]
    for s, fs in declared:
        cases = ", ".join(f"below {fmt(c.below_speed)} m/s" for c in fs.cases)
        text = (
            f"safety fields of {s.name} ({fs.frame} frame): protective field reaching "
            f"{fmt(_reach(fs.protective), 3)} m from the {fs.frame} origin at the top speed"
            + ("" if fs.warning is None else f", warning {fmt(_reach(fs.warning), 3)} m")
            + (f"; {len(fs.cases)} speed cases ({cases})" if fs.cases else "; one case")
        )
        out.append(
            Mitigation(
                "",
                f"protective field set of {s.name}",
                text,
                ("person_in_path", "fixed_structure"),
                (),
            )
        )
    if declared:
        others = [s.name for s in spec.sensors if s.field_set is None]
        if others:
            text = (
                f"{', '.join(others)}: no field set; with field sets declared on other "
                "sensors they stop or slow nothing (not part of the safety function)"
            )
            out.append(
                Mitigation(
                    "", "sensors outside the safety function", text, ("sensor_loss",), tuple(others)
                )
            )
    return out


def _sector(heading_deg: float, fov_deg: float) -> np.ndarray:
    """The whole degrees (0-359, robot frame) a sensor's beam spans, ``(n,)``; a single ray
    (fov 0) its own heading."""
    if fov_deg <= 0:
        return np.array([np.round(heading_deg / DEGREE) * DEGREE % 360.0])
    steps = np.arange(-fov_deg / 2, fov_deg / 2 + DEGREE / 2, DEGREE)
    return np.unique(np.round((heading_deg + steps) / DEGREE) * DEGREE % 360.0)


def _redundancy(spec: RobotSpec) -> list[Mitigation]:
    """Per sensor, the other sensors that look in any of its directions (by heading and
    field of view alone, the mounting offsets and ranges aside) and the share of its sector
    they cover."""
    sectors = {s.name: _sector(s.heading_deg, s.fov_deg) for s in spec.sensors}
    ranges = {s.name: s.range for s in spec.sensors}
    out = []
    for s in spec.sensors:
        mine = sectors[s.name]
        others = [n for n in sectors if n != s.name and np.isin(mine, sectors[n]).any()]
        if not others:
            text = "no other sensor looks in its directions: its loss leaves them unsensed"
        else:
            union = np.unique(np.concatenate([sectors[n] for n in others]))
            share = float(np.isin(mine, union).mean())
            named = ", ".join(f"{n} ({fmt(ranges[n])} m)" for n in others)
            text = (
                f"its directions are also seen by {named}: "
                f"{'all' if share == 1 else f'{share:.0%}'} of its "
                f"{'heading' if s.fov_deg <= 0 else f'{fmt(s.fov_deg)}° sector'} "
                f"(by heading and field of view; ranges differ, range {fmt(s.range)} m)"
            )
        out.append(Mitigation("", f"redundancy of {s.name}", text, ("sensor_loss",), (s.name,)))
    return out


def declared_mitigations(spec: RobotSpec) -> tuple[Mitigation, ...]:
    """Every risk-reduction measure ``spec`` declares, numbered ``M1``, ``M2``, ...: the
    protective field, the hazard zones, the speed limitation, the stopping distance at
    cruise speed, the controller with its add-ons, and per sensor the others covering its
    directions (the one list of the spec's mitigations; the hazards take theirs from it)."""
    # A path follower with field sets stops on those, not on the zones' field.
    fields = _field_sets(spec)
    zone_field = (
        [] if any(m.name.startswith("protective field set") for m in fields) else [_field(spec)]
    )
    found = [
        *zone_field,
        _zones(spec),
        _speed(spec),
        _stopping(spec),
        _controller(spec),
        *fields,
        *_redundancy(spec),
    ]
    return tuple(
        Mitigation(f"M{i}", m.name, m.declared, m.against, m.sensors)
        for i, m in enumerate(found, start=1)
    )


def _against(
    mitigations: tuple[Mitigation, ...], kind: HazardKind, sensor: str | None = None
) -> tuple[Mitigation, ...]:
    return tuple(
        m
        for m in mitigations
        if kind in m.against and (not m.sensors or sensor is None or sensor in m.sensors)
    )


# ----------------------------------------------------------------------------- evidence
def _plural(n: int, word: str) -> str:
    return f"{n:,} {word}" + ("" if n == 1 else "s")


def _entries(n: int) -> str:
    """``1 red-zone entry``, ``3 red-zone entries``."""
    return f"{n:,} red-zone " + ("entry" if n == 1 else "entries")


def _collision_rows(a: Assessment) -> list[CriterionResult]:
    return [c for c in a.criteria if c.source == "simulation" and c.metric in COLLISION_METRICS]


def _criterion_evidence(c: CriterionResult) -> Evidence:
    side = "upper" if c.kind == "max" else "lower"
    bound = f"{'' if c.confidence is None else f'{c.confidence:.0%} '}{side} bound"
    finding = (
        f"{fmt(c.value, 3)} per km, {bound} {fmt(c.bound, 3)} against {limit_text(c.kind, c.limit)}"
    )
    if not c.counts_in_verdict:
        finding += " (not counted in the verdict)"
    return Evidence(
        "criterion",
        f"collisions per km (every red-zone entry), simulation, mission "
        f"{mission_label(c.mission, c.length_m)}",
        finding,
        c.status,
        c.counts_in_verdict,
    )


def _impact(m: MissionSimulation) -> str:
    speed = m.impact_speed_mps
    if speed is None:
        return "no impact"
    return f"impact speed mean {fmt(speed.mean, 3)} / max {fmt(speed.max, 3)} m/s (all entries)"


def _moving(m: MissionSimulation) -> int:
    return int(m.collisions_moving_total)


def _fixed(m: MissionSimulation) -> int:
    return int(m.collisions_total) - int(m.collisions_moving_total)


def _zero_bound(m: MissionSimulation) -> float:
    """The upper bound [1/km] at :data:`CONFIDENCE` of a collision rate with no collision in
    the mission's episodes: the judge's rule (colliding episodes, one collision each)."""
    return burst_rate_bounds(0, m.episodes, (1.0, 1.0), CONFIDENCE)[1] / (m.length_m / 1000)


def _limit(a: Assessment) -> tuple[str, float] | None:
    """The strictest collision criterion of the spec, ``(kind, limit)``, if any."""
    limits = [c.limit for c in a.spec.acceptance if c.metric in COLLISION_METRICS]
    return ("max", min(limits)) if limits else None


def _collision_hazard(
    a: Assessment, kind: HazardKind, causes: list[Cause]
) -> tuple[tuple[Evidence, ...], Residual, str]:
    """Evidence and residual risk of a collision hazard (persons: the red-zone entries with
    a moving obstacle; fixed structure: the others)."""
    sim = a.simulation
    count = _moving if kind == "person_in_path" else _fixed
    what = "with a moving obstacle" if kind == "person_in_path" else "with fixed structure"
    if sim is None:
        return (), "not_assessed", "the simulator did not run in this assessment"
    evidence = [_criterion_evidence(c) for c in _collision_rows(a)]
    for i, m in enumerate(sim.missions):
        k = count(m)
        evidence.append(
            Evidence(
                "simulation",
                f"simulation, mission {mission_label(i, m.length_m)}",
                f"{_entries(k)} {what} "
                f"in {_plural(m.episodes, 'episode')} (of {m.collisions_total} in all, in "
                f"{m.collision_episodes} colliding episodes); {_impact(m)}",
                "observed",
            )
        )
        if k:
            causes.append(
                Cause(
                    f"simulation: {_entries(k)} {what} on mission {mission_label(i, m.length_m)}",
                    "simulation",
                )
            )
    episodes = sum(m.episodes for m in sim.missions)
    total = sum(count(m) for m in sim.missions)
    rows = _collision_rows(a)
    failed = [c for c in rows if c.status == "fail"]
    if total:
        worst = max(
            (m.impact_speed_mps.max for m in sim.missions if count(m) and m.impact_speed_mps),
            default=None,
        )
        text = (
            f"in simulation: {_plural(total, 'collision')} {what} in "
            f"{_plural(episodes, 'episode')}"
            + ("" if worst is None else f", impact speed up to {fmt(worst, 3)} m/s")
        )
        if rows:
            text += "; the collision-rate rows (every collision) are " + ", ".join(
                f"mission {c.mission}: {c.status} (bound {fmt(c.bound, 3)}/km)" for c in rows
            )
        return tuple(evidence), "occurs", text
    bounds = ", ".join(
        f"{fmt(_zero_bound(m), 3)}/km on mission {i}" for i, m in enumerate(sim.missions)
    )
    text = (
        f"no collision {what} in {_plural(episodes, 'episode')}; rate <= {bounds} "
        f"({CONFIDENCE:.0%}; with no collision the bound counts colliding episodes, one "
        "collision each)"
    )
    limit = _limit(a)
    if limit is None:
        return tuple(evidence), "not_observed", text + "; the spec sets no collision limit"
    if failed:
        return (
            tuple(evidence),
            "inconclusive",
            text + f"; but the collision rate fails {limit_text(*limit)} on mission(s) "
            f"{', '.join(str(c.mission) for c in failed)} through the other collisions",
        )
    short = [i for i, m in enumerate(sim.missions) if _zero_bound(m) > limit[1]]
    if short:
        per = sorted({m.episodes for m in sim.missions})
        return (
            tuple(evidence),
            "inconclusive",
            text + f": inconclusive against {limit_text(*limit)} per km on mission(s) "
            f"{', '.join(map(str, short))} ({' / '.join(map(str, per))} episodes per mission "
            "bound the rate no lower)",
        )
    return tuple(evidence), "bounded", text + f", within the limit {limit_text(*limit)} per km"


def _sensing_causes(a: Assessment) -> list[Cause]:
    """The critical fault modes (criticality) and the diagnosis of the collision rows."""
    causes = [
        Cause(
            f"loss of detection: {c.sensor} {c.mode} at its envelope ({c.label}, {c.source}) "
            f"breaks a safety criterion (margin ratio {fmt(c.margin_ratio, 3)}): critical",
            "criticality",
            c.sensor,
            c.mode,
        )
        for c in a.criticality or ()
        if c.status == "critical"
    ]
    if a.diagnosis is not None:
        for row in a.diagnosis.criteria:
            if row.metric not in COLLISION_METRICS or row.cause == "none":
                continue
            where = (
                f"diagnosis: the collision rate on mission {row.mission} is {row.status} (with "
                f"perfect sensing: {row.perfect_status or 'not judged'})"
            )
            if row.cause == "sensing":
                text = f"{where}: sensing causes it ({', '.join(row.sensors)})"
            else:
                text = f"{where}: the environment or the controller causes it, not the sensors"
            causes.append(Cause(text, "diagnosis"))
    return causes


def _mover(m: MovingObstacle) -> str:
    """``1 person (radius 0.3 m, 1 m/s) crossing at 30 % of the route after 8 s``."""
    motion = m.motion
    text = f"{_plural(m.count, m.kind)} (radius {fmt(m.radius)} m, {fmt(m.speed)} m/s) "
    text += motion.kind.replace("_", " ")
    if isinstance(motion, Crossing):
        at = motion.at
        where = (
            f"({fmt(at[0])}, {fmt(at[1])})" if isinstance(at, tuple) else f"{at:.0%} of the route"
        )
        text += f" at {where} after {fmt(motion.time)} s"
    return text + " in every episode"


def _person(a: Assessment, mitigations: tuple[Mitigation, ...]) -> Hazard:
    spec = a.spec
    movers = spec.environment.moving_obstacles
    description = (
        "a person (or another moving obstacle) in the robot's path inside its hazard zone: "
        "a collision unless personnel detection triggers the protective stop or avoidance "
        "in time"
    )
    if not movers:
        return Hazard(
            "H1",
            "person_in_path",
            "Person in the path",
            description,
            None,
            (Cause("the operating domain declares no moving obstacles", "spec"),),
            _against(mitigations, "person_in_path"),
            (),
            "not_assessed",
            "the spec declares no person or other moving obstacle, so no "
            "simulated episode puts one in the path; the assessment gives no evidence on people",
        )
    causes = [Cause(_mover(m), "spec") for m in movers]
    causes += _sensing_causes(a)
    evidence, residual, text = _collision_hazard(a, "person_in_path", causes)
    return Hazard(
        "H1",
        "person_in_path",
        "Person in the path",
        description,
        None,
        tuple(causes),
        _against(mitigations, "person_in_path"),
        evidence,
        residual,
        text,
    )


def _structure(a: Assessment, mitigations: tuple[Mitigation, ...]) -> Hazard:
    spec = a.spec
    env, site = spec.environment, spec.site
    causes = []
    if site is not None:
        where = "the site map's occupied cells" if env.map is not None else "the arena's walls"
        solids = ", ".join(name for name, _ in site.solids)
        causes.append(
            Cause(f"{where}" + (f" and the racks and walls {solids}" if solids else ""), "spec")
        )
    else:
        causes.append(Cause("the arena's walls", "spec"))
    obstacles = env.obstacles
    amount = (
        _plural(obstacles.count, "static obstacle")
        if obstacles.count is not None
        else f"static obstacles at {fmt(obstacles.density)} per m²"
    )
    causes.append(
        Cause(
            f"{amount} ({obstacles.shape}, mu_R {fmt(spec.obstacle_mean_radius)} m), unknown "
            "to the planner (pallets, boxes)",
            "spec",
        )
    )
    causes += _sensing_causes(a)
    evidence, residual, text = _collision_hazard(a, "fixed_structure", causes)
    return Hazard(
        "H2",
        "fixed_structure",
        "Collision with fixed structure",
        "the robot hits a rack, a wall, a pallet or another static obstacle (a collision "
        "with everything but the moving obstacles)",
        None,
        tuple(causes),
        _against(mitigations, "fixed_structure"),
        evidence,
        residual,
        text,
    )


def _criticality_evidence(c: Criticality) -> Evidence:
    if c.margin is None:
        margin = "–"
    else:
        hi = f"beyond {fmt(c.searched_to, 3)}" if c.margin[1] is None else fmt(c.margin[1], 3)
        margin = f"[{fmt(c.margin[0], 3)}, {hi}] {c.unit}"
    effects = ", ".join(
        f"{EFFECT_WORDS[name]} {e.value:+.3g} {_ci(e.ci95)}"
        for name, e in c.effect.items()
        if name in EFFECT_WORDS
    )
    finding = f"margin {margin}, ratio {fmt(c.margin_ratio, 3)}; {effects}"
    return Evidence("criticality", f"{c.mode} at {fmt(c.envelope, 3)} {c.unit}", finding, c.status)


EFFECT_WORDS = {
    "collisions": "entries",
    "impact_speed_mps": "impact speed [m/s]",
}
"""The criticality effects a sensor hazard shows, in words (docs/results.md,
``criticality``; the least clearance is in the criticality table)."""


def _campaign_evidence(a: Assessment, sensor: str) -> list[Evidence]:
    """The fault-mode campaign's effects on ``sensor`` in the spec's own configuration, as
    one row (docs/sensors.md, "Ablation")."""
    study = None if a.sensitivity is None else a.sensitivity.fault_modes
    if study is None or not study.configurations:
        return []
    first = study.configurations[0].configuration
    effects = [e for e in study.effects if e.sensor == sensor and e.configuration == first]
    if not effects:
        return []
    finding = "; ".join(
        f"{e.fault}: {e.extra_collisions:+.3g} {_ci(e.extra_collisions_ci95)}" for e in effects
    )
    return [
        Evidence(
            "fault_campaign",
            f"fault campaign, mission {effects[0].mission} ({study.episodes} paired, {first})",
            f"extra entries per mission: {finding}",
            "observed",
        )
    ]


def _ci(interval: tuple[float, float] | None) -> str:
    return "" if interval is None else f"[{interval[0]:+.3g}, {interval[1]:+.3g}]"


def _sensor(a: Assessment, index: int, name: str, mitigations: tuple[Mitigation, ...]) -> Hazard:
    spec = a.spec
    sensor = next(s for s in spec.sensors if s.name == name)
    entries = [c for c in a.criticality or () if c.sensor == name]
    mine = _against(mitigations, "sensor_loss", name)
    redundant = [m for m in mine if m.name.startswith("redundancy")]
    lonely = any(m.declared.startswith("no other sensor") for m in redundant)
    description = (
        f"{name} ({sensor.kind}, {fmt(sensor.range)} m) is lost or degraded: personnel and "
        "obstacle detection in its directions fails or reads wrong"
    )
    if entries:
        causes = tuple(
            Cause(
                c.label
                + (": critical (breaks a safety criterion)" if c.status == "critical" else ""),
                "criticality",
                name,
                c.mode,
            )
            for c in entries
        )
    else:
        declared = ", ".join(f.mode for f in sensor.faults) or f"the {sensor.kind} envelope"
        causes = (Cause(f"fault modes declared: {declared}", "spec", name),)
    evidence = tuple([_criticality_evidence(c) for c in entries] + _campaign_evidence(a, name))
    if a.criticality is None:
        residual: Residual = "not_assessed"
        text = "the criticality study (dose-response) did not run"
    elif not entries:
        residual, text = "not_assessed", "no fault mode of this sensor was studied"
    else:
        critical = [c for c in entries if c.status == "critical"]
        open_ = [c for c in entries if c.status == "inconclusive"]
        if critical:
            residual = "occurs"
            text = "not tolerated as simulated: " + "; ".join(
                f"{c.label} breaks a safety criterion at its envelope (margin ratio "
                f"{fmt(c.margin_ratio, 3)})"
                for c in critical
            )
        elif open_:
            residual = "inconclusive"
            needed = [c.episodes_needed for c in open_ if c.episodes_needed]
            text = (
                f"{len(open_)} of {len(entries)} fault modes undecided at "
                f"{entries[0].episodes} paired episodes per level"
                + (f" (about {max(needed):,} would decide)" if needed else "")
            )
        else:
            residual = "bounded"
            text = (
                f"every one of its {len(entries)} fault modes at its envelope keeps every "
                "safety criterion (margin ratio at least 1)"
            )
    if lonely:
        text += "; no other sensor covers its directions"
    return Hazard(
        f"H{index}",
        "sensor_loss",
        f"Loss or degradation of {name}",
        description,
        name,
        causes,
        mine,
        evidence,
        residual,
        text,
    )


# ----------------------------------------------------------------------------- PL
NOT_COVERED = (
    "Performance level: the toolkit assigns none. A PL a-e (ISO 13849-1) follows from the "
    "category, the MTTFd of each channel, the diagnostic coverage (DC) and the measures "
    "against common cause failure of the safety-related parts of the control system; none "
    "of them is in the spec or the simulation. The PL is the user's to claim, against the "
    "PLr of the risk assessment.",
    "Hardware faults and their diagnostic coverage: the campaigns inject the declared reading "
    "faults (noise, bias, drift, stuck, dropout, blind) of one sensor at a time; failure "
    "rates of scanners, drives and brakes, and how well diagnostics detect them, are not "
    "modelled.",
    "Common cause failure: no campaign fails two sensors together (dust, glare, a shared "
    "power supply or mounting blinding redundant sensors at once); the correlated campaign "
    "correlates errors, not failures.",
    "Software: the simulated controller is safetykit's model of the zone controller and its "
    "add-ons, not the robot's software; its systematic faults are out of scope.",
    "Verification on the real truck and site (ISO 13849-2, ISO 3691-4): the simulator is a 2D "
    "geometric world (assumption A6); measured stopping distances, field tests of the "
    "protective field and personnel detection remain to be done.",
)
"""What the evidence does not support for a PL claim, whatever the run."""


def _safety_functions(
    a: Assessment, mitigations: tuple[Mitigation, ...]
) -> tuple[SafetyFunction, ...]:
    spec, sim = a.spec, a.simulation
    ids = {m.name: m.id for m in mitigations}
    episodes = 0 if sim is None else sum(m.episodes for m in sim.missions)
    hits = 0 if sim is None else sum(m.collisions_total for m in sim.missions)
    movers = sum(m.count for m in spec.environment.moving_obstacles)
    if sim is None:
        detection = speed = stopping = "not exercised: the simulator did not run"
    else:
        people = (
            f", {_plural(movers, 'moving obstacle')} in every episode"
            if movers
            else ", no person in any episode"
        )
        detection = (
            f"exercised in simulation: {_plural(episodes, 'episode')} over "
            f"{_plural(len(sim.missions), 'mission')}{people}; "
            f"{_entries(hits)}"
        )
        fastest = max(
            (m.impact_speed_mps.max for m in sim.missions if m.impact_speed_mps), default=None
        )
        speed = (
            f"exercised in simulation: the robot drives its missions at "
            f"{fmt(spec.body.cruise_speed)} m/s"
            + ("" if fastest is None else f"; largest impact speed {fmt(fastest, 3)} m/s")
        )
        check = (
            f"spec check: stopping distance {fmt(stopping_distance(spec), 3)} m at cruise "
            f"against b_Y {fmt(_protective_band(spec), 3)} m"
        )
        body = spec.body
        if body.reaction_time is None and body.max_deceleration is None:
            stopping = (
                "not exercised: the spec declares no reaction time and no deceleration, so the "
                f"simulated robot stops at once; {check}"
            )
        else:
            stopping = (
                "exercised in simulation: the command acts after the reaction time, the speed "
                f"changes by at most a tau per duty cycle; {check}"
            )
    entries = a.criticality
    if entries is None:
        faults = "not exercised: the criticality study did not run"
    else:
        per = entries[0].episodes if entries else 0
        faults = (
            f"exercised in the fault campaigns: {_plural(len(entries), 'fault mode')} of "
            f"{_plural(len({c.sensor for c in entries}), 'sensor')} at their envelopes, "
            f"{per} paired episodes per level"
        )
    redundancy = tuple(m.id for m in mitigations if m.name.startswith("redundancy"))
    fields = tuple(m.id for m in mitigations if m.name.startswith("protective field"))
    return (
        SafetyFunction(
            "personnel and obstacle detection with protective stop or avoidance in the "
            "protective field",
            (*fields, ids["hazard zones"], ids["controller"]),
            detection,
        ),
        SafetyFunction("speed limitation", (ids["speed limitation"],), speed),
        SafetyFunction(
            "stopping within the protective field", (ids["stopping distance"],), stopping
        ),
        SafetyFunction("detection despite one sensor's fault", redundancy, faults),
    )


def _supports(hazards: tuple[Hazard, ...]) -> str:
    counts = {k: sum(h.residual == k for h in hazards) for k in RESIDUAL_LABELS}
    shown = ", ".join(f"{n} {RESIDUAL_LABELS[k]}" for k, n in counts.items() if n)
    return (
        "The evidence supports, as input to the risk assessment and to the verification of "
        "the safety requirements, how the safety functions above behave in the simulated "
        f"operating domain: of the {len(hazards)} hazards, {shown} (residual risk). It is "
        "evidence about the design as simulated, not a performance level."
    )


def hazard_log(a: Assessment) -> HazardLog:
    """The hazard log of assessment ``a`` from its spec and results alone (see the module)."""
    spec = a.spec
    mitigations = declared_mitigations(spec)
    hazards = (
        _person(a, mitigations),
        _structure(a, mitigations),
        *(_sensor(a, i, s.name, mitigations) for i, s in enumerate(spec.sensors, start=3)),
    )
    return HazardLog(
        hazards,
        mitigations,
        stopping_distance(spec),
        _safety_functions(a, mitigations),
        _supports(hazards),
        NOT_COVERED,
    )
