"""Scenario specs: a validated, frozen description of a world, a robot, its sensors and a script.

A spec is written in TOML (see ``scenarios/specs/*.toml``; copy one and edit it) and loaded with
:func:`load_spec`. Every table maps onto one frozen dataclass below; an unknown key, a value out of
range or a landmark outside the arena raises one ``ValueError`` naming the field's full path, for
example ``world.landmarks[2].x``.

Coordinates
-----------
The arena is the rectangle ``x in [0, world.width]``, ``y in [0, world.height]`` (metres) with the
origin at its south-west corner, x east, y north, headings counter-clockwise from +x. Walls stand
just outside it. Angles in specs are in degrees (fields ending ``_deg``); everything handed to
estimators is in radians.

Trajectory segments (``[[trajectory]]`` tables, told apart by ``kind``)
--------------------------------------------------------------------
- ``forward``: drive ``distance`` metres straight ahead in ``steps`` steps;
- ``turn``: turn ``angle_deg`` (positive = left, counter-clockwise) on the spot in ``steps`` steps;
- ``waypoints``: drive through ``points`` (``[[x, y], ...]``) at ``speed``, ``laps`` times;
- ``random_tour``: ``steps`` steps driving between random waypoints (drawn from the world stream).

Events (``[[events]]``, ``kind = "kidnap"``): before step ``step`` (or when trajectory segment
``after_segment`` has ended, which suits physics-mode segments of unknown length) the robot is
moved to
``to = "start"`` (the initial pose), ``"pose"`` (``x``, ``y``, ``theta_deg``) or ``"visited"`` (the
true pose after the earlier step ``visited_step``).

A ``visited_step`` is checked when the spec is loaded against the most steps the route before the
kidnap can take (:func:`route_step_bounds`): exactly when those segments have fixed lengths
(forward, turn, random tour), else against the waypoint segments' ``max_steps``; a
``visited_step`` the robot turns out not to have reached yet is reported by the recording, at
the kidnap (waypoint segments last as long as the robot takes).

Odometry (``[odometry]``): the noise added to the measured increments, and optionally
``calibration``, a fitted error model (:mod:`scenarios.calibration`) that estimators are told.

:func:`load_spec` also takes a drawn world's reference ``FAMILY:SPLIT:WORLD`` (see
:mod:`scenarios.family`).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

from ratslam2.config import load_toml, to_mapping
from ratslam2.paths import safe_name
from ratslam2.setup import OdometryNoise

__all__ = [
    "Color",
    "Landmark",
    "Clutter",
    "WorldSpec",
    "StartPose",
    "RobotSpec",
    "CameraSpec",
    "LandmarkSensorSpec",
    "SensorsSpec",
    "Forward",
    "Turn",
    "Waypoints",
    "RandomTour",
    "Segment",
    "KidnapEvent",
    "OdometrySpec",
    "ScenarioSpec",
    "load_spec",
    "parse_spec",
    "spec_to_dict",
    "spec_to_toml",
    "shipped_scenarios",
    "DEFAULT_SCENARIOS",
    "route_step_bounds",
]

Color = tuple[float, float, float]

#: The scenarios ``ratslam2 compare`` runs by default.
DEFAULT_SCENARIOS: tuple[str, ...] = (
    "seed-kidnap",
    "square-loop",
    "long-tour",
    "kidnap-revisit",
    "kidnap-unvisited",
)


class SpecError(ValueError):
    """A bad spec value; ``field`` is the path of the offending field relative to its table."""

    def __init__(self, field_path: str, message: str) -> None:
        super().__init__(f"{field_path} {message}")
        self.field = field_path
        self.detail = message


#: Upper bounds that keep a spec within what this simulator can record in reasonable time and
#: memory (a typo such as ``steps = 10000000`` fails at load time, not after hours).
MAX_ARENA_M = 200.0  # m, arena width and height
MAX_STEPS = 100_000  # steps, one segment's and the whole route's
MAX_WALL_PANELS = 200  # panels per wall
MAX_LANDMARKS = 500  # pillars in one world
MAX_CLUTTER = 500  # clutter boxes in one world
MAX_NAME_LENGTH = 100  # characters of a scenario name


def _number(owner: Any, name: str, lo: float | None = None, hi: float | None = None,
            lo_open: bool = False, integer: bool = False) -> None:
    value = getattr(owner, name)
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(name, f"must be {kind}, got {value!r}")
    if integer and not isinstance(value, int):
        raise SpecError(name, f"must be an integer, got {value!r}")
    if not math.isfinite(value):
        raise SpecError(name, f"must be finite, got {value!r}")
    if lo is not None and (value <= lo if lo_open else value < lo):
        raise SpecError(name, f"must be {'>' if lo_open else '>='} {lo}, got {value!r}")
    if hi is not None and value > hi:
        raise SpecError(name, f"must be <= {hi}, got {value!r}")
    if not integer:
        object.__setattr__(owner, name, float(value))


def _rgb(value: Any, name: str) -> Color:
    if (not isinstance(value, (tuple, list)) or len(value) != 3
            or not all(isinstance(c, (int, float)) and not isinstance(c, bool) and 0 <= c <= 1
                       for c in value)):
        raise SpecError(name, f"must be [r, g, b] with each in [0, 1], got {value!r}")
    return tuple(float(c) for c in value)


def _color(owner: Any, name: str) -> None:
    object.__setattr__(owner, name, _rgb(getattr(owner, name), name))


def _choice(owner: Any, name: str, allowed: tuple[str, ...]) -> None:
    value = getattr(owner, name)
    if value not in allowed:
        raise SpecError(name, f"must be one of {', '.join(map(repr, allowed))}, got {value!r}")


# ---------------------------------------------------------------------------------------- world


@dataclass(frozen=True)
class Landmark:
    """A cylindrical pillar with a known id: position (m), colour, radius and height (m)."""

    id: int
    x: float
    y: float
    color: Color = (0.8, 0.2, 0.2)
    radius: float = 0.15
    height: float = 1.5

    def __post_init__(self) -> None:
        _number(self, "id", lo=0, integer=True)
        _number(self, "x")
        _number(self, "y")
        _color(self, "color")
        _number(self, "radius", lo=0, lo_open=True, hi=5.0)
        _number(self, "height", lo=0, lo_open=True, hi=20.0)


@dataclass(frozen=True)
class Clutter:
    """``count`` random static boxes (drawn from the world stream) of side in [min_size, max_size]."""

    count: int = 0
    min_size: float = 0.2  # m
    max_size: float = 0.5  # m
    height: float = 0.4  # m; low enough that the landmark sensor (mounted higher) sees over it
    clearance: float = 1.0  # m kept free around the start pose and each landmark

    def __post_init__(self) -> None:
        _number(self, "count", lo=0, hi=MAX_CLUTTER, integer=True)
        _number(self, "min_size", lo=0, lo_open=True, hi=10.0)
        _number(self, "max_size", lo=0, lo_open=True, hi=10.0)
        _number(self, "height", lo=0, lo_open=True, hi=20.0)
        _number(self, "clearance", lo=0)
        if self.max_size < self.min_size:
            raise SpecError("max_size", f"must be >= min_size ({self.min_size}), got {self.max_size}")


_DEFAULT_WALLS: tuple[Color, ...] = (
    (0.85, 0.25, 0.20),  # south (y = 0)
    (0.20, 0.60, 0.25),  # east (x = width)
    (0.20, 0.35, 0.85),  # north (y = height)
    (0.90, 0.80, 0.20),  # west (x = 0)
)


@dataclass(frozen=True)
class WorldSpec:
    """The walled arena ``[0, width] x [0, height]`` (m).

    Each wall has its own colour (``wall_colors``: south, east, north, west) and is split into
    ``wall_panels`` panels whose brightness steps along the wall (a coarse texture), so views of
    different places and directions differ.
    """

    width: float = 10.0
    height: float = 10.0
    wall_height: float = 1.5
    wall_colors: tuple[Color, Color, Color, Color] = _DEFAULT_WALLS
    wall_panels: int = 5
    landmarks: tuple[Landmark, ...] = ()
    clutter: Clutter = field(default_factory=Clutter)

    def __post_init__(self) -> None:
        _number(self, "width", lo=0, lo_open=True, hi=MAX_ARENA_M)
        _number(self, "height", lo=0, lo_open=True, hi=MAX_ARENA_M)
        _number(self, "wall_height", lo=0, lo_open=True, hi=20.0)
        _number(self, "wall_panels", lo=1, hi=MAX_WALL_PANELS, integer=True)
        if not isinstance(self.wall_colors, (tuple, list)) or len(self.wall_colors) != 4:
            raise SpecError("wall_colors", "must list four colours (south, east, north, west)")
        object.__setattr__(self, "wall_colors", tuple(
            _rgb(c, f"wall_colors[{i}]") for i, c in enumerate(self.wall_colors)))
        object.__setattr__(self, "landmarks", tuple(self.landmarks))
        if len(self.landmarks) > MAX_LANDMARKS:
            raise SpecError("landmarks", f"holds {len(self.landmarks)} pillars, more than {MAX_LANDMARKS}")
        seen: set[int] = set()
        for i, lm in enumerate(self.landmarks):
            if not isinstance(lm, Landmark):
                raise SpecError(f"landmarks[{i}]", "must be a Landmark table")
            for axis, size in (("x", self.width), ("y", self.height)):
                v = getattr(lm, axis)
                if not (lm.radius <= v <= size - lm.radius):
                    raise SpecError(
                        f"landmarks[{i}].{axis}",
                        f"= {v} puts the pillar outside the arena [0, {size}] (radius {lm.radius})",
                    )
            if lm.id in seen:
                raise SpecError(f"landmarks[{i}].id", f"= {lm.id} is used twice; ids must be unique")
            seen.add(lm.id)
            for j, other in enumerate(self.landmarks[:i]):
                if math.hypot(lm.x - other.x, lm.y - other.y) < lm.radius + other.radius:
                    raise SpecError(f"landmarks[{i}]", f"(id {lm.id}) overlaps landmarks[{j}] "
                                    f"(id {other.id}): pillars may not intersect")

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(x_min, y_min, x_max, y_max)`` of the arena (m)."""
        return (0.0, 0.0, self.width, self.height)


