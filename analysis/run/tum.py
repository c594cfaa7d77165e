"""Planar trajectories in TUM format (``t x y z qx qy qz qw``), as ``evo_ape tum`` reads them."""

from __future__ import annotations

import os

import numpy as np

from ratslam2.core.angles import wrap_angle

__all__ = ["tum_text", "read_tum"]


def tum_text(times, poses) -> str:
    """Planar poses in TUM format: ``t x y z qx qy qz qw`` with z = 0 and a yaw quaternion.

    Parameters
    ----------
    times : array_like, shape (n,)
        Time stamps (s).
    poses : array_like, shape (n, 3)
        ``x, y, theta`` (m, m, rad).
    """
    t = np.asarray(times, dtype=float).reshape(-1)
    p = np.asarray(poses, dtype=float)
    if p.shape != (len(t), 3):
        raise ValueError(f"poses must have shape ({len(t)}, 3), got {p.shape}")
    half = 0.5 * p[:, 2]
    qz, qw = np.sin(half), np.cos(half)
    lines = ["# timestamp tx ty tz qx qy qz qw"]
    for ti, (x, y), z, w in zip(t.tolist(), p[:, :2].tolist(), qz.tolist(), qw.tolist()):
        lines.append(f"{ti!r} {x!r} {y!r} 0.0 0.0 0.0 {z!r} {w!r}")  # repr: exact round trip
    return "\n".join(lines) + "\n"


def read_tum(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read a planar TUM file written by :func:`tum_text`: ``(times (n,), poses (n, 3))``."""
    data = np.loadtxt(path, comments="#", ndmin=2)
    if data.shape[1] != 8:
        raise ValueError(f"{path}: a TUM file has 8 columns, got {data.shape[1]}")
    theta = 2.0 * np.arctan2(data[:, 6], data[:, 7])
    return data[:, 0], np.column_stack([data[:, 1], data[:, 2], wrap_angle(theta)])
