"""Sensors: the camera (TinyRenderer; forward or panoramic), the range-bearing landmark sensor, odometry noise.

The pure parts (:func:`landmark_candidates`, :func:`noisy_odometry`) take every input as an argument;
the PyBullet parts (:func:`render_camera`, :func:`line_of_sight`) take the client.
"""

from __future__ import annotations

import math

import numpy as np

from ratslam2.core.interface import Pose2
from ratslam2.core.setup import OdometryNoise
from scenarios.bullet import BulletClient, pybullet
from scenarios.panorama import render_panorama
from scenarios.spec import CameraSpec, LandmarkSensorSpec

__all__ = [
    "CAMERA_FORWARD_OFFSET",
    "render_camera",
    "landmark_candidates",
    "line_of_sight",
    "sense_landmarks",
    "visible_landmarks",
    "noisy_landmarks",
    "noisy_odometry",
]

CAMERA_FORWARD_OFFSET = 0.35  # m ahead of the robot's origin (in front of the Husky's top plate)


def vertical_fov_deg(horizontal_fov_deg: float, width: int, height: int) -> float:
    """PyBullet's projection takes the vertical field of view; convert from the horizontal one."""
    half = math.radians(horizontal_fov_deg) / 2
    return math.degrees(2 * math.atan(math.tan(half) * height / width))


def render_camera(client: BulletClient, pose: Pose2, spec: CameraSpec) -> np.ndarray:
    """The camera's image at ``pose``: shape ``(height, width, 3)``, uint8 RGB (a panoramic
    camera's: :func:`scenarios.panorama.render_panorama`)."""
    if spec.panoramic:
        return render_panorama(client, pose, spec.width, spec.height, spec.views,
                               spec.mount_height, spec.far)
    c, s = math.cos(pose.theta), math.sin(pose.theta)
    eye = [pose.x + CAMERA_FORWARD_OFFSET * c, pose.y + CAMERA_FORWARD_OFFSET * s, spec.mount_height]
    target = [eye[0] + c, eye[1] + s, spec.mount_height]
    view = client.computeViewMatrix(eye, target, [0, 0, 1])
    proj = client.computeProjectionMatrixFOV(vertical_fov_deg(spec.fov_deg, spec.width, spec.height),
                                             spec.width / spec.height, 0.05, spec.far)
    _, _, rgba, _, _ = client.getCameraImage(spec.width, spec.height, view, proj,
                                             renderer=pybullet.ER_TINY_RENDERER,
                                             flags=pybullet.ER_NO_SEGMENTATION_MASK,
                                             shadow=0)
    img = np.asarray(rgba, dtype=np.uint8).reshape(spec.height, spec.width, 4)
    return np.ascontiguousarray(img[:, :, :3])


def landmark_candidates(pose: Pose2, positions: np.ndarray, max_range: float,
                        field_of_view: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Landmarks within range and field of view of ``pose``, ignoring occlusion.

    Parameters
    ----------
    positions : numpy.ndarray, shape (k, 2)
        Landmark positions (m).
    max_range : float
        m.
    field_of_view : float
        Full angle (rad), centred on the heading; ``>= 2 pi`` sees all round.

    Returns
    -------
    index, range, bearing : numpy.ndarray
        Indices into ``positions`` of the candidates, their true ranges (m) and bearings (rad,
        counter-clockwise from the heading, wrapped to (-pi, pi]).
    """
    d = np.asarray(positions, dtype=float).reshape(-1, 2) - [pose.x, pose.y]
    rng = np.hypot(d[:, 0], d[:, 1])
    bearing = np.arctan2(d[:, 1], d[:, 0]) - pose.theta
    bearing = np.pi - np.mod(np.pi - bearing, 2 * np.pi)  # wrap to (-pi, pi]
    ok = (rng <= max_range) & (rng > 1e-6)
    if field_of_view < 2 * np.pi:
        ok &= np.abs(bearing) <= field_of_view / 2
    idx = np.flatnonzero(ok)
    return idx, rng[idx], bearing[idx]


def line_of_sight(client: BulletClient, origin: np.ndarray, targets: np.ndarray,
                  bodies: np.ndarray) -> np.ndarray:
    """Whether a ray from ``origin`` to each target hits ``bodies[i]`` first (one batched ray test).

    ``origin`` shape (3,), ``targets`` shape (k, 3), ``bodies`` shape (k,) PyBullet body ids.
    """
    if len(targets) == 0:
        return np.zeros(0, dtype=bool)
    hits = client.rayTestBatch([list(map(float, origin))] * len(targets), targets.tolist())
    return np.array([h[0] == b for h, b in zip(hits, bodies)], dtype=bool)


def sense_landmarks(client: BulletClient, pose: Pose2, ids: np.ndarray, positions: np.ndarray,
                    bodies: np.ndarray, spec: LandmarkSensorSpec,
                    rng: np.random.Generator) -> np.ndarray:
    """Noisy readings of the visible landmarks: rows ``id, range, bearing``, shape ``(m, 3)``.

    :func:`visible_landmarks` then :func:`noisy_landmarks`.
    """
    idx, r, b = visible_landmarks(client, pose, positions, bodies, spec)
    return noisy_landmarks(ids, idx, r, b, spec, rng)


def visible_landmarks(client: BulletClient, pose: Pose2, positions: np.ndarray, bodies: np.ndarray,
                      spec: LandmarkSensorSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The landmarks the sensor sees at ``pose``: indices into ``positions``, true ranges, bearings.

    A landmark is visible within ``max_range`` and the field of view when the ray from the sensor
    (at ``mount_height`` above the robot's origin) to the pillar's axis hits that pillar first.
    """
    idx, r, b = landmark_candidates(pose, positions, spec.max_range, math.radians(spec.fov_deg))
    if idx.size:
        z = spec.mount_height
        targets = np.column_stack([positions[idx], np.full(idx.size, z)])
        seen = line_of_sight(client, np.array([pose.x, pose.y, z]), targets, bodies[idx])
        idx, r, b = idx[seen], r[seen], b[seen]
    return idx, r, b


def noisy_landmarks(ids: np.ndarray, idx: np.ndarray, r: np.ndarray, b: np.ndarray,
                    spec: LandmarkSensorSpec, rng: np.random.Generator) -> np.ndarray:
    """Readings ``id, range, bearing`` (shape ``(m, 3)``) of the visible landmarks ``idx`` (true
    ranges ``r``, bearings ``b``): independent Gaussian noise on range and bearing; ranges stay > 0.
    """
    # Draw noise for every candidate slot in a fixed order so the stream stays aligned per step.
    noise_r = rng.normal(0.0, 1.0, idx.size) * spec.range_sigma
    noise_b = rng.normal(0.0, 1.0, idx.size) * math.radians(spec.bearing_sigma_deg)
    r = np.maximum(r + noise_r, 1e-3)
    b = np.pi - np.mod(np.pi - (b + noise_b), 2 * np.pi)
    return np.column_stack([ids[idx].astype(float), r, b])


def noisy_odometry(increment: np.ndarray, noise: OdometryNoise, rng: np.random.Generator) -> np.ndarray:
    """Add the spec's Gaussian odometry noise to a measured increment ``[dx, dy, dtheta]``.

    The standard deviations follow :meth:`ratslam2.core.setup.OdometryNoise.sigmas` of the
    increment itself. Three normals are drawn every step (even when all sigmas are 0), so changing
    the noise level never shifts the stream.
    """
    inc = np.asarray(increment, dtype=float)
    return inc + rng.normal(0.0, 1.0, 3) * noise.sigmas(*inc)