# ---------------------------------------------------------------------------------------- robot


@dataclass(frozen=True)
class StartPose:
    """The initial pose: position (m) and heading (degrees, counter-clockwise from +x)."""

    x: float = 1.0
    y: float = 1.0
    theta_deg: float = 0.0

    def __post_init__(self) -> None:
        _number(self, "x")
        _number(self, "y")
        _number(self, "theta_deg")


@dataclass(frozen=True)
class RobotSpec:
    """The robot and how it is simulated.

    ``mode = "physics"``: the Husky from ``pybullet_data`` is driven by wheel velocity commands
    through the physics at ``physics_hz``; odometry comes from its wheel encoders (slip included).
    ``mode = "kinematic"``: poses are set exactly as the script says; odometry is the true
    increment. In both, the spec's ``odometry`` noise is added on top. ``dt`` is the step period.
    """

    model: str = "husky"
    mode: str = "physics"
    dt: float = 0.25  # s per step
    physics_hz: int = 120  # physics substeps per second (physics mode)
    max_speed: float = 1.0  # m/s
    max_turn_rate_deg: float = 90.0  # deg/s
    start: StartPose = field(default_factory=StartPose)

    def __post_init__(self) -> None:
        _choice(self, "model", ("husky",))
        _choice(self, "mode", ("physics", "kinematic"))
        _number(self, "dt", lo=0, lo_open=True, hi=2.0)
        _number(self, "physics_hz", lo=30, hi=2000, integer=True)
        _number(self, "max_speed", lo=0, lo_open=True, hi=2.0)
        _number(self, "max_turn_rate_deg", lo=0, lo_open=True, hi=360.0)
        if self.mode == "physics" and round(self.dt * self.physics_hz) < 1:
            raise SpecError("dt", f"must hold at least one physics substep at {self.physics_hz} Hz")

    @property
    def substeps(self) -> int:
        """Physics substeps per step."""
        return max(1, round(self.dt * self.physics_hz))


