"""The robot: a Husky driven through the physics, or a kinematic body set exactly.

Physics mode loads ``husky/husky.urdf`` from ``pybullet_data`` and drives its four wheels with
velocity commands (left pair, right pair). Odometry is read from the wheel joint angles every
physics substep, so wheel slip shows up as odometry error:

.. math::

    \\Delta s = r \\frac{\\Delta\\phi_l + \\Delta\\phi_r}{2}, \\qquad
    \\Delta\\theta = r \\frac{\\Delta\\phi_r - \\Delta\\phi_l}{B_{\\mathrm{eff}}}

with the wheel radius :math:`r` and the *effective* track width :math:`B_{\\mathrm{eff}}`. The
Husky is skid-steered: its wheels scrub sideways in a turn, so the geometric track (0.571 m)
overstates the turn rate about threefold. :data:`HUSKY_EFFECTIVE_TRACK` is calibrated by
:func:`scenarios.calibration.calibrate_track_width` (least squares of encoder wheel-angle difference against the true
heading change over a calibration course driven by the scenarios' own controller, in
:mod:`scenarios.calibration`); rerun it after changing the model, the controller or the physics
rate.

The Husky is loaded without its visual meshes (:func:`husky_urdf`): the forward camera never
sees the robot, and TinyRenderer would otherwise rasterise its meshes every frame (about 8 ms of
a 64 x 48 frame's 9.5 ms, for identical images). Collision shapes and inertias are unchanged.

The drive ramps the wheel speed targets at :data:`WHEEL_ACCELERATION` (a step change would
spin the wheels on the floor). Kinematic mode moves along exact unicycle arcs; its odometry is
the true increment.

The :class:`Controller` turns scripted segments into ``(v, w)`` commands from the true pose, as
a remote operator would: feed-forward plus feedback for forward/turn segments, turn-then-drive
for waypoints, coverage-seeking random waypoints (with via points around obstacles) for tours.
"""

from __future__ import annotations

import atexit
import functools
import math
import re
import shutil
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np

from ratslam2.core.angles import angle_diff
from ratslam2.core.interface import Odometry, Pose2
from scenarios.bullet import BulletClient, pybullet, pybullet_data, quiet_c_output
from scenarios.drivable import grid_via
from scenarios.route import Forward, RandomTour, Turn, Waypoints
from scenarios.spec import RobotSpec
from scenarios.world import World, segment_clearance

__all__ = [
    "HUSKY_WHEEL_RADIUS",
    "HUSKY_TRACK",
    "HUSKY_EFFECTIVE_TRACK",
    "HuskyRobot",
    "KinematicRobot",
    "arc_increment",
    "husky_urdf",
    "Controller",
]

HUSKY_WHEEL_RADIUS = 0.17775  # m, from husky.urdf (wheel cylinder radius)
HUSKY_TRACK = 0.5708  # m, geometric distance between the left and right wheels (husky.urdf)
#: Effective track width (m) of the skid-steered Husky on ``plane.urdf`` with the controller
#: below: ``scenarios.calibration.calibrate_track_width()`` gives 1.716 at 120 Hz and 1.689 at
#: 240 Hz (iterations=4, about 30 s; ``ratslam2 bench husky-calibration`` reruns it). The
#: fixed-point iteration scatters by about 0.01 m from one iteration count to the next, so 1.70
#: stands for both rates. The geometric track is 0.571 m, so plain differential-drive odometry
#: would overstate turns threefold.
HUSKY_EFFECTIVE_TRACK = 1.70
MOTOR_FORCE = 60.0  # N m, the velocity controllers' torque limit per wheel
WHEEL_ACCELERATION = 1.0  # m/s^2 at the wheel rim: how fast the drive ramps wheel speed targets
_WHEELS = ("front_left_wheel", "front_right_wheel", "rear_left_wheel", "rear_right_wheel")


@functools.cache
def husky_urdf() -> str:
    """Path of ``husky/husky.urdf`` without its ``<visual>`` elements (a copy in a temporary
    folder of this process, mesh paths made absolute; removed at exit)."""
    data = Path(pybullet_data.getDataPath()) / "husky"
    text = re.sub(r"<visual>.*?</visual>", "", (data / "husky.urdf").read_text(), flags=re.S)
    text = text.replace('filename="meshes/', f'filename="{data / "meshes"}/')
    folder = tempfile.mkdtemp(prefix="ratslam2-husky-")
    atexit.register(shutil.rmtree, folder, True)
    path = Path(folder) / "husky.urdf"
    path.write_text(text)
    return str(path)


def arc_increment(ds: float, dtheta: float) -> tuple[float, float]:
    """Robot-frame ``(dx, dy)`` of a circular arc of length ``ds`` turning by ``dtheta``."""
    if abs(dtheta) < 1e-9:
        return ds, ds * dtheta / 2
    radius = ds / dtheta
    return radius * math.sin(dtheta), radius * (1.0 - math.cos(dtheta))


def _compose(a: tuple[float, float, float], b: tuple[float, float, float]) -> tuple[float, float, float]:
    c, s = math.cos(a[2]), math.sin(a[2])
    return (a[0] + c * b[0] - s * b[1], a[1] + s * b[0] + c * b[1], a[2] + b[2])


