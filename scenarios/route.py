"""The route of a scenario: trajectory segments and kidnap events, and the steps a route takes.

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

Checks against the world and the robot (points inside the arena, speeds within the robot's) are
made by :class:`scenarios.spec.ScenarioSpec`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scenarios.validation import MAX_ARENA_M, MAX_STEPS, MIN_SPEED, SpecError, _choice, _number

__all__ = [
    "Forward",
    "Turn",
    "Waypoints",
    "RandomTour",
    "Segment",
    "KidnapEvent",
    "route_step_bounds",
]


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
        _number(self, "speed", lo=MIN_SPEED)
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