# -------------------------------------------------------------------------------------- sensors


@dataclass(frozen=True)
class CameraSpec:
    """Forward camera (TinyRenderer): resolution (px), horizontal field of view, mount height (m)."""

    enabled: bool = True
    width: int = 64
    height: int = 48
    fov_deg: float = 90.0
    mount_height: float = 0.6
    far: float = 30.0  # m, far clipping plane

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise SpecError("enabled", f"must be true or false, got {self.enabled!r}")
        _number(self, "width", lo=1, hi=1024, integer=True)
        _number(self, "height", lo=1, hi=1024, integer=True)
        _number(self, "fov_deg", lo=0, lo_open=True, hi=170.0)
        _number(self, "mount_height", lo=0, lo_open=True)
        _number(self, "far", lo=0.5)


@dataclass(frozen=True)
class LandmarkSensorSpec:
    """Range-bearing sensor: limits (m, degrees), Gaussian noise, mount height (m).

    A landmark is seen when its centre is within ``max_range`` and ``|bearing| <= fov_deg / 2`` and
    a ray from the sensor to the pillar's axis at mount height hits that pillar first.
    ``identities = false`` records readings without the landmark's id (the episode keeps the true
    ids for scoring only; no estimator is given them).
    """

    enabled: bool = True
    max_range: float = 5.0
    fov_deg: float = 180.0
    range_sigma: float = 0.05
    bearing_sigma_deg: float = 2.0
    mount_height: float = 0.7
    identities: bool = True  # readings carry the landmark's id

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise SpecError("enabled", f"must be true or false, got {self.enabled!r}")
        if not isinstance(self.identities, bool):
            raise SpecError("identities", f"must be true or false, got {self.identities!r}")
        _number(self, "max_range", lo=0, lo_open=True)
        _number(self, "fov_deg", lo=0, lo_open=True, hi=360.0)
        _number(self, "range_sigma", lo=0)
        _number(self, "bearing_sigma_deg", lo=0)
        _number(self, "mount_height", lo=0, lo_open=True)


