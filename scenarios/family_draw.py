"""Drawing one :class:`~scenarios.spec.ScenarioSpec` from a :class:`~scenarios.family.Family`.

Every choice takes the one generator handed in (seeded from family, split and world by
:meth:`Family.draw`), in a fixed order: arena, walls, pillars, clutter count, robot mode, route,
kidnaps. Numbers are rounded to millimetres (and 0.001 of a colour channel) so a spec written to
TOML reads back identical.
"""

from __future__ import annotations

import math

import numpy as np

from scenarios.family_dists import REPORT_LEG_M, REPORT_TURN_STEPS, STEPS_PER_LENGTH
from scenarios.route import Forward, KidnapEvent, RandomTour, Turn, Waypoints, route_step_bounds
from scenarios.spec import Clutter, Landmark, RobotSpec, ScenarioSpec, StartPose, WorldSpec
from scenarios.world import segment_clearance

__all__ = ["draw_spec"]

_TRIES = 300
COVERAGE_CANDIDATES = 4  # a new route place is the farthest from the known ones of this many


def _r(v: float, nd: int = 3) -> float:
    return float(round(float(v), nd))


def _colors(rng: np.random.Generator, palette, n: int, alike: float) -> list[tuple]:
    """``n`` colours from ``palette``: fresh ones without repeats while the palette lasts, or (with
    chance ``alike``) a copy of one drawn before."""
    out: list[tuple] = []
    fresh = list(rng.permutation(len(palette)))
    for i in range(n):
        copy = i > 0 and rng.random() < alike
        if copy or not fresh:
            out.append(out[int(rng.integers(len(out)))] if out else palette[fresh.pop()])
        else:
            out.append(palette[fresh.pop()])
    return [tuple(_r(c) for c in col) for col in out]


def _place_pillars(p, rng, n: int, w: float, h: float) -> list | None:
    pts: list[tuple[float, float]] = []

    def free(x: float, y: float) -> bool:
        return all(math.hypot(x - a, y - b) >= p.min_spacing for a, b in pts)

    while len(pts) < n:
        for _ in range(_TRIES):
            x, y = (_r(v) for v in rng.uniform([p.margin, p.margin], [w - p.margin, h - p.margin]))
            pair = p.mirror and len(pts) + 1 < n
            mx, my = _r(w - x), _r(h - y)
            if free(x, y) and (not pair or (free(mx, my) and math.hypot(x - mx, y - my) >= p.min_spacing)):
                pts.append((x, y))
                if pair:
                    pts.append((mx, my))
                break
        else:
            return None
    return pts


class RouteError(ValueError):
    """Raised when a draw boxes its route in; :meth:`Family.draw` retries on the next stream."""


def _pillars(fam, rng, w: float, h: float) -> list[Landmark]:
    p = fam.pillars
    n = int(rng.integers(p.count[0], p.count[1] + 1))
    for _restart in range(50):  # random sequential placement; start again when it jams
        pts = _place_pillars(p, rng, n, w, h)
        if pts is not None:
            break
    else:
        raise ValueError(f"family {fam.name}: pillars.count: could not place {n} pillars "
                         f"{p.min_spacing} m apart in a {w} x {h} m arena")
    colors = _colors(rng, p.palette, n, p.repeat)
    if p.mirror:  # a mirrored pair shares its colour: one view, two places
        colors = [colors[i - 1] if i % 2 else colors[i] for i in range(n)]
    return [Landmark(id=i, x=x, y=y, color=c, radius=p.radius, height=p.height)
            for i, ((x, y), c) in enumerate(zip(pts, colors))]


