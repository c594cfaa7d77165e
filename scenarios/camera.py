"""The camera's spec: ``[sensors.camera]``, a forward perspective camera or a panoramic one.

Re-exported by :mod:`scenarios.spec`, whose :class:`~scenarios.spec.SensorsSpec` holds it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from scenarios.validation import SpecError, _choice, _number

__all__ = ["CameraSpec", "CAMERA_KINDS", "CAMERA_DEFAULTS", "PANORAMA_VERSION"]

#: The camera kinds (``sensors.camera.kind``).
CAMERA_KINDS: tuple[str, ...] = ("forward", "panoramic")
#: Bumped when the panorama's stitching changes; part of a panoramic spec's hash.
PANORAMA_VERSION = 1
#: Defaults by kind: (width, height, fov_deg, views). The panorama's 96 x 20 px is chosen a
#: priori: 3.75 degrees a column, square pixels at the horizon, rows spanning +-33 degrees of
#: elevation (about the forward camera's 74-degree vertical field), from 4 views of 90 degrees.
CAMERA_DEFAULTS: dict[str, tuple[int, int, float, int | None]] = {
    "forward": (64, 48, 90.0, None), "panoramic": (96, 20, 360.0, 4)}


@dataclass(frozen=True)
class CameraSpec:
    """The camera (TinyRenderer): resolution (px), horizontal field of view, mount height (m).

    ``kind = "forward"`` (the default): one perspective view ``fov_deg`` wide (default 64 x 48
    px, 90 degrees) from ``scenarios.sensors.CAMERA_FORWARD_OFFSET`` ahead of the robot.
    ``kind = "panoramic"``: a 360-degree cylindrical strip (default 96 x 20 px) stitched from
    ``views`` perspective views (3-12, default 4) around the robot's origin
    (:mod:`scenarios.panorama`); ``fov_deg`` is 360. Width, height and ``fov_deg`` left out take
    the kind's defaults (:data:`CAMERA_DEFAULTS`).
    """

    enabled: bool = True
    width: int | None = None
    height: int | None = None
    fov_deg: float | None = None
    mount_height: float = 0.6
    far: float = 30.0  # m, far clipping plane
    kind: str = "forward"
    views: int | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise SpecError("enabled", f"must be true or false, got {self.enabled!r}")
        _choice(self, "kind", CAMERA_KINDS)
        defaults = CAMERA_DEFAULTS[self.kind]
        for name, value in zip(("width", "height", "fov_deg", "views"), defaults):
            if getattr(self, name) is None:
                object.__setattr__(self, name, value)
        _number(self, "width", lo=1, hi=1024, integer=True)
        _number(self, "height", lo=1, hi=1024, integer=True)
        _number(self, "mount_height", lo=0, lo_open=True)
        _number(self, "far", lo=0.5)
        if self.kind == "forward":
            _number(self, "fov_deg", lo=0, lo_open=True, hi=170.0)
            if self.views is not None:
                raise SpecError("views", 'applies to kind = "panoramic" only')
            return
        if self.fov_deg != 360.0:
            raise SpecError("fov_deg", f"of a panoramic camera is 360, got {self.fov_deg!r}")
        object.__setattr__(self, "fov_deg", 360.0)
        _number(self, "views", lo=3, hi=12, integer=True)
        if self.width < 2 * self.views:
            raise SpecError("width", f"= {self.width} must be >= 2 columns per view "
                            f"({2 * self.views} for {self.views} views)")
        # Rows span tan(elevation) in [-t, t] with square pixels at the horizon: at most +-60
        # degrees, and each view must cover t / cos(half a view) within a 150-degree field.
        t = self.height * math.pi / self.width
        if t > math.tan(math.radians(60.0)) or (
                t / math.cos(math.pi / self.views) > math.tan(math.radians(75.0))):
            raise SpecError("height", f"= {self.height} is too tall for a {self.width}-column "
                            f"panorama of {self.views} views: its rows would span "
                            f"+-{math.degrees(math.atan(t)):.0f} degrees of elevation (at most "
                            f"+-60, and {self.views} views cover less): lower height or raise width")

    @property
    def panoramic(self) -> bool:
        """Whether this is the 360-degree panoramic camera."""
        return self.kind == "panoramic"