@dataclass(frozen=True)
class SensorsSpec:
    camera: CameraSpec = field(default_factory=CameraSpec)
    landmarks: LandmarkSensorSpec = field(default_factory=LandmarkSensorSpec)


# ---------------------------------------------------------------------------------- trajectory


@dataclass(frozen=True)
class Forward:
    """Drive ``distance`` m straight ahead (negative: backwards) in ``steps`` steps."""

    steps: int
    distance: float
    kind: str = "forward"

    def __post_init__(self) -> None:
        _number(self, "steps", lo=1, hi=MAX_STEPS, integer=True)
        _number(self, "distance", lo=-MAX_ARENA_M * 100, hi=MAX_ARENA_M * 100)


@dataclass(frozen=True)
class Turn:
    """Turn on the spot by ``angle_deg`` (positive: left / counter-clockwise) in ``steps`` steps."""

    steps: int
    angle_deg: float
    kind: str = "turn"

    def __post_init__(self) -> None:
        _number(self, "steps", lo=1, hi=MAX_STEPS, integer=True)
        _number(self, "angle_deg", lo=-360.0 * 100, hi=360.0 * 100)


@dataclass(frozen=True)
class Waypoints:
    """Drive through ``points`` in order at ``speed`` (m/s), ``laps`` times.

    A point counts as reached within ``tolerance`` (m). ``max_steps`` bounds each point's leg.
    With ``via_clearance`` (m), a point whose straight leg from where the robot is passes closer
    than that to a pillar or clutter box is reached through a random via point (world stream)
    with clear legs (for routes whose start is not known in advance, e.g. after a kidnap).
    """

    points: tuple[tuple[float, float], ...]
    speed: float = 0.5
    laps: int = 1
    tolerance: float = 0.15
    max_steps: int = 5_000
    via_clearance: float | None = None
    kind: str = "waypoints"

    def __post_init__(self) -> None:
        pts = self.points
        if not isinstance(pts, (tuple, list)) or not pts:
            raise SpecError("points", "must be a non-empty list of [x, y]")
        for i, pt in enumerate(pts):
            if (not isinstance(pt, (tuple, list)) or len(pt) != 2
                    or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                               and math.isfinite(v) for v in pt)):
                raise SpecError(f"points[{i}]", f"must be [x, y] (finite numbers), got {pt!r}")
        object.__setattr__(self, "points", tuple((float(a), float(b)) for a, b in pts))
        _number(self, "speed", lo=0, lo_open=True)
        _number(self, "laps", lo=1, hi=1000, integer=True)
        _number(self, "tolerance", lo=0, lo_open=True)
        _number(self, "max_steps", lo=1, hi=MAX_STEPS, integer=True)
        if self.via_clearance is not None:
            _number(self, "via_clearance", lo=0)