class _Planner:
    """Random places in the arena and clear straight legs between them."""

    def __init__(self, fam, rng, w: float, h: float, landmarks) -> None:
        self.r, self.rng = fam.route, rng
        self.lo = np.array([self.r.margin, self.r.margin])
        self.hi = np.array([w - self.r.margin, h - self.r.margin])
        self.obstacles = np.array([(lm.x, lm.y, lm.radius) for lm in landmarks]).reshape(-1, 3)

    def clear(self, a, b, extra: float = 0.0) -> bool:
        need = self.r.clearance + extra
        return segment_clearance(np.asarray(a), np.asarray(b), self.obstacles) > need

    def landing(self, driven: np.ndarray):
        """A place with a clear leg from every point of ``driven`` (where a visited kidnap may put
        the robot); None if 60 draws fail."""
        for _ in range(60):
            p = self.place()
            if all(self.clear(q, p) for q in driven):
                return p
        return None

    def place(self, here=None, away_from=None, candidates: int = _TRIES):
        """A random clear place (a clear leg from ``here``, at least ``min_leg`` away); with
        ``away_from`` (points), the farthest from them of up to ``candidates`` clear ones."""
        best, score, found = None, -1.0, 0
        for _ in range(_TRIES):
            p = tuple(_r(v) for v in self.rng.uniform(self.lo, self.hi))
            if not self.clear(p, p):
                continue
            if here is not None and (math.dist(p, here) < self.r.min_leg or not self.clear(here, p)):
                continue
            if away_from is None:
                return p
            s = min(math.dist(p, q) for q in away_from)
            if s > score:
                best, score = p, s
            found += 1
            if found >= candidates:
                break
        if best is None and here is None:
            raise RouteError("route: found no clear place")
        return best

    def tour(self, start, length: float, known: list) -> list:
        """Places from ``start`` whose legs add up to ``length`` m; with chance ``revisit`` the next
        is one of ``known`` (not the last two), so the tour comes back to earlier ground, else the
        new place farthest from the known ones of :data:`COVERAGE_CANDIDATES`, so it spreads."""
        pts, here, total = [], start, 0.0
        while total < length:
            nxt = None
            old = [q for q in known[:-2] if math.dist(q, here) >= self.r.min_leg and self.clear(here, q)]
            if old and self.rng.random() < self.r.revisit:
                nxt = old[int(self.rng.integers(len(old)))]
            else:  # a new place, the best for coverage of a few
                nxt = self.place(here, away_from=known, candidates=COVERAGE_CANDIDATES)
            if nxt is None:  # boxed in by pillars: go back to a known place, or give up
                back = [q for q in known if q != here and self.clear(here, q)]
                if not back:
                    raise RouteError("route: found no clear leg")
                nxt = back[int(self.rng.integers(len(back)))]
            pts.append(nxt)
            known.append(nxt)
            total += math.dist(here, nxt)
            here = nxt
        return pts


def _samples(start, segments, spacing: float = 0.25) -> np.ndarray:
    """Points every ``spacing`` m along the straight legs from ``start`` through every segment's
    points (where the robot drives, near enough), shape ``(k, 2)``."""
    pts = [start] + [p for seg in segments for p in seg.points]
    out = [np.asarray(start, dtype=float)]
    for a, b in zip(pts[:-1], pts[1:]):
        n = max(1, int(math.dist(a, b) / spacing))
        out.extend(np.linspace(a, b, n + 1)[1:])
    return np.asarray(out)


