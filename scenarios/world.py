"""The PyBullet world of a scenario: floor, panelled walls, landmark pillars and optional clutter.

Coordinates follow :mod:`scenarios.spec`: the arena is ``[0, width] x [0, height]`` (m), walls
stand just outside it. Every PyBullet call goes through a client of its own (DIRECT mode, one
per recording, see :mod:`scenarios.bullet`), so recordings in one process or a pool never share
state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from scenarios.bullet import BulletClient, pybullet, quiet_c_output
from scenarios.spec import StartPose, WorldSpec
from scenarios.textured import (
    TextureLoader,
    texture_folder,
    textured_floor,
    textured_panel,
    textured_pillar,
)

__all__ = [
    "World", "build_world", "place_clutter", "panel_colors", "segment_clearance", "WALL_THICKNESS",
]

WALL_THICKNESS = 0.2  # m


@dataclass
class World:
    """Handles of the bodies built in a client.

    Attributes
    ----------
    client : BulletClient
    landmark_bodies : dict of int to int
        Landmark id -> PyBullet body id (for line-of-sight tests).
    obstacles : numpy.ndarray, shape (k, 3)
        ``x, y, radius`` (m) of every pillar and clutter box (bounding circle), for path planning.
    clutter : numpy.ndarray, shape (c, 3)
        ``x, y, side`` (m) of each clutter box.
    """

    client: BulletClient
    spec: WorldSpec
    landmark_bodies: dict[int, int]
    obstacles: np.ndarray
    clutter: np.ndarray


def _box(client: BulletClient, center, half_extents, rgba, collide: bool = True) -> int:
    vis = client.createVisualShape(pybullet.GEOM_BOX, halfExtents=half_extents, rgbaColor=rgba)
    col = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half_extents) if collide else -1
    return client.createMultiBody(baseMass=0, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                                  basePosition=center)


def panel_colors(base: tuple[float, float, float], panels: int) -> np.ndarray:
    """Colours of a wall's panels, shape ``(panels, 3)``: brightness ramps along the wall and every
    other panel is tinted towards white, so position along a wall is visible in the image."""
    i = np.arange(panels)
    ramp = 0.45 + 0.55 * (i + 0.5) / panels
    rgb = np.asarray(base, dtype=float)[None, :] * ramp[:, None]
    odd = (i % 2 == 1)[:, None]
    return np.where(odd, 0.7 * rgb + 0.3, rgb).clip(0.0, 1.0)


def _walls(client: BulletClient, spec: WorldSpec, loader: TextureLoader | None = None) -> None:
    """The four walls of panels; with ``loader``, each panel's inner face is textured."""
    w, h, t, z = spec.width, spec.height, WALL_THICKNESS, spec.wall_height
    # (start, end) of each wall's centre line, running south, east, north, west.
    lines = [((-t, -t / 2), (w + t, -t / 2)), ((w + t / 2, -t), (w + t / 2, h + t)),
             ((w + t, h + t / 2), (-t, h + t / 2)), ((-t / 2, h + t), (-t / 2, -t))]
    for (a, b), base in zip(lines, spec.wall_colors):
        a, b = np.asarray(a), np.asarray(b)
        length = float(np.linalg.norm(b - a))
        along = (b - a) / length
        colors = panel_colors(base, spec.wall_panels)
        for k in range(spec.wall_panels):
            c = a + along * (k + 0.5) * length / spec.wall_panels
            half_len = length / spec.wall_panels / 2
            half = [half_len, t / 2, z / 2] if abs(along[0]) > 0.5 else [t / 2, half_len, z / 2]
            if loader is None:
                _box(client, [c[0], c[1], z / 2], half, [*colors[k], 1.0])
                continue
            step = along * length / spec.wall_panels
            inward = np.array([-along[1], along[0]]) * t / 2  # the walls run counter-clockwise
            textured_panel(client, loader, spec.appearance, [c[0], c[1], z / 2], half,
                           a + step * k, a + step * (k + 1), inward, z, tuple(colors[k]),
                           (1, k, spec.wall_panels))


def segment_clearance(a: np.ndarray, b: np.ndarray, obstacles: np.ndarray) -> float:
    """Smallest distance (m) from the segment ``a -> b`` to the surface of any obstacle circle.

    ``obstacles`` has shape ``(k, 3)`` (x, y, radius); returns ``inf`` when there are none.
    """
    if len(obstacles) == 0:
        return math.inf
    a = np.asarray(a, dtype=float)
    d = np.asarray(b, dtype=float) - a
    rel = obstacles[:, :2] - a
    denom = float(d @ d)
    u = np.clip(rel @ d / denom, 0.0, 1.0) if denom > 0 else np.zeros(len(obstacles))
    closest = a + u[:, None] * d
    return float(np.min(np.linalg.norm(obstacles[:, :2] - closest, axis=1) - obstacles[:, 2]))


