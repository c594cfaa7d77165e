"""What a bag import is told: which topics make an episode, and what a bag does not say.

:class:`BagTopics` names the topics by role (:data:`ALLOWED_TYPES`: the message types each role
accepts); :class:`BagImportConfig` holds what the episode's
:class:`~ratslam2.core.setup.SensorSetup` needs and a bag lacks (nominal noise, the camera's
field of view, the time base, the image size). :func:`scenarios.rosbag.read_bag` reads a bag
with them; the module docstring there gives the rules.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ratslam2.core.config import check_choice, check_integer, check_positive, check_range
from ratslam2.core.setup import OdometryNoise
from scenarios.ros_messages import (
    COMPRESSED_IMAGE,
    IMAGE,
    MARKER_ARRAY,
    ODOMETRY,
    POSE_STAMPED,
)

__all__ = ["ALLOWED_TYPES", "TIME_BASES", "BagImportConfig", "BagTopics"]

#: The message types each role accepts.
ALLOWED_TYPES = {
    "odometry": (ODOMETRY,),
    "image": (IMAGE, COMPRESSED_IMAGE),
    "truth": (ODOMETRY, POSE_STAMPED),
    "landmarks": (MARKER_ARRAY,),
}

#: What a message's time is: its header stamp, or the time the bag recorded it at.
TIME_BASES = ("header", "log")

@dataclass(frozen=True)
class BagTopics:
    """The topics of a bag that make an episode.

    Parameters
    ----------
    odometry : str
        The odometry topic (``nav_msgs/msg/Odometry``); one step per message after the first.
    truth : str
        The ground-truth topic (``nav_msgs/msg/Odometry`` or ``geometry_msgs/msg/PoseStamped``).
    image : str or None
        The camera topic (``sensor_msgs/msg/Image`` or ``sensor_msgs/msg/CompressedImage``).
    landmarks : str or None
        The landmark topic (``visualization_msgs/msg/MarkerArray``, robot frame).
    """

    odometry: str
    truth: str
    image: str | None = None
    landmarks: str | None = None

    def roles(self) -> dict[str, str]:
        """``role -> topic`` for the topics given."""
        return {role: topic for role, topic in (("odometry", self.odometry), ("truth", self.truth),
                                                ("image", self.image),
                                                ("landmarks", self.landmarks)) if topic}


@dataclass(frozen=True)
class BagImportConfig:
    """What a bag does not say and the episode's :class:`SensorSetup` needs.

    Parameters
    ----------
    margin : float
        Added on every side of the truth's extent to make ``SensorSetup.bounds`` (m, >= 0; ours).
    odometry_noise : OdometryNoise
        The odometry's nominal noise (unknown from a bag; zero by default, or a calibration's,
        :func:`scenarios.odometry_model.load_calibration`).
    camera_field_of_view : float
        The camera's horizontal field of view (rad, in (0, 2 pi]; an image message does not carry
        it; 90 degrees by default, ours).
    range_sigma : float
        The landmark sensor's nominal range noise (m, > 0; unknown from a bag, ours: 0.1 m).
    bearing_sigma : float
        Its nominal bearing noise (rad, > 0; ours: 0.05 rad).
    time_base : str
        ``"header"``: every message's time is its header stamp; ``"log"``: the time the bag
        recorded it at (for headers left unstamped).
    image_size : tuple of int or None
        ``(width, height)`` in pixels (each >= 1) that every kept image is area-averaged to, or
        None to keep the bag's size (the default). The estimators shrink views far more (RatSLAM
        2.0 to 12 x 8), so a long log loses nothing by being imported small.
    max_truth_gap : float
        The longest gap between two truth messages (s, > 0) that a step may be interpolated
        across (ours: 1 s, ten periods of a 10 Hz truth; a GPS at 1 Hz still passes).
    """

    margin: float = 1.0
    odometry_noise: OdometryNoise = field(default_factory=OdometryNoise)
    camera_field_of_view: float = math.radians(90.0)
    range_sigma: float = 0.1
    bearing_sigma: float = 0.05
    time_base: str = "header"
    image_size: tuple[int, int] | None = None  # px (width, height); None: the bag's
    max_truth_gap: float = 1.0  # s

    def __post_init__(self) -> None:
        check_choice("BagImportConfig", "time_base", self.time_base, TIME_BASES)
        if self.image_size is not None:
            size = tuple(self.image_size) if isinstance(self.image_size, (tuple, list)) else ()
            if len(size) != 2:
                raise ValueError("BagImportConfig.image_size must be (width, height) in pixels or "
                                 f"None, got {self.image_size!r}")
            for axis, value in zip(("width", "height"), size):
                check_integer("BagImportConfig", f"image_size {axis}", value, minimum=1, unit="px")
            object.__setattr__(self, "image_size", (int(size[0]), int(size[1])))
        check_positive("BagImportConfig", "max_truth_gap", self.max_truth_gap)
        check_positive("BagImportConfig", "margin", self.margin, allow_zero=True)
        check_range("BagImportConfig", "camera_field_of_view", self.camera_field_of_view,
                    0.0, 2 * math.pi, low_open=True)
        check_positive("BagImportConfig", "range_sigma", self.range_sigma)
        check_positive("BagImportConfig", "bearing_sigma", self.bearing_sigma)
        if not isinstance(self.odometry_noise, OdometryNoise):
            raise ValueError("BagImportConfig.odometry_noise must be an OdometryNoise, got "
                             f"{type(self.odometry_noise).__name__}")
