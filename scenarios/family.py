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

import numpy as np

from ratslam2.core.config import load_toml
from ratslam2.core.paths import safe_name
from scenarios.appearance import Appearance
from scenarios.drivable import route_problems
from scenarios.family_dists import (
    ArenaDist,
    ClutterDist,
    KidnapDist,
    PillarsDist,
    RobotDist,
    RouteDist,
    WallsDist,
)
from scenarios.family_draw import RouteError, draw_spec
from scenarios.spec import CameraSpec, OdometrySpec, RobotSpec, ScenarioSpec, SensorsSpec
from scenarios.spec_build import build
from scenarios.validation import MAX_STEPS, SpecError
from scenarios.world_ref import WorldRef, _check_axes, parse_world_ref, world_ref

__all__ = ["Family", "WorldRef", "list_families", "load_family", "world_ref", "parse_world_ref",
           "SPLITS"]

#: Split name -> the code mixed into the draw's seed.
SPLITS: dict[str, int] = {"tune": 0, "test": 1}
DRAW_ATTEMPTS = 20  # draws of one world before giving up (each from its own child stream)
#: Most steps of a ``loops`` route: its planner checks each new leg against every place so far,
#: so drawing grows with the square of the length (10,000 steps draw in about 2 s, the spec's
#: own limit of 100,000 in minutes).
MAX_LOOP_STEPS = 10_000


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
    return build(Family, data, "")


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
