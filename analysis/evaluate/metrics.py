"""Trajectory metrics: ATE, heading RMSE, per-axis errors, RPE, final error, kidnap recovery
(:mod:`analysis.evaluate.kidnaps`, re-exported here) and the share of landmark readings
associated correctly; the robustness counts are :mod:`analysis.evaluate.robustness`.

Pure functions on arrays. A trajectory is an ``(n, 3)`` array of ``x, y, theta`` (m, m, rad), one
row per step; the estimate and the truth are aligned by step index (``truth[i]`` is the true pose
after step ``i``, ``estimate[i]`` the estimator's belief after consuming step ``i``).

Alignment: by default none (``align="none"``), because every run starts from a known pose in the
world frame, so a frame offset is a real error. ``align="se2"`` first applies the rigid planar
transform that best maps the estimate onto the truth in the least-squares sense (Umeyama 1991
without scale, i.e. 2-D Kabsch), as SLAM papers do for estimators whose frame is arbitrary.

Headings are compared through :func:`ratslam2.core.angles.angle_diff` (wrapped to (-pi, pi]).

References
----------
Umeyama, S. (1991). Least-squares estimation of transformation parameters between two point
patterns. IEEE TPAMI 13(4), 376-380 (eqs. 38-42).
Sturm, J. et al. (2012). A benchmark for the evaluation of RGB-D SLAM systems. IROS (ATE, RPE).
"""

from __future__ import annotations

import math

import numpy as np

from analysis.evaluate.kidnaps import KidnapRecovery, kidnap_recovery
from ratslam2.core.angles import angle_diff, wrap_angle

__all__ = [
    "ALIGNMENTS",
    "as_trajectory",
    "as_pair",
    "KidnapRecovery",
    "align_se2",
    "apply_se2",
    "error_series",
    "position_errors",
    "ate",
    "heading_rmse",
    "relative_pose_errors",
    "rpe",
    "final_error",
    "kidnap_recovery",
    "association_scores",
]

#: The alignments :func:`ate` and :func:`heading_rmse` accept.
ALIGNMENTS = ("none", "se2")


def as_trajectory(name: str, values) -> np.ndarray:
    """``values`` as a finite ``(n, 3)`` float trajectory; ``ValueError`` naming ``name`` otherwise."""
    arr = np.asarray(values, dtype=float)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3) (x, y, theta), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    return arr


def as_pair(estimate, truth) -> tuple[np.ndarray, np.ndarray]:
    """The estimate and the truth as trajectories of one shape, at least one pose long."""
    est = as_trajectory("estimate", estimate)
    tru = as_trajectory("truth", truth)
    if est.shape != tru.shape:
        raise ValueError(f"estimate and truth must have the same shape, got {est.shape} and {tru.shape}")
    if len(est) == 0:
        raise ValueError("estimate and truth must hold at least one pose")
    return est, tru


def align_se2(source_xy, target_xy) -> tuple[float, np.ndarray]:
    """The rigid planar transform minimising ``sum ||R(phi) source_i + t - target_i||^2``.

    Umeyama's closed form without scale (eqs. 38-42, 2-D): with centred point sets the optimal
    rotation is ``R = U S V^T`` from the SVD of the cross-covariance ``target^T source``, ``S``
    fixing a reflection.

    Parameters
    ----------
    source_xy, target_xy : numpy.ndarray, shape (n, 2)
        Corresponding positions (m).

    Returns
    -------
    phi : float
        Rotation angle (rad, wrapped).
    t : numpy.ndarray, shape (2,)
        Translation (m).
    """
    src = np.asarray(source_xy, dtype=float)
    dst = np.asarray(target_xy, dtype=float)
    if src.shape != dst.shape or src.ndim != 2 or src.shape[1] != 2:
        raise ValueError(f"source and target must both be (n, 2), got {src.shape} and {dst.shape}")
    mu_s, mu_d = src.mean(axis=0), dst.mean(axis=0)
    cross = (dst - mu_d).T @ (src - mu_s) / len(src)
    U, _, Vt = np.linalg.svd(cross)
    S = np.eye(2)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[1, 1] = -1.0
    R = U @ S @ Vt
    phi = math.atan2(R[1, 0], R[0, 0])
    return wrap_angle(phi), mu_d - R @ mu_s


def apply_se2(poses, phi: float, t) -> np.ndarray:
    """Transform an ``(n, 3)`` trajectory by rotation ``phi`` (rad) and translation ``t`` (m)."""
    p = np.asarray(poses, dtype=float)
    c, s = math.cos(phi), math.sin(phi)
    out = np.empty_like(p)
    out[:, 0] = c * p[:, 0] - s * p[:, 1] + t[0]
    out[:, 1] = s * p[:, 0] + c * p[:, 1] + t[1]
    out[:, 2] = wrap_angle(p[:, 2] + phi)
    return out


def _aligned(est: np.ndarray, tru: np.ndarray, align: str) -> np.ndarray:
    if align == "none":
        return est
    if align == "se2":
        phi, t = align_se2(est[:, :2], tru[:, :2])
        return apply_se2(est, phi, t)
    raise ValueError(f"align must be one of {', '.join(ALIGNMENTS)}, got {align!r}")


def error_series(estimate, truth) -> np.ndarray:
    """Per-step errors ``estimate - truth``: ``x`` (m), ``y`` (m), wrapped ``theta`` (rad).

    Returns
    -------
    numpy.ndarray, shape (n, 3)
    """
    est, tru = as_pair(estimate, truth)
    err = est - tru
    err[:, 2] = angle_diff(est[:, 2], tru[:, 2])
    return err


def position_errors(estimate, truth) -> np.ndarray:
    """Euclidean position error of each step (m), shape ``(n,)``."""
    err = error_series(estimate, truth)
    return np.hypot(err[:, 0], err[:, 1])


