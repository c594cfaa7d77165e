"""The noise-free part of a recording: what the simulation gives before any sensor noise is drawn.

A :class:`Trace` holds, per step, the time, the odometry increment as measured before noise,
the true pose after the step, the camera image, and the landmarks the sensor sees (index into
the spec's landmarks, true range and bearing, after the line-of-sight test), plus the pose
before step 0 and the kidnaps. :func:`scenarios.record.record` makes one from the world stream of
the run seed and then draws the sensor stream's noise over it; where the simulation never drew
from the world stream (a family world, whose geometry and route come from its world index), the
trace is the same for every seed, so :func:`scenarios.record.episode_for` keeps it in the
episode cache (:func:`trace_path`) and makes the episodes of the other seeds by drawing their noise
over it.

A trace file is written and read like an episode (:func:`scenarios.episode.save_arrays`, never
unpickled) and carries a content checksum; one that fails it is not used.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ratslam2.core.interface import Pose2
from ratslam2.core.paths import inside, safe_name
from scenarios.episode import FORMAT_VERSION, Kidnap, content_checksum, load_arrays, save_arrays

__all__ = ["Trace", "trace_path", "save_trace", "load_trace"]

_ARRAYS = ("times", "increments", "truth", "lm_step", "lm_index", "lm_range", "lm_bearing")


@dataclass(frozen=True, eq=False)
class Trace:
    """A recording before sensor noise (see the module docstring).

    Parameters
    ----------
    times : numpy.ndarray, shape (n,)
        Time of each step (s).
    increments : numpy.ndarray, shape (n, 3)
        The odometry increment ``dx, dy, dtheta`` of each step as measured, before noise.
    truth : numpy.ndarray, shape (n, 3)
        True ``x, y, theta`` after each step.
    images : numpy.ndarray or None, shape (n, height, width, 3), uint8
        The camera image of each step, or None without a camera.
    lm_step, lm_index : numpy.ndarray, shape (k,), int64
        For each landmark sighting, its step and the landmark's index in the spec.
    lm_range, lm_bearing : numpy.ndarray, shape (k,)
        Its true range (m) and bearing (rad), in the order the sensor reports them.
    initial_pose : Pose2
        The true pose before step 0.
    kidnaps : tuple of Kidnap
        The kidnapping events.
    """

    times: np.ndarray
    increments: np.ndarray
    truth: np.ndarray
    images: np.ndarray | None
    lm_step: np.ndarray
    lm_index: np.ndarray
    lm_range: np.ndarray
    lm_bearing: np.ndarray
    initial_pose: Pose2
    kidnaps: tuple[Kidnap, ...]

    def __len__(self) -> int:
        return len(self.times)

    def sightings(self) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Per step, the landmarks seen: ``(index, range, bearing)`` arrays."""
        bounds = np.searchsorted(self.lm_step, np.arange(len(self) + 1))
        return [(self.lm_index[lo:hi], self.lm_range[lo:hi], self.lm_bearing[lo:hi])
                for lo, hi in zip(bounds[:-1], bounds[1:])]


def trace_path(spec, cache_dir: Path) -> Path:
    """Where the seed-free trace of ``spec`` is kept: ``traces/<name>-<spec hash>-v<format>.npz``
    in the episode cache (a folder of its own, so the cache's top level holds episodes only)."""
    name = f"traces/{safe_name(spec.name)}-{spec.hash}-v{FORMAT_VERSION}.npz"
    return inside(Path(cache_dir), name, what=f"scenario {spec.name!r}")


def _meta(spec_hash: str, trace: Trace) -> dict:
    p = trace.initial_pose
    return {"format_version": FORMAT_VERSION, "spec_hash": spec_hash, "initial_pose": [p.x, p.y, p.theta],
            "kidnaps": [[k.step, k.pose.x, k.pose.y, k.pose.theta] for k in trace.kidnaps]}


def save_trace(path: Path, spec_hash: str, trace: Trace) -> Path:
    """Write ``trace`` of the spec with hash ``spec_hash`` to ``path`` atomically."""
    arrays = {name: getattr(trace, name) for name in _ARRAYS}
    if trace.images is not None:
        arrays["images"] = trace.images
    meta = _meta(spec_hash, trace)
    meta["checksum"] = content_checksum(meta, arrays)
    arrays["meta"] = np.frombuffer(json.dumps(meta).encode(), dtype=np.uint8)
    return save_arrays(path, arrays)


def load_trace(path: Path, spec_hash: str) -> Trace:
    """The trace in ``path``; ``ValueError`` when it is not one of spec ``spec_hash`` of this
    format, or fails its checksum."""
    data = load_arrays(path, required=("meta", *_ARRAYS))
    meta = json.loads(bytes(data.pop("meta")).decode())
    if not isinstance(meta, dict) or meta.get("format_version") != FORMAT_VERSION:
        raise ValueError(f"trace {path}: not a trace of format version {FORMAT_VERSION}")
    if meta.get("spec_hash") != spec_hash:
        raise ValueError(f"trace {path}: it is of spec {meta.get('spec_hash')}, not {spec_hash}")
    stored = meta.pop("checksum", None)
    if stored is None or stored != content_checksum(meta, data):
        raise ValueError(f"trace {path}: content checksum mismatch")
    return Trace(
        times=data["times"], increments=data["increments"], truth=data["truth"],
        images=data.get("images"), lm_step=data["lm_step"], lm_index=data["lm_index"],
        lm_range=data["lm_range"], lm_bearing=data["lm_bearing"],
        initial_pose=Pose2(*meta["initial_pose"]),
        kidnaps=tuple(Kidnap(int(k[0]), Pose2(k[1], k[2], k[3])) for k in meta["kidnaps"]),
    )
