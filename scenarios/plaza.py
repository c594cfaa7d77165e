"""The Plaza range-only robot logs (CMU Robotics Institute) as episodes, read from GTSAM's data.

GTSAM's Python package ships ``Plaza1_.mat`` and ``Plaza2_.mat`` in its ``Data`` folder; this
module reads them from the installed package (:func:`gtsam.findExampleDataFile`, no copy in this
repository) and turns each into an :class:`~scenarios.episode.Episode` every estimator replays.

What is known of the data
-------------------------
The logs were recorded outdoors by a vehicle carrying a radio ranging node that measured its
distance to four stationary nodes (beacons) on a plaza. Each ``.mat`` file holds (the dataset's
log description, as quoted in GTSAM's ``RangeISAMExample_plaza.m``):

- ``GT`` ground-truth path "from GPS": time (s), x (m), y (m), heading (rad);
- ``DR`` odometry input: time (s), distance travelled (m), heading change (rad) since the
  previous row; ``DRp`` the dead-reckoned path integrated from it;
- ``TL`` surveyed beacon positions: id, x (m), y (m);
- ``TD`` ranges: time (s), sender (antenna) id, receiver (beacon) id, range (m).

Times are seconds on the log's own clock (not Unix time); ``DR``'s times are ``GT``'s rows
1..n, so the truth is exact at every step (interpolation is the identity here). The odometry
is irregular in time (Plaza1 0.17-0.23 s, Plaza2 0.008-0.35 s between rows); ranges come at
about 4 Hz, each to one beacon. Facts checked on the data (``tests/scenarios/test_plaza.py``):

- Plaza1's ``GT`` heading equals the heading integrated from ``DR`` (within 1e-6 rad): its
  ground-truth heading is the odometry's, not an independent measurement. Plaza1's heading
  error therefore measures departure from the odometry heading.
- Plaza2's ``GT`` heading points backwards (median pi from the direction of travel); GTSAM's
  example adds ``headingOffset = pi`` to it, and so does this loader.
- The ranges read long: against the true distances (GT interpolated at the range times) the
  residuals have median +2.84 m on Plaza1 (+2.80 m on Plaza2), robust spread (1.4826 MAD)
  1.22 m (1.77 m), and a tail of outliers (1.8 % beyond 5 m on Plaza1, 11.6 % on Plaza2).

Nominal sensors (what the designer is told, :data:`PLAZA_RANGE_SENSOR`,
:data:`PLAZA_ODOMETRY_NOISE`) were calibrated on **Plaza1 only** (the tune log) and are used
unchanged on Plaza2 (the test log): the range bias and spread above, and the odometry's spread
over 25-step windows against ``GT`` (about 0.1 m forward per 5 m, 0.12 m sideways).

Conversion: step ``i`` is ``DR`` row ``i``: odometry ``(distance, 0, heading change)`` composed
translation first (as :func:`ratslam2.core.se2.compose` and GTSAM's ``Pose2.compose`` do), ``dt``
the time since the previous row (the first row's since ``GT``'s first time); every range with a
time in ``(t_{i-1}, t_i]`` is attached to step ``i``; the truth after step ``i`` is ``GT`` at
``t_i``, the initial pose ``GT``'s first row (headings offset as above). Integrated, the
odometry's path length is within 0.2 % of the ground truth's on both logs.

References
----------
J. Djugash, S. Singh, G. Kantor, W. Zhang, "Range-only SLAM for robots operating
cooperatively with sensor networks", ICRA 2006 (the Plaza data). GTSAM
``examples/RangeISAMExample_plaza2.cpp`` and ``matlab/gtsam_examples/RangeISAMExample_plaza.m``.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ratslam2.core.interface import Pose2
from ratslam2.core.setup import OdometryNoise, RangeSensorSetup, SensorSetup
from scenarios.episode import Episode

__all__ = [
    "PlazaLog",
    "LOGS",
    "PLAZA_RANGE_SENSOR",
    "PLAZA_ODOMETRY_NOISE",
    "log_names",
    "is_log",
    "data_file",
    "load_log",
]


@dataclass(frozen=True)
class PlazaLog:
    """One Plaza log: its name, GTSAM data file, ground-truth heading offset and description."""

    name: str
    file: str  # in gtsam's Data folder
    heading_offset: float  # rad, added to GT's heading (GTSAM's example's headingOffset)
    description: str
    heading_from_odometry: bool = False  # GT's heading is the one integrated from DR


#: The logs, by scenario name.
LOGS: dict[str, PlazaLog] = {
    "plaza1": PlazaLog("plaza1", "Plaza1_.mat", 0.0,
                       "real robot, range-only: 4 beacons, 1.86 km, 32 min (CMU Plaza1, GTSAM data)",
                       heading_from_odometry=True),
    "plaza2": PlazaLog("plaza2", "Plaza2_.mat", float(np.pi),
                       "real robot, range-only: 4 beacons, 1.35 km, 7 min (CMU Plaza2, GTSAM data)"),
}

#: The range sensor as calibrated on Plaza1: bias and spread of the residuals against the
#: truth (median and 1.4826 MAD); the reach is above every reading of both logs (75 m, 89 m).
PLAZA_RANGE_SENSOR = RangeSensorSetup(range_sigma=1.22, max_range=100.0, range_bias=2.84)

#: The odometry's nominal noise, from Plaza1's 25-step windows against GT: 0.1 m per metre
#: forward; sideways drift of 0.12 m per 5 m read as heading noise of 0.025 rad per metre.
PLAZA_ODOMETRY_NOISE = OdometryNoise(translation_floor=1e-3, translation_fraction=0.1,
                                     rotation_floor=1e-3, rotation_per_metre=0.025)

#: Margin (m) around the truth and the beacons that makes the arena's bounds.
_MARGIN = 10.0


def log_names() -> list[str]:
    """The log scenario names (sorted)."""
    return sorted(LOGS)


def is_log(name: str) -> bool:
    """Whether ``name`` is one of the logs' scenario names."""
    return str(name) in LOGS


