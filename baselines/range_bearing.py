"""The range-bearing landmark model shared by the EKF, the particle filter and the factor graph.

The robot moves by a robot-frame increment ``u = (dx, dy, dtheta)`` (the odometry), composed with
:func:`ratslam2.core.se2.compose` (its Jacobians are :func:`ratslam2.core.se2.jacobian_compose_pose`
and :func:`ratslam2.core.se2.jacobian_compose_increment`), and reads landmarks as range and bearing:
:func:`observation_model` and its Jacobians, and the inverse (a landmark's position from a reading)
with its Jacobians. Every function here takes all it needs as arguments and is vectorised over
leading axes, so the particle filter calls the same kernel for all its particles at once and the
EKF calls it for one pose. The noise each baseline assumes is :class:`baselines.noise.NoiseConfig`.

References
----------
S. Thrun, W. Burgard, D. Fox, *Probabilistic Robotics*, MIT Press 2005: Sec. 6.6 (range-bearing
landmark model), Sec. 10.2 (EKF SLAM).
"""

from __future__ import annotations

import numpy as np

from ratslam2.core.angles import wrap_angle

__all__ = [
    "observation_model",
    "jacobian_observation_pose",
    "jacobian_observation_landmark",
    "observation_jacobians",
    "inverse_observation",
    "jacobian_inverse_pose",
    "jacobian_inverse_measurement",
]


def observation_model(poses, landmarks):
    """Range and bearing of landmarks seen from poses (Probabilistic Robotics eq. 6.40).

    .. math::

        r = \\sqrt{(m_x - x)^2 + (m_y - y)^2},\\qquad
        \\phi = \\mathrm{wrap}(\\operatorname{atan2}(m_y - y, m_x - x) - \\theta)

    Parameters
    ----------
    poses : array_like, shape (..., 3)
    landmarks : array_like, shape (..., 2)
        Landmark positions (m); broadcast against ``poses[..., :2]``.

    Returns
    -------
    numpy.ndarray, shape (..., 2)
        ``(range, bearing)`` in metres and radians.
    """
    p = np.asarray(poses, dtype=float)
    m = np.asarray(landmarks, dtype=float)
    ddx = m[..., 0] - p[..., 0]
    ddy = m[..., 1] - p[..., 1]
    out = np.empty(np.broadcast_shapes(p.shape[:-1], m.shape[:-1]) + (2,), dtype=float)
    out[..., 0] = np.hypot(ddx, ddy)
    out[..., 1] = wrap_angle(np.arctan2(ddy, ddx) - p[..., 2])
    return out


def _deltas(pose, landmark):
    p = np.asarray(pose, dtype=float)
    m = np.asarray(landmark, dtype=float)
    ddx, ddy = m[0] - p[0], m[1] - p[1]
    q = ddx * ddx + ddy * ddy
    return ddx, ddy, q, np.sqrt(q)


def jacobian_observation_pose(pose, landmark) -> np.ndarray:
    """:math:`\\partial h / \\partial (x, y, \\theta)`, shape (2, 3), for one landmark."""
    ddx, ddy, q, r = _deltas(pose, landmark)
    return np.array([[-ddx / r, -ddy / r, 0.0], [ddy / q, -ddx / q, -1.0]])


def jacobian_observation_landmark(pose, landmark) -> np.ndarray:
    """:math:`\\partial h / \\partial (m_x, m_y)`, shape (2, 2), for one landmark."""
    ddx, ddy, q, r = _deltas(pose, landmark)
    return np.array([[ddx / r, ddy / r], [-ddy / q, ddx / q]])


def observation_jacobians(pose, landmarks) -> tuple[np.ndarray, np.ndarray]:
    """Both Jacobians for many landmarks from one pose: ``(H_pose (L, 2, 3), H_landmark (L, 2, 2))``.

    The vectorised :func:`jacobian_observation_pose` and :func:`jacobian_observation_landmark`.
    """
    p = np.asarray(pose, dtype=float).reshape(3)
    m = np.asarray(landmarks, dtype=float).reshape(-1, 2)
    ddx, ddy = m[:, 0] - p[0], m[:, 1] - p[1]
    q = ddx * ddx + ddy * ddy
    r = np.sqrt(q)
    Hm = np.empty((len(m), 2, 2))
    Hm[:, 0, 0], Hm[:, 0, 1] = ddx / r, ddy / r
    Hm[:, 1, 0], Hm[:, 1, 1] = -ddy / q, ddx / q
    Hp = np.zeros((len(m), 2, 3))
    Hp[:, :, :2] = -Hm
    Hp[:, 1, 2] = -1.0
    return Hp, Hm


def inverse_observation(pose, measurement) -> np.ndarray:
    """The landmark position that a ``(range, bearing)`` reading places, shape (2,).

    .. math:: m = (x + r\\cos(\\theta + \\phi),\\; y + r\\sin(\\theta + \\phi))
    """
    x, y, theta = (float(v) for v in np.asarray(pose, dtype=float))
    r, phi = (float(v) for v in np.asarray(measurement, dtype=float))
    return np.array([x + r * np.cos(theta + phi), y + r * np.sin(theta + phi)])


def jacobian_inverse_pose(pose, measurement) -> np.ndarray:
    """:math:`\\partial m / \\partial (x, y, \\theta)` of :func:`inverse_observation`, shape (2, 3)."""
    theta = float(np.asarray(pose, dtype=float)[2])
    r, phi = (float(v) for v in np.asarray(measurement, dtype=float))
    a = theta + phi
    return np.array([[1.0, 0.0, -r * np.sin(a)], [0.0, 1.0, r * np.cos(a)]])


def jacobian_inverse_measurement(pose, measurement) -> np.ndarray:
    """:math:`\\partial m / \\partial (r, \\phi)` of :func:`inverse_observation`, shape (2, 2)."""
    theta = float(np.asarray(pose, dtype=float)[2])
    r, phi = (float(v) for v in np.asarray(measurement, dtype=float))
    a = theta + phi
    return np.array([[np.cos(a), -r * np.sin(a)], [np.sin(a), r * np.cos(a)]])
