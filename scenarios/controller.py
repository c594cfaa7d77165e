"""The scripted driver: scripted segments to ``(v, w)`` commands from the true pose.

The :class:`Controller` drives as a remote operator would: feed-forward plus feedback for
forward/turn segments, turn-then-drive for waypoints, coverage-seeking random waypoints (with via
points around obstacles, :func:`scenarios.drivable.grid_via`) for tours. It drives either robot
of :mod:`scenarios.robot`; the recorder (:mod:`scenarios.record`) asks it for one command a step.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator

import numpy as np

from ratslam2.core.angles import angle_diff
from ratslam2.core.interface import Odometry, Pose2
from scenarios.drivable import grid_via
from scenarios.route import Forward, RandomTour, Turn, Waypoints
from scenarios.spec import RobotSpec
from scenarios.world import World, segment_clearance

__all__ = ["Controller", "TOUR_BACKUP_STEPS", "TOUR_STUCK_STEPS"]

_TURN_IN_PLACE = 0.35  # rad: heading errors above this are turned on the spot before driving
K_HEADING_PHYSICS = 1.2  # rad/s per rad of heading error: the Husky coasts, a higher gain overshoots
TOUR_CANDIDATES = 8  # random-tour waypoint draws per choice
TOUR_MEMORY = 4  # a new random-tour waypoint keeps away from this many previous ones
TOUR_VIA_TRIES = 30  # random via points tried when a waypoint's straight leg is blocked
TOUR_STUCK_STEPS = 40  # a random-tour leg that gets no closer in this many steps is given up ...
TOUR_BACKUP_STEPS = 8  # ... after backing off for this many steps at 0.3 m/s


class Controller:
    """Turns scripted segments into ``(v, w)`` commands from the true pose.

    ``next_command(pose)`` returns the command for the coming step, or None when the script ended.
    :meth:`rebase` re-anchors relative segments after a kidnapping so the script continues
    from the new pose instead of driving back.
    """

    def __init__(self, segments, robot: RobotSpec, world: World, rng: np.random.Generator,
                 exact: bool) -> None:
        self.segments = list(segments)
        self.spec = robot
        self.world = world
        self.rng = rng
        self.dt = robot.dt
        self.v_max = robot.max_speed
        self.w_max = math.radians(robot.max_turn_rate_deg)
        # Kinematic bodies follow commands exactly, so a dead-beat gain (1/dt) lands on target;
        # the Husky has inertia, so a softer gain avoids overshoot and oscillation.
        self.exact = exact
        self.k_heading = 1.0 / self.dt if exact else K_HEADING_PHYSICS
        # Feedback on the tracking error of scripted segments (none needed when exact).
        self.k_feedback = 0.0 if exact else 2.0
        # Slow down near a waypoint (1/s): the Husky needs room to stop.
        self.k_approach = 1.0 / self.dt if exact else 1.0
        self._pose: Pose2 | None = None
        self._anchor: Pose2 | None = None
        #: Called with a segment's index before its first step; may return a new pose (kidnap).
        self.before_segment: Callable[[int], Pose2 | None] | None = None
        self._iter: Iterator[tuple[float, float]] = self._commands()

    def rebase(self, old: Pose2, new: Pose2) -> None:
        if self._anchor is not None:
            rel = self._anchor.between(old)  # old = anchor ⊕ rel  ⇒  anchor' = new ⊕ rel⁻¹
            c, s = math.cos(rel.dtheta), math.sin(rel.dtheta)
            inv = Odometry(-(c * rel.dx + s * rel.dy), -(-s * rel.dx + c * rel.dy), -rel.dtheta)
            self._anchor = new.compose(inv)

    def next_command(self, pose: Pose2) -> tuple[float, float] | None:
        """The ``(v, w)`` command for the step starting at ``pose``; None once the script is done."""
        self._pose = pose
        try:
            return next(self._iter)
        except StopIteration:
            return None

    # A generator over the whole script: it reads the current pose from ``self._pose`` (set by
    # next_command) and yields one command per step.
    def _commands(self) -> Iterator[tuple[float, float]]:
        for index, seg in enumerate(self.segments):
            if self.before_segment is not None:
                moved = self.before_segment(index)  # a kidnap between segments returns the new pose
                if moved is not None:
                    self._pose = moved
            if isinstance(seg, (Forward, Turn)):
                self._anchor = self._pose
                for k in range(1, seg.steps + 1):
                    yield self._relative(seg, k)
                self._anchor = None
            elif isinstance(seg, Waypoints):
                for _lap in range(seg.laps):
                    for pt in seg.points:
                        goal = np.array(pt)
                        if seg.via_clearance is not None:
                            via = self._via(goal, seg.via_clearance)
                            if via is not None:
                                yield from self._reach(via, seg.speed, seg.tolerance, seg.max_steps)
                        yield from self._reach(goal, seg.speed, seg.tolerance, seg.max_steps)
            elif isinstance(seg, RandomTour):
                yield from self._random_tour(seg)

    def _relative(self, seg, k: int) -> tuple[float, float]:
        """Command for step ``k`` of a forward/turn segment: the segment's own per-step motion
        (feed-forward) plus feedback on the error from where step ``k - 1`` should have ended."""
        n = seg.steps
        if isinstance(seg, Forward):
            per_step = Odometry(seg.distance / n, 0.0, 0.0)
            planned = Odometry(seg.distance * (k - 1) / n, 0.0, 0.0)
        else:
            per_step = Odometry(0.0, 0.0, math.radians(seg.angle_deg) / n)
            planned = Odometry(0.0, 0.0, math.radians(seg.angle_deg) * (k - 1) / n)
        e = self._pose.between(self._anchor.compose(planned))
        w = per_step.dtheta / self.dt + self.k_feedback * e.dtheta
        if isinstance(seg, Forward):
            v = per_step.dx / self.dt + self.k_feedback * e.dx
            w += self.k_feedback * math.atan2(e.dy, max(abs(per_step.dx), 0.05))  # back onto the line
        else:
            v = 0.0  # turn on the spot: a Husky still coasting from a drive just stops
        return float(np.clip(v, -self.v_max, self.v_max)), float(np.clip(w, -self.w_max, self.w_max))

    def _go_to(self, goal: np.ndarray, speed: float) -> tuple[float, float]:
        pose = self._pose
        dx, dy = goal[0] - pose.x, goal[1] - pose.y
        rho = math.hypot(dx, dy)
        alpha = angle_diff(math.atan2(dy, dx), pose.theta)
        w = float(np.clip(self.k_heading * alpha, -self.w_max, self.w_max))
        if abs(alpha) > _TURN_IN_PLACE:
            return 0.0, w
        return min(speed, self.k_approach * rho) * math.cos(alpha), w

    def _reached(self, goal: np.ndarray, tolerance: float) -> bool:
        return math.hypot(goal[0] - self._pose.x, goal[1] - self._pose.y) < tolerance

    def _reach(self, goal: np.ndarray, speed: float, tolerance: float,
               max_steps: int) -> Iterator[tuple[float, float]]:
        for _ in range(max_steps):
            if self._reached(goal, tolerance):
                return
            yield self._go_to(goal, speed)
        raise ValueError(f"waypoint {tuple(goal)} not reached within max_steps = {max_steps}")

    def _via(self, goal: np.ndarray, need: float) -> np.ndarray | None:
        """A via point for a waypoint whose straight leg from here passes within ``need`` m of
        an obstacle: the first of :data:`TOUR_VIA_TRIES` random points (world stream) with both
        legs clear, else the shortest way round through a point of a fixed grid
        (:func:`scenarios.drivable.grid_via`); None when the leg is clear or no point will do."""
        here = np.array([self._pose.x, self._pose.y])
        obstacles = self.world.obstacles
        if segment_clearance(here, goal, obstacles) > need:
            return None
        w = self.world.spec
        first = min(need, segment_clearance(here, here, obstacles) - 1e-6)
        for via in self.rng.uniform([0.8, 0.8], [w.width - 0.8, w.height - 0.8],
                                    size=(TOUR_VIA_TRIES, 2)):
            if (segment_clearance(here, via, obstacles) > first
                    and segment_clearance(via, goal, obstacles) > need):
                return via
        return grid_via(here, goal, obstacles, need, w.width, w.height)

    def _random_tour(self, seg: RandomTour) -> Iterator[tuple[float, float]]:
        """Drive between random waypoints for ``seg.steps`` steps.

        Each new waypoint is the best of :data:`TOUR_CANDIDATES` uniform draws that can be
        reached by a straight leg, or by two legs through a random via point, keeping
        ``seg.clearance`` from every obstacle: the one farthest from the last
        :data:`TOUR_MEMORY` waypoints, so the tour spreads over the arena (and comes back).

        A leg that gets no closer to its waypoint (by 0.1 m) for :data:`TOUR_STUCK_STEPS` steps
        is given up: the robot backs off for :data:`TOUR_BACKUP_STEPS` steps and draws a new
        waypoint. The legs keep their clearance, but a skid-steer cuts corners: without this,
        ``long-tour`` seed 0 drove its bumper into a pillar at step ~1,530 and spun its wheels
        there for the rest of the run (the odometry reported 2.4 m and 2.8 rad every 20 steps).
        Steps spent backing off count towards ``seg.steps``.
        """
        w = self.world.spec
        lo = np.array([seg.margin, seg.margin])
        hi = np.array([w.width - seg.margin, w.height - seg.margin])
        obstacles = self.world.obstacles

        def clear(a: np.ndarray, b: np.ndarray, need: float) -> bool:
            return segment_clearance(a, b, obstacles) > need

        def route_to(here: np.ndarray, goal: np.ndarray) -> list[np.ndarray] | None:
            # The robot stops within the tolerance of a waypoint, perhaps a little inside the
            # clearance: a first leg may start there as long as it gets no closer.
            first = min(seg.clearance, segment_clearance(here, here, obstacles) - 1e-6)
            if clear(here, goal, first):
                return [goal]
            for via in self.rng.uniform(lo, hi, size=(TOUR_VIA_TRIES, 2)):
                if clear(here, via, first) and clear(via, goal, seg.clearance):
                    return [via, goal]
            return None

        route: list[np.ndarray] = []
        recent: list[np.ndarray] = []
        best, since, backup = math.inf, 0, 0
        for _ in range(seg.steps):
            if backup:
                backup -= 1
                yield -0.3, 0.0
                continue
            while route and self._reached(route[0], seg.tolerance):
                route.pop(0)
                best, since = math.inf, 0
            if route:
                dist = math.hypot(route[0][0] - self._pose.x, route[0][1] - self._pose.y)
                if dist < best - 0.1:
                    best, since = dist, 0
                else:
                    since += 1
                if since >= TOUR_STUCK_STEPS:
                    route, best, since, backup = [], math.inf, 0, TOUR_BACKUP_STEPS - 1
                    yield -0.3, 0.0
                    continue
            if not route:
                here = np.array([self._pose.x, self._pose.y])
                for _attempt in range(100):
                    cands = [g for g in self.rng.uniform(lo, hi, size=(TOUR_CANDIDATES, 2))
                             if np.linalg.norm(g - here) >= 1.0]
                    score = [min((float(np.linalg.norm(g - r)) for r in recent), default=0.0)
                             for g in cands]
                    for k in np.argsort(score)[::-1]:
                        found = route_to(here, cands[k])
                        if found:
                            route = found
                            break
                    if route:
                        break
                else:
                    raise ValueError("random_tour: found no free waypoint; lower clearance or margin")
                recent = (recent + [route[-1]])[-TOUR_MEMORY:]
            yield self._go_to(route[0], seg.speed)
