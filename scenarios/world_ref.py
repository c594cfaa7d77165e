"""World references: ``FAMILY[+AXIS...]:SPLIT:WORLD``, one drawn world of a scenario family.

``rooms:test:7`` is world 7 of the ``test`` split of family ``rooms``, plain and seen by the
forward camera; the paired axes are suffixes of the family, in any order, each at most once:
``rooms+textured:test:7``, ``rooms+panoramic:test:7``, ``rooms+textured+panoramic:test:7``
(``+plain`` and ``+forward`` name the defaults). Re-exported by :mod:`scenarios.family`.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from scenarios.appearance import APPEARANCES
from scenarios.camera import CAMERA_KINDS

__all__ = ["WorldRef", "world_ref", "parse_world_ref"]


def _check_axes(appearance: str, camera: str) -> None:
    if appearance not in APPEARANCES:
        raise ValueError(f"appearance must be one of {', '.join(APPEARANCES)}, got {appearance!r}")
    if camera not in CAMERA_KINDS:
        raise ValueError(f"camera must be one of {', '.join(CAMERA_KINDS)}, got {camera!r}")


@dataclass(frozen=True)
class WorldRef:
    """A reference ``FAMILY[+AXIS...]:SPLIT:WORLD`` to one drawn world (see :func:`world_ref`)."""

    family: str
    split: str
    world: int
    appearance: str = "plain"
    camera: str = "forward"

    @property
    def label(self) -> str:
        """The family with its non-default axes, e.g. ``"rooms+textured"``: what tables group by."""
        return world_ref(self.family, self.split, self.world, self.appearance,
                         self.camera).split(":")[0]


def world_ref(family: str, split: str, index: int, appearance: str = "plain",
              camera: str = "forward") -> str:
    """``"FAMILY:SPLIT:WORLD"`` with the non-default axes as suffixes of the family, e.g.
    ``"rooms:test:7"``, ``"rooms+textured:test:7"``, ``"rooms+textured+panoramic:test:7"``."""
    _check_axes(appearance, camera)
    axes = "".join(f"+{a}" for a in (appearance, camera) if a not in ("plain", "forward"))
    return f"{family}{axes}:{split}:{int(index)}"


_REF = re.compile(r"([A-Za-z0-9_./~-]+)((?:\+[A-Za-z0-9_.-]*)*):(tune|test):(\d+)")  # a family name or a path
_AXES = {"plain": "appearance", "textured": "appearance", "forward": "camera",
         "panoramic": "camera"}


def parse_world_ref(text: str) -> WorldRef | None:
    """The :class:`WorldRef` of ``text`` when it reads ``FAMILY[+AXIS...]:SPLIT:WORLD``, else None.

    The axes (``+plain`` or ``+textured``, ``+forward`` or ``+panoramic``) come in any order,
    each axis at most once; a suffix that is neither, or a second value of one axis, raises
    ValueError naming it.
    """
    m = _REF.fullmatch(str(text).strip())
    if not m:
        return None
    axes: dict[str, str] = {}
    for suffix in m[2].split("+")[1:]:
        axis = _AXES.get(suffix)
        if axis is None:
            raise ValueError(f"world reference {text!r}: unknown axis {suffix!r}; allowed: "
                             f"+plain or +textured (appearance), +forward or +panoramic (camera)")
        if axis in axes:
            raise ValueError(f"world reference {text!r}: the {axis} is given twice "
                             f"({axes[axis]!r} and {suffix!r})")
        axes[axis] = suffix
    return WorldRef(m[1], m[3], int(m[4]), axes.get("appearance", "plain"),
                    axes.get("camera", "forward"))
