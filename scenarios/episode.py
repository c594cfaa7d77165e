"""A recorded episode: what the robot perceived, the ground truth, and the scenario's events.

An :class:`Episode` is made once per (spec, seed) by simulating the scenario and is then replayed
to every estimator, so all of them see identical data. It is stored as arrays (compact, fast to
save and load) and hands out :class:`ratslam2.core.interface.Step` objects on demand.

This module is also the project's one reader and writer of ``.npz`` files
(:func:`save_arrays`, :func:`load_arrays`): written atomically, read without unpickling.

Indexing convention: ``truth[i]`` is the true pose *after* step ``i``; the pose before step 0 is
``initial_pose``. A :class:`Kidnap` at step ``k`` moves the robot between steps ``k - 1`` and
``k``: step ``k``'s odometry covers only the robot's own motion after the jump.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import tempfile
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ratslam2.core.interface import (
    LandmarkObservation,
    Odometry,
    Pose2,
    RangeObservation,
    Step,
)
from ratslam2.core.setup import (
    CameraSetup,
    LandmarkSensorSetup,
    OdometryNoise,
    RangeSensorSetup,
    SensorSetup,
)

__all__ = [
    "FORMAT_VERSION",
    "Kidnap",
    "Episode",
    "setup_to_dict",
    "setup_from_dict",
    "save_arrays",
    "load_arrays",
    "content_checksum",
]

#: Bump when the recorded content or layout changes, the simulator's behaviour included (cached
#: episodes are keyed by it, so older ones are recorded again).
# 2: the Husky's calibrated track and wheel-speed ramp changed what physics episodes contain.
# 3: a random tour gives up a leg it is stuck on (backs off, draws a new waypoint).
# 4: physics at 120 Hz (30 substeps a step, was 240 Hz).
FORMAT_VERSION = 4


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def content_checksum(meta: Mapping, arrays: Mapping[str, np.ndarray]) -> str:
    """SHA-256 of an episode's metadata (canonical JSON) and of every array's dtype, shape and bytes.

    Stored in the file by :meth:`Episode.save` and checked by :meth:`Episode.load`, so a file
    that was truncated, flipped or edited (say the truth moved by 1 m) is never used.
    """
    h = hashlib.sha256(json.dumps(meta, sort_keys=True, separators=(",", ":")).encode())
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{a.dtype.str}:{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def save_arrays(path: str | os.PathLike, arrays: Mapping[str, np.ndarray]) -> Path:
    """Write named arrays to a compressed ``.npz`` file atomically (temporary name, then rename).

    The file gets the mode a plain ``open()`` would give it, so a shared cache stays readable.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.name + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            np.savez_compressed(fh, **arrays)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def load_arrays(path: str | os.PathLike, required: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """Read every array of an ``.npz`` file into memory (never unpickles).

    Parameters
    ----------
    path : path-like
        The file.
    required : tuple of str
        Names that must be present; a missing one is a ``ValueError`` naming the file and the name.
    """
    with np.load(path, allow_pickle=False) as data:
        arrays = {name: data[name] for name in data.files}
    missing = [name for name in required if name not in arrays]
    if missing:
        raise ValueError(f"{path}: missing array {missing[0]!r}; has {', '.join(sorted(arrays)) or 'none'}")
    return arrays


@dataclass(frozen=True)
class Kidnap:
    """The robot is moved to ``pose`` just before step ``step`` (no odometry, no observations)."""

    step: int
    pose: Pose2


def setup_to_dict(setup: SensorSetup) -> dict:
    """A JSON-serialisable dict of a :class:`SensorSetup`.

    ``range_sensor`` and ``beacon_map`` appear only where set, so a setup without them gives the
    dict (and the stored metadata) it gave before range sensors existed.
    """
    d = dataclasses.asdict(setup)
    d["landmark_map"] = {str(k): list(v) for k, v in setup.landmark_map.items()}
    if setup.range_sensor is None:
        d.pop("range_sensor")
    if setup.beacon_map:
        d["beacon_map"] = {str(k): list(v) for k, v in setup.beacon_map.items()}
    else:
        d.pop("beacon_map")
    return d


def setup_from_dict(d: Mapping) -> SensorSetup:
    """Inverse of :func:`setup_to_dict`; a dict written before range sensors existed loads too."""
    ranges = d.get("range_sensor")
    return SensorSetup(
        dt=d["dt"],
        bounds=tuple(d["bounds"]),
        odometry_noise=OdometryNoise(**d["odometry_noise"]),
        landmark_sensor=None if d["landmark_sensor"] is None else LandmarkSensorSetup(**d["landmark_sensor"]),
        camera=None if d["camera"] is None else CameraSetup(**d["camera"]),
        landmark_map={int(k): tuple(v) for k, v in d["landmark_map"].items()},
        range_sensor=None if ranges is None else RangeSensorSetup(**ranges),
        beacon_map={int(k): tuple(v) for k, v in d.get("beacon_map", {}).items()},
    )


@dataclass(frozen=True, eq=False)
class Episode:
    """A recorded run of a scenario.

    Parameters
    ----------
    scenario : str
        The scenario's name.
    spec_hash : str
        Hash of the scenario spec (hex), part of the cache key and of every result's provenance.
    seed : int
        The seed the episode was recorded with.
    spec : Mapping
        The scenario spec as plain data (JSON-serialisable).
    setup : SensorSetup
        What the robot's designer knows (handed to estimators).
    initial_pose : Pose2
        The true (and known) pose before step 0.
    times : numpy.ndarray, shape (n,)
        Time of each step (s); a robot's log spaces them unevenly (each step's own ``dt`` is in
        ``odometry``).
    odometry : numpy.ndarray, shape (n, 4)
        ``dx, dy, dtheta, dt`` per step, robot frame (what the robot measured, noise included).
    truth : numpy.ndarray, shape (n, 3)
        True ``x, y, theta`` after each step.
    landmarks : numpy.ndarray, shape (k, 4)
        Every landmark reading as ``step, id, range, bearing``, sorted by step; ``id`` is the
        true identity even where the sensor withholds it from the steps.
    images : numpy.ndarray or None, shape (m, height, width, 3), uint8
        The camera images, or None if the camera was off: one per step (``m == n``) unless
        ``image_steps`` says which steps have one.
    image_steps : numpy.ndarray or None, shape (m,), int
        The step of each image, strictly increasing (a camera slower than the odometry, as in a
        robot's log); the other steps have no image. None: image ``i`` is step ``i``'s.
    kidnaps : tuple of Kidnap
        The kidnapping events.
    ranges : numpy.ndarray, shape (k, 3)
        Every range-only beacon reading as ``step, id, range``, sorted by step (``id`` -1 for a
        reading without identity). Stored only where non-empty, so files without it load.
    """

    scenario: str
    spec_hash: str
    seed: int
    spec: Mapping
    setup: SensorSetup
    initial_pose: Pose2
    times: np.ndarray
    odometry: np.ndarray
    truth: np.ndarray
    landmarks: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    images: np.ndarray | None = None
    kidnaps: tuple[Kidnap, ...] = ()
    image_steps: np.ndarray | None = None
    ranges: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))

    def __post_init__(self) -> None:
        n = len(self.times)
        if self.odometry.shape != (n, 4):
            raise ValueError(f"Episode.odometry must have shape ({n}, 4), got {self.odometry.shape}")
        if self.truth.shape != (n, 3):
            raise ValueError(f"Episode.truth must have shape ({n}, 3), got {self.truth.shape}")
        if self.landmarks.ndim != 2 or self.landmarks.shape[1] != 4:
            raise ValueError(f"Episode.landmarks must have shape (k, 4), got {self.landmarks.shape}")
        if self.image_steps is None:
            if self.images is not None and (self.images.shape[0] != n or self.images.dtype != np.uint8):
                raise ValueError("Episode.images must be uint8 with one image per step")
        else:
            at = np.asarray(self.image_steps)
            if self.images is None or self.images.dtype != np.uint8 or at.shape != self.images.shape[:1]:
                raise ValueError("Episode.images must be uint8 with one image per entry of image_steps")
            if at.size and (not np.issubdtype(at.dtype, np.integer) or at[0] < 0 or at[-1] >= n
                            or np.any(np.diff(at) <= 0)):
                raise ValueError(f"Episode.image_steps must be strictly increasing step indices in "
                                 f"0..{n - 1}")
        rows = self.landmarks[:, 0].astype(np.int64)
        if rows.size and np.any(np.diff(rows) < 0):
            raise ValueError("Episode.landmarks must be sorted by step")
        ranges = np.asarray(self.ranges, dtype=float)
        if ranges.ndim != 2 or ranges.shape[1] != 3:
            raise ValueError(f"Episode.ranges must have shape (k, 3), got {ranges.shape}")
        range_rows = ranges[:, 0].astype(np.int64)
        if range_rows.size and (np.any(np.diff(range_rows) < 0) or range_rows[0] < 0
                                or range_rows[-1] >= n):
            raise ValueError(f"Episode.ranges must be sorted by step, steps in 0..{n - 1}")
        object.__setattr__(self, "ranges", ranges)
        # Per-step slices into the landmark and range tables, so step(i) costs O(observations).
        object.__setattr__(self, "_lm_bounds", np.searchsorted(rows, np.arange(n + 1)))
        object.__setattr__(self, "_range_bounds", np.searchsorted(range_rows, np.arange(n + 1)))
        sensor = self.setup.landmark_sensor
        object.__setattr__(self, "_ids_shown", sensor is None or sensor.identities)
        if self.image_steps is None:
            image_of = None
        else:  # step -> index into images, -1 where the step has none
            image_of = np.full(n, -1, dtype=np.int64)
            image_of[np.asarray(self.image_steps, dtype=np.int64)] = np.arange(len(self.image_steps))
        object.__setattr__(self, "_image_of", image_of)

    def __len__(self) -> int:
        return len(self.times)

    @property
    def from_log(self) -> bool:
        """Whether the episode is a robot's log (a Plaza log, an imported bag) rather than a
        simulated scenario: it then has no world to draw, only ``setup.bounds``."""
        return self.spec.get("kind") == "log" or "source" in self.spec

    def step(self, i: int) -> Step:
        """The :class:`Step` the robot perceives at index ``i``.

        Readings carry their landmark's id unless the landmark sensor withholds identities
        (``setup.landmark_sensor.identities`` False): then every id is None (the true ids stay in
        :attr:`landmarks`, for scoring).
        """
        lo, hi = self._lm_bounds[i], self._lm_bounds[i + 1]
        shown = self._ids_shown
        obs = tuple(
            LandmarkObservation(int(r[1]) if shown else None, float(r[2]), float(r[3]))
            for r in self.landmarks[lo:hi]
        )
        lo, hi = self._range_bounds[i], self._range_bounds[i + 1]
        ranges = tuple(RangeObservation(None if r[1] < 0 else int(r[1]), float(r[2]))
                       for r in self.ranges[lo:hi])
        o = self.odometry[i]
        if self.images is None:
            image = None
        elif self._image_of is None:
            image = self.images[i]
        else:
            k = self._image_of[i]
            image = None if k < 0 else self.images[k]
        return Step(
            t=float(self.times[i]),
            odometry=Odometry(float(o[0]), float(o[1]), float(o[2]), float(o[3])),
            image=image,
            landmarks=obs,
            ranges=ranges,
        )

    def steps(self) -> Iterator[Step]:
        """Iterate over all steps in order."""
        for i in range(len(self)):
            yield self.step(i)

    def truth_pose(self, i: int) -> Pose2:
        """The true pose after step ``i``."""
        return Pose2.from_array(self.truth[i])

    # ---------------------------------------------------------------- storage

    def save(self, path: str | os.PathLike) -> Path:
        """Write the episode to a compressed ``.npz`` file atomically (temporary name, rename)."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        meta = {
            "format_version": FORMAT_VERSION,
            "scenario": self.scenario,
            "spec_hash": self.spec_hash,
            "seed": int(self.seed),
            "spec": self.spec,
            "setup": setup_to_dict(self.setup),
            "initial_pose": [self.initial_pose.x, self.initial_pose.y, self.initial_pose.theta],
            "kidnaps": [[k.step, k.pose.x, k.pose.y, k.pose.theta] for k in self.kidnaps],
        }
        arrays = {
            "times": self.times,
            "odometry": self.odometry,
            "truth": self.truth,
            "landmarks": self.landmarks,
        }
        if self.images is not None:
            arrays["images"] = self.images
        if self.image_steps is not None:
            arrays["image_steps"] = np.asarray(self.image_steps, dtype=np.int64)
        if len(self.ranges):
            arrays["ranges"] = self.ranges
        meta["checksum"] = content_checksum(meta, arrays)
        arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
        return save_arrays(path, arrays)

    @classmethod
    def load(cls, path: str | os.PathLike) -> Episode:
        """Read an episode written by :meth:`save` (never unpickles)."""
        data = load_arrays(path, required=("meta", "times", "odometry", "truth", "landmarks"))
        meta = json.loads(bytes(data.pop("meta")).decode())
        if not isinstance(meta, dict):
            raise ValueError(f"episode {path}: its metadata is a {type(meta).__name__}, not a table")
        if meta.get("format_version") != FORMAT_VERSION:
            raise ValueError(
                f"episode {path} has format version {meta.get('format_version')}, "
                f"expected {FORMAT_VERSION}"
            )
        stored = meta.pop("checksum", None)
        if stored is None or stored != content_checksum(meta, data):
            raise ValueError(f"episode {path}: content checksum mismatch (the file was altered "
                             "or written without one)")
        try:
            return cls._from_meta(meta, data)
        except (KeyError, TypeError, AttributeError, IndexError) as exc:  # a checksummed but odd file
            what = f"missing {exc}" if isinstance(exc, KeyError) else " ".join(str(exc).split())
            raise ValueError(f"episode {path}: malformed metadata ({what})") from None
        except ValueError as exc:
            raise ValueError(f"episode {path}: {' '.join(str(exc).split())}") from None

    @classmethod
    def _from_meta(cls, meta: dict, data: dict) -> Episode:
        """The episode of a checked file's metadata and arrays (:meth:`load`)."""
        if not isinstance(meta.get("setup"), Mapping) or not isinstance(meta.get("kidnaps"), list):
            raise TypeError("setup must be a table and kidnaps a list")
        for k in meta["kidnaps"]:
            if not (isinstance(k, list) and len(k) == 4
                    and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in k)):
                raise TypeError(f"a kidnap must be [step, x, y, theta], got {k!r}")
        return cls(
            scenario=meta["scenario"],
            spec_hash=meta["spec_hash"],
            seed=meta["seed"],
            spec=meta["spec"],
            setup=setup_from_dict(meta["setup"]),
            initial_pose=Pose2(*meta["initial_pose"]),
            times=data["times"],
            odometry=data["odometry"],
            truth=data["truth"],
            landmarks=data["landmarks"],
            images=data.get("images"),
            image_steps=data.get("image_steps"),
            kidnaps=tuple(Kidnap(int(k[0]), Pose2(k[1], k[2], k[3])) for k in meta["kidnaps"]),
            ranges=data["ranges"] if "ranges" in data else np.zeros((0, 3)),
        )
