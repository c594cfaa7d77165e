"""Panoramas stitched from the forward camera, for the benchmark's ``stitched`` camera.

Until a world records its own panoramic camera, a 360-degree view of a recorded world can be
made from the forward camera itself: the world is built again in PyBullet as it was recorded
(:func:`scenarios.world.build_world` with the episode seed's world stream, so the clutter is the
same; the robot's body is not loaded), and at each view's true pose the forward camera
(:func:`scenarios.sensors.render_camera`, the spec's resolution, field of view and mount height)
renders four views 90 degrees apart from one point, the robot's origin (the forward camera's
eye moved back by its offset, so that a turn of the robot is a pure rotation of the strip). Their columns are resampled to equal angles (linear
interpolation between pixel columns; rows are left as rendered, so a row's height varies by up
to ``1 / cos 45`` across each quarter) and joined into a strip of ``4 width`` columns: the centre
column looks straight ahead, left of centre sees the robot's left, and the strip wraps around.
The field of view must be 90 degrees.
"""

from __future__ import annotations

import math

import numpy as np

from ratslam2.core.interface import Pose2
from ratslam2.core.seeds import split_run_seed
from ratslam2.core.setup import CameraSetup

__all__ = ["stitch_columns", "stitched_panoramas"]


def stitch_columns(width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For a strip of ``4 width`` columns: which quarter view, and which two pixel columns with what weight.

    Column ``u`` looks at ``alpha = pi - (u + 0.5) 2 pi / (4 width)`` (rad, left positive); the
    quarter ``k`` (heading offset ``k pi / 2``) covers it at ``phi = alpha - k pi / 2`` in
    ``[-pi/4, pi/4]``, which a 90-degree pinhole camera of ``width`` columns sees at pixel
    coordinate ``x = width / 2 (1 - tan phi) - 0.5``.

    Returns ``(view (4 width,), left column (4 width,), weight of the right column (4 width,))``.
    """
    n = 4 * width
    alpha = math.pi - (np.arange(n) + 0.5) * 2 * math.pi / n
    k = np.mod(np.round(alpha / (math.pi / 2)), 4).astype(int)
    phi = alpha - np.round(alpha / (math.pi / 2)) * (math.pi / 2)
    x = np.clip(width / 2 * (1 - np.tan(phi)) - 0.5, 0.0, width - 1.0)
    left = np.minimum(np.floor(x).astype(int), width - 2)
    return k, left, x - left


def stitched_panoramas(spec, seed: int, poses: np.ndarray) -> tuple[np.ndarray, CameraSetup]:
    """The stitched panoramas at ``poses`` ``(n, 3)`` of the world of ``spec`` recorded with ``seed``.

    Returns the images ``(n, height, 4 width, 3)`` uint8 and their :class:`CameraSetup`
    (field of view ``2 pi``).
    """
    from scenarios.bullet import connect
    from scenarios.sensors import CAMERA_FORWARD_OFFSET, render_camera
    from scenarios.world import build_world

    cam = spec.sensors.camera
    if not math.isclose(cam.fov_deg, 90.0):
        raise ValueError(f"stitched panoramas need a 90-degree forward camera, got {cam.fov_deg} degrees")
    view, left, w = stitch_columns(cam.width)
    out = np.empty((len(poses), cam.height, 4 * cam.width, 3), dtype=np.uint8)
    client = connect()
    try:
        build_world(client, spec.world, spec.robot.start, np.random.default_rng(split_run_seed(seed).world))
        for i, (x, y, theta) in enumerate(np.asarray(poses, dtype=float)):
            quarters = []  # one centre of projection, the robot's origin: a turn is a pure rotation
            for q in range(4):
                h = theta + q * math.pi / 2
                at = Pose2(x - CAMERA_FORWARD_OFFSET * math.cos(h), y - CAMERA_FORWARD_OFFSET * math.sin(h), h)
                quarters.append(render_camera(client, at, cam))
            quarters = np.stack(quarters).astype(float)  # (4, h, w, 3)
            strip = (1 - w)[None, :, None] * quarters[view, :, left].transpose(1, 0, 2) \
                + w[None, :, None] * quarters[view, :, left + 1].transpose(1, 0, 2)
            out[i] = np.clip(np.round(strip), 0, 255).astype(np.uint8)
    finally:
        client.disconnect()
    return out, CameraSetup(4 * cam.width, cam.height, 2 * math.pi)
