"""Textured surfaces in PyBullet: wall panels, pillars and the floor of a textured world.

:func:`scenarios.world.build_world` calls these when ``world.appearance.kind = "textured"``. Each
surface is a mesh (a quad for a wall panel's inner face and the floor, the side of a cylinder for
a pillar) with texture coordinates, carrying a texture of :mod:`scenarios.appearance` loaded into
TinyRenderer (``loadTexture``, ``changeVisualShape(textureUniqueId=...)``). The collision shapes
are those of the plain world, made in the same order, so the physics, the landmark sensor's rays
and therefore the route and the odometry are the same under either appearance; the floor's quad
has no collision shape and is made last.

Textures are written as PNG files into a temporary folder only long enough to be loaded.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np

from scenarios.appearance import Appearance, floor_texture, surface_texture, texture_pixels
from scenarios.bullet import BulletClient, pybullet

__all__ = ["TextureLoader", "textured_panel", "textured_pillar", "textured_floor",
           "PILLAR_SEGMENTS"]

PILLAR_SEGMENTS = 24  # facets of a pillar's side mesh
FLOOR_LIFT = 0.002  # m the floor's quad sits above the ground plane


class TextureLoader:
    """Loads uint8 RGB arrays into a client's TinyRenderer as textures, once per key."""

    def __init__(self, client: BulletClient, folder: str | Path) -> None:
        self.client, self.folder = client, Path(folder)
        self._ids: dict[tuple, int] = {}

    def load(self, key: tuple, make) -> int:
        """The texture id for ``key``; ``make()`` gives its ``(h, w, 3)`` uint8 array the first time."""
        if key not in self._ids:
            from PIL import Image

            path = self.folder / f"t{len(self._ids)}.png"
            Image.fromarray(np.ascontiguousarray(make())).save(path)
            self._ids[key] = self.client.loadTexture(str(path))
        return self._ids[key]


def _quads(n_quads: int) -> list[int]:
    """Triangle indices of ``n_quads`` quads (vertices 4i..4i+3). TinyRenderer culls back faces:
    each quad is seen only from where its vertices run counter-clockwise."""
    out: list[int] = []
    for q in range(n_quads):
        a, b, c, d = 4 * q, 4 * q + 1, 4 * q + 2, 4 * q + 3
        out += [a, b, c, a, c, d]
    return out


def _mesh_body(client: BulletClient, vertices, uvs, normals, position, collision: int,
               texture: int) -> int:
    vis = client.createVisualShape(pybullet.GEOM_MESH, vertices=vertices,
                                   indices=_quads(len(vertices) // 4), uvs=uvs,
                                   normals=normals, rgbaColor=[1, 1, 1, 1])
    body = client.createMultiBody(baseMass=0, baseCollisionShapeIndex=collision,
                                  baseVisualShapeIndex=vis, basePosition=list(position))
    client.changeVisualShape(body, -1, textureUniqueId=texture, rgbaColor=[1, 1, 1, 1])
    return body


def textured_panel(client: BulletClient, loader: TextureLoader, app: Appearance, center,
                   half_extents, p0, p1, inward, height: float, color, key: tuple) -> int:
    """A wall panel: the plain world's collision box at ``center`` and a textured quad on its
    inner face, from ``p0`` to ``p1`` (the panel's ends on the wall's centre line, in the wall's
    running direction) offset by ``inward`` (the vector from the centre line to the inner face)."""
    length = math.dist(p0, p1)
    w_px, h_px = texture_pixels(length, app.texels_per_m), texture_pixels(height, app.texels_per_m)
    tex = loader.load(("panel", tuple(color), key, w_px, h_px),
                      lambda: surface_texture(app, color, key, h_px, w_px))
    col = client.createCollisionShape(pybullet.GEOM_BOX, halfExtents=half_extents)
    c = np.asarray(center, dtype=float)
    a = np.asarray(p0, dtype=float) + inward - c[:2]  # local to the body's position
    b = np.asarray(p1, dtype=float) + inward - c[:2]
    z0, z1 = -c[2], height - c[2]
    # Seen from inside, the end the wall runs towards (p1) is on the left: texture column 0
    # (and the quad runs counter-clockwise, so it faces the arena).
    vertices = [[b[0], b[1], z0], [a[0], a[1], z0], [a[0], a[1], z1], [b[0], b[1], z1]]
    uvs = [[0, 0], [1, 0], [1, 1], [0, 1]]
    n = (np.asarray(inward) / np.linalg.norm(inward)).tolist() + [0.0]  # faces the arena
    return _mesh_body(client, vertices, uvs, [n] * 4, c, col, tex)


def textured_pillar(client: BulletClient, loader: TextureLoader, app: Appearance, x: float,
                    y: float, radius: float, height: float, color, yaw: float) -> tuple[int, int]:
    """A pillar: the plain world's collision cylinder and a textured side mesh turned by ``yaw``
    (rad) about its axis. Returns ``(body, collision shape)``."""
    circ = 2 * math.pi * radius
    w_px, h_px = texture_pixels(circ, app.texels_per_m), texture_pixels(height, app.texels_per_m)
    key = (2,)
    tex = loader.load(("pillar", tuple(color), w_px, h_px),
                      lambda: surface_texture(app, color, key, h_px, w_px))
    col = client.createCollisionShape(pybullet.GEOM_CYLINDER, radius=radius, height=height)
    vertices, uvs, normals = [], [], []
    for j in range(PILLAR_SEGMENTS):
        quad = []
        for k in (j, j + 1):
            phi = yaw + 2 * math.pi * k / PILLAR_SEGMENTS
            quad.append((math.cos(phi), math.sin(phi), k / PILLAR_SEGMENTS))
        (c0, s0, u0), (c1, s1, u1) = quad
        vertices += [[radius * c0, radius * s0, -height / 2], [radius * c1, radius * s1, -height / 2],
                     [radius * c1, radius * s1, height / 2], [radius * c0, radius * s0, height / 2]]
        uvs += [[u0, 0], [u1, 0], [u1, 1], [u0, 1]]
        normals += [[c0, s0, 0], [c1, s1, 0], [c1, s1, 0], [c0, s0, 0]]
    body = _mesh_body(client, vertices, uvs, normals, (x, y, height / 2), col, tex)
    return body, col


def textured_floor(client: BulletClient, loader: TextureLoader, app: Appearance, width: float,
                   height: float) -> int:
    """A textured quad over the arena ``[0, width] x [0, height]``, without a collision shape."""
    per_m = app.texels_per_m / 2
    w_px, h_px = texture_pixels(width, per_m), texture_pixels(height, per_m)
    tex = loader.load(("floor", w_px, h_px), lambda: floor_texture(app, h_px, w_px))
    vertices = [[0, 0, 0], [width, 0, 0], [width, height, 0], [0, height, 0]]
    uvs = [[0, 0], [1, 0], [1, 1], [0, 1]]
    return _mesh_body(client, vertices, uvs, [[0, 0, 1]] * 4, (0.0, 0.0, FLOOR_LIFT), -1, tex)


def texture_folder() -> tempfile.TemporaryDirectory:
    """A temporary folder for the texture files of one build."""
    return tempfile.TemporaryDirectory(prefix="ratslam2-textures-")