def data_file(name: str) -> Path:
    """The log's ``.mat`` file in the installed ``gtsam`` package; ``ValueError`` if absent."""
    log = _log(name)
    try:
        import gtsam

        path = Path(gtsam.findExampleDataFile(log.file))
    except (ImportError, RuntimeError, IndexError) as exc:
        raise ValueError(f"scenario {name!r}: GTSAM's data file {log.file} is not installed ({exc})") from None
    if not path.is_file():
        raise ValueError(f"scenario {name!r}: GTSAM's data file {path} does not exist")
    return path


def _log(name: str) -> PlazaLog:
    if name not in LOGS:
        raise ValueError(f"unknown log {name!r}; known: {', '.join(log_names())}")
    return LOGS[name]


def _interpolate_poses(times, gt_times, gt_poses) -> np.ndarray:
    """Poses at ``times``: positions linearly, headings linearly on the unwrapped angle."""
    heading = np.unwrap(gt_poses[:, 2])
    out = np.column_stack([np.interp(times, gt_times, gt_poses[:, 0]),
                           np.interp(times, gt_times, gt_poses[:, 1]),
                           np.interp(times, gt_times, heading)])
    out[:, 2] = (out[:, 2] + np.pi) % (2 * np.pi) - np.pi
    out[:, 2] = np.where(out[:, 2] == -np.pi, np.pi, out[:, 2])
    return out


def load_log(name: str, seed: int = 0) -> Episode:
    """The log ``name`` as an :class:`Episode` (see the module docstring for the conversion).

    ``seed`` is only recorded in the episode (the log is the same for every seed); the
    episode's ``spec_hash`` is a digest of the data file's bytes.
    """
    from scipy.io import loadmat

    log = _log(name)
    path = data_file(name)
    raw = path.read_bytes()
    data = loadmat(path)
    gt = np.asarray(data["GT"], dtype=float)
    dr = np.asarray(data["DR"], dtype=float)
    td = np.asarray(data["TD"], dtype=float)
    tl = np.asarray(data["TL"], dtype=float)
    t0 = gt[0, 0]
    times = dr[:, 0]
    if np.any(np.diff(np.concatenate([[t0], times])) <= 0):
        raise ValueError(f"scenario {name!r}: the odometry's time stamps are not increasing")
    gt_poses = gt[:, 1:4].copy()
    gt_poses[:, 2] += log.heading_offset
    truth = _interpolate_poses(times, gt[:, 0], gt_poses)
    start = _interpolate_poses(np.array([t0]), gt[:, 0], gt_poses)[0]
    dt = np.diff(np.concatenate([[t0], times]))
    odometry = np.column_stack([dr[:, 1], np.zeros(len(dr)), dr[:, 2], dt])
    # a range at time t belongs to the first step whose time is >= t: (t_{i-1}, t_i]
    order = np.argsort(td[:, 0], kind="stable")
    td = td[order]
    step = np.searchsorted(times, td[:, 0], side="left")
    keep = (step < len(times)) & (td[:, 3] > 0)
    ranges = np.column_stack([step[keep], td[keep, 2], td[keep, 3]]).astype(float)
    beacons = {int(r[0]): (float(r[1]), float(r[2])) for r in tl}
    xy = np.vstack([truth[:, :2], tl[:, 1:3]])
    lo, hi = xy.min(axis=0) - _MARGIN, xy.max(axis=0) + _MARGIN
    setup = SensorSetup(
        dt=float(np.median(dt)),
        bounds=(float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])),
        odometry_noise=PLAZA_ODOMETRY_NOISE,
        range_sensor=PLAZA_RANGE_SENSOR,
        beacon_map=beacons,
    )
    digest = hashlib.sha256(raw).hexdigest()
    spec = {"kind": "log", "name": log.name, "source": f"gtsam Data/{log.file}", "sha256": digest,
            "description": log.description}
    return Episode(
        scenario=log.name,
        spec_hash=digest[:16],
        seed=int(seed),
        spec=spec,
        setup=setup,
        initial_pose=Pose2.from_array(start),
        times=times - t0,
        odometry=odometry,
        truth=truth,
        ranges=ranges,
    )
