"""A user's ROS 1 or ROS 2 bag as an :class:`~scenarios.episode.Episode` every estimator replays.

:func:`read_bag` reads a bag with the pure-Python ``rosbags`` package (the ``bag`` extra:
``pip install 'ratslam2[bag]'``); a ROS 1 bag is a ``.bag`` file, a ROS 2 bag its folder (with
``metadata.yaml``) or one ``.db3`` / ``.mcap`` storage file. Bags without embedded message
definitions (older ROS 2 bags) are decoded with rosbags' standard ROS 2 message types.

Topics and their message types (:data:`ALLOWED_TYPES`):

- **odometry** ``nav_msgs/msg/Odometry``: one step per message after the first, in the bag's
  order. Step ``i`` carries the increment from pose ``i`` to pose ``i + 1`` in the robot frame of
  pose ``i`` (planar: ``x``, ``y`` and the yaw of the quaternion), ``dt`` the difference of the
  two stamps; its time is its message's stamp minus the first message's. The twist is not read.
- **image** ``sensor_msgs/msg/Image`` (encodings ``rgb8``, ``bgr8``, ``mono8``, ``rgba8``,
  ``bgra8``) or ``sensor_msgs/msg/CompressedImage`` (any format Pillow decodes); stored as RGB
  uint8 at the bag's size, which must be the same for every image.
- **truth** ``nav_msgs/msg/Odometry`` or ``geometry_msgs/msg/PoseStamped``: interpolated
  linearly (the yaw unwrapped) at the first odometry stamp (the episode's known start pose) and
  at every step; used by the metrics only. Odometry messages outside the truth's time span are
  dropped, so the episode covers the time both exist.
- **landmarks** ``visualization_msgs/msg/MarkerArray``: each marker with action ``ADD`` is one
  landmark, ``id`` its identity and ``pose.position`` its position in the robot's frame (m), read
  as range and bearing, so the sensor gives identities (``LandmarkSensorSetup.identities`` True).
  Markers of other actions are ignored; an array's stamp is its first marker's, and an array
  without readings is skipped. A ``geometry_msgs/msg/PoseArray`` is not accepted: it has no
  identities, and the episode's table needs the true ones for scoring.

Attachment rule (images and landmark arrays): a message goes to the step whose time is nearest
its stamp (a tie to the earlier step); messages more than half the median odometry period
before the first step or after the last are dropped; where several messages of one topic land on
one step, the one nearest in time is kept (a tie: the earlier).

Every topic's stamps must increase strictly in the bag's order. The stamps are the header stamps
(:attr:`BagImportConfig.time_base` ``"header"``, the default) or, for a log whose headers are not
stamped, the times the bag recorded each message at (``"log"``); one time base throughout.

The :class:`~ratslam2.core.setup.SensorSetup`: ``dt`` the median odometry period; ``bounds`` the
true path's extent (at the steps) plus :attr:`BagImportConfig.margin`; the odometry noise
:attr:`BagImportConfig.odometry_noise` (unknown from a bag: zero by default, so every baseline's
own floors apply, or a calibration's); the camera's size from the images and its field of view
:attr:`BagImportConfig.camera_field_of_view`; the landmark sensor's range limit the largest
range read and its field of view twice the largest bearing read (capped at a full turn).

Only the images the attachment rule keeps are decoded (the bag is read a second time for them),
each area-averaged to :attr:`BagImportConfig.image_size` when one is given, so the episode holds
``steps with an image x height x width x 3`` bytes of the size asked for.

The truth is interpolated only across gaps of at most :attr:`BagImportConfig.max_truth_gap`
seconds: a step inside a longer gap between two truth messages is refused, naming the gap, since
a straight line across it would invent the path the metrics score.

Every failure is a ``ValueError`` (or an ``ImportError`` without ``rosbags``) of one line naming
the file and, where one is at fault, the topic.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ratslam2.core import se2
from ratslam2.core.angles import wrap_angle
from ratslam2.core.images import area_matrix
from ratslam2.core.interface import Pose2
from ratslam2.core.setup import CameraSetup, LandmarkSensorSetup, SensorSetup
from scenarios.bag_config import ALLOWED_TYPES, TIME_BASES, BagImportConfig, BagTopics
from scenarios.episode import Episode
from scenarios.ros_messages import (
    IMAGE_ENCODINGS,
    ODOMETRY,
    image_rgb,
    marker_readings,
    planar_pose,
    stamp_ns,
)

__all__ = ["BagTopics", "BagImportConfig", "ALLOWED_TYPES", "IMAGE_ENCODINGS", "TIME_BASES",
           "read_bag", "bag_topics"]

_INSTALL = "reading bags needs the rosbags package: pip install 'ratslam2[bag]'"


def _open(path: Path):
    """An opened ``rosbags`` AnyReader on ``path``; ValueError one line when it is not a bag."""
    try:
        from rosbags.highlevel import AnyReader
        from rosbags.typesys import Stores, get_typestore
    except ImportError as exc:
        raise ImportError(f"{_INSTALL} ({exc})") from None
    if not path.exists():
        raise ValueError(f"bag {str(path)!r}: no such file or folder")
    try:
        reader = AnyReader([path], default_typestore=get_typestore(Stores.LATEST))
        reader.open()
    except Exception as exc:  # the reader's own errors, and a file its parsers choke on
        raise ValueError(f"bag {str(path)!r}: not a ROS 1 or ROS 2 bag "
                         f"({' '.join(str(exc).split()) or type(exc).__name__})") from None
    return reader


def bag_topics(path: str | Path) -> dict[str, str]:
    """Every topic of a bag and its message type (``None`` where connections disagree)."""
    reader = _open(Path(path))
    try:
        return {name: info.msgtype for name, info in reader.topics.items()}
    finally:
        reader.close()


def _read_topic(reader, path: Path, role: str, topic: str, convert: Callable | None,
                log_time: bool, only: set[int] | None = None):
    """``(stamps, [convert(msg, msgtype)])`` of one topic, checked; a stamp is the header's (a
    MarkerArray's: its first marker's, None without markers) or, with ``log_time``, the bag's.
    With ``convert`` None only the stamps are read (the values list is empty); with ``only``,
    only the messages of those indices are converted (in the topic's order)."""
    topics = reader.topics
    if topic not in topics:
        present = ", ".join(f"{t} ({i.msgtype})" for t, i in sorted(topics.items())) or "none"
        raise ValueError(f"bag {str(path)!r}: no {role} topic {topic!r}; topics present: {present}")
    allowed = ALLOWED_TYPES[role]
    found = topics[topic].msgtype
    if found not in allowed:
        raise ValueError(f"bag {str(path)!r}: {role} topic {topic!r} has type {found}; "
                         f"allowed: {', '.join(allowed)}")
    stamps, values = [], []
    connections = [c for c in reader.connections if c.topic == topic]
    for k, (con, logged, raw) in enumerate(reader.messages(connections=connections)):
        try:
            msg = reader.deserialize(raw, con.msgtype)
            if log_time:
                stamp = int(logged)
            elif hasattr(msg, "header"):
                stamp = stamp_ns(msg)
            else:
                stamp = stamp_ns(msg.markers[0]) if msg.markers else None
            if convert is not None and (only is None or k in only):
                values.append(convert(msg, con.msgtype))
        except ValueError as exc:
            raise ValueError(f"bag {str(path)!r}: {role} topic {topic!r}, message {k}: "
                             f"{exc}") from None
        except Exception as exc:  # a corrupt message: the reader's own errors
            text = " ".join(str(exc).split()) or type(exc).__name__
            raise ValueError(f"bag {str(path)!r}: {role} topic {topic!r}, message {k} does not "
                             f"decode ({text})") from None
        stamps.append(stamp)
    if not stamps:
        raise ValueError(f"bag {str(path)!r}: {role} topic {topic!r} has no messages")
    return stamps, values


def _check_monotonic(path: Path, role: str, topic: str, stamps: np.ndarray,
                     index: np.ndarray | None = None) -> None:
    """ValueError naming the first message (its index in the topic, ``index[k]`` if given)
    whose stamp is not after the one before."""
    back = np.flatnonzero(np.diff(stamps) <= 0)
    if back.size:
        k = int(back[0]) + 1
        where = k if index is None else int(index[k])
        raise ValueError(
            f"bag {str(path)!r}: {role} topic {topic!r}: stamps must increase, message {where} "
            f"is at {stamps[k] * 1e-9:.9f} s after {stamps[k - 1] * 1e-9:.9f} s")


def _attach(step_ns: np.ndarray, stamps: np.ndarray, half: float) -> tuple[np.ndarray, np.ndarray]:
    """``(message index, step index)`` of the messages kept by the attachment rule."""
    j = np.clip(np.searchsorted(step_ns, stamps), 1, len(step_ns) - 1) if len(step_ns) > 1 \
        else np.zeros(len(stamps), dtype=np.int64)
    if len(step_ns) > 1:  # nearest of the two neighbours, a tie to the earlier
        earlier = (stamps - step_ns[j - 1]) <= (step_ns[j] - stamps)
        j = np.where(earlier, j - 1, j)
    gap = np.abs(stamps - step_ns[j]).astype(float)
    inside = (stamps >= step_ns[0] - half) & (stamps <= step_ns[-1] + half)
    idx = np.flatnonzero(inside)
    # per step, the nearest message (a tie: the earlier, which lexsort's stability keeps first)
    order = idx[np.lexsort((gap[idx], j[idx]))]
    first = np.r_[True, j[order][1:] != j[order][:-1]] if order.size else np.zeros(0, bool)
    chosen = np.sort(order[first])
    return chosen, j[chosen]


def _check_truth_gaps(where: str, topic: str, truth_t: np.ndarray, at: np.ndarray,
                      max_gap: float, t0: int) -> None:
    """ValueError naming the first gap longer than ``max_gap`` s between two truth messages
    (times ``truth_t``, s after ``t0`` ns) that a step time of ``at`` falls strictly inside."""
    if len(truth_t) < 2:
        return
    k = np.clip(np.searchsorted(truth_t, at, side="right"), 1, len(truth_t) - 1)
    lo, hi = truth_t[k - 1], truth_t[k]
    inside = (at > lo) & (at < hi) & (hi - lo > max_gap)
    if np.any(inside):
        i = int(np.flatnonzero(inside)[0])
        n = int(np.unique(k[inside]).size)
        start = t0 * 1e-9
        raise ValueError(
            f"{where}: truth topic {topic!r} has {n} gap{'s' if n > 1 else ''} longer than "
            f"max_truth_gap {max_gap:g} s with steps inside, the first {hi[i] - lo[i]:.3f} s "
            f"from {start + lo[i]:.3f} s to {start + hi[i]:.3f} s (bag time); interpolating "
            "across it would invent the path the metrics score (allow it with a larger "
            "max_truth_gap)")


def read_bag(path: str | Path, topics: BagTopics, config: BagImportConfig | None = None,
             name: str | None = None) -> Episode:
    """Read a bag into an :class:`Episode` (see the module docstring for every rule).

    Parameters
    ----------
    path : path-like
        A ROS 1 ``.bag`` file, a ROS 2 bag folder, or a ROS 2 ``.db3`` / ``.mcap`` file.
    topics : BagTopics
        Which topic is which.
    config : BagImportConfig, optional
        What the bag does not say (defaults: :class:`BagImportConfig`).
    name : str, optional
        The episode's scenario name (default: the bag's file or folder name without suffix).

    Returns
    -------
    Episode
        Seed 0, no kidnaps; ``spec`` records the bag, its topics and the first odometry stamp.
    """
    path = Path(path)
    config = config or BagImportConfig()
    name = name or path.stem or "bag"
    reader = _open(path)
    try:
        read = {}
        log = config.time_base == "log"
        odo_s, odo = _read_topic(reader, path, "odometry", topics.odometry,
                                 lambda m, t: planar_pose(m.pose.pose), log)
        truth_s, truth = _read_topic(
            reader, path, "truth", topics.truth,
            lambda m, t: planar_pose(m.pose.pose if t == ODOMETRY else m.pose), log)
        read["odometry"] = (np.asarray(odo_s, dtype=np.int64), np.asarray(odo, dtype=float))
        read["truth"] = (np.asarray(truth_s, dtype=np.int64), np.asarray(truth, dtype=float))
        if topics.image:  # the stamps now; the images the attachment keeps, later
            img_s, _ = _read_topic(reader, path, "image", topics.image, None, log)
            read["image"] = (np.asarray(img_s, dtype=np.int64), None)
        if topics.landmarks:
            lm_s, lms = _read_topic(reader, path, "landmarks", topics.landmarks,
                                    lambda m, t: marker_readings(m), log)
            kept = [k for k, rows in enumerate(lms) if len(rows)]  # an empty array: no readings
            read["landmarks"] = (np.array([lm_s[k] for k in kept], dtype=np.int64),
                                 [lms[k] for k in kept], np.array(kept, dtype=np.int64))
        roles = topics.roles()
        for role, (stamps, _, *index) in read.items():
            _check_monotonic(path, role, roles[role], stamps, *index)
        return _episode(path, topics, config, name, read,
                        lambda kept: _decode_images(reader, path, topics.image, kept, config, log))
    finally:
        reader.close()


def _decode_images(reader, path: Path, topic: str, kept: np.ndarray, config: BagImportConfig,
                   log_time: bool) -> np.ndarray:
    """The image messages ``kept`` (indices into the topic, increasing) as RGB uint8, shape
    ``(len(kept), height, width, 3)``, each area-averaged to ``config.image_size`` if given;
    every one written straight into the array, so no second copy is held."""
    out: np.ndarray | None = None
    first: tuple[int, ...] | None = None
    shrink: tuple[np.ndarray, np.ndarray] | None = None
    done = 0

    def keep(msg, msgtype) -> None:
        nonlocal out, first, shrink, done
        img = image_rgb(msg, msgtype)
        if first is None:
            first = img.shape
            h, w = img.shape[:2]
            if config.image_size is not None and config.image_size != (w, h):
                shrink = (area_matrix(h, config.image_size[1]), area_matrix(w, config.image_size[0]))
            size = (h, w) if shrink is None else (config.image_size[1], config.image_size[0])
            out = np.empty((len(kept),) + size + (3,), dtype=np.uint8)
        elif img.shape != first:
            sizes = ", ".join(f"{s[1]}x{s[0]}" for s in sorted({first, img.shape}))
            raise ValueError(f"images of several sizes ({sizes}); all must be one size")
        if shrink is not None:  # the rows of all three channels at once, then the columns
            h, w = first[:2]
            rows = (shrink[0] @ img.reshape(h, w * 3).astype(float)).reshape(-1, w, 3)
            img = np.rint((rows.transpose(0, 2, 1) @ shrink[1].T).transpose(0, 2, 1))
        out[done] = img
        done += 1

    _read_topic(reader, path, "image", topic, keep, log_time, only={int(k) for k in kept})
    return out


def _episode(path: Path, topics: BagTopics, config: BagImportConfig, name: str, read,
             decode: Callable[[np.ndarray], np.ndarray]) -> Episode:
    """The episode from the checked streams (``role -> (stamps ns, values)``; the images'
    values are ``decode(kept message indices)``)."""
    where = f"bag {str(path)!r}"
    odo_s, odo = read["odometry"]
    truth_s, truth = read["truth"]
    within = (odo_s >= truth_s[0]) & (odo_s <= truth_s[-1])
    odo_s, odo = odo_s[within], odo[within]
    if len(odo_s) < 2:
        raise ValueError(f"{where}: fewer than two odometry messages ({topics.odometry!r}) lie "
                         f"within the truth's time span ({topics.truth!r}), so there is no step")
    for role, values in (("odometry", odo), ("truth", truth)):
        bad = ~np.isfinite(np.asarray(values, dtype=float)).all(axis=1)
        if bad.any():
            raise ValueError(f"{where}: {role} message {int(np.flatnonzero(bad)[0])} on "
                             f"{getattr(topics, role)!r} has a pose that is not finite (NaN or inf)")
    t0 = odo_s[0]
    increments = se2.between(odo[:-1], odo[1:])
    dt = np.diff(odo_s) * 1e-9
    times = (odo_s[1:] - t0) * 1e-9
    truth_t = (truth_s - t0) * 1e-9
    yaw = np.unwrap(truth[:, 2])
    at = np.r_[0.0, times]
    _check_truth_gaps(where, topics.truth, truth_t, at, config.max_truth_gap, t0)
    poses = np.column_stack([np.interp(at, truth_t, truth[:, 0]),
                             np.interp(at, truth_t, truth[:, 1]),
                             wrap_angle(np.interp(at, truth_t, yaw))])
    step_ns = odo_s[1:]
    half = 0.5 * float(np.median(np.diff(odo_s)))
    images = image_steps = None
    camera = None
    if "image" in read:
        img_s, _ = read["image"]
        kept, image_steps = _attach(step_ns, img_s, half)
        if kept.size:
            images = decode(kept)
            camera = CameraSetup(int(images.shape[2]), int(images.shape[1]),
                                 config.camera_field_of_view)
        else:
            image_steps = None
    table = np.zeros((0, 4))
    sensor = None
    if "landmarks" in read:
        lm_s, lms, _ = read["landmarks"]
        kept, at_step = _attach(step_ns, lm_s, half)
        parts = [np.column_stack([np.full(len(lms[k]), float(s)), lms[k]])
                 for k, s in zip(kept, at_step)]
        table = np.concatenate(parts) if parts else table
        if len(table):
            sensor = LandmarkSensorSetup(
                max_range=float(table[:, 2].max()),
                field_of_view=float(min(2 * math.pi, max(2 * np.abs(table[:, 3]).max(), 1e-6))),
                range_sigma=config.range_sigma, bearing_sigma=config.bearing_sigma,
                identities=True)
    x0, y0 = poses[:, :2].min(axis=0) - config.margin
    x1, y1 = poses[:, :2].max(axis=0) + config.margin
    if x1 <= x0:
        x0, x1 = x0 - 0.5, x1 + 0.5
    if y1 <= y0:
        y0, y1 = y0 - 0.5, y1 + 0.5
    setup = SensorSetup(dt=float(np.median(dt)), bounds=(x0, y0, x1, y1),
                        odometry_noise=config.odometry_noise, landmark_sensor=sensor,
                        camera=camera)
    spec = {"name": name, "source": "rosbag", "bag": str(path.resolve()),
            "topics": topics.roles(), "start_stamp_ns": int(t0)}
    digest = hashlib.sha256(json.dumps(spec, sort_keys=True).encode())
    for a in (times, increments, poses, table) + (() if images is None else (images, image_steps)):
        digest.update(np.ascontiguousarray(a).tobytes())
    return Episode(
        scenario=name, spec_hash=digest.hexdigest()[:16], seed=0, spec=spec, setup=setup,
        initial_pose=Pose2.from_array(poses[0]), times=times,
        odometry=np.column_stack([increments, dt]), truth=poses[1:], landmarks=table,
        images=images, image_steps=image_steps)
