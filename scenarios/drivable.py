"""Whether a drawn world's robot can drive its route: a geometric check, made when drawing, and
the via points that take the recorder's robot round a pillar.

:meth:`scenarios.family.Family.draw` calls :func:`route_problems` on every spec it draws and
draws again from the world's next child stream when it finds a problem (the world keeps its
kidnap kind), so no family hands out a world its robot cannot drive. The check needs no
simulator: segment-to-circle distances, about a millisecond a world.

What it checks, for a route of ``waypoints`` segments (the rest of a route with other segments
is not checked; neither is clutter, placed and steered around at recording time):

- every straight leg the route plans (from the start to the first point, between consecutive
  points, from a ``pose`` or ``start`` kidnap's landing to the next segment's first point)
  keeps ``clearance`` from every pillar;
- after a kidnap to a ``visited`` step, the robot lands where it was at that step, which the
  draw knows only roughly: from *every* point of the route it may have reached by then (every
  :data:`SAMPLE_SPACING` m along its legs, up to the path length it can drive in that many
  steps at the route's speed, with :data:`SPEED_SLACK` to spare), the leg to the next segment's first point must keep
  ``clearance``, or a via point of the grid :func:`via_grid` must have both legs clear
  (:func:`grid_via`). The recorder (``scenarios.controller.Controller._via``) tries random via points
  first and, when they all fail, takes :func:`grid_via`'s, so such a landing is always driven
  round the pillar. ``kidnap:test:1006`` and ``kidnap:tune:3`` stopped recording because the
  robot landed behind a pillar where 1-5 % of via points are clear, all 30 random ones missed,
  and it drove into the pillar for ``max_steps``.
"""

from __future__ import annotations

import math

import numpy as np

from scenarios.route import Waypoints
from scenarios.spec import ScenarioSpec
from scenarios.world import segment_clearance

__all__ = ["route_problems", "grid_via", "via_grid", "leg_clearances", "SAMPLE_SPACING", "VIA_GRID",
           "VIA_MARGIN", "GRID_FIRST_CLEARANCE"]

#: Spacing (m) of the points along the driven route where a visited kidnap may land.
SAMPLE_SPACING = 0.25
#: Spacing (m) of the grid of via points.
VIA_GRID = 0.25
#: Margin (m) of via points from the walls (that of the recorder's random ones).
VIA_MARGIN = 0.8
#: Clearance (m) the first leg to a grid via point keeps (or the robot's own, where less): the
#: robot may have landed closer to a pillar than the planned legs go (the Husky cuts corners),
#: and from there a leg that keeps the full clearance may lead nowhere. The Husky is 0.67 m wide.
GRID_FIRST_CLEARANCE = 0.4
#: Factor on the path length the robot can drive by a visited step (the Husky may overshoot
#: its commanded speed a little), plus 0.5 m.
SPEED_SLACK = 1.2


def _samples(points: list[tuple[float, float]]) -> tuple[np.ndarray, np.ndarray]:
    """Points every :data:`SAMPLE_SPACING` m along the straight legs through ``points`` and the
    path length (m) to each."""
    out, along = [np.asarray(points[0], dtype=float)], [0.0]
    for a, b in zip(points[:-1], points[1:]):
        n = max(1, int(math.dist(a, b) / SAMPLE_SPACING))
        out.extend(np.linspace(a, b, n + 1)[1:])
        along.extend(along[-1] + math.dist(a, b) * np.arange(1, n + 1) / n)
    return np.asarray(out).reshape(-1, 2), np.asarray(along)


def leg_clearances(origins: np.ndarray, goals: np.ndarray, obstacles: np.ndarray) -> np.ndarray:
    """Clearance (m) of every straight leg from ``origins`` (k, 2) to ``goals`` (m, 2), shape
    (k, m): the smallest distance from the leg to any obstacle circle's surface (``obstacles``
    (j, 3): x, y, radius); inf without obstacles."""
    origins, goals = np.asarray(origins, float).reshape(-1, 2), np.asarray(goals, float).reshape(-1, 2)
    if len(obstacles) == 0:
        return np.full((len(origins), len(goals)), math.inf)
    a = origins[:, None, None, :]
    d = goals[None, :, None, :] - a
    rel = obstacles[None, None, :, :2] - a
    denom = np.sum(d * d, axis=-1)
    u = np.sum(rel * d, axis=-1) / np.where(denom > 0, denom, 1.0)
    closest = a + np.clip(np.where(denom > 0, u, 0.0), 0.0, 1.0)[..., None] * d
    dist = np.linalg.norm(obstacles[None, None, :, :2] - closest, axis=-1) - obstacles[None, None, :, 2]
    return dist.min(axis=-1)


def via_grid(width: float, height: float) -> np.ndarray:
    """The candidate via points ``(n, 2)``: every :data:`VIA_GRID` m, :data:`VIA_MARGIN` m from
    the walls."""
    xs = np.arange(VIA_MARGIN, width - VIA_MARGIN + 1e-9, VIA_GRID)
    ys = np.arange(VIA_MARGIN, height - VIA_MARGIN + 1e-9, VIA_GRID)
    return np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)