@dataclass(frozen=True)
class RandomTour:
    """``steps`` steps between waypoints drawn uniformly at least ``margin`` m inside the walls.

    Waypoints and the straight legs between them keep ``clearance`` m from pillars and clutter.
    """

    steps: int
    speed: float = 0.5
    margin: float = 1.0
    clearance: float = 0.8
    tolerance: float = 0.15
    kind: str = "random_tour"

    def __post_init__(self) -> None:
        _number(self, "steps", lo=1, hi=MAX_STEPS, integer=True)
        _number(self, "speed", lo=0, lo_open=True)
        _number(self, "margin", lo=0)
        _number(self, "clearance", lo=0)
        _number(self, "tolerance", lo=0, lo_open=True)


Segment = Forward | Turn | Waypoints | RandomTour
_SEGMENTS: dict[str, type] = {"forward": Forward, "turn": Turn, "waypoints": Waypoints,
                              "random_tour": RandomTour}


@dataclass(frozen=True)
class KidnapEvent:
    """Move the robot between two steps: just before step ``step``, or as trajectory segment
    ``after_segment`` ends (before the next segment's first step; give exactly one of the two).

    ``to``: ``"start"`` (the initial pose), ``"pose"`` (``x``, ``y``, ``theta_deg``) or
    ``"visited"`` (the true pose after the earlier step ``visited_step``).
    """

    step: int | None = None
    after_segment: int | None = None
    to: str = "pose"
    x: float | None = None
    y: float | None = None
    theta_deg: float | None = None
    visited_step: int | None = None
    kind: str = "kidnap"

    def __post_init__(self) -> None:
        _choice(self, "kind", ("kidnap",))
        if (self.step is None) == (self.after_segment is None):
            raise SpecError("step", "or after_segment: give exactly one of the two")
        if self.step is not None:
            _number(self, "step", lo=1, integer=True)
        else:
            _number(self, "after_segment", lo=0, integer=True)
        _choice(self, "to", ("start", "pose", "visited"))
        if self.to == "pose":
            for name in ("x", "y", "theta_deg"):
                if getattr(self, name) is None:
                    raise SpecError(name, 'is required when to = "pose"')
                _number(self, name)
        if self.to == "visited":
            if self.visited_step is None:
                raise SpecError("visited_step", 'is required when to = "visited"')
            _number(self, "visited_step", lo=0, integer=True)
            if self.step is not None and self.visited_step >= self.step - 1:
                raise SpecError("visited_step", f"must be < step - 1 = {self.step - 1}, got {self.visited_step}")


def route_step_bounds(segments, start: tuple[float, float] | None,
                      dt: float) -> tuple[int, int | None]:
    """Bounds ``(lo, hi)`` on the steps the trajectory ``segments`` take (hi None: unbounded).

    Forward, turn and random-tour segments take exactly their ``steps``. A waypoints segment takes
    at least its legs' length, less the tolerance at each end, at 1.1 times its ``speed`` (the
    first leg counts only from the known ``start`` of the first segment), and at most
    ``max_steps`` per point and lap (twice that with via points; the controller gives up beyond).
    """
    lo = hi = 0
    for k, seg in enumerate(segments):
        if not isinstance(seg, Waypoints):
            lo += seg.steps
            hi += seg.steps
            continue
        pts = list(seg.points) * seg.laps
        legs = list(zip(pts[:-1], pts[1:]))
        travel = sum(max(0.0, math.dist(a, b) - 2 * seg.tolerance) for a, b in legs)
        if k == 0 and start is not None:
            travel += max(0.0, math.dist(start, pts[0]) - seg.tolerance)
        lo += int(travel / (1.1 * seg.speed * dt))
        hi += seg.max_steps * len(pts) * (1 if seg.via_clearance is None else 2)
    return lo, hi