def _loops(fam, rng, plan: _Planner, start, steps: int, kind: str):
    """Waypoint segments of a ``loops`` route, cut by the kidnaps of ``kind``."""
    r, dt = fam.route, fam.robot.dt

    length = steps * r.speed * dt * STEPS_PER_LENGTH
    kidnaps = {"none": [], "visited": ["visited"], "unvisited": ["unvisited"],
               "double": [str(k) for k in rng.permutation(["visited", "unvisited"])]}[kind]
    cuts = sorted(float(c) for c in rng.uniform(*fam.kidnap.at, size=len(kidnaps)))
    if len(cuts) == 2 and cuts[1] - cuts[0] < 0.2:  # leave a stretch of route between the two
        mid = (cuts[0] + cuts[1]) / 2
        cuts = [mid - 0.1, mid + 0.1]
    bounds = [0.0, *cuts, 1.0]
    segments, events, known, here = [], [], [start], start
    for k in range(len(bounds) - 1):
        part = length * (bounds[k + 1] - bounds[k])
        before = set(known)
        if k > 0:
            lo, _ = route_step_bounds(segments, start, dt)
            driven = _samples(start, segments)
            if kidnaps[k - 1] == "visited":
                # The robot lands at a random earlier step, anywhere on the route so far (0.8 of
                # its fewest steps, so the step is surely driven). It heads for a place clear of
                # every point of that route; the segment's via points take it round a pillar
                # where its true landing pose makes that needed.
                step_hi = max(6, int(0.8 * lo))
                here = plan.landing(driven) or plan.place()
                events.append(KidnapEvent(after_segment=k - 1, to="visited",
                                          visited_step=int(rng.integers(5, step_hi))))
                pts = [here] + plan.tour(here, part, known)
            else:
                target = plan.place(away_from=[tuple(q) for q in driven])
                events.append(KidnapEvent(after_segment=k - 1, to="pose", x=target[0], y=target[1],
                                          theta_deg=_r(rng.uniform(-180, 180), 1)))
                pts = plan.tour(target, part, known)
                if not before.intersection(pts):  # come back to ground seen before the kidnap
                    back = [q for q in before if plan.clear(pts[-1], q)
                            and math.dist(q, pts[-1]) >= r.min_leg]
                    if back:
                        pts.append(back[int(rng.integers(len(back)))])
        else:
            pts = plan.tour(here, part, known)
        # After a kidnap the robot starts where the plan cannot know: let it go round pillars.
        segments.append(Waypoints(points=tuple(pts), speed=r.speed, tolerance=r.tolerance,
                                  via_clearance=r.clearance if k > 0 else None))
        here = pts[-1]
    return segments, events


def _rat_route(fam, rng, plan: _Planner, start, steps: int) -> Waypoints:
    """A ``ratinabox`` route: one waypoints segment along a RatInABox path from ``start``."""
    from scenarios.rat_route import rat_waypoints

    r = fam.route
    length = steps * r.speed * fam.robot.dt * STEPS_PER_LENGTH
    try:
        pts = rat_waypoints(tuple(plan.lo), tuple(plan.hi), plan.obstacles, r.clearance, start,
                            length, r.spacing, r.rat_scale, rng)
    except ValueError as exc:  # the rat was boxed in: draw the world again
        raise RouteError(str(exc)) from None
    legs = zip([start] + pts[:-1], pts)
    if any(not plan.clear(a, b, extra=-r.clearance / 2) for a, b in legs):
        raise RouteError("route: a leg of the rat's path cuts within half the clearance of a pillar")
    return Waypoints(points=tuple(pts), speed=r.speed, tolerance=r.tolerance)


def _report(fam, rng, plan: _Planner, start, steps: int):
    """The report's kidnap (see :mod:`scenarios.family`): a short leg from ``start``, a turn of
    90 degrees on the spot, a kidnap back to the start pose, then the leg again and a looping
    tour of the rest of the route. Returns the segments, the events and the start heading (deg)."""

    r, dt = fam.route, fam.robot.dt
    for _ in range(_TRIES):
        length = float(rng.uniform(*REPORT_LEG_M))
        heading = _r(rng.uniform(-180, 180), 1)
        end = (_r(start[0] + length * math.cos(math.radians(heading))),
               _r(start[1] + length * math.sin(math.radians(heading))))
        inside = bool(np.all(np.asarray(end) >= plan.lo) and np.all(np.asarray(end) <= plan.hi))
        if inside and plan.clear(start, end):
            break
    else:
        raise RouteError("route: found no clear first leg for the report's kidnap")
    leg_steps = max(1, round(length / (r.speed * dt)))
    turn = float(rng.choice([-90.0, 90.0]))
    rest = steps * r.speed * dt * STEPS_PER_LENGTH - length
    known = [start, end]
    pts = [end] + plan.tour(end, rest, known)
    segments = [Forward(steps=leg_steps, distance=_r(leg_steps * r.speed * dt)),
                Turn(steps=REPORT_TURN_STEPS, angle_deg=turn),
                Waypoints(points=tuple(pts), speed=r.speed, tolerance=r.tolerance,
                          via_clearance=r.clearance)]
    return segments, [KidnapEvent(after_segment=1, to="start")], heading


