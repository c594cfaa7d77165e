"""The panoramic camera: a 360-degree cylindrical strip stitched from perspective views.

The panorama of width ``W`` and height ``H`` is a cylinder around the robot's origin at the
camera's mount height. Column ``c`` looks at the heading plus ``(W // 2 - c) * 2 pi / W``
(counter-clockwise positive): the centre column ``W // 2`` looks straight ahead, columns to its
left see to the robot's left, column 0 looks straight back, and the strip wraps round (columns
0 and ``W - 1`` are neighbours). Row ``r`` looks at ``tan(elevation) = t (1 - 2 (r + 0.5) / H)``
with ``t = H pi / W``, so pixels are square at the horizon. A turn of the robot by
``2 pi k / W`` therefore moves the image ``k`` columns to the right (``numpy.roll(image, k,
axis=1)``): exactly, up to the renderer's rounding, when ``k`` is a multiple of ``W / views``
(the same views are rendered), and to within the bilinear resampling otherwise.

:func:`panorama_sampling` (pure) maps every panorama pixel to a bilinear sample of one of
``views`` perspective views, each a little wider than ``360 / views`` degrees and rendered at a
resolution that samples at least as densely as the panorama everywhere; :func:`render_panorama`
renders the views with TinyRenderer and resamples them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from ratslam2.core.interface import Pose2
from scenarios.bullet import BulletClient, pybullet

__all__ = ["PanoramaSampling", "panorama_sampling", "column_angles", "render_panorama"]


@dataclass(frozen=True)
class PanoramaSampling:
    """How a panorama is sampled from its views.

    Attributes
    ----------
    view_width, view_height : int
        Pixels of each perspective view.
    hfov_deg, vfov_deg : float
        Each view's horizontal and vertical field of view (degrees).
    yaws : numpy.ndarray, shape (views,)
        Each view's direction relative to the heading (rad, counter-clockwise).
    index : numpy.ndarray, shape (4, H, W)
        Flat indices into the stacked views ``(views, view_height, view_width)`` of the four
        bilinear neighbours of each panorama pixel.
    weight : numpy.ndarray, shape (4, H, W)
        Their weights (summing to 1).
    """

    view_width: int
    view_height: int
    hfov_deg: float
    vfov_deg: float
    yaws: np.ndarray
    index: np.ndarray
    weight: np.ndarray


def column_angles(width: int) -> np.ndarray:
    """The direction (rad, relative to the heading, counter-clockwise) of each column."""
    return (width // 2 - np.arange(width)) * (2 * np.pi / width)


@lru_cache(maxsize=16)
def panorama_sampling(width: int, height: int, views: int) -> PanoramaSampling:
    """The sampling of a ``width x height`` panorama from ``views`` perspective views."""
    step = 2 * math.pi / width
    half_h = math.pi / views + step  # a column's margin on each side for the bilinear taps
    t = height * math.pi / width
    tan_v = t / math.cos(half_h) + 1.0 / height  # and a row's margin at the corners
    # Square view pixels, as dense at a view's centre as the panorama's (a row per 2t/H of
    # tan(elevation), a column per 2 pi/W rad); the view is then at least 2 half_h wide.
    view_h = math.ceil(height * tan_v / t)
    view_w = math.ceil(view_h * math.tan(half_h) / tan_v)
    tan_h = tan_v * view_w / view_h
    phi = column_angles(width)
    j = np.round(phi / (2 * math.pi / views)).astype(int) % views
    yaws = np.arange(views) * (2 * math.pi / views)
    delta = np.angle(np.exp(1j * (phi - yaws[j])))  # in [-pi/views, pi/views]
    tan_e = t * (1 - 2 * (np.arange(height) + 0.5) / height)
    # Perspective image coordinates (pixel centres at integers): left of the view is +delta.
    x = (1 - np.tan(delta) / tan_h) / 2 * view_w - 0.5  # (W,)
    y = (1 - tan_e[:, None] / np.cos(delta)[None, :] / tan_v) / 2 * view_h - 0.5  # (H, W)
    x = np.broadcast_to(x, (height, width))
    x0 = np.clip(np.floor(x).astype(int), 0, view_w - 2)
    y0 = np.clip(np.floor(y).astype(int), 0, view_h - 2)
    fx, fy = np.clip(x - x0, 0, 1), np.clip(y - y0, 0, 1)
    base = np.broadcast_to(j, (height, width)) * view_h * view_w
    index = np.stack([base + y0 * view_w + x0, base + y0 * view_w + x0 + 1,
                      base + (y0 + 1) * view_w + x0, base + (y0 + 1) * view_w + x0 + 1])
    weight = np.stack([(1 - fy) * (1 - fx), (1 - fy) * fx, fy * (1 - fx), fy * fx])
    return PanoramaSampling(view_w, view_h, math.degrees(2 * math.atan(tan_h)),
                            math.degrees(2 * math.atan(tan_v)), yaws, index, weight)


def render_panorama(client: BulletClient, pose: Pose2, width: int, height: int, views: int,
                    mount_height: float, far: float) -> np.ndarray:
    """The panorama at ``pose``: shape ``(height, width, 3)``, uint8 RGB (see module docstring)."""
    s = panorama_sampling(width, height, views)
    eye = [pose.x, pose.y, mount_height]
    proj = client.computeProjectionMatrixFOV(s.vfov_deg, s.view_width / s.view_height, 0.05, far)
    stack = np.empty((views, s.view_height, s.view_width, 3), dtype=np.uint8)
    for k, yaw in enumerate(s.yaws):
        a = pose.theta + float(yaw)
        view = client.computeViewMatrix(eye, [eye[0] + math.cos(a), eye[1] + math.sin(a),
                                              mount_height], [0, 0, 1])
        _, _, rgba, _, _ = client.getCameraImage(s.view_width, s.view_height, view, proj,
                                                 renderer=pybullet.ER_TINY_RENDERER,
                                                 flags=pybullet.ER_NO_SEGMENTATION_MASK, shadow=0)
        stack[k] = np.asarray(rgba, dtype=np.uint8).reshape(s.view_height, s.view_width, 4)[..., :3]
    flat = stack.reshape(-1, 3).astype(np.float32)
    out = np.zeros((height, width, 3), dtype=np.float32)
    for tap in range(4):
        out += flat[s.index[tap]] * s.weight[tap][..., None].astype(np.float32)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)
