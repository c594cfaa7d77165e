"""The optional read-outs an estimator may expose beside its estimates, and what they return.

``belief()`` (:class:`BeliefReadout`): what an estimator believes about its position after a
step, one of the frozen kinds here: a grid of cells (:class:`GridBelief2D`), weighted particles
(:class:`ParticleBelief`) or a Gaussian (:class:`GaussianBelief`); the runner records it only
when asked (``ratslam2 compare --record-belief``). ``beacon_estimates()``
(:class:`BeaconReadout`): where a range-only estimator puts the beacons. ``final_trajectory()``
(:class:`TrajectoryReadout`): a mapping estimator's final estimate of every step's pose.
:func:`ratslam2.core.contract.check_estimator` checks each an estimator has. ``Estimator`` and
``NotResetError`` in the docstrings below are :mod:`ratslam2.core.interface`'s.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

__all__ = ["GridBelief2D", "ParticleBelief", "GaussianBelief", "Belief", "BELIEF_KINDS",
           "BeliefReadout", "BeaconReadout", "TrajectoryReadout", "trajectory_problem"]


def _float_array(owner: str, name: str, value, shape: tuple[int | None, ...]) -> np.ndarray:
    arr = np.array(value, dtype=float)  # a copy: the belief does not alias the estimator's state
    if arr.ndim != len(shape) or any(s is not None and a != s for a, s in zip(arr.shape, shape)):
        want = "(" + ", ".join("n" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{owner}.{name} must have shape {want}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{owner}.{name} must be finite")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class GridBelief2D:
    """A belief over position on a rectangular grid of cells (world frame).

    Parameters
    ----------
    x_edges : array_like, shape (nx + 1,)
        Cell edges along x (m), strictly increasing.
    y_edges : array_like, shape (ny + 1,)
        Cell edges along y (m), strictly increasing.
    density : array_like, shape (ny, nx)
        Probability density (1/m²) of each cell, row ``j`` along y, column ``i`` along x;
        non-negative, with total mass ``sum(density * cell areas)`` of 1.
    """

    x_edges: np.ndarray
    y_edges: np.ndarray
    density: np.ndarray

    def __post_init__(self) -> None:
        xe = _float_array("GridBelief2D", "x_edges", self.x_edges, (None,))
        ye = _float_array("GridBelief2D", "y_edges", self.y_edges, (None,))
        for name, e in (("x_edges", xe), ("y_edges", ye)):
            if len(e) < 2 or np.any(np.diff(e) <= 0):
                raise ValueError(f"GridBelief2D.{name} must be at least 2 strictly increasing values")
        d = _float_array("GridBelief2D", "density", self.density, (len(ye) - 1, len(xe) - 1))
        if np.any(d < 0):
            raise ValueError("GridBelief2D.density must be non-negative")
        mass = float(np.sum(d * np.outer(np.diff(ye), np.diff(xe))))
        if not abs(mass - 1.0) <= 1e-6:
            raise ValueError(f"GridBelief2D.density must integrate to 1 over the cells, got {mass:.6g}")
        for name, value in (("x_edges", xe), ("y_edges", ye), ("density", d)):
            object.__setattr__(self, name, value)

    def mass(self) -> np.ndarray:
        """Probability of each cell, shape (ny, nx), summing to 1."""
        return self.density * np.outer(np.diff(self.y_edges), np.diff(self.x_edges))


@dataclass(frozen=True, eq=False)
class ParticleBelief:
    """A belief over position as weighted particles (world frame).

    Parameters
    ----------
    xy : array_like, shape (n, 2)
        Particle positions (m), ``n >= 1``.
    weights : array_like, shape (n,)
        Non-negative weights summing to 1.
    """

    xy: np.ndarray
    weights: np.ndarray

    def __post_init__(self) -> None:
        xy = _float_array("ParticleBelief", "xy", self.xy, (None, 2))
        if len(xy) == 0:
            raise ValueError("ParticleBelief.xy must hold at least one particle")
        w = _float_array("ParticleBelief", "weights", self.weights, (len(xy),))
        if np.any(w < 0) or not abs(float(w.sum()) - 1.0) <= 1e-6:
            raise ValueError(f"ParticleBelief.weights must be non-negative and sum to 1, got sum {w.sum():.6g}")
        object.__setattr__(self, "xy", xy)
        object.__setattr__(self, "weights", w)


@dataclass(frozen=True, eq=False)
class GaussianBelief:
    """A Gaussian belief over position (world frame).

    Parameters
    ----------
    mean : array_like, shape (2,)
        Mean position (m).
    cov : array_like, shape (2, 2)
        Covariance of the position (m²), symmetric positive semi-definite.
    """

    mean: np.ndarray
    cov: np.ndarray

    def __post_init__(self) -> None:
        mean = _float_array("GaussianBelief", "mean", self.mean, (2,))
        cov = _float_array("GaussianBelief", "cov", self.cov, (2, 2))
        scale = max(1.0, float(np.abs(cov).max()))
        if not np.allclose(cov, cov.T, rtol=0.0, atol=1e-9 * scale):
            raise ValueError("GaussianBelief.cov must be symmetric")
        if np.linalg.eigvalsh(cov).min() < -1e-9 * scale:
            raise ValueError("GaussianBelief.cov must be positive semi-definite")
        object.__setattr__(self, "mean", mean)
        object.__setattr__(self, "cov", cov)


#: The kinds a ``belief()`` read-out returns.
Belief = GridBelief2D | ParticleBelief | GaussianBelief
BELIEF_KINDS: tuple[type, ...] = (GridBelief2D, ParticleBelief, GaussianBelief)


@runtime_checkable
class BeliefReadout(Protocol):
    """An estimator with a belief read-out (optional, beside :class:`Estimator`).

    ``belief()`` returns the belief over position after the last ``step`` as a
    :class:`GridBelief2D`, :class:`ParticleBelief` or :class:`GaussianBelief`; it raises
    :class:`NotResetError` before ``reset`` and leaves the estimator's state unchanged.
    """

    def belief(self) -> Belief: ...


@runtime_checkable
class BeaconReadout(Protocol):
    """An optional read-out of a range-only SLAM or localisation estimator: where the beacons are.

    ``beacon_estimates()`` returns, after a step, a mapping of beacon id to its estimated
    position ``[x, y]`` (m, world frame; copies); before ``reset`` it raises
    :class:`~ratslam2.core.interface.NotResetError`.
    """

    def beacon_estimates(self) -> Mapping[int, np.ndarray]: ...


@runtime_checkable
class TrajectoryReadout(Protocol):
    """An optional read-out of a mapping estimator: its final estimate of the whole trajectory.

    ``final_trajectory()`` returns, after the ``n``-th step since ``reset``, an ``(n, 3)`` float
    array: row ``k`` is the estimator's current estimate of the pose (x m, y m, theta rad wrapped
    to (-pi, pi], world frame) at step ``k``, with everything it has learned since (a pose graph's
    smoothed poses, where ``Estimate.pose`` is the filtered one at the time); a copy. Before
    ``reset`` it raises :class:`~ratslam2.core.interface.NotResetError`.

    Who has it: an estimator whose map or graph revises its past does (the factor graph's and
    the visual pose graph's iSAM2 poses, the experience maps of ``ratslam`` and of the
    ``ratslam2`` map loop: each step's pose relative to its node composed onto the node's relaxed
    pose); one that does not smooth (dead reckoning, the EKF, MCL, the grid loop
    ``ratslam2:report``) does not, and its final trajectory *is* its online one. The runner reads
    it once after the last step (:mod:`analysis.run.replay`) and scores it as ``final_ate_m``
    beside ``ate_m``; without it the two are equal.
    """

    def final_trajectory(self) -> np.ndarray: ...


def trajectory_problem(trajectory: np.ndarray, n: int) -> str | None:
    """What makes ``trajectory`` not a :class:`TrajectoryReadout` of ``n`` steps (its shape or
    a value that is not finite), as the end of a message; None when it is one (headings aside)."""
    if trajectory.shape != (n, 3):
        return f"must be a finite ({n}, 3) array, one pose per step, got shape {trajectory.shape}"
    if not np.all(np.isfinite(trajectory)):
        return f"must be a finite ({n}, 3) array, one pose per step, got a value that is not finite"
    return None
