"""The world part of a scenario spec (``[world]``): the walled arena, its pillars and clutter.

Frozen dataclasses, each validated in its constructor; a bad field raises
:class:`scenarios.validation.SpecError` naming it. :class:`scenarios.spec.ScenarioSpec` nests
:class:`WorldSpec`; coordinates are those of :mod:`scenarios.spec`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from scenarios.appearance import Appearance
from scenarios.validation import (
    MAX_ARENA_M,
    MAX_CLUTTER,
    MAX_LANDMARKS,
    MAX_WALL_PANELS,
    Color,
    SpecError,
    _color,
    _number,
    _rgb,
)

__all__ = ["Clutter", "Landmark", "WorldSpec"]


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
    different places and directions differ. ``appearance`` (:mod:`scenarios.appearance`) keeps
    these flat colours (``plain``, the default) or textures walls, pillars and floor.
    """

    width: float = 10.0
    height: float = 10.0
    wall_height: float = 1.5
    wall_colors: tuple[Color, Color, Color, Color] = _DEFAULT_WALLS
    wall_panels: int = 5
    landmarks: tuple[Landmark, ...] = ()
    clutter: Clutter = field(default_factory=Clutter)
    appearance: Appearance = field(default_factory=Appearance)

    def __post_init__(self) -> None:
        if not isinstance(self.appearance, Appearance):
            raise SpecError("appearance", "must be an [appearance] table")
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