def ate(estimate, truth, align: str = "none") -> float:
    """Absolute trajectory error: RMSE of the position error (m) after ``align``.

    .. math:: \\mathrm{ATE} = \\sqrt{\\tfrac{1}{n}\\sum_i \\lVert p_i - q_i \\rVert^2}
    """
    est, tru = as_pair(estimate, truth)
    est = _aligned(est, tru, align)
    d2 = np.sum((est[:, :2] - tru[:, :2]) ** 2, axis=1)
    return float(np.sqrt(np.mean(d2)))


def heading_rmse(estimate, truth, align: str = "none") -> float:
    """RMSE of the wrapped heading error (rad) after ``align`` (the same transform as :func:`ate`)."""
    est, tru = as_pair(estimate, truth)
    est = _aligned(est, tru, align)
    return float(np.sqrt(np.mean(angle_diff(est[:, 2], tru[:, 2]) ** 2)))


def _relative(poses: np.ndarray, delta: int) -> np.ndarray:
    """Robot-frame increments ``P_i^{-1} P_{i+delta}``, shape ``(n - delta, 3)``."""
    a, b = poses[:-delta], poses[delta:]
    c, s = np.cos(a[:, 2]), np.sin(a[:, 2])
    dx, dy = b[:, 0] - a[:, 0], b[:, 1] - a[:, 1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy, angle_diff(b[:, 2], a[:, 2])], axis=1)


def relative_pose_errors(estimate, truth, delta: int = 1) -> np.ndarray:
    """Relative pose errors over ``delta`` steps, all overlapping pairs ``(i, i + delta)``.

    .. math:: E_i = (Q_i^{-1} Q_{i+\\Delta})^{-1} (P_i^{-1} P_{i+\\Delta})

    with ``P`` the estimate and ``Q`` the truth (SE(2)); a pair straddling a kidnapping counts the
    jump the estimator did not see, like any other motion it got wrong.

    Returns
    -------
    numpy.ndarray, shape (n - delta, 3)
        ``x, y`` (m) and wrapped ``theta`` (rad) of each :math:`E_i`, in the frame of the true
        increment's end.
    """
    est, tru = as_pair(estimate, truth)
    if not isinstance(delta, (int, np.integer)) or delta < 1:
        raise ValueError(f"delta must be an integer >= 1 step, got {delta!r}")
    if delta >= len(est):
        raise ValueError(f"delta must be < the number of poses ({len(est)}), got {delta}")
    rel_e, rel_t = _relative(est, delta), _relative(tru, delta)
    # E = inv(T) * Pe: rotate the difference into T's frame.
    c, s = np.cos(rel_t[:, 2]), np.sin(rel_t[:, 2])
    dx, dy = rel_e[:, 0] - rel_t[:, 0], rel_e[:, 1] - rel_t[:, 1]
    return np.stack([c * dx + s * dy, -s * dx + c * dy, angle_diff(rel_e[:, 2], rel_t[:, 2])], axis=1)


def rpe(estimate, truth, delta: int = 1) -> float:
    """Translational RPE: RMSE of the translation part of :func:`relative_pose_errors` (m).

    NaN when the trajectory has ``delta`` poses or fewer (no pair to compare).
    """
    est, tru = as_pair(estimate, truth)
    if isinstance(delta, (int, np.integer)) and delta >= len(est) >= 1:
        return float("nan")
    e = relative_pose_errors(est, tru, delta)
    return float(np.sqrt(np.mean(e[:, 0] ** 2 + e[:, 1] ** 2)))


def final_error(estimate, truth) -> float:
    """Position error at the last step (m)."""
    return float(position_errors(estimate, truth)[-1])


def association_scores(assigned, true_ids, labels: str = "own") -> tuple[float, float]:
    """Share of landmark readings associated correctly, and share dropped, over a run.

    Parameters
    ----------
    assigned : array_like, shape (k,)
        The estimator's association of each reading (NaN where it dropped the reading).
    true_ids : array_like, shape (k,)
        The true landmark id of each reading.
    labels : str
        ``"map"``: the associations are landmark-map ids, so a reading is right when its
        association equals its true id. ``"own"``: they are the estimator's own landmark
        indices (SLAM), so each index stands for the true id most of its readings have
        (majority purity) and a reading is right when its true id is its index's majority id.

    Returns
    -------
    correct, dropped : float
        Fractions of all readings (NaN when there are none); a dropped reading is not correct.
    """
    a = np.asarray(assigned, dtype=float).reshape(-1)
    t = np.asarray(true_ids, dtype=float).reshape(-1)
    if a.shape != t.shape:
        raise ValueError(f"assigned and true_ids must have one entry per reading, got {a.shape} and {t.shape}")
    if labels not in ("own", "map"):
        raise ValueError(f"labels must be 'own' or 'map', got {labels!r}")
    if a.size == 0:
        return math.nan, math.nan
    kept = ~np.isnan(a)
    if labels == "map":
        right = kept & (a == t)
    else:
        right = np.zeros(a.size, dtype=bool)
        if kept.any():
            pairs = np.column_stack([a[kept], t[kept]])
            uniq, counts = np.unique(pairs, axis=0, return_counts=True)
            # the majority true id of each label: the most frequent (label, id) pair per label
            order = np.lexsort((-counts, uniq[:, 0]))
            first = np.r_[True, uniq[order][1:, 0] != uniq[order][:-1, 0]]
            majority = dict(zip(uniq[order][first, 0], uniq[order][first, 1]))
            right[kept] = np.array([majority[x] for x in a[kept]]) == t[kept]
    return float(right.mean()), float((~kept).mean())

