"""Decoding the ROS messages a bag import reads (:mod:`scenarios.rosbag`), from the message
objects ``rosbags`` deserialises: header stamps, planar poses, images as RGB, landmark markers.
"""

from __future__ import annotations

import io
import math

import numpy as np

__all__ = ["ODOMETRY", "IMAGE", "COMPRESSED_IMAGE", "POSE_STAMPED", "MARKER_ARRAY",
           "IMAGE_ENCODINGS", "stamp_ns", "yaw", "planar_pose", "image_rgb", "marker_readings"]

ODOMETRY = "nav_msgs/msg/Odometry"
IMAGE = "sensor_msgs/msg/Image"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"

#: ``sensor_msgs/msg/Image`` encodings read, and how each becomes RGB: (channels, channel order).
IMAGE_ENCODINGS = {"rgb8": (3, [0, 1, 2]), "bgr8": (3, [2, 1, 0]), "mono8": (1, [0, 0, 0]),
                   "rgba8": (4, [0, 1, 2]), "bgra8": (4, [2, 1, 0])}


def stamp_ns(msg) -> int:
    """A message's header stamp in nanoseconds."""
    s = msg.header.stamp
    return int(s.sec) * 1_000_000_000 + int(s.nanosec)


def yaw(q) -> float:
    """The yaw (rad) of a ``geometry_msgs/msg/Quaternion``."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def planar_pose(pose) -> tuple[float, float, float]:
    """``(x, y, yaw)`` of a ``geometry_msgs/msg/Pose``."""
    return float(pose.position.x), float(pose.position.y), yaw(pose.orientation)


def image_rgb(msg, msgtype: str) -> np.ndarray:
    """An image message as an RGB uint8 array ``(height, width, 3)``."""
    if msgtype == COMPRESSED_IMAGE:
        from PIL import Image, UnidentifiedImageError

        try:
            with Image.open(io.BytesIO(bytes(msg.data))) as img:
                return np.asarray(img.convert("RGB"), dtype=np.uint8)
        except (UnidentifiedImageError, OSError) as exc:
            raise ValueError(f"a {msg.format!r} image Pillow cannot decode ({exc})") from None
    enc = str(msg.encoding).lower()
    if enc not in IMAGE_ENCODINGS:
        raise ValueError(f"image encoding {msg.encoding!r} is not read; allowed: "
                         f"{', '.join(IMAGE_ENCODINGS)}")
    channels, order = IMAGE_ENCODINGS[enc]
    h, w, row = int(msg.height), int(msg.width), int(msg.step)
    data = np.asarray(msg.data, dtype=np.uint8)
    if h < 1 or w < 1 or row < w * channels or data.size < h * row:
        raise ValueError(f"a {h}x{w} {enc} image with step {row} and {data.size} bytes")
    pixels = data[: h * row].reshape(h, row)[:, : w * channels].reshape(h, w, channels)
    return np.ascontiguousarray(pixels[:, :, order])


def marker_readings(msg) -> np.ndarray:
    """A MarkerArray's ``ADD`` markers as rows ``id, range, bearing`` (robot frame)."""
    rows = []
    for m in msg.markers:
        if int(m.action) != 0:  # ADD (0); MODIFY is ADD's alias in ROS 2
            continue
        x, y = float(m.pose.position.x), float(m.pose.position.y)
        r = math.hypot(x, y)
        if r > 0:
            rows.append((float(m.id), r, math.atan2(y, x)))
    return np.array(rows, dtype=float).reshape(-1, 3)