class KinematicRobot:
    """A body that follows commands exactly: each step is a unicycle arc over ``dt``."""

    def __init__(self, start: Pose2, dt: float) -> None:
        self.dt = dt
        self._pose = start

    def pose(self) -> Pose2:
        return self._pose

    def drive(self, v: float, w: float) -> np.ndarray:
        """Move for one step; return the odometry increment ``[dx, dy, dtheta]`` (exact)."""
        dtheta = w * self.dt
        dx, dy = arc_increment(v * self.dt, dtheta)
        self._pose = self._pose.compose(Odometry(dx, dy, dtheta))
        return np.array([dx, dy, dtheta])

    def teleport(self, pose: Pose2) -> None:
        self._pose = pose


class HuskyRobot:
    """The Husky in a PyBullet client, driven by wheel velocities through ``substeps`` per step.

    Parameters
    ----------
    client : BulletClient
    start : Pose2
    dt : float
        Step period (s).
    physics_hz : int
        Physics rate; ``round(dt * physics_hz)`` substeps per step.
    track : float
        Effective track width (m) used both to map ``(v, w)`` to wheel speeds and in the odometry.
    """

    def __init__(self, client: BulletClient, start: Pose2, dt: float, physics_hz: int,
                 track: float = HUSKY_EFFECTIVE_TRACK) -> None:
        self.client = client
        self.dt = dt
        self.substeps = max(1, round(dt * physics_hz))
        self.track = track
        self.physics_hz = physics_hz
        client.setTimeStep(1.0 / physics_hz)
        with quiet_c_output():
            self.body = client.loadURDF(husky_urdf(), [start.x, start.y, 0.05],
                                        client.getQuaternionFromEuler([0, 0, start.theta]))
        names = {client.getJointInfo(self.body, j)[1].decode(): j
                 for j in range(client.getNumJoints(self.body))}
        self.wheels = [names[n] for n in _WHEELS]  # FL, FR, RL, RR
        self._command(0.0, 0.0)
        for _ in range(int(0.5 * physics_hz)):  # settle onto the floor
            client.stepSimulation()
        self.rest_z = client.getBasePositionAndOrientation(self.body)[0][2]
        self._angles = self._wheel_angles()

    # ------------------------------------------------------------------ state

    def pose(self) -> Pose2:
        pos, orn = self.client.getBasePositionAndOrientation(self.body)
        return Pose2(pos[0], pos[1], self.client.getEulerFromQuaternion(orn)[2])

    def _wheel_angles(self) -> np.ndarray:
        return np.array([s[0] for s in self.client.getJointStates(self.body, self.wheels)])

    def _command(self, v: float, w: float) -> None:
        """Set the wheel speed targets for ``(v, w)`` at once (no ramp)."""
        self._wheel_target = self._wheel_speeds(v, w)
        self._set_wheels(self._wheel_target)

    def _wheel_speeds(self, v: float, w: float) -> np.ndarray:
        left = (v - w * self.track / 2) / HUSKY_WHEEL_RADIUS
        right = (v + w * self.track / 2) / HUSKY_WHEEL_RADIUS
        return np.array([left, right])

    def _set_wheels(self, lr: np.ndarray) -> None:
        left, right = float(lr[0]), float(lr[1])
        self.client.setJointMotorControlArray(self.body, self.wheels, pybullet.VELOCITY_CONTROL,
                                              targetVelocities=[left, right, left, right],
                                              forces=[MOTOR_FORCE] * 4)

    # ----------------------------------------------------------------- motion

    def drive(self, v: float, w: float) -> np.ndarray:
        """Command ``(v, w)`` for one step; return the encoder odometry ``[dx, dy, dtheta]``.

        The increment composes one encoder arc per physics substep (encoders sampled at the
        physics rate, as a motor controller would).
        """
        goal = self._wheel_speeds(v, w)
        max_change = WHEEL_ACCELERATION / HUSKY_WHEEL_RADIUS / self.physics_hz  # rad/s per substep
        inc = (0.0, 0.0, 0.0)
        r = HUSKY_WHEEL_RADIUS
        for _ in range(self.substeps):
            # Ramp the wheel speed targets: a step change would spin the wheels on the floor.
            self._wheel_target = self._wheel_target + np.clip(goal - self._wheel_target,
                                                              -max_change, max_change)
            self._set_wheels(self._wheel_target)
            self.client.stepSimulation()
            angles = self._wheel_angles()
            d = angles - self._angles
            self._angles = angles
            dl, dr = (d[0] + d[2]) / 2, (d[1] + d[3]) / 2
            ds, dth = r * (dl + dr) / 2, r * (dr - dl) / self.track
            inc = _compose(inc, (*arc_increment(ds, dth), dth))
        return np.array(inc)

    def teleport(self, pose: Pose2) -> None:
        """Move the robot (a kidnapping): base pose set, velocities zeroed, wheels not turned."""
        self.client.resetBasePositionAndOrientation(
            self.body, [pose.x, pose.y, self.rest_z], self.client.getQuaternionFromEuler([0, 0, pose.theta]))
        self.client.resetBaseVelocity(self.body, [0, 0, 0], [0, 0, 0])
        self._angles = self._wheel_angles()


# --------------------------------------------------------------------------------- controller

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
