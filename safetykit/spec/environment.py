"""The spec's environment and missions: arena or site map, polygons, obstacles, waypoints,
stations and routes (docs/sites.md)."""

from __future__ import annotations

from typing import Annotated, Literal

import numpy as np
from pydantic import Field, model_validator

from safetykit.spec import geometry
from safetykit.spec.fields import (
    Angle,
    ClusteringK,
    Coordinate,
    Density,
    Frozen,
    Length,
    Name,
    Speed,
    Spread,
)


class Arena(Frozen):
    """Walled rectangle [m]; the origin is its lower-left corner."""

    width: Length = Field(description="[m] Extent of the arena along x.", examples=[5.0])
    height: Length = Field(description="[m] Extent of the arena along y.", examples=[5.0])


class Obstacles(Frozen):
    """Unknown static obstacles: how many, what shape, how big, how placed."""

    count: Annotated[int, Field(strict=True, ge=0, le=geometry.MAX_OBSTACLES)] | None = Field(
        default=None,
        description="[-] Number of obstacles in every episode (exactly one of count and "
        "density); they must fit side by side on the floor.",
        examples=[15],
    )
    density: Density | None = Field(
        default=None,
        description="[1/m^2] Mean number of obstacles per square metre, mu_O; the simulator "
        "draws a Poisson (or, with clustering_k, negative binomial) count. At most what fits "
        "side by side, and at most 100,000 expected in the arena.",
        examples=[0.6],
    )
    shape: Literal["box", "cylinder"] = Field(
        default="box", description="[-] Obstacle shape: axis-aligned `box` or `cylinder`."
    )
    side: Length | None = Field(
        default=None,
        description="[m] Side of a box obstacle (mu_R = side / 2); the largest obstacle must fit "
        "in the arena.",
        examples=[0.4],
    )
    diameter: Length | None = Field(
        default=None,
        description="[m] Diameter of a cylinder obstacle (mu_R = diameter / 2).",
        examples=[0.5],
    )
    mean_radius: Length | None = Field(
        default=None, description="[m] Obstacle mean radius mu_R, given directly.", examples=[0.2]
    )
    size_spread: Spread = Field(
        default=0.0,
        description="[-] Relative spread of sizes in the simulator: radius mu_R (1 + "
        "size_spread U(-1, 1)); below 1 so that no obstacle has size 0.",
        examples=[0.0, 0.3],
    )
    clustering_k: ClusteringK | None = Field(
        default=None,
        description="[-] Gamma shape k of obstacle clustering, in [0.05, 1e6] (count variance "
        "factor 1 + mean / k); null = Poisson placement.",
        examples=[None, 2.0],
    )

    @model_validator(mode="after")
    def _one_of(self) -> Obstacles:
        if (self.count is None) == (self.density is None):
            raise ValueError("give exactly one of count and density")
        sizes = [k for k in ("side", "diameter", "mean_radius") if getattr(self, k) is not None]
        if len(sizes) != 1:
            raise ValueError("give exactly one of side, diameter and mean_radius")
        if self.side is not None and self.shape != "box":
            raise ValueError("side is for boxes; a cylinder takes diameter")
        if self.diameter is not None and self.shape != "cylinder":
            raise ValueError("diameter is for cylinders; a box takes side")
        return self

    @property
    def mean_radius_m(self) -> float:
        """mu_R [m]: half the box side, half the cylinder diameter, or as given."""
        if self.side is not None:
            return self.side / 2
        if self.diameter is not None:
            return self.diameter / 2
        return float(self.mean_radius)  # type: ignore[arg-type]


Point = tuple[Coordinate, Coordinate]


class SitePolygon(Frozen):
    """A rack, a wall or a keep-out area of the site, as a polygon in the map frame [m]."""

    name: Name = Field(description="[-] Name of the polygon, shown in errors and the report.")
    kind: Literal["rack", "wall", "keep_out"] = Field(
        description="[-] `rack` or `wall`: a solid the sensors see and the robot can hit; "
        "`keep_out`: an area the route must avoid, not sensed (a painted floor zone)."
    )
    points: Annotated[tuple[Point, ...], Field(min_length=3, max_length=10_000)] = Field(
        description="[m] Vertices [[x, y], ...] in the map (or arena) frame, in order around "
        "the outline; a valid polygon inside the map or arena.",
        examples=[[[5.0, 2.5], [25.0, 2.5], [25.0, 3.7], [5.0, 3.7]]],
    )

    @model_validator(mode="after")
    def _shape(self) -> SitePolygon:
        geometry.checked_polygon(self.points, "the polygon")
        return self


Fraction = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=1)]
Duration = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=1e6)]
TurnRate = Annotated[float, Field(strict=True, allow_inf_nan=False, ge=0, le=1e3)]