def place_clutter(spec: WorldSpec, start: StartPose, rng: np.random.Generator) -> np.ndarray:
    """Clutter boxes ``x, y, side`` (m), shape ``(count, 3)``, drawn from the world stream ``rng``.

    Boxes keep ``clutter.clearance`` from the start and every pillar, 0.3 m from the walls and
    from each other. :func:`build_world` draws them first from the world stream, so
    ``place_clutter(spec, start, default_rng(SeedSequence(seed).spawn(3)[0]))`` reproduces a
    recording's clutter without PyBullet.
    """
    c = spec.clutter
    placed: list[tuple[float, float, float]] = []
    keep = [(start.x, start.y, 0.0)] + [(lm.x, lm.y, lm.radius) for lm in spec.landmarks]
    for _ in range(c.count):
        for _attempt in range(1000):
            side = rng.uniform(c.min_size, c.max_size)
            half = side / 2
            x = rng.uniform(half + 0.3, spec.width - half - 0.3)
            y = rng.uniform(half + 0.3, spec.height - half - 0.3)
            r = half * math.sqrt(2)
            ok = all(math.hypot(x - kx, y - ky) > r + kr + c.clearance for kx, ky, kr in keep)
            ok = ok and all(math.hypot(x - px, y - py) > r + ps * 0.71 + 0.3 for px, py, ps in placed)
            if ok:
                placed.append((x, y, side))
                break
        else:
            raise ValueError(f"world.clutter.count = {c.count}: cannot place that many boxes with "
                             f"clearance {c.clearance} m in the arena")
    return np.array(placed, dtype=float).reshape(-1, 3)


def build_world(client: BulletClient, spec: WorldSpec, start: StartPose,
                rng: np.random.Generator) -> World:
    """Load the floor and build walls, pillars and clutter in ``client``.

    Parameters
    ----------
    rng : numpy.random.Generator
        The world stream (clutter placement and colours).

    A textured world (``spec.appearance``) gets its wall panels, pillars and floor from
    :mod:`scenarios.textured`, with the same collision shapes made in the same order and no
    draw from ``rng``; clutter keeps its plain colours.
    """
    if spec.appearance.textured:
        with texture_folder() as folder:
            return _build(client, spec, start, rng, TextureLoader(client, folder))
    return _build(client, spec, start, rng, None)


def _build(client: BulletClient, spec: WorldSpec, start: StartPose, rng: np.random.Generator,
           loader: TextureLoader | None) -> World:
    with quiet_c_output():
        client.loadURDF("plane.urdf", [spec.width / 2, spec.height / 2, 0.0])
    _walls(client, spec, loader)
    bodies: dict[int, int] = {}
    for lm in spec.landmarks:
        if loader is not None:
            # Turned to face away from the centre, so point-symmetric pillar pairs look alike.
            yaw = math.atan2(lm.y - spec.height / 2, lm.x - spec.width / 2)
            bodies[lm.id], _ = textured_pillar(client, loader, spec.appearance, lm.x, lm.y,
                                               lm.radius, lm.height, lm.color, yaw)
            continue
        vis = client.createVisualShape(pybullet.GEOM_CYLINDER, radius=lm.radius, length=lm.height,
                                       rgbaColor=[*lm.color, 1.0])
        col = client.createCollisionShape(pybullet.GEOM_CYLINDER, radius=lm.radius, height=lm.height)
        bodies[lm.id] = client.createMultiBody(baseMass=0, baseCollisionShapeIndex=col,
                                               baseVisualShapeIndex=vis,
                                               basePosition=[lm.x, lm.y, lm.height / 2])
    clutter = place_clutter(spec, start, rng)
    for x, y, side in clutter:
        rgb = rng.uniform(0.15, 0.95, size=3)
        _box(client, [x, y, spec.clutter.height / 2], [side / 2, side / 2, spec.clutter.height / 2],
             [*rgb, 1.0])
    if loader is not None and spec.appearance.floor:
        textured_floor(client, loader, spec.appearance, spec.width, spec.height)
    obstacles = np.concatenate([
        np.array([(lm.x, lm.y, lm.radius) for lm in spec.landmarks], dtype=float).reshape(-1, 3),
        np.column_stack([clutter[:, :2], clutter[:, 2] * math.sqrt(0.5)]) if len(clutter)
        else np.zeros((0, 3)),
    ])
    return World(client, spec, bodies, obstacles, clutter)
