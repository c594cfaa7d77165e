"""The one home of planar rigid-body (SE(2)) arithmetic on ``(x, y, theta)`` arrays.

Poses and increments are float arrays whose last axis is ``(x, y, theta)`` in metres and radians;
every function broadcasts over leading axes. An increment is expressed in the frame of the pose
it is applied to (the robot frame of odometry). Headings come out wrapped to (-pi, pi] by
:func:`ratslam2.core.angles.wrap_angle`.

The baselines' motion models, the experience map's pose graph, the RatSLAM 2.0 model and the
scenarios' robot all compose poses through this module; see ``docs/design.md``.
"""

from __future__ import annotations

import math

import numpy as np

from ratslam2.core.angles import angle_diff, wrap_angle

__all__ = [
    "compose",
    "between",
    "difference",
    "jacobian_compose_pose",
    "jacobian_compose_increment",
]


def compose(pose, increment) -> np.ndarray:
    """``pose ⊕ increment``: apply a robot-frame increment to a pose.

    .. math::

        x' = x + \\cos\\theta\\,dx - \\sin\\theta\\,dy,\\quad
        y' = y + \\sin\\theta\\,dx + \\cos\\theta\\,dy,\\quad
        \\theta' = \\mathrm{wrap}(\\theta + d\\theta)

    Parameters
    ----------
    pose : array_like, shape (..., 3)
        ``(x, y, theta)`` in the world frame (m, rad).
    increment : array_like, shape (..., 3)
        ``(dx, dy, dtheta)`` in the frame of ``pose``; broadcast against it.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
    """
    p = np.asarray(pose, dtype=float)
    u = np.asarray(increment, dtype=float)
    if p.shape == (3,) and u.shape == (3,):  # one pose: scalar arithmetic, the same formula
        x, y, th = p.tolist()
        dx, dy, dth = u.tolist()
        c, s = math.cos(th), math.sin(th)
        t = math.pi - (math.pi - (th + dth)) % (2.0 * math.pi)  # ratslam2.core.angles.wrap_angle's
        return np.array([x + c * dx - s * dy, y + s * dx + c * dy, t])
    c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
    out = np.empty(np.broadcast_shapes(p.shape, u.shape), dtype=float)
    out[..., 0] = p[..., 0] + c * u[..., 0] - s * u[..., 1]
    out[..., 1] = p[..., 1] + s * u[..., 0] + c * u[..., 1]
    out[..., 2] = wrap_angle(p[..., 2] + u[..., 2])
    return out


def between(a, b) -> np.ndarray:
    """``a⁻¹ ⊕ b``: the pose ``b`` in the frame of ``a``, so ``compose(a, between(a, b)) == b``.

    Parameters
    ----------
    a, b : array_like, shape (..., 3)
        Poses in the world frame; broadcast against each other.

    Returns
    -------
    numpy.ndarray, shape (..., 3)
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    c, s = np.cos(a[..., 2]), np.sin(a[..., 2])
    dx, dy = b[..., 0] - a[..., 0], b[..., 1] - a[..., 1]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=float)
    out[..., 0] = c * dx + s * dy
    out[..., 1] = -s * dx + c * dy
    out[..., 2] = wrap_angle(b[..., 2] - a[..., 2])
    return out


def difference(a, b) -> np.ndarray:
    """World-frame difference ``a - b`` with the heading wrapped: ``(dx, dy, wrap(dtheta))``."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    out = np.empty(np.broadcast_shapes(a.shape, b.shape), dtype=float)
    out[..., :2] = a[..., :2] - b[..., :2]
    out[..., 2] = angle_diff(a[..., 2], b[..., 2])
    return out


def jacobian_compose_pose(pose, increment) -> np.ndarray:
    """:math:`F = \\partial (x \\oplus u) / \\partial x`, shape (..., 3, 3).

    .. math::

        F = \\begin{pmatrix} 1 & 0 & -s\\,dx - c\\,dy \\\\ 0 & 1 & c\\,dx - s\\,dy \\\\ 0 & 0 & 1
        \\end{pmatrix},\\quad c = \\cos\\theta,\\ s = \\sin\\theta
    """
    p = np.asarray(pose, dtype=float)
    u = np.asarray(increment, dtype=float)
    shape = np.broadcast_shapes(p.shape, u.shape)[:-1]
    c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
    out = np.zeros(shape + (3, 3), dtype=float)
    out[..., 0, 0] = out[..., 1, 1] = out[..., 2, 2] = 1.0
    out[..., 0, 2] = -s * u[..., 0] - c * u[..., 1]
    out[..., 1, 2] = c * u[..., 0] - s * u[..., 1]
    return out


def jacobian_compose_increment(pose) -> np.ndarray:
    """:math:`G = \\partial (x \\oplus u) / \\partial u`, shape (..., 3, 3): the rotation by theta."""
    p = np.asarray(pose, dtype=float)
    c, s = np.cos(p[..., 2]), np.sin(p[..., 2])
    out = np.zeros(p.shape[:-1] + (3, 3), dtype=float)
    out[..., 0, 0] = c
    out[..., 0, 1] = -s
    out[..., 1, 0] = s
    out[..., 1, 1] = c
    out[..., 2, 2] = 1.0
    return out