def _firsts(origins: np.ndarray, obstacles: np.ndarray, need: float) -> np.ndarray:
    """What the first leg to a grid via point must clear: :data:`GRID_FIRST_CLEARANCE` (at most
    ``need``), or less where the origin itself is closer to an obstacle."""
    first = min(need, GRID_FIRST_CLEARANCE)
    if len(obstacles) == 0:
        return np.full(len(origins), float(first))
    own = np.linalg.norm(origins[:, None, :] - obstacles[None, :, :2], axis=-1) - obstacles[None, :, 2]
    return np.minimum(first, own.min(axis=1) - 1e-6)


def grid_via(here, goal, obstacles: np.ndarray, need: float, width: float,
             height: float) -> np.ndarray | None:
    """The via point of :func:`via_grid` with the shortest path ``here -> via -> goal`` whose
    second leg keeps ``need`` m from every obstacle and whose first keeps
    :data:`GRID_FIRST_CLEARANCE` (or the clearance of ``here`` itself, if that is less); None
    when no grid point does."""
    vias = via_grid(width, height)
    here = np.asarray(here, dtype=float).reshape(1, 2)
    first = _firsts(here, obstacles, need)[0]
    ok = (leg_clearances(here, vias, obstacles)[0] > first) & (
        leg_clearances(vias, np.asarray(goal, float), obstacles)[:, 0] > need)
    if not ok.any():
        return None
    vias = vias[ok]
    length = np.linalg.norm(vias - here, axis=1) + np.linalg.norm(vias - np.asarray(goal, float), axis=1)
    return vias[int(np.argmin(length))]


def _unreachable(origins: np.ndarray, goal, obstacles: np.ndarray, need: float, width: float,
                 height: float) -> np.ndarray:
    """Boolean mask of the ``origins`` from which neither the straight leg to ``goal`` nor any
    :func:`grid_via` keeps ``need``."""
    goal = np.asarray(goal, dtype=float)
    blocked = leg_clearances(origins, goal, obstacles)[:, 0] <= need
    if not blocked.any():
        return blocked
    vias = via_grid(width, height)
    vias = vias[leg_clearances(vias, goal, obstacles)[:, 0] > need]
    out = blocked.copy()
    if len(vias):
        idx = np.flatnonzero(blocked)
        firsts = _firsts(origins[idx], obstacles, need)
        reach = leg_clearances(origins[idx], vias, obstacles) > firsts[:, None]
        out[idx] = ~reach.any(axis=1)
    return out


def route_problems(spec: ScenarioSpec, clearance: float) -> list[str]:
    """What keeps the robot of ``spec`` from driving its route (empty when nothing does).

    Parameters
    ----------
    spec : ScenarioSpec
        A drawn world (any spec: segments other than ``waypoints`` end the check).
    clearance : float
        Clearance (m) every leg must keep from every pillar's surface (a family's
        ``route.clearance``).

    Returns
    -------
    list of str
        One line per leg that comes closer, naming the segment, the leg and its clearance.
    """
    obstacles = np.array([(lm.x, lm.y, lm.radius) for lm in spec.world.landmarks],
                         dtype=float).reshape(-1, 3)
    w, h = spec.world.width, spec.world.height
    kidnaps = {e.after_segment + 1: e for e in spec.events if e.after_segment is not None}
    problems: list[str] = []
    start = (spec.robot.start.x, spec.robot.start.y)
    driven: list[list[tuple[float, float]]] = [[start]]  # polylines, one per stretch between kidnaps
    for k, seg in enumerate(spec.trajectory):
        if not isinstance(seg, Waypoints):
            return problems  # the rest of the route is not known at drawing time
        pts = [tuple(map(float, p)) for p in seg.points]
        event = kidnaps.get(k)
        legs = list(zip(pts[:-1], pts[1:]))
        if event is not None and event.to == "visited":
            parts, offset = [], 0.0
            for line in driven:  # path length runs on over kidnaps (a jump adds none)
                pts_, along = _samples(line)
                parts.append((pts_, along + offset))
                offset += along[-1]
            origins = np.concatenate([q for q, _ in parts])
            along = np.concatenate([d for _, d in parts])
            reach = SPEED_SLACK * event.visited_step * seg.speed * spec.robot.dt + 0.5
            origins = origins[along <= reach]
            stuck = _unreachable(origins, pts[0], obstacles, clearance, w, h)
            if stuck.any():
                at = tuple(round(float(v), 3) for v in origins[int(np.flatnonzero(stuck)[0])])
                problems.append(
                    f"segment {k}: after the visited kidnap, from {at} (driven before) neither the "
                    f"leg to {pts[0]} nor any via point keeps {clearance} m from the pillars")
            driven.append(list(pts))
        else:
            if event is not None:
                land = start if event.to == "start" else (float(event.x), float(event.y))
                driven.append([land])
            legs.insert(0, (driven[-1][-1], pts[0]))
            driven[-1] = driven[-1] + pts
        for a, b in legs:
            c = segment_clearance(np.asarray(a), np.asarray(b), obstacles)
            if c <= clearance:
                problems.append(f"segment {k}: the leg {a} -> {b} passes {c:.3f} m from a pillar "
                                f"(needs > {clearance} m)")
    return problems
