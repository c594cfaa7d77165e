"""How a world looks: the ``[world.appearance]`` table and the textures of a textured world.

``kind = "plain"`` (the default) is the flat-coloured world of :mod:`scenarios.world`: each wall
panel one colour, brightness stepped along the wall. ``kind = "textured"`` puts a texture on
every wall panel, every pillar and the floor, drawn from ``seed``. The patterns are chosen from
``kinds`` and span several spatial scales, as indoor surfaces do:

- ``noise``: value noise, two octaves of a random lattice (cells of 3-24 texels), smoothly
  interpolated: stains, plaster, carpet;
- ``stripes``: a square wave of random orientation (0-180 degrees) and period (4-32 texels);
- ``bricks``: courses of bricks with mortar lines, laid horizontally or vertically, brick
  length 8-40 texels, course height a third to a half of that;
- ``posters``: a background with 3-8 random shapes (discs, rectangles, triangles) of random
  sizes and colours.

Every texture mixes the surface's own colour (the plain world's colour of that panel or
pillar) with a second colour by its pattern, so the wall's colour still tells walls apart.

Determinism and look-alike places: a surface's texture is drawn from a generator seeded by
``SeedSequence([seed, *key])``, where the key is what the plain world makes the surface look
like (its colour, and a panel's index and count along its wall). Surfaces that look alike in the
plain world (a mirrored wall, a pillar copying another's colour) therefore get the same texture,
and a family's ``alike``/``mirror`` knobs still make look-alike places; every other surface gets
its own. With ``symmetric = true`` the floor texture is point-symmetric about the arena's centre
(as a mirrored family's walls and pillars are). No draw touches the run seed's streams, so a
world's geometry, route and noise are the same under either appearance.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenarios.validation import SpecError, _number

__all__ = ["Appearance", "APPEARANCES", "TEXTURE_KINDS", "TEXTURE_VERSION", "surface_texture",
           "floor_texture", "texture_pixels", "MAX_TEXTURE_PX"]

#: The appearance kinds (``world.appearance.kind``).
APPEARANCES: tuple[str, ...] = ("plain", "textured")
#: The texture patterns (``world.appearance.kinds``).
TEXTURE_KINDS: tuple[str, ...] = ("noise", "stripes", "bricks", "posters")
#: Bumped when the texture drawing changes; part of a textured spec's hash, so cached episodes
#: of textured worlds are recorded again.
TEXTURE_VERSION = 1
#: The largest texture side (texels); a bigger surface has coarser texels.
MAX_TEXTURE_PX = 1024


@dataclass(frozen=True)
class Appearance:
    """``[world.appearance]``: plain (flat colours) or textured surfaces.

    Attributes
    ----------
    kind : str
        ``"plain"`` or ``"textured"``.
    seed : int
        Seeds every texture draw (>= 0); a drawn world gets one from its own stream.
    kinds : tuple of str
        The patterns to choose from (each surface picks one uniformly), from
        :data:`TEXTURE_KINDS`.
    texels_per_m : float
        Texture resolution on walls and pillars (texels per metre, 4-128); chosen a priori so a
        texel at 5 m spans about a pixel of the 64x48, 90-degree camera (12 cm per pixel at 5 m
        needs 8 texels per metre; 32 keeps the finest pattern below the camera's resolution at
        1-2 m).
    floor : bool
        Texture the floor too (at half of ``texels_per_m``); else the floor stays plain.
    symmetric : bool
        Make the floor texture point-symmetric about the arena's centre (for mirrored worlds).
    contrast : float
        How far (0-1) a pattern moves a surface's colour towards its second colour.
    """

    kind: str = "plain"
    seed: int = 0
    kinds: tuple[str, ...] = TEXTURE_KINDS
    texels_per_m: float = 32.0
    floor: bool = True
    symmetric: bool = False
    contrast: float = 0.7

    def __post_init__(self) -> None:
        if self.kind not in APPEARANCES:
            raise SpecError("kind", f"must be one of {', '.join(map(repr, APPEARANCES))}, "
                            f"got {self.kind!r}")
        _number(self, "seed", lo=0, hi=2**63 - 1, integer=True)
        if not isinstance(self.kinds, (tuple, list)) or not self.kinds:
            raise SpecError("kinds", f"must list one or more of {', '.join(TEXTURE_KINDS)}")
        for i, k in enumerate(self.kinds):
            if k not in TEXTURE_KINDS:
                raise SpecError(f"kinds[{i}]", f"must be one of "
                                f"{', '.join(map(repr, TEXTURE_KINDS))}, got {k!r}")
        if len(set(self.kinds)) != len(self.kinds):
            raise SpecError("kinds", f"lists a kind twice: {list(self.kinds)!r}")
        object.__setattr__(self, "kinds", tuple(self.kinds))
        _number(self, "texels_per_m", lo=4.0, hi=128.0)
        _number(self, "contrast", lo=0.0, hi=1.0)
        for name in ("floor", "symmetric"):
            if not isinstance(getattr(self, name), bool):
                raise SpecError(name, f"must be true or false, got {getattr(self, name)!r}")

    @property
    def textured(self) -> bool:
        """Whether surfaces carry textures."""
        return self.kind == "textured"


def texture_pixels(length_m: float, texels_per_m: float) -> int:
    """Texels along a surface side of ``length_m`` metres (at least 8, at most
    :data:`MAX_TEXTURE_PX`)."""
    return int(min(MAX_TEXTURE_PX, max(8, round(length_m * texels_per_m))))


def _color_key(color) -> list[int]:
    return [int(round(float(c) * 1000)) for c in color]


def _value_noise(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    """Two octaves of value noise on an ``(h, w)`` grid, values in [0, 1]."""
    out = np.zeros((h, w))
    cell = float(rng.uniform(8, 24))
    for amp in (0.65, 0.35):
        gh, gw = int(np.ceil(h / cell)) + 2, int(np.ceil(w / cell)) + 2
        lattice = rng.random((gh, gw))
        y, x = np.arange(h) / cell, np.arange(w) / cell
        y0, x0 = y.astype(int), x.astype(int)
        fy, fx = y - y0, x - x0
        sy, sx = fy * fy * (3 - 2 * fy), fx * fx * (3 - 2 * fx)  # smoothstep
        a = lattice[y0][:, x0] * (1 - sx) + lattice[y0][:, x0 + 1] * sx
        b = lattice[y0 + 1][:, x0] * (1 - sx) + lattice[y0 + 1][:, x0 + 1] * sx
        out += amp * (a * (1 - sy)[:, None] + b * sy[:, None])
        cell = max(3.0, cell / 3)
    lo, hi = out.min(), out.max()
    return (out - lo) / (hi - lo) if hi > lo else out


def _stripes(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    angle = rng.uniform(0, np.pi)
    period = rng.uniform(4, 32)
    yy, xx = np.mgrid[0:h, 0:w]
    phase = (xx * np.cos(angle) + yy * np.sin(angle)) / period + rng.random()
    return (np.mod(phase, 1.0) < rng.uniform(0.3, 0.7)).astype(float)


def _bricks(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    length = rng.uniform(8, 40)
    course = length * rng.uniform(0.33, 0.5)
    mortar = max(1.0, course * 0.15)
    vertical = rng.random() < 0.5
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    if vertical:
        xx, yy = yy, xx
    row = np.floor(yy / course)
    shift = np.where(row % 2 == 1, length / 2, 0.0)
    in_joint = (np.mod(yy, course) < mortar) | (np.mod(xx + shift, length) < mortar)
    shade = rng.uniform(0.55, 1.0, size=(int(row.max()) + 2,))  # each course its own tone
    return np.where(in_joint, 0.0, shade[row.astype(int)])


def _posters(rng: np.random.Generator, h: int, w: int) -> np.ndarray:
    out = np.full((h, w), rng.uniform(0.0, 0.3))
    yy, xx = np.mgrid[0:h, 0:w].astype(float)
    scale = min(h, w)
    for _ in range(int(rng.integers(3, 9))):
        cx, cy = rng.uniform(0, w), rng.uniform(0, h)
        r = rng.uniform(0.1, 0.45) * scale
        shape = int(rng.integers(3))
        if shape == 0:
            mask = (xx - cx) ** 2 + (yy - cy) ** 2 < r * r
        elif shape == 1:
            mask = (np.abs(xx - cx) < r) & (np.abs(yy - cy) < r * rng.uniform(0.3, 1.0))
        else:
            mask = (yy > cy - r) & (yy < cy + r) & (np.abs(xx - cx) < (yy - (cy - r)) / 2)
        out[mask] = rng.uniform(0.3, 1.0)
    return out


_PATTERNS = {"noise": _value_noise, "stripes": _stripes, "bricks": _bricks, "posters": _posters}


def _paint(rng: np.random.Generator, base, pattern: np.ndarray, contrast: float) -> np.ndarray:
    """``base`` mixed with a random second colour by ``pattern`` (0-1): uint8 RGB."""
    second = rng.uniform(0.0, 1.0, size=3)
    base = np.asarray(base, dtype=float)
    mix = contrast * pattern[..., None]
    rgb = base * (1 - mix) + second * mix
    return np.round(np.clip(rgb, 0.0, 1.0) * 255).astype(np.uint8)


def surface_texture(app: Appearance, color, key: tuple[int, ...], height_px: int,
                    width_px: int) -> np.ndarray:
    """The texture of one wall panel or pillar: shape ``(height_px, width_px, 3)``, uint8 RGB.

    Row 0 is the top of the surface, column 0 its left end as seen from inside the arena.
    ``color`` is the surface's plain colour and ``key`` the rest of what the plain world makes
    it look like (see the module docstring); equal inputs give equal textures.
    """
    rng = np.random.default_rng(np.random.SeedSequence([app.seed, *_color_key(color), *key]))
    kind = app.kinds[int(rng.integers(len(app.kinds)))]
    pattern = _PATTERNS[kind](rng, height_px, width_px)
    return _paint(rng, color, pattern, app.contrast)


def floor_texture(app: Appearance, height_px: int, width_px: int) -> np.ndarray:
    """The floor's texture: shape ``(height_px, width_px, 3)``, uint8 RGB; row 0 is the arena's
    north edge, column 0 its west edge. Value noise over a grey, with a few posters (rugs);
    point-symmetric about the centre when ``app.symmetric``."""
    rng = np.random.default_rng(np.random.SeedSequence([app.seed, 0xF1008]))
    pattern = 0.6 * _value_noise(rng, height_px, width_px) + 0.4 * _posters(rng, height_px, width_px)
    tex = _paint(rng, (0.55, 0.55, 0.55), pattern, app.contrast)
    if app.symmetric:
        half = height_px // 2
        tex[height_px - half:] = tex[:half][::-1, ::-1]
        if height_px % 2:  # the middle row is symmetric about its own centre
            mid = tex[half]
            tex[half] = np.where(np.arange(width_px)[:, None] < width_px // 2, mid, mid[::-1])
    return tex
