"""Scenario families: distributions of worlds, drawn into ordinary :class:`ScenarioSpec`s.

A family (``scenarios/specs/families/NAME.toml``) describes ranges and choices, not values: the
arena's size, wall colours from a palette (with knobs for how alike walls may be), pillars
(count, colours, placement), clutter, the route, kidnap events by kind, the robot's mode and the
episode's length. :meth:`Family.draw` turns ``(split, world)`` into one spec, deterministically:
the draw's generator is seeded by ``SeedSequence([family id, split code, world])`` with the
family id taken from a SHA-256 of its name, so ``tune`` and ``test`` worlds come from separate
streams and never coincide.

Two paired axes change how a world looks and what the camera sees, never its geometry, route or
noise (a family's ``[appearance]`` table sets its textured worlds' texture options): the appearance (``plain``, today's flat colours, or ``textured``, see
:mod:`scenarios.appearance`) and the camera (``forward`` or ``panoramic``, see
:mod:`scenarios.panorama`). A world reference names them as suffixes of the family:
``rooms:test:7`` (plain, forward), ``rooms+textured:test:7``, ``rooms+panoramic:test:7``,
``rooms+textured+panoramic:test:7`` (suffixes in any order, each at most once; ``+plain`` and
``+forward`` name the defaults).

Routes (``route.kind``)
-----------------------
- ``loops``: waypoints through random places in the arena; with probability ``route.revisit``
  the next place is one visited before, so the route comes back to known ground (loop closures).
  Legs keep ``route.clearance`` from every pillar. The route's length aims at ``route.steps``
  steps (driven at ``route.speed``; ``STEPS_PER_LENGTH`` turns time into path length).
- ``random_tour``: one ``random_tour`` segment of ``route.steps`` steps (the tour's waypoints are
  drawn at recording time from the run seed's world stream, and avoid clutter).
- ``ratinabox``: a rat's foraging path from RatInABox (:mod:`scenarios.rat_route`), drawn with
  the world, of the length ``route.steps`` aims at, inside ``route.margin`` and
  ``route.clearance`` m from every pillar, as waypoints ``route.spacing`` m apart.

Clutter is placed at recording time (from the run seed) and only random tours steer around it, so
``clutter.count`` above 0 needs ``route.kind = "random_tour"``.

Kidnap kinds (``kidnap.kinds``; each world picks one uniformly)
----------------------------------------------------------------
- ``none``; ``visited``: after part of the route, to the true pose at a random earlier step
  anywhere along the route so far (``to = "visited"``); ``unvisited``: to a pose far from the route
  so far, a drive there, then the rest of the route, which returns to visited places; ``double``:
  one of each, in random order, in one run. Kidnaps need ``route.kind = "loops"``.
- ``kidnap.report``, the share of worlds (0-1) whose kidnap is instead the RatSLAM 2.0 report's
  (its section 3.5, the shipped ``seed-kidnap``): a short straight leg from the start
  (``REPORT_LEG_M`` m), a turn on the spot of 90 degrees either way (``REPORT_TURN_STEPS``
  steps), a kidnap back to the start pose, then the leg again and a looping tour of the rest of
  the route. Whether a world is one is drawn from a stream of its own, so the other worlds keep
  their kind and draw.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass, field, replace
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from ratslam2.core.config import load_toml
from ratslam2.core.paths import safe_name
from scenarios.appearance import Appearance
from scenarios.spec import CameraSpec, Clutter, OdometrySpec, RobotSpec, ScenarioSpec, SensorsSpec
from scenarios.spec_io import _build
from scenarios.validation import (
    MAX_ARENA_M,
    MAX_CLUTTER,
    MAX_LANDMARKS,
    MAX_STEPS,
    MAX_WALL_PANELS,
    Color,
    SpecError,
    _number,
    _rgb,
)
from scenarios.world_ref import WorldRef, _check_axes, parse_world_ref, world_ref

__all__ = ["Family", "WorldRef", "list_families", "load_family", "world_ref", "parse_world_ref",
           "SPLITS"]

#: Split name -> the code mixed into the draw's seed.
SPLITS: dict[str, int] = {"tune": 0, "test": 1}
KIDNAP_KINDS = ("none", "visited", "unvisited", "double")
ROUTE_KINDS = ("loops", "random_tour", "ratinabox")
REPORT_LEG_M = (2.0, 3.0)  # the report kidnap's first leg (m); the report drives 2.5 m
REPORT_TURN_STEPS = 15  # the report turns 90 degrees in 15 steps of 6 degrees
STEPS_PER_LENGTH = 0.7  # share of a loops route's steps spent driving (the rest turning)
DRAW_ATTEMPTS = 20  # draws of one world before giving up (each from its own child stream)
#: Most steps of a ``loops`` route: its planner checks each new leg against every place so far,
#: so drawing grows with the square of the length (10,000 steps draw in about 2 s, the spec's
#: own limit of 100,000 in minutes).
MAX_LOOP_STEPS = 10_000


def _range(owner: Any, name: str, lo: float, integer: bool = False, hi: float | None = None) -> None:
    """Validate ``[min, max]`` (a scalar means ``[v, v]``) with ``lo <= min <= max`` (``<= hi``:
    the spec's own limit, checked here so an oversized family fails before anything is drawn)."""
    value = getattr(owner, name)
    if not isinstance(value, (tuple, list)):
        value = (value, value)
    if len(value) != 2:
        raise SpecError(name, f"must be [min, max], got {list(value)!r}")
    for v in value:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise SpecError(name, f"must be [min, max] of finite numbers, got {list(value)!r}")
        if integer and not isinstance(v, int):
            raise SpecError(name, f"must be [min, max] of integers, got {list(value)!r}")
        if v < lo:
            raise SpecError(name, f"must be >= {lo}, got {list(value)!r}")
        if hi is not None and v > hi:
            raise SpecError(name, f"must be <= {hi:g} (the spec's limit), got {list(value)!r}")
    if value[0] > value[1]:
        raise SpecError(name, f"has min > max: {list(value)!r}")
    object.__setattr__(owner, name, tuple(int(v) if integer else float(v) for v in value))


def _probability(owner: Any, name: str) -> None:
    _number(owner, name, lo=0.0, hi=1.0)


def _palette(owner: Any, name: str) -> None:
    value = getattr(owner, name)
    if not isinstance(value, (tuple, list)) or not value:
        raise SpecError(name, "must list at least one [r, g, b] colour")
    object.__setattr__(owner, name, tuple(_rgb(c, f"{name}[{i}]") for i, c in enumerate(value)))


_WALLS = ((0.85, 0.25, 0.20), (0.20, 0.60, 0.25), (0.20, 0.35, 0.85), (0.90, 0.80, 0.20),
          (0.60, 0.30, 0.75), (0.20, 0.75, 0.75), (0.95, 0.55, 0.15), (0.55, 0.55, 0.55))
_PILLARS = ((0.90, 0.10, 0.10), (0.10, 0.75, 0.20), (0.15, 0.30, 0.95), (0.95, 0.85, 0.10),
            (0.85, 0.20, 0.85), (0.10, 0.85, 0.85), (0.95, 0.55, 0.10), (0.50, 0.50, 0.50))


@dataclass(frozen=True)
class ArenaDist:
    """Arena width and height ranges (m) and the wall height (m)."""

    width: tuple[float, float] = (8.0, 12.0)
    height: tuple[float, float] = (6.0, 10.0)
    wall_height: float = 1.5

    def __post_init__(self) -> None:
        _range(self, "width", lo=2.0, hi=MAX_ARENA_M)
        _range(self, "height", lo=2.0, hi=MAX_ARENA_M)
        _number(self, "wall_height", lo=0, lo_open=True)


@dataclass(frozen=True)
class WallsDist:
    """Wall colours drawn from ``palette``; ``alike`` is the chance (0-1) that a wall repeats the
    colour of an earlier one; ``mirror`` gives opposite walls one colour; ``panels`` a range."""

    palette: tuple[Color, ...] = _WALLS
    alike: float = 0.0
    mirror: bool = False
    panels: tuple[int, int] = (4, 6)

    def __post_init__(self) -> None:
        _palette(self, "palette")
        _probability(self, "alike")
        if not isinstance(self.mirror, bool):
            raise SpecError("mirror", f"must be true or false, got {self.mirror!r}")
        _range(self, "panels", lo=1, integer=True, hi=MAX_WALL_PANELS)


@dataclass(frozen=True)
class PillarsDist:
    """Pillars: ``count`` range, colours from ``palette`` (``repeat``: chance 0-1 a pillar copies an
    earlier one's colour), radius and height (m), ``margin`` (m) from the walls, ``min_spacing``
    (m, centre to centre); ``mirror`` places them in pairs point-symmetric about the centre."""

    count: tuple[int, int] = (4, 8)
    palette: tuple[Color, ...] = _PILLARS
    repeat: float = 0.0
    mirror: bool = False
    radius: float = 0.15
    height: float = 1.5
    margin: float = 1.0
    min_spacing: float = 2.0

    def __post_init__(self) -> None:
        _range(self, "count", lo=0, integer=True, hi=MAX_LANDMARKS)
        _palette(self, "palette")
        _probability(self, "repeat")
        if not isinstance(self.mirror, bool):
            raise SpecError("mirror", f"must be true or false, got {self.mirror!r}")
        _number(self, "radius", lo=0, lo_open=True)
        _number(self, "height", lo=0, lo_open=True)
        _number(self, "margin", lo=0)
        _number(self, "min_spacing", lo=0, lo_open=True)
        if self.margin < self.radius:
            raise SpecError("margin", f"must be >= radius ({self.radius}), got {self.margin}")


@dataclass(frozen=True)
class ClutterDist:
    """Clutter boxes: ``count`` range; the rest as :class:`scenarios.spec.Clutter`."""

    count: tuple[int, int] = (0, 0)
    min_size: float = 0.2
    max_size: float = 0.35
    height: float = 0.4
    clearance: float = 1.2

    def __post_init__(self) -> None:
        _range(self, "count", lo=0, integer=True, hi=MAX_CLUTTER)
        Clutter(0, self.min_size, self.max_size, self.height, self.clearance)  # validates the rest


@dataclass(frozen=True)
class RouteDist:
    """The route: ``kind`` (``loops``, ``random_tour`` or ``ratinabox``), target ``steps`` range,
    ``revisit`` (chance 0-1 the next place is an earlier one), ``speed`` (m/s), ``margin`` (m from
    the walls), ``clearance`` (m from pillars), ``tolerance`` (m, waypoint reached), ``min_leg``
    (m); for ``ratinabox``, ``spacing`` (m along the rat's path between waypoints) and
    ``rat_scale`` (the arena is this many times a rat's box, see :mod:`scenarios.rat_route`)."""

    kind: str = "loops"
    steps: tuple[int, int] = (400, 900)
    revisit: float = 0.35
    speed: float = 0.5
    margin: float = 1.0
    clearance: float = 0.8
    tolerance: float = 0.2
    min_leg: float = 2.0
    spacing: float = 0.5
    rat_scale: float = 10.0

    def __post_init__(self) -> None:
        if self.kind not in ROUTE_KINDS:
            raise SpecError("kind", f"must be one of {', '.join(map(repr, ROUTE_KINDS))}, "
                            f"got {self.kind!r}")
        _range(self, "steps", lo=10, integer=True, hi=MAX_STEPS)
        _probability(self, "revisit")
        for name in ("speed", "margin", "clearance", "tolerance", "min_leg"):
            _number(self, name, lo=0, lo_open=name in ("speed", "tolerance"))
        _number(self, "spacing", lo=0.1, hi=5.0)
        _number(self, "rat_scale", lo=1.0, hi=100.0)


@dataclass(frozen=True)
class KidnapDist:
    """Kidnaps: ``kinds`` to choose from (``none``, ``visited``, ``unvisited``, ``double``),
    ``at``, the range of the route's length (fraction 0-1) after which a kidnap happens, and
    ``report``, the share of worlds (0-1) given the report's kidnap instead (module docstring)."""

    kinds: tuple[str, ...] = ("none",)
    at: tuple[float, float] = (0.35, 0.65)
    report: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.kinds, (tuple, list)) or not self.kinds:
            raise SpecError("kinds", f"must list one or more of {', '.join(KIDNAP_KINDS)}")
        for i, k in enumerate(self.kinds):
            if k not in KIDNAP_KINDS:
                raise SpecError(f"kinds[{i}]", f"must be one of {', '.join(map(repr, KIDNAP_KINDS))}, "
                                f"got {k!r}")
        object.__setattr__(self, "kinds", tuple(self.kinds))
        _range(self, "at", lo=0.05)
        if self.at[1] > 0.95:
            raise SpecError("at", f"must be <= 0.95, got {list(self.at)!r}")
        _probability(self, "report")