@dataclass(frozen=True)
class OdometrySpec(OdometryNoise):
    """The odometry: the Gaussian noise added on top of the measured increment (the
    :class:`~ratslam2.setup.OdometryNoise` fields, as before), and ``calibration``, a shipped
    odometry calibration (``scenarios/specs/odometry/NAME.toml``) or a ``.toml`` path.

    Estimators are told the calibration's fitted noise model when one is named (it covers the
    wheel slip as well as the added noise), else the added noise itself.
    """

    calibration: str | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.calibration is not None:
            if not isinstance(self.calibration, str) or not self.calibration:
                raise SpecError("calibration", f"must name a calibration, got {self.calibration!r}")
            from scenarios.odometry_model import calibration_path

            try:
                calibration_path(self.calibration)
            except ValueError as exc:
                raise SpecError("calibration", f"= {self.calibration!r}: {exc}") from None

    def added_noise(self) -> OdometryNoise:
        """The added noise alone, as a plain :class:`OdometryNoise`."""
        return OdometryNoise(*(getattr(self, f.name) for f in dataclasses.fields(OdometryNoise)))


# ------------------------------------------------------------------------------------- scenario


@dataclass(frozen=True)
class ScenarioSpec:
    """A whole scenario. ``hash`` is a stable hex digest of the canonical spec (all fields)."""

    name: str
    description: str = ""
    world: WorldSpec = field(default_factory=WorldSpec)
    robot: RobotSpec = field(default_factory=RobotSpec)
    sensors: SensorsSpec = field(default_factory=SensorsSpec)
    odometry: OdometrySpec = field(default_factory=OdometrySpec)
    trajectory: tuple[Segment, ...] = ()
    events: tuple[KidnapEvent, ...] = ()

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name.strip():
            raise SpecError("name", f"must be a non-empty string, got {self.name!r}")
        if len(self.name) > MAX_NAME_LENGTH or safe_name(self.name) != self.name:
            raise SpecError("name", f"must be a plain name of at most {MAX_NAME_LENGTH} letters, "
                            f"digits, '.', '_' or '-' (it names files), got {self.name!r}")
        object.__setattr__(self, "trajectory", tuple(self.trajectory))
        object.__setattr__(self, "events", tuple(self.events))
        if not self.trajectory:
            raise SpecError("trajectory", "must hold at least one segment")
        w = self.world
        for what, x, y in [("robot.start", self.robot.start.x, self.robot.start.y)] + [
            (f"events[{i}]", e.x, e.y) for i, e in enumerate(self.events) if e.to == "pose"
        ]:
            for axis, v, size in (("x", x, w.width), ("y", y, w.height)):
                if not (0 < v < size):
                    raise SpecError(f"{what}.{axis}", f"= {v} is outside the arena (0, {size})")
        for i, seg in enumerate(self.trajectory):
            if isinstance(seg, Waypoints):
                for j, (x, y) in enumerate(seg.points):
                    if not (0 < x < w.width and 0 < y < w.height):
                        raise SpecError(f"trajectory[{i}].points[{j}]",
                                        f"= [{x}, {y}] is outside the arena")
            if isinstance(seg, RandomTour) and (2 * seg.margin >= min(w.width, w.height)):
                raise SpecError(f"trajectory[{i}].margin", f"= {seg.margin} leaves no room in the arena")
            speed = turn_rate = 0.0
            if isinstance(seg, Forward):
                speed = abs(seg.distance) / (seg.steps * self.robot.dt)
            if isinstance(seg, Turn):
                turn_rate = abs(seg.angle_deg) / (seg.steps * self.robot.dt)
            if speed > self.robot.max_speed + 1e-9:
                raise SpecError(f"trajectory[{i}].distance",
                                f"needs {speed:.3g} m/s, more than robot.max_speed = "
                                f"{self.robot.max_speed} m/s")
            if turn_rate > self.robot.max_turn_rate_deg + 1e-9:
                raise SpecError(f"trajectory[{i}].angle_deg",
                                f"needs {turn_rate:.3g} deg/s, more than robot.max_turn_rate_deg = "
                                f"{self.robot.max_turn_rate_deg} deg/s")
            if isinstance(seg, (Waypoints, RandomTour)) and seg.speed > self.robot.max_speed:
                raise SpecError(f"trajectory[{i}].speed",
                                f"must be <= robot.max_speed = {self.robot.max_speed}")
        keys = [(e.step, e.after_segment) for e in self.events]
        if len(set(keys)) != len(keys):
            raise SpecError("events", "has two kidnaps at the same moment")
        n = self.fixed_steps
        start = (self.robot.start.x, self.robot.start.y)
        least, most = route_step_bounds(self.trajectory, start, self.robot.dt)
        if least > MAX_STEPS:
            raise SpecError("trajectory", f"takes at least {least} steps, more than {MAX_STEPS}")
        for i, e in enumerate(self.events):
            if e.step is not None and n is not None and e.step >= n:
                raise SpecError(f"events[{i}].step", f"= {e.step} must be < the episode's {n} steps")
            if e.step is not None and e.step >= most:
                raise SpecError(f"events[{i}].step", f"= {e.step} is beyond the route's at most "
                                f"{most} steps")
            if e.after_segment is not None and e.to == "visited":
                # The kidnap comes after the steps of segments 0..after_segment.
                _, before = route_step_bounds(self.trajectory[:e.after_segment + 1], start,
                                              self.robot.dt)
                if e.visited_step >= before:
                    exact = all(not isinstance(s, Waypoints)
                                for s in self.trajectory[:e.after_segment + 1])
                    raise SpecError(f"events[{i}].visited_step",
                                    f"= {e.visited_step} is beyond the route before the kidnap "
                                    f"({'exactly' if exact else 'at most'} {before} steps)")
            if e.after_segment is not None and e.after_segment >= len(self.trajectory) - 1:
                raise SpecError(f"events[{i}].after_segment",
                                f"= {e.after_segment} must be < {len(self.trajectory) - 1} "
                                "(a segment must follow the kidnap)")

    @property
    def fixed_steps(self) -> int | None:
        """The number of steps if every segment has a fixed length (no waypoints), else None."""
        total = 0
        for seg in self.trajectory:
            if isinstance(seg, Waypoints):
                return None
            total += seg.steps
        return total

    @property
    def hash(self) -> str:
        """A stable 16-hex-digit digest of the canonical spec (sorted-key JSON of every field,
        and of the named odometry calibration's noise model, so refitting it changes the hash)."""
        data = spec_to_dict(self)
        if self.sensors.landmarks.identities:  # the default: specs from before the option keep their hash
            del data["sensors"]["landmarks"]["identities"]
        name = getattr(self.odometry, "calibration", None)
        if name:
            from scenarios.odometry_model import load_calibration

            data["odometry_calibration"] = dataclasses.asdict(load_calibration(name).noise)
        canonical = json.dumps(data, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()[:16]


# ------------------------------------------------------------------------------------ parsing


def _build(cls: type, data: Any, path: str) -> Any:
    """Build dataclass ``cls`` from a TOML table, naming any bad field by its full ``path``."""
    if not isinstance(data, Mapping):
        raise ValueError(f"{path or 'spec'} must be a table, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    prefix = f"{path}." if path else ""
    if unknown:
        raise ValueError(f"unknown key {prefix}{unknown[0]}; allowed here: {', '.join(sorted(names))}")
    kwargs: dict[str, Any] = {}
    for name, value in data.items():
        kwargs[name] = _value(hints[name], value, f"{prefix}{name}")
    try:
        return cls(**kwargs)
    except SpecError as exc:
        raise ValueError(f"{prefix}{exc.field} {exc.detail}") from None
    except ValueError as exc:  # e.g. OdometryNoise's own messages name Class.field
        raise ValueError(f"{path}: {exc}" if path else str(exc)) from None
    except TypeError as exc:
        missing = str(exc).split("argument")[-1].strip(": ")
        raise ValueError(f"{path or 'spec'} is missing required key(s) {missing}") from None


def _is_segment(tp: Any) -> bool:
    return set(typing.get_args(tp)) == set(_SEGMENTS.values())


def _value(tp: Any, value: Any, path: str) -> Any:
    """Convert one TOML value to the annotated type: tables to dataclasses, lists to tuples."""
    if _is_segment(tp):
        kind = value.get("kind") if isinstance(value, Mapping) else None
        if kind not in _SEGMENTS:
            raise ValueError(f"{path}.kind must be one of {', '.join(map(repr, _SEGMENTS))}, got {kind!r}")
        return _build(_SEGMENTS[kind], value, path)
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return _build(tp, value, path)
    args = typing.get_args(tp)
    if typing.get_origin(tp) is tuple and len(args) == 2 and args[1] is Ellipsis:
        inner = args[0]
        if _is_segment(inner) or (dataclasses.is_dataclass(inner) and isinstance(inner, type)):
            if not isinstance(value, (list, tuple)):
                raise ValueError(f"{path} must be a list of tables, got {type(value).__name__}")
            return tuple(_value(inner, v, f"{path}[{i}]") for i, v in enumerate(value))
    if isinstance(value, list):
        return tuple(tuple(v) if isinstance(v, list) else v for v in value)
    return value


def parse_spec(data: Mapping[str, Any]) -> ScenarioSpec:
    """Build a :class:`ScenarioSpec` from plain data (a TOML document, or :func:`spec_to_dict`)."""
    return _build(ScenarioSpec, data, "")


def spec_to_dict(spec: ScenarioSpec) -> dict[str, Any]:
    """The spec as plain JSON/TOML-serialisable data; :func:`parse_spec` inverts it."""

    def strip_none(v: Any) -> Any:
        if isinstance(v, dict):
            return {k: strip_none(x) for k, x in v.items() if x is not None}
        if isinstance(v, list):
            return [strip_none(x) for x in v]
        return v

    return strip_none(to_mapping(spec))


def spec_to_toml(spec: ScenarioSpec, header: str = "") -> str:
    """The spec as a TOML document (``header`` lines become leading comments); loading it with
    :func:`load_spec` gives an equal spec (floats are written exactly)."""
    import tomli_w

    comments = "".join(f"# {line}\n" for line in header.splitlines())
    return comments + tomli_w.dumps(spec_to_dict(spec))


def _specs_dir() -> Path:
    return Path(str(resources.files("scenarios") / "specs"))


def shipped_scenarios() -> list[str]:
    """Names of the scenario specs shipped in ``scenarios/specs`` (sorted)."""
    return sorted(p.stem for p in _specs_dir().glob("*.toml"))


def load_spec(name_or_path: str | Path) -> ScenarioSpec:
    """Load a shipped scenario by name, a spec from a ``.toml`` path, or a drawn world by its
    reference ``FAMILY:SPLIT:WORLD`` (see :mod:`scenarios.family`).

    Raises
    ------
    ValueError
        For an unknown name (listing the known ones), malformed TOML or an invalid spec.
    """
    text = str(name_or_path)
    from scenarios.family import load_family, parse_world_ref  # family imports this module

    ref = parse_world_ref(text)
    if ref is not None and not Path(text).is_file():
        return load_family(ref.family).draw(ref.split, ref.world)
    path = Path(text)
    if text.endswith(".toml") or path.is_file():
        if not path.is_file():
            raise ValueError(f"scenario spec file {text!r} does not exist")
        where = str(path)
    else:
        path = _specs_dir() / f"{text}.toml"
        if not path.is_file():
            raise ValueError(f"unknown scenario {text!r}; known: {', '.join(shipped_scenarios())}")
        where = text
    data = load_toml(path)
    try:
        return parse_spec(data)
    except ValueError as exc:
        raise ValueError(f"scenario {where}: {exc}") from None
