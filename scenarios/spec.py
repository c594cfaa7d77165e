"""Scenario specs: a validated, frozen description of a world, a robot, its sensors and a script.

A spec is written in TOML (see ``scenarios/specs/*.toml``; copy one and edit it) and loaded with
:func:`scenarios.spec_io.load_spec`. Every table maps onto one frozen dataclass below (the
trajectory segments and kidnap events: :mod:`scenarios.route`; ``[world.appearance]``:
:mod:`scenarios.appearance`; ``[sensors.camera]``: :mod:`scenarios.camera`); an unknown key, a
value out of range or a landmark outside the arena raises one ``ValueError`` naming the field's
full path, for example ``world.landmarks[2].x``.

Coordinates
-----------
The arena is the rectangle ``x in [0, world.width]``, ``y in [0, world.height]`` (metres) with the
origin at its south-west corner, x east, y north, headings counter-clockwise from +x. Walls stand
just outside it. Angles in specs are in degrees (fields ending ``_deg``); everything handed to
estimators is in radians.

Odometry (``[odometry]``): the noise added to the measured increments, and optionally
``calibration``, a fitted error model (:mod:`scenarios.calibration`) that estimators are told.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from typing import Any

from ratslam2.core.config import to_mapping
from ratslam2.core.paths import safe_name
from ratslam2.core.setup import OdometryNoise
from scenarios.appearance import TEXTURE_VERSION, Appearance
from scenarios.camera import CAMERA_KINDS, PANORAMA_VERSION, CameraSpec
from scenarios.route import (
    Forward,
    KidnapEvent,
    RandomTour,
    Segment,
    Turn,
    Waypoints,
    route_step_bounds,
)
from scenarios.validation import (
    MAX_NAME_LENGTH,
    MAX_ODOMETRY_NOISE,
    MAX_STEPS,
    SpecError,
    _choice,
    _number,
)
from scenarios.world_spec import Clutter, Landmark, WorldSpec

__all__ = [
    "spec_to_dict",
    "Landmark",
    "Clutter",
    "WorldSpec",
    "StartPose",
    "RobotSpec",
    "CameraSpec",
    "CAMERA_KINDS",
    "LandmarkSensorSpec",
    "SensorsSpec",
    "OdometrySpec",
    "ScenarioSpec",
    "DEFAULT_SCENARIOS",
]

#: The scenarios ``ratslam2 compare`` runs by default.
DEFAULT_SCENARIOS: tuple[str, ...] = (
    "seed-kidnap",
    "square-loop",
    "long-tour",
    "kidnap-revisit",
    "kidnap-unvisited",
)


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


# ------------------------------------------------------------------------------------- odometry


@dataclass(frozen=True)
class OdometrySpec(OdometryNoise):
    """The odometry: the Gaussian noise added on top of the measured increment (the
    :class:`~ratslam2.core.setup.OdometryNoise` fields, as before), and ``calibration``, a shipped
    odometry calibration (``scenarios/specs/odometry/NAME.toml``) or a ``.toml`` path.

    Estimators are told the calibration's fitted noise model when one is named (it covers the
    wheel slip as well as the added noise), else the added noise itself.
    """

    calibration: str | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        for f in dataclasses.fields(OdometryNoise):  # noise past this is no odometry at all
            if getattr(self, f.name) > MAX_ODOMETRY_NOISE:
                raise SpecError(f.name, f"must be <= {MAX_ODOMETRY_NOISE}, got {getattr(self, f.name)!r}")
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
        if self.world.appearance.textured:  # redrawn textures record again
            data["texture_version"] = TEXTURE_VERSION
        if self.sensors.camera.panoramic:
            data["panorama_version"] = PANORAMA_VERSION
        if self.sensors.landmarks.identities:  # the default: specs from before the option keep their hash
            del data["sensors"]["landmarks"]["identities"]
        name = getattr(self.odometry, "calibration", None)
        if name:
            from scenarios.odometry_model import load_calibration

            data["odometry_calibration"] = dataclasses.asdict(load_calibration(name).noise)
        canonical = json.dumps(data, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(canonical.encode()).hexdigest()[:16]


def spec_to_dict(spec: ScenarioSpec) -> dict[str, Any]:
    """The spec as plain JSON/TOML-serialisable data; :func:`scenarios.spec_io.parse_spec` inverts it.

    The appearance and camera-kind fields are left out at their defaults (a plain world, a
    forward camera), so such a spec's data, hash and TOML are those it had before the fields
    existed.
    """

    def strip_none(v: Any) -> Any:
        if isinstance(v, dict):
            return {k: strip_none(x) for k, x in v.items() if x is not None}
        if isinstance(v, list):
            return [strip_none(x) for x in v]
        return v

    data = strip_none(to_mapping(spec))
    if spec.world.appearance == Appearance():
        del data["world"]["appearance"]
    if not spec.sensors.camera.panoramic:
        del data["sensors"]["camera"]["kind"]
    return data