@dataclass(frozen=True)
class RobotDist:
    """Robot ``modes`` to choose from (``physics``, ``kinematic``), step ``dt`` (s), ``physics_hz``."""

    modes: tuple[str, ...] = ("physics",)
    dt: float = 0.25
    physics_hz: int = RobotSpec.physics_hz

    def __post_init__(self) -> None:
        if not isinstance(self.modes, (tuple, list)) or not self.modes:
            raise SpecError("modes", "must list 'physics' and/or 'kinematic'")
        object.__setattr__(self, "modes", tuple(self.modes))
        for i, m in enumerate(self.modes):
            if m not in ("physics", "kinematic"):
                raise SpecError(f"modes[{i}]", f"must be 'physics' or 'kinematic', got {m!r}")
        RobotSpec(mode="physics", dt=self.dt, physics_hz=self.physics_hz)  # validates dt, rate


@dataclass(frozen=True)
class Family:
    """A distribution of scenarios; :meth:`draw` gives one :class:`ScenarioSpec` per (split, world)."""

    name: str
    description: str = ""
    arena: ArenaDist = field(default_factory=ArenaDist)
    walls: WallsDist = field(default_factory=WallsDist)
    pillars: PillarsDist = field(default_factory=PillarsDist)
    clutter: ClutterDist = field(default_factory=ClutterDist)
    route: RouteDist = field(default_factory=RouteDist)
    kidnap: KidnapDist = field(default_factory=KidnapDist)
    robot: RobotDist = field(default_factory=RobotDist)
    sensors: SensorsSpec = field(default_factory=SensorsSpec)
    odometry: OdometrySpec = field(default_factory=OdometrySpec)
    appearance: Appearance = field(default_factory=Appearance)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or safe_name(self.name) != self.name:
            raise SpecError("name", f"must be letters, digits, '_', '.' or '-', got {self.name!r}")
        if self.appearance.kind != "plain" or self.appearance.seed != 0:
            raise SpecError("appearance", "sets a textured world's textures (kinds, texels_per_m, "
                            "floor, symmetric, contrast); its kind and seed come from the world "
                            "reference (+textured) and the draw")
        if self.sensors.camera.panoramic:
            raise SpecError("sensors.camera.kind", "is chosen by the world reference "
                            "(+panoramic), not the family")
        p, a, r = self.pillars, self.arena, self.route
        w, h = a.width[0], a.height[0]  # the smallest arena must hold the most pillars
        free_w, free_h = w - 2 * p.margin, h - 2 * p.margin
        if free_w < 0 or free_h < 0:
            raise SpecError("pillars.margin", f"= {p.margin} leaves no room in a {w} x {h} m arena")
        # Random placement reliably fills two thirds of what a square grid at min_spacing holds
        # (random sequential packing jams near 0.55 of the area, the square grid covers 0.79).
        grid = (math.floor(free_w / p.min_spacing) + 1) * (math.floor(free_h / p.min_spacing) + 1)
        if p.count[1] > grid * 2 // 3:
            raise SpecError("pillars.count", f"= {list(p.count)}: at most {grid * 2 // 3} pillars fit "
                            f"{p.min_spacing} m apart and {p.margin} m from the walls in the "
                            f"smallest arena ({w} x {h} m)")
        if 2 * r.margin >= min(w, h) - 1.0:
            raise SpecError("route.margin", f"= {r.margin} leaves no room in a {w} x {h} m arena")
        if self.clutter.count[1] > 0 and r.kind != "random_tour":
            raise SpecError("clutter.count", 'above 0 needs route.kind = "random_tour" (only random '
                            "tours steer around clutter)")
        if r.kind != "loops" and (set(self.kidnap.kinds) != {"none"} or self.kidnap.report > 0):
            raise SpecError("kidnap.kinds", 'other than "none" need route.kind = "loops"')
        if r.kind == "loops" and r.steps[1] > MAX_LOOP_STEPS:
            raise SpecError("route.steps", f"= {list(r.steps)}: a loops route draws at most "
                            f"{MAX_LOOP_STEPS} steps (a random_tour takes up to {MAX_STEPS})")
        if r.speed > RobotSpec.max_speed:
            raise SpecError("route.speed", f"must be <= the robot's max_speed {RobotSpec.max_speed}")

    def draw(self, split: str, world: int, appearance: str = "plain",
             camera: str = "forward") -> ScenarioSpec:
        """The scenario of world ``world`` (an integer >= 0) of split ``split`` (tune or test),
        with ``appearance`` (plain or textured) and ``camera`` (forward or panoramic).

        The axes change only how the world looks and what the camera sees: the world is drawn
        first, as a plain world with a forward camera, and the axes are applied to it, so one
        world index has the same geometry, route, odometry noise and kidnaps under every
        appearance and camera. A textured world's texture seed comes from a child stream of the
        world's seed of its own, which no plain draw uses.
        """
        _check_axes(appearance, camera)
        if split not in SPLITS:
            raise ValueError(f"split must be one of {', '.join(SPLITS)}, got {split!r}")
        if isinstance(world, bool) or not isinstance(world, (int, np.integer)) or world < 0:
            raise ValueError(f"world must be an integer >= 0, got {world!r}")
        spec = _draw_plain(self, split, int(world))
        if (appearance, camera) == ("plain", "forward"):
            return spec
        fid = int.from_bytes(hashlib.sha256(self.name.encode()).digest()[:8], "little")
        # The world's children: 0 the kidnap kind, 1..DRAW_ATTEMPTS the draws, then whether it is
        # the report's kidnap (see _draw_plain), then the texture seed: each stream used once.
        texture_ss = np.random.SeedSequence([fid, SPLITS[split], int(world)]).spawn(
            DRAW_ATTEMPTS + 3)[-1]
        seed = int(texture_ss.generate_state(1, np.uint64)[0] >> np.uint64(1))
        name = "-".join([spec.name, *(a for a in (appearance, camera) if a not in ("plain", "forward"))])
        about = f"{self.description} [{world_ref(self.name, split, int(world), appearance, camera)}]"
        return replace(_with_axes(self, spec, appearance, camera, seed), name=name, description=about)

    def _draw_plain(self, split: str, world: int) -> ScenarioSpec:
        fid = int.from_bytes(hashlib.sha256(self.name.encode()).digest()[:8], "little")
        from scenarios.family_draw import (  # the drawing, kept apart from the schema
            RouteError,
            draw_spec,
        )

        name = f"{self.name}-{split}-{int(world)}"
        about = f"{self.description} [{world_ref(self.name, split, int(world))}]"
        # The kidnap kind comes from a stream of its own, so a draw that boxes its route in (rare)
        # and starts again from the next child stream keeps the world's kind; whether it is the
        # report's kidnap comes from the last child, so the others are those of a family without.
        kind_ss, *attempts, report_ss = np.random.SeedSequence(
            [fid, SPLITS[split], int(world)]).spawn(DRAW_ATTEMPTS + 2)
        kinds = self.kidnap.kinds
        kind = kinds[int(np.random.default_rng(kind_ss).integers(len(kinds)))]
        if self.kidnap.report > 0 and np.random.default_rng(report_ss).random() < self.kidnap.report:
            kind = "report"
        # A draw whose robot could not drive its route (scenarios.drivable) is drawn again too.
        from scenarios.drivable import route_problems

        for ss in attempts:
            try:
                spec = draw_spec(self, np.random.default_rng(ss), name, about, kind)
            except RouteError:
                continue
            if not route_problems(spec, self.route.clearance):
                return spec
        raise ValueError(f"family {self.name}: world {world} of {split}: no drivable route found "
                         f"in {DRAW_ATTEMPTS} draws; lower route.clearance or pillars.count")


