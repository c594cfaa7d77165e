"""The distributions a scenario family draws from: one frozen dataclass a part of the world.

Each holds ranges (``[min, max]``; a scalar means ``[v, v]``) and choices, validated against the
spec's own limits (:mod:`scenarios.validation`) so an oversized family fails before anything is
drawn; :class:`scenarios.family.Family` nests them and :mod:`scenarios.family_draw` draws from
them. The constants below are the drawing's own (see :mod:`scenarios.family`'s docstring).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from scenarios.spec import Clutter, RobotSpec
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

__all__ = ["ArenaDist", "ClutterDist", "KidnapDist", "PillarsDist", "RobotDist", "RouteDist",
           "WallsDist", "KIDNAP_KINDS", "ROUTE_KINDS", "REPORT_LEG_M", "REPORT_TURN_STEPS",
           "STEPS_PER_LENGTH"]

KIDNAP_KINDS = ("none", "visited", "unvisited", "double")
ROUTE_KINDS = ("loops", "random_tour", "ratinabox")
REPORT_LEG_M = (2.0, 3.0)  # the report kidnap's first leg (m); the report drives 2.5 m
REPORT_TURN_STEPS = 15  # the report turns 90 degrees in 15 steps of 6 degrees
STEPS_PER_LENGTH = 0.7  # share of a loops route's steps spent driving (the rest turning)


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