class RandomWalk(Frozen):
    """Constant velocity with random turns: a Poisson turn process, reflecting off the walls."""

    kind: Literal["random_walk"] = Field(
        description="[-] Motion model: walk straight at `speed`, turn to a uniformly random "
        "heading at the events of a Poisson process, reflect off the walls."
    )
    turn_rate: TurnRate = Field(
        default=0.2,
        description="[1/s] Mean number of random turns per second (0: straight lines, "
        "reflected by the walls).",
        examples=[0.2],
    )


class Crossing(Frozen):
    """A straight walk that crosses the route at a given point at a given time."""

    kind: Literal["crossing"] = Field(
        description="[-] Motion model: a straight line at `speed` through a point of the "
        "route, reached at `time`."
    )
    at: Fraction | Point = Field(
        description="[m] Where the route is crossed: a fraction of the planned path from "
        "the start (a number from 0 to 1), or a point [x, y] in the map (or arena) frame (the "
        "route's heading there is that of the nearest leg).",
        examples=[0.5, [12.0, 6.1]],
    )
    time: Duration = Field(
        description="[s] Time after the episode's start at which the mover's centre is at `at`.",
        examples=[4.0],
    )
    angle_deg: Angle = Field(
        default=90.0,
        description="[deg] Direction of the walk from the route's heading at the crossing, "
        "counter-clockwise (90: from the route's right to its left); not along the route.",
        examples=[90.0, -60.0],
    )

    @model_validator(mode="after")
    def _crosses(self) -> Crossing:
        if abs(np.sin(np.radians(self.angle_deg))) < 1e-3:
            raise ValueError(f"angle_deg {self.angle_deg:g} walks along the route, not across it")
        return self


class StepOut(Crossing):
    """Steps out of a rack gap or doorway into the robot's aisle: a :class:`Crossing`'s line
    (``at``, ``time``, ``angle_deg``), walked only from ``depth`` back to the route point."""

    kind: Literal["step_out"] = Field(  # type: ignore[assignment]
        description="[-] Motion model: wait in the free space beside the route (a rack gap, a "
        "doorway), step out at `speed` along a line through a point of the route, reach it at "
        "`time`, then stand there (`stop`) or walk on across; never through a rack or wall."
    )
    depth: Length = Field(
        default=2.0,
        description="[m] How far back from the route the mover waits (less where the free "
        "space ends first: the back of the gap).",
        examples=[1.5],
    )
    stop: bool = Field(
        default=True,
        description="[-] Stand at the route point after stepping out (true) or walk on across "
        "the aisle until the free space ends (false).",
    )


class AisleWalk(Frozen):
    """Walks from one random free point of the site map to the next along free-space paths."""

    kind: Literal["aisle_walk"] = Field(
        description="[-] Motion model (needs `environment.map`): walk at `speed` along the "
        "shortest free-space path to a random free point of the map, pause, walk on to the "
        "next; never through a rack or wall."
    )
    pause: Duration = Field(
        default=0.0,
        description="[s] Time the mover stands at each point it reaches before walking on.",
        examples=[2.0],
    )


PositiveDuration = Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, le=1e6)]


class Parked(Frozen):
    """Stands still at a point of the route for a while: a pallet put down in an aisle."""

    kind: Literal["parked"] = Field(
        description="[-] Motion model: stand at a point of the route (moved across it by "
        "`offset`, never into a rack or wall) from `time` for `duration` seconds; absent "
        "before and after (put down and taken away)."
    )
    at: Fraction | Point = Field(
        description="[m] Where it stands: a fraction of the planned path from the start (a "
        "number from 0 to 1), or a point [x, y] in the map (or arena) frame (the route's "
        "heading there is that of the nearest leg).",
        examples=[0.5, [12.0, 6.1]],
    )
    offset: Coordinate = Field(
        default=0.0,
        description="[m] Distance across the route from `at`, to the left of the route's "
        "heading (negative: to its right); shortened where the free space ends first, so the "
        "disc stays off every rack and wall.",
        examples=[0.0, -0.6],
    )
    time: Duration = Field(
        default=0.0,
        description="[s] Time after the episode's start at which it is put down.",
        examples=[0.0, 20.0],
    )
    duration: PositiveDuration | None = Field(
        default=None,
        description="[s] How long it stands before it is taken away (null: until the episode "
        "ends).",
        examples=[30.0],
    )


MoverMotion = Annotated[
    RandomWalk | Crossing | AisleWalk | StepOut | Parked, Field(discriminator="kind")
]