@lru_cache(maxsize=512)
def _draw_plain(fam: Family, split: str, world: int) -> ScenarioSpec:
    """The plain, forward-camera draw of a world, remembered (a draw is a pure function of its
    arguments, and a ``ratinabox`` route takes seconds)."""
    return fam._draw_plain(split, world)


def _with_axes(fam: Family, spec: ScenarioSpec, appearance: str, camera: str,
               texture_seed: int) -> ScenarioSpec:
    """``spec`` (a plain world with the family's camera) under ``appearance`` and ``camera``."""
    world, sensors = spec.world, spec.sensors
    if appearance == "textured":
        mirrored = fam.walls.mirror or fam.pillars.mirror or fam.appearance.symmetric
        world = replace(world, appearance=replace(fam.appearance, kind="textured",
                                                  seed=texture_seed, symmetric=mirrored))
    if camera == "panoramic":
        cam = sensors.camera
        sensors = replace(sensors, camera=CameraSpec(
            enabled=cam.enabled, mount_height=cam.mount_height, far=cam.far, kind="panoramic"))
    return replace(spec, world=world, sensors=sensors)


def _families_dir() -> Path:
    return Path(str(resources.files("scenarios") / "specs" / "families"))


def list_families() -> list[str]:
    """Names of the shipped families (sorted)."""
    return sorted(p.stem for p in _families_dir().glob("*.toml"))


def parse_family(data: dict) -> Family:
    """Build a :class:`Family` from plain data (a TOML document)."""
    return _build(Family, data, "")


def load_family(name_or_path: str | Path) -> Family:
    """Load a shipped family by name or one from a ``.toml`` path; a bad one raises ValueError."""
    text = str(name_or_path)
    path = Path(text)
    if not (text.endswith(".toml") or path.is_file()):
        path = _families_dir() / f"{text}.toml"
        if not path.is_file():
            raise ValueError(f"unknown family {text!r}; known: {', '.join(list_families())}")
    elif not path.is_file():
        raise ValueError(f"family file {text!r} does not exist")
    try:
        return parse_family(load_toml(path))
    except ValueError as exc:
        raise ValueError(f"family {text}: {exc}") from None
