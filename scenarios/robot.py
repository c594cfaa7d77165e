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

What drives either robot is :class:`scenarios.controller.Controller`.
"""

from __future__ import annotations

import atexit
import functools
import math
import re
import shutil
import tempfile
from pathlib import Path

import numpy as np

from ratslam2.core.interface import Odometry, Pose2
from scenarios.bullet import BulletClient, pybullet, pybullet_data, quiet_c_output

__all__ = [
    "HUSKY_WHEEL_RADIUS",
    "HUSKY_TRACK",
    "HUSKY_EFFECTIVE_TRACK",
    "HuskyRobot",
    "KinematicRobot",
    "arc_increment",
    "husky_urdf",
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
