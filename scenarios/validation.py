"""Checking spec values: the error that names a bad field, the size limits, and small checkers.

The spec tables (:mod:`scenarios.spec`, :mod:`scenarios.route`, :mod:`scenarios.family`) check
their fields in ``__post_init__`` with the helpers here; a bad value raises :class:`SpecError`
with the field's name, which :func:`scenarios.spec_io.parse_spec` extends to the field's full
path.
"""

from __future__ import annotations

import math
from typing import Any

__all__ = [
    "Color",
    "SpecError",
    "MAX_ARENA_M",
    "MAX_STEPS",
    "MAX_WALL_PANELS",
    "MAX_LANDMARKS",
    "MAX_CLUTTER",
    "MAX_NAME_LENGTH",
]

Color = tuple[float, float, float]


class SpecError(ValueError):
    """A bad spec value; ``field`` is the path of the offending field relative to its table."""

    def __init__(self, field_path: str, message: str) -> None:
        super().__init__(f"{field_path} {message}")
        self.field = field_path
        self.detail = message


#: Upper bounds that keep a spec within what this simulator can record in reasonable time and
#: memory (a typo such as ``steps = 10000000`` fails at load time, not after hours).
MAX_ARENA_M = 200.0  # m, arena width and height
MAX_STEPS = 100_000  # steps, one segment's and the whole route's
MAX_WALL_PANELS = 200  # panels per wall
MAX_LANDMARKS = 500  # pillars in one world
MAX_CLUTTER = 500  # clutter boxes in one world
MAX_NAME_LENGTH = 100  # characters of a scenario name
MAX_ODOMETRY_NOISE = 1.0  # each added odometry noise term (m or rad per step, per metre, per rad)
MIN_SPEED = 1e-3  # m/s, the slowest waypoint speed (slower routes take more than MAX_STEPS)


def _number(owner: Any, name: str, lo: float | None = None, hi: float | None = None,
            lo_open: bool = False, integer: bool = False) -> None:
    value = getattr(owner, name)
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SpecError(name, f"must be {kind}, got {value!r}")
    if integer and not isinstance(value, int):
        raise SpecError(name, f"must be an integer, got {value!r}")
    if not math.isfinite(value):
        raise SpecError(name, f"must be finite, got {value!r}")
    if lo is not None and (value <= lo if lo_open else value < lo):
        raise SpecError(name, f"must be {'>' if lo_open else '>='} {lo}, got {value!r}")
    if hi is not None and value > hi:
        raise SpecError(name, f"must be <= {hi}, got {value!r}")
    if not integer:
        object.__setattr__(owner, name, float(value))


def _rgb(value: Any, name: str) -> Color:
    if (not isinstance(value, (tuple, list)) or len(value) != 3
            or not all(isinstance(c, (int, float)) and not isinstance(c, bool) and 0 <= c <= 1
                       for c in value)):
        raise SpecError(name, f"must be [r, g, b] with each in [0, 1], got {value!r}")
    return tuple(float(c) for c in value)


def _color(owner: Any, name: str) -> None:
    object.__setattr__(owner, name, _rgb(getattr(owner, name), name))


def _choice(owner: Any, name: str, allowed: tuple[str, ...]) -> None:
    value = getattr(owner, name)
    if value not in allowed:
        raise SpecError(name, f"must be one of {', '.join(map(repr, allowed))}, got {value!r}")