def draw_spec(fam, rng: np.random.Generator, name: str, description: str,
              kind: str) -> ScenarioSpec:
    """One scenario of ``fam`` (see :mod:`scenarios.family`) with kidnaps of ``kind`` (one of
    ``scenarios.family.KIDNAP_KINDS``, or ``"report"``), every choice from ``rng``."""
    a, wd = fam.arena, fam.walls
    w, h = _r(rng.uniform(*a.width)), _r(rng.uniform(*a.height))
    if wd.mirror:
        s, e = _colors(rng, wd.palette, 2, wd.alike)
        walls = [s, e, s, e]
    else:
        walls = _colors(rng, wd.palette, 4, wd.alike)
    panels = int(rng.integers(wd.panels[0], wd.panels[1] + 1))
    landmarks = _pillars(fam, rng, w, h)
    c = fam.clutter
    clutter = Clutter(int(rng.integers(c.count[0], c.count[1] + 1)), c.min_size, c.max_size,
                      c.height, c.clearance)
    mode = fam.robot.modes[int(rng.integers(len(fam.robot.modes)))]
    robot_kw = dict(mode=mode, dt=fam.robot.dt, physics_hz=fam.robot.physics_hz)
    world = WorldSpec(width=w, height=h, wall_height=a.wall_height, wall_colors=tuple(walls),
                      wall_panels=panels, landmarks=tuple(landmarks), clutter=clutter)
    r = fam.route
    plan = _Planner(fam, rng, w, h, landmarks)
    start = plan.place()
    if r.kind == "ratinabox":  # outside the polygon RatInABox keeps round each pillar
        from scenarios.rat_route import PILLAR_SIDES

        reach = (fam.pillars.radius + r.clearance) / math.cos(math.pi / PILLAR_SIDES)
        for _ in range(_TRIES):
            if plan.clear(start, start, extra=reach - fam.pillars.radius - r.clearance + 0.01):
                break
            start = plan.place()
        else:
            raise RouteError("route: found no start clear of the pillars' walls")
    steps = int(rng.integers(r.steps[0], r.steps[1] + 1))
    segments, events = [], []
    if r.kind == "ratinabox":
        segments = [_rat_route(fam, rng, plan, start, steps)]
        first = segments[0].points[0]
        heading = _r(math.degrees(math.atan2(first[1] - start[1], first[0] - start[0])), 1)
    elif r.kind == "random_tour":
        segments.append(RandomTour(steps=steps, speed=r.speed, margin=r.margin,
                                   clearance=r.clearance, tolerance=r.tolerance))
        heading = _r(rng.uniform(-180, 180), 1)
    elif kind == "report":
        segments, events, heading = _report(fam, rng, plan, start, steps)
    else:
        segments, events = _loops(fam, rng, plan, start, steps, kind)
        first = segments[0].points[0]
        heading = _r(math.degrees(math.atan2(first[1] - start[1], first[0] - start[0])), 1)
    return ScenarioSpec(
        name=name, description=description, world=world,
        robot=RobotSpec(**robot_kw, start=StartPose(start[0], start[1], heading)),
        sensors=fam.sensors, odometry=fam.odometry,
        trajectory=tuple(segments), events=tuple(events))


