"""A tiny ray-cast camera for tests: a square arena whose walls are coloured panels.

``render(pose, ...)`` returns the ``(height, width, 3)`` uint8 view from ``pose``: each column
casts a ray at its bearing (column 0 is the left edge, bearing +fov/2), finds the wall it hits
and paints the panel's colour over a height that shrinks with distance; ceiling and floor are
plain grey. Views from nearby poses look alike and views of other walls do not, which is all
the place-recognition tests need.
"""

from __future__ import annotations

import math

import numpy as np

from ratslam2.core.contract import synthetic_episode


def panel_colours(n_panels: int = 48, seed: int = 0) -> np.ndarray:
    """Random distinct panel colours around the perimeter, shape (n_panels, 3), in [0, 1]."""
    return np.random.default_rng(seed).uniform(0.05, 0.95, size=(n_panels, 3))


def render(pose, colours: np.ndarray, arena: float = 10.0, width: int = 32, height: int = 24,
           fov: float = math.radians(90.0)) -> np.ndarray:
    x, y, theta = (float(v) for v in pose)
    bearing = fov / 2 - (np.arange(width) + 0.5) * fov / width
    phi = theta + bearing
    c, s = np.cos(phi), np.sin(phi)
    with np.errstate(divide="ignore"):
        tx = np.where(c > 0, (arena - x) / c, np.where(c < 0, -x / c, np.inf))
        ty = np.where(s > 0, (arena - y) / s, np.where(s < 0, -y / s, np.inf))
    t = np.minimum(tx, ty)
    hx, hy = x + t * c, y + t * s
    # perimeter coordinate: bottom, right, top, left walls in turn
    per = np.where(ty < tx, np.where(s < 0, hx, 2 * arena + (arena - hx)),
                   np.where(c > 0, arena + hy, 3 * arena + (arena - hy)))
    panel = np.floor(per / (4 * arena) * len(colours)).astype(int) % len(colours)
    wall = colours[panel] / (1.0 + 0.05 * t[:, None])  # (width, 3)
    half = np.clip(0.5 * height * 1.5 / np.maximum(t, 1e-3), 0, 0.5 * height)  # wall half-height, px
    rows = np.abs(np.arange(height) + 0.5 - 0.5 * height)[:, None]
    img = np.where(rows[:, :, None] < half[None, :, None], wall[None],
                   np.where((np.arange(height) < height / 2)[:, None, None], 0.8, 0.3))
    return np.clip(img * 255, 0, 255).astype(np.uint8)


def camera_episode(n_steps: int, seed: int, colours: np.ndarray, **kwargs):
    """:func:`ratslam2.core.contract.synthetic_episode` with a rendered view of the true pose each step."""
    from dataclasses import replace

    from ratslam2.core.setup import CameraSetup

    ep = synthetic_episode(n_steps, seed, camera=CameraSetup(32, 24, math.radians(90.0)), **kwargs)
    steps = tuple(replace(s, image=render(ep.truth[k], colours)) for k, s in enumerate(ep.steps))
    return replace(ep, steps=steps)
