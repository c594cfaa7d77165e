"""Small ROS 1 and ROS 2 bags written with ``rosbags`` itself (typestore serialisation), for the
bag importer's tests: a known stream of poses, images and landmark markers."""

from __future__ import annotations

import io
import math
from pathlib import Path

import numpy as np

KINDS = ("ros2-sqlite3", "ros2-mcap", "ros1")
#: The truth's frame is the odometry's moved by this (m): an estimator starts at the truth's pose.
OFFSET = (10.0, -3.0)
#: The drive's forward speed (m/s) and turn rate (rad/s).
SPEED, TURN_RATE = 0.5, 0.4


def typestore(kind: str):
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC if kind == "ros1" else Stores.LATEST)


def _header(ts, stamp_ns: int, frame: str = "odom"):
    T = ts.types["builtin_interfaces/msg/Time"]
    H = ts.types["std_msgs/msg/Header"]
    stamp = T(sec=int(stamp_ns // 1_000_000_000), nanosec=int(stamp_ns % 1_000_000_000))
    if "seq" in H.__dataclass_fields__:
        return H(seq=0, stamp=stamp, frame_id=frame)
    return H(stamp=stamp, frame_id=frame)


def _pose(ts, x: float, y: float, yaw: float):
    P, Pt, Q = (ts.types[f"geometry_msgs/msg/{n}"] for n in ("Pose", "Point", "Quaternion"))
    return P(position=Pt(x=float(x), y=float(y), z=0.0),
             orientation=Q(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))


def odometry(ts, stamp_ns: int, x: float, y: float, yaw: float):
    g = ts.types
    V3 = g["geometry_msgs/msg/Vector3"]
    twist = g["geometry_msgs/msg/TwistWithCovariance"](
        twist=g["geometry_msgs/msg/Twist"](linear=V3(x=0.0, y=0.0, z=0.0),
                                           angular=V3(x=0.0, y=0.0, z=0.0)),
        covariance=np.zeros(36))
    return g["nav_msgs/msg/Odometry"](
        header=_header(ts, stamp_ns), child_frame_id="base_link",
        pose=g["geometry_msgs/msg/PoseWithCovariance"](pose=_pose(ts, x, y, yaw),
                                                      covariance=np.zeros(36)),
        twist=twist)


def pose_stamped(ts, stamp_ns: int, x: float, y: float, yaw: float):
    return ts.types["geometry_msgs/msg/PoseStamped"](header=_header(ts, stamp_ns, "map"),
                                                     pose=_pose(ts, x, y, yaw))


def image(ts, stamp_ns: int, rgb: np.ndarray, encoding: str = "rgb8", pad: int = 0):
    """An Image of ``rgb`` (h, w, 3) in ``encoding`` (rgb8, bgr8 or mono8: channel 0), rows
    padded by ``pad`` bytes."""
    h, w, _ = rgb.shape
    pixels = {"rgb8": rgb, "bgr8": rgb[:, :, ::-1], "mono8": rgb[:, :, :1]}[encoding]
    rows = pixels.reshape(h, -1)
    rows = np.concatenate([rows, np.zeros((h, pad), dtype=np.uint8)], axis=1)
    return ts.types["sensor_msgs/msg/Image"](
        header=_header(ts, stamp_ns, "camera"), height=h, width=w, encoding=encoding,
        is_bigendian=0, step=rows.shape[1], data=np.ascontiguousarray(rows).reshape(-1))


def compressed_image(ts, stamp_ns: int, rgb: np.ndarray, fmt: str = "png"):
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format=fmt.upper())
    return ts.types["sensor_msgs/msg/CompressedImage"](
        header=_header(ts, stamp_ns, "camera"), format=fmt,
        data=np.frombuffer(buf.getvalue(), dtype=np.uint8))


def marker_array(ts, stamp_ns: int, landmarks, action: int = 0):
    """A MarkerArray of ``(id, x, y)`` in the robot frame."""
    g = ts.types
    M = g["visualization_msgs/msg/Marker"]
    fields = M.__dataclass_fields__
    markers = []
    for lid, x, y in landmarks:
        kw = dict(
            header=_header(ts, stamp_ns, "base_link"), ns="landmarks", id=int(lid), type=2,
            action=action, pose=_pose(ts, x, y, 0.0),
            scale=g["geometry_msgs/msg/Vector3"](x=0.1, y=0.1, z=0.1),
            color=g["std_msgs/msg/ColorRGBA"](r=1.0, g=0.0, b=0.0, a=1.0),
            lifetime=g["builtin_interfaces/msg/Duration"](sec=0, nanosec=0),
            frame_locked=False, points=[], colors=[], text="", mesh_resource="",
            mesh_use_embedded_materials=False)
        if "texture_resource" in fields:
            kw.update(texture_resource="", uv_coordinates=[],
                      texture=g["sensor_msgs/msg/CompressedImage"](
                          header=_header(ts, 0, ""), format="", data=np.zeros(0, np.uint8)),
                      mesh_file=g["visualization_msgs/msg/MeshFile"](filename="",
                                                                      data=np.zeros(0, np.uint8)))
        markers.append(M(**{k: v for k, v in kw.items() if k in fields}))
    return g["visualization_msgs/msg/MarkerArray"](markers=markers)


def write_bag(path: Path, kind: str, topics: dict, ts=None) -> Path:
    """Write ``topics`` (``name -> (msgtype, [(log time ns, message), ...])``) as a bag of ``kind``
    (:data:`KINDS`) at ``path`` (a ``.bag`` file for ROS 1, a folder for ROS 2); returns it."""
    ts = ts or typestore(kind)
    if kind == "ros1":
        from rosbags.rosbag1 import Writer

        writer, serialise = Writer(path), ts.serialize_ros1
    else:
        from rosbags.rosbag2 import StoragePlugin, Writer

        plugin = StoragePlugin.MCAP if kind == "ros2-mcap" else StoragePlugin.SQLITE3
        writer, serialise = Writer(path, version=9, storage_plugin=plugin), ts.serialize_cdr
    with writer:
        for name, (msgtype, messages) in topics.items():
            con = writer.add_connection(name, msgtype, typestore=ts)
            for t, msg in messages:
                writer.write(con, int(t), serialise(msg, msgtype))
    return path


def stream(n: int = 12, seed: int = 0, jitter: float = 0.3):
    """A known drive: odometry poses at uneven times (0.1 s nominal) on an arc at :data:`SPEED`
    and :data:`TURN_RATE`, a truth moved by :data:`OFFSET` from them, a 6x8 image 10 ms after
    every third odometry message from the second, and a landmark array 10 ms before every other
    one from the second.

    Returns a dict of arrays: ``odo_ns`` (n,), ``odo`` (n, 3), ``truth_ns`` (m,), ``truth``
    (m, 3), ``img_ns`` (k,), ``images`` (k, 6, 8, 3), ``lm_ns`` (j,), ``landmarks`` (list of
    (id, x, y) rows per array, robot frame).
    """
    rng = np.random.default_rng(seed)
    dt = 0.1 * (1 + jitter * rng.uniform(-1, 1, n - 1))
    t = 5.0 + np.r_[0.0, np.cumsum(dt)]  # a bag's clock does not start at zero
    v, w = SPEED, TURN_RATE
    yaw = 0.3 + w * (t - t[0])
    x = 2.0 + np.cumsum(np.r_[0.0, v * dt * np.cos(yaw[:-1])])
    y = -1.0 + np.cumsum(np.r_[0.0, v * dt * np.sin(yaw[:-1])])
    odo = np.column_stack([x, y, np.angle(np.exp(1j * yaw))])
    # the truth at every odometry time, between them and a little beyond both ends
    truth_t = np.sort(np.r_[t[0] - 0.05, t, 0.5 * (t[:-1] + t[1:]), t[-1] + 0.05])
    truth = np.column_stack([np.interp(truth_t, t, x) + OFFSET[0], np.interp(truth_t, t, y) + OFFSET[1],
                             np.angle(np.exp(1j * np.interp(truth_t, t, yaw)))])
    img_idx = np.arange(1, n, 3)
    img_t = t[img_idx] + 0.01
    images = rng.integers(0, 256, size=(len(img_idx), 6, 8, 3), dtype=np.uint8)
    lm_idx = np.arange(1, n, 2)
    lm_t = t[lm_idx] - 0.01
    landmarks = [[(7, 1.0 + 0.1 * k, 0.5), (3, 2.0, -1.0 - 0.1 * k)] for k in range(len(lm_idx))]
    ns = lambda a: np.round(np.asarray(a) * 1e9).astype(np.int64)  # noqa: E731
    return {"odo_ns": ns(t), "odo": odo, "truth_ns": ns(truth_t), "truth": truth,
            "img_ns": ns(img_t), "img_idx": img_idx, "images": images, "lm_ns": ns(lm_t),
            "lm_idx": lm_idx, "landmarks": landmarks}


def stream_topics(kind: str, s: dict, *, truth_type: str = "odometry", compressed: bool = False,
                  encoding: str = "rgb8") -> dict:
    """The :func:`write_bag` topics of a :func:`stream`: /odom, /truth, /camera, /landmarks.

    Each message is logged at its stream time; its header stamp is the same unless ``s`` has
    ``KEY_header`` (for instance ``odo_ns_header``) for that stream.
    """
    ts = typestore(kind)

    def timed(key):  # (log time, header stamp) pairs
        return list(zip(s[key], s.get(f"{key}_header", s[key])))

    odo = [(t, odometry(ts, h, *p)) for (t, h), p in zip(timed("odo_ns"), s["odo"])]
    if truth_type == "odometry":
        truth = ("nav_msgs/msg/Odometry",
                 [(t, odometry(ts, h, *p)) for (t, h), p in zip(timed("truth_ns"), s["truth"])])
    else:
        truth = ("geometry_msgs/msg/PoseStamped",
                 [(t, pose_stamped(ts, h, *p)) for (t, h), p in zip(timed("truth_ns"), s["truth"])])
    if compressed:
        cam = ("sensor_msgs/msg/CompressedImage",
               [(t, compressed_image(ts, h, im)) for (t, h), im in zip(timed("img_ns"), s["images"])])
    else:
        cam = ("sensor_msgs/msg/Image", [(t, image(ts, h, im, encoding, pad=2))
                                         for (t, h), im in zip(timed("img_ns"), s["images"])])
    lms = [(t, marker_array(ts, h, rows)) for (t, h), rows in zip(timed("lm_ns"), s["landmarks"])]
    return {"/odom": ("nav_msgs/msg/Odometry", odo), "/truth": truth, "/camera": cam,
            "/landmarks": ("visualization_msgs/msg/MarkerArray", lms)}