class MovingObstacle(Frozen):
    """People or vehicles moving independently of the robot, as discs (docs/simulator.md)."""

    kind: Literal["person", "vehicle", "pallet"] = Field(
        default="person",
        description="[-] What it is: `person`, `vehicle` or `pallet` (a label; the size is "
        "`radius`).",
    )
    count: Annotated[int, Field(strict=True, ge=1, le=100)] = Field(
        default=1,
        description="[-] How many move like this in every episode (a crossing is one mover).",
        examples=[3],
    )
    radius: Length = Field(
        description="[m] Radius of the disc the mover occupies (a pallet: half its diagonal, "
        "the disc that covers it).",
        examples=[0.3, 0.72],
    )
    speed: Speed | None = Field(
        default=None,
        description="[m/s] Walking or driving speed; required by every motion but `parked` "
        "(which does not move and takes none).",
        examples=[1.2],
    )
    motion: MoverMotion = Field(
        description="[-] Motion model: `random_walk` (turn_rate), `crossing` (at, time, "
        "angle_deg), `aisle_walk` (pause; needs a map), `step_out` (at, time, angle_deg, "
        "depth, stop) or `parked` (at, offset, time, duration). On a site map every motion "
        "keeps the mover's disc in free space."
    )

    @model_validator(mode="after")
    def _one_crossing(self) -> MovingObstacle:
        kind = self.motion.kind
        if kind in ("crossing", "step_out", "parked") and self.count != 1:
            words = "parked mover" if kind == "parked" else kind.replace("_", " ")
            raise ValueError(f"a {words} is one mover (count 1); list one entry per {words}")
        if kind == "parked" and self.speed is not None:
            raise ValueError("a parked mover stands still: omit speed")
        if kind != "parked" and self.speed is None:
            raise ValueError(f"give the speed of a {kind} mover")
        return self


class Environment(Frozen):
    """Where the robot drives: a walled arena or a site map, with unknown static obstacles."""

    map: Name | None = Field(
        default=None,
        description="[-] ROS map_server YAML of the site (image, resolution, origin, negate, "
        "occupied_thresh, free_thresh), relative to the spec file; waypoints are then in the "
        "map frame [m] and the arena may be omitted (docs/sites.md).",
        examples=["warehouse_map.yaml"],
    )
    # Typed Arena, not Arena | None: a validated spec always has one (filled in from the
    # map's extent when omitted, safetykit.spec.schema), so no user of it checks for None.
    arena: Arena = Field(  # type: ignore[assignment]
        default=None,
        description="[m] The walled rectangle; required without a map, and with a map its "
        "extent (filled in from the map when omitted).",
    )
    polygons: Annotated[tuple[SitePolygon, ...], Field(max_length=10_000)] = Field(
        default=(),
        description="[-] Racks, walls and keep-out areas as polygons, inside the map or arena.",
    )
    stations: dict[Name, Point] = Field(
        default_factory=dict,
        description="[m] Named places {name: [x, y]} in the map (or arena) frame, for "
        "missions given as a route.",
        examples=[{"dock": [2.5, 5.2], "aisle_1_east": [26.0, 5.2]}],
    )
    obstacles: Obstacles = Field(description="[-] The unknown static obstacles.")
    moving_obstacles: Annotated[tuple[MovingObstacle, ...], Field(max_length=100)] = Field(
        default=(),
        description="[-] People and vehicles moving independently of the robot (simulated "
        "only: the model assumes static obstacles, docs/simulator.md).",
    )

    @model_validator(mode="after")
    def _site(self) -> Environment:
        if self.arena is None and self.map is None:
            raise ValueError("give an arena (or a map)")
        if self.map is None:
            for i, mover in enumerate(self.moving_obstacles):
                if mover.motion.kind == "aisle_walk":
                    raise ValueError(
                        f"moving_obstacles[{i}]: aisle_walk walks the free space of a site "
                        "map: give environment.map (or use random_walk in an arena)"
                    )
        return self


class Mission(Frozen):
    """A straight planned path of a given length, or a polyline of waypoints [m]."""

    length: Length | None = Field(
        default=None,
        description="[m] Length d of a straight planned path between a random start and goal "
        "(exactly one of length and waypoints); start and goal keep body radius + r_Y + 0.3 m "
        "from the walls.",
        examples=[3.0],
    )
    waypoints: Annotated[tuple[Point, ...], Field(min_length=2)] | None = Field(
        default=None,
        description="[m] Polyline [[x, y], ...] in the arena (or map) frame, start first, goal "
        "last; every point keeps body radius + r_Y from the walls.",
        examples=[[[0.6, 0.6], [4.4, 0.6], [4.4, 4.4]]],
    )
    route: Annotated[tuple[Name, ...], Field(min_length=2, max_length=1000)] | None = Field(
        default=None,
        description="[-] Station names of environment.stations, start first, goal last: the "
        "waypoints (exactly one of length, waypoints and route).",
        examples=[["dock", "aisle_1_east"]],
    )

    @model_validator(mode="after")
    def _one_of(self) -> Mission:
        if (self.length is None) == (self.waypoints is None):
            raise ValueError("give exactly one of length, waypoints and route")
        if self.waypoints is not None and self.length_m <= 0:
            raise ValueError("the waypoints must not all coincide")
        return self

    @property
    def length_m(self) -> float:
        """d [m], the planned path length."""
        if self.waypoints is None:
            return float(self.length)  # type: ignore[arg-type]
        points = np.asarray(self.waypoints, dtype=float)
        return float(np.sum(np.hypot(*np.diff(points, axis=0).T)))
