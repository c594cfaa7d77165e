"""Kidnap recovery: how an estimator fared after each kidnapping, and where each kidnap landed.

A kidnap is recovered when the estimate is back under 0.5 m and 15 degrees of the truth for 5
steps, or back where the estimator's own map put the place (the *map form*,
:func:`map_agreement`: the estimate relative to the estimator's estimate at its first visit of
the place agrees with the truth's relative pose within the same thresholds), which dead
reckoning, blind to the kidnap's jump, does not meet.

Pure functions on per-step arrays (re-exported by :mod:`analysis.evaluate.metrics`). The estimator's
error series decide whether it recovered; the *truth* alone decides where a kidnap landed, so the
landing kind is the same for every estimator of one episode:

- a kidnap at step ``k`` lands on a *visited* place when the true pose at ``k`` is within
  ``visit_radius`` m and ``visit_heading`` rad of some true pose before ``k``; else it lands in
  *unvisited* ground. The heading matters because a camera sees a place seen from the other side
  as new: the scenarios' forward cameras have a 90 degree horizontal field of view
  (:class:`scenarios.spec.CameraSpec` ``fov_deg``), so two views of one place within 30 degrees
  of each other share at least two thirds of the field (the runner's
  ``recovery_visit_heading_deg``). A panoramic camera sees all round from any heading, so for
  its episodes the heading does not matter (:func:`visit_heading_for`);
- the *first familiar step* ``j >= k`` is the first step, before the next kidnap or the end, at
  which the true pose is within those radii of a true pose before ``k`` (``j = k`` for a visited
  landing; None if the robot never comes back to known ground).

A camera-only estimator can come back only once it sees a place it has mapped, so the recovery
of each kind is scored from ``j`` on (``steps_after_familiar``), and in unvisited ground, steps
``[k, j)``, any relocalisation flag is wrong (nothing there is mapped), as is any jump that takes
the estimate farther from the truth than the odometry alone (:func:`analysis.evaluate.robustness.worsening_jumps`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ratslam2.core.angles import angle_diff
from ratslam2.core.config import check_positive
from ratslam2.core.panorama import is_panoramic
from ratslam2.core.se2 import between

__all__ = ["LANDINGS", "KidnapRecovery", "kidnap_recovery", "familiar_steps", "map_agreement",
           "map_disagreement", "visit_heading_for"]

_OWNER = "kidnap_recovery"

#: The landing kinds of a kidnap.
LANDINGS = ("visited", "unvisited")


@dataclass(frozen=True)
class KidnapRecovery:
    """How an estimator fared after one kidnapping.

    Attributes
    ----------
    step : int
        The kidnap step ``k`` (the robot was moved just before step ``k``).
    recovered : bool
        Whether the error came under both thresholds and stayed there (see :func:`kidnap_recovery`).
    steps_to_recover : int or None
        Steps consumed after the jump, step ``k`` included, until the error came under the
        thresholds for good (1 = already right after the first step); None if not recovered.
    error_before_m : float
        Position error at step ``k - 1`` (NaN when ``k == 0``).
    error_after_m : float
        Position error at step ``k``, the first estimate after the jump.
    map_form : bool
        Whether the recovery counted only by the map form (the estimate relative to the
        estimator's own estimate at its first visit of the place agrees with the truth's relative
        pose; see :func:`kidnap_recovery`): recovered, but not under the plain thresholds.
    landing : str or None
        ``"visited"`` or ``"unvisited"`` (see the module docstring); None when scored without
        the truth.
    first_familiar : int or None
        The first familiar step ``j`` (``k`` for a visited landing); None when never familiar
        before the next kidnap or the end, or without the truth.
    steps_after_familiar : int or None
        Steps from ``j``, step ``j`` included, until the error came under the thresholds for
        good, counting only a held stretch that starts at or after ``j`` (as
        ``steps_to_recover`` counts from ``k``); None when never familiar or not recovered
        from ``j`` on.
    unvisited_relocalisations : int or None
        Steps of ``[k, j)`` (to the next kidnap or the end where never familiar) the estimator
        flagged ``relocalised``: all wrong, nothing there is mapped. 0 for a visited landing;
        None without the truth or without flags.
    unvisited_false_jumps : int or None
        Steps of ``[k, j)`` whose estimate jumped farther from the truth than the odometry
        alone would have put it. 0 for a visited landing; None without the truth or without
        the jump series.
    """

    step: int
    recovered: bool
    steps_to_recover: int | None
    error_before_m: float
    error_after_m: float
    map_form: bool = False
    landing: str | None = None
    first_familiar: int | None = None
    steps_after_familiar: int | None = None
    unvisited_relocalisations: int | None = None
    unvisited_false_jumps: int | None = None

    def to_dict(self) -> dict:
        """The fields as plain values; the landing fields only where the truth was given."""
        def opt(v):
            return None if v is None else int(v)

        out = {
            "step": int(self.step),
            "recovered": bool(self.recovered),
            "steps_to_recover": opt(self.steps_to_recover),
            "error_before_m": None if math.isnan(self.error_before_m) else float(self.error_before_m),
            "error_after_m": float(self.error_after_m),
            "map_form": bool(self.map_form),
        }
        if self.landing is not None:
            out.update({
                "landing": self.landing,
                "first_familiar": opt(self.first_familiar),
                "steps_after_familiar": opt(self.steps_after_familiar),
                "unvisited_relocalisations": opt(self.unvisited_relocalisations),
                "unvisited_false_jumps": opt(self.unvisited_false_jumps),
            })
        return out


def visit_heading_for(camera, heading: float) -> float | None:
    """The heading window (rad) of a visit for a robot with ``camera`` (a
    :class:`ratslam2.core.setup.CameraSetup` or None): ``heading``, or None (any heading) for a
    panorama (:func:`ratslam2.core.panorama.is_panoramic`), which sees a place whole from every
    heading."""
    return None if is_panoramic(camera) else heading


def _first_held(window: np.ndarray, hold: int) -> int | None:
    """The first index from which ``window`` stays true for ``hold`` steps (or to its end)."""
    m = len(window)
    bad_idx = np.append(np.flatnonzero(~window), m)
    first_bad = bad_idx[np.searchsorted(bad_idx, np.arange(m))]  # first bad step at or after j
    run_len = first_bad - np.arange(m)  # consecutive good steps starting at j
    hits = np.flatnonzero(window & (run_len >= np.minimum(hold, m - np.arange(m))))
    return int(hits[0]) if hits.size else None


def familiar_steps(truth, k: int, end: int, visit_radius: float, visit_heading: float | None) -> np.ndarray:
    """Which steps of ``[k, end)`` are familiar: true pose within ``visit_radius`` m and
    ``visit_heading`` rad (None: at any heading) of a true pose before ``k``; shape ``(end - k,)``."""
    tru = np.asarray(truth, dtype=float)
    if k == 0:
        return np.zeros(end - k, dtype=bool)
    return _familiar(tru, k, end, _squared_distances(tru, k, end), visit_radius, visit_heading)


def _squared_distances(tru: np.ndarray, k: int, end: int) -> np.ndarray:
    """Squared distances (m^2) of the true positions of steps ``[k, end)`` (rows) from those
    before ``k`` (columns)."""
    return ((tru[k:end, None, :2] - tru[None, :k, :2]) ** 2).sum(axis=2)


def _familiar(tru, k, end, d2, visit_radius, visit_heading) -> np.ndarray:
    """:func:`familiar_steps` from the squared distances ``d2`` of :func:`_squared_distances`."""
    if visit_heading is None:
        return (d2 < visit_radius ** 2).any(axis=1)
    turn = np.abs(angle_diff(tru[k:end, None, 2], tru[None, :k, 2]))
    return ((d2 < visit_radius ** 2) & (turn < visit_heading)).any(axis=1)


def _series(name: str, values, n: int) -> np.ndarray | None:
    if values is None:
        return None
    arr = np.asarray(values, dtype=float).reshape(-1)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {arr.shape}")
    return np.nan_to_num(arr, nan=0.0) != 0


def map_disagreement(estimate, truth, k: int, end: int,
                     visit_radius: float) -> tuple[np.ndarray, np.ndarray]:
    """How far each step ``j`` of ``[k, end)`` is from where the estimator's map put it.

    With ``i`` the first step before ``k`` whose true position is within ``visit_radius`` m of
    the truth at ``j``: the distance (m) and the absolute heading difference (rad) between the
    estimate's pose at ``j`` relative to its pose at ``i`` and the truth's pose at ``j``
    relative to its pose at ``i``; NaN where the robot is at no place passed before ``k``.
    Two arrays of shape ``(end - k,)``."""
    est = np.asarray(estimate, dtype=float)
    tru = np.asarray(truth, dtype=float)
    if k == 0:
        return np.full(end - k, np.nan), np.full(end - k, np.nan)
    return _map_disagreement(est, tru, k, end, _squared_distances(tru, k, end) < visit_radius ** 2)


def _map_disagreement(est, tru, k, end, near) -> tuple[np.ndarray, np.ndarray]:
    """:func:`map_disagreement` from ``near``, the steps ``[k, end)`` (rows) within the visit
    radius of those before ``k`` (columns)."""
    visited = near.any(axis=1)
    first = np.argmax(near, axis=1)  # the first visit's step (valid where visited)
    rel_est = between(est[first], est[k:end])
    rel_tru = between(tru[first], tru[k:end])
    off = np.hypot(rel_est[:, 0] - rel_tru[:, 0], rel_est[:, 1] - rel_tru[:, 1])
    turn = np.abs(angle_diff(rel_est[:, 2], rel_tru[:, 2]))
    return np.where(visited, off, np.nan), np.where(visited, turn, np.nan)


def map_agreement(estimate, truth, k: int, end: int, visit_radius: float,
                  position_threshold: float, heading_threshold: float) -> np.ndarray:
    """Which steps of ``[k, end)`` meet the map form: at a place passed before ``k``, with the
    :func:`map_disagreement` under ``position_threshold`` m and ``heading_threshold`` rad;
    shape ``(end - k,)``.

    Dead reckoning carries its estimate through a kidnap unmoved, so its relative pose is off by
    the kidnap's jump (up to its drift) and it meets the map form only where the jump itself is
    within the thresholds."""
    off, turn = map_disagreement(estimate, truth, k, end, visit_radius)
    with np.errstate(invalid="ignore"):
        return (off < position_threshold) & (turn < heading_threshold)


def kidnap_recovery(
    position_error,
    heading_error,
    kidnap_steps,
    *,
    position_threshold: float = 0.5,
    heading_threshold: float = math.radians(15.0),
    hold: int = 5,
    truth=None,
    estimate=None,
    visit_radius: float = 0.5,
    visit_heading: float | None = math.radians(30.0),
    relocalised=None,
    jumps=None,
) -> list[KidnapRecovery]:
    """Recovery from each kidnapping, judged on per-step error series.

    After a kidnap at step ``k`` the estimator has recovered at the first step ``j >= k`` from which
    step ``j`` is *good* for ``hold`` consecutive steps — or, where fewer than ``hold`` steps
    remain before the next kidnapping (or the end of the episode), for all the remaining ones.
    The search stops at the next kidnapping: recovery must happen before the robot is moved again.

    A step is good when the position error is below ``position_threshold`` and the absolute
    heading error below ``heading_threshold`` (the plain form), or, with ``truth`` and
    ``estimate``, when it meets the *map form* (:func:`map_agreement`): the robot is back within
    ``visit_radius`` of a place it passed before ``k``, and the estimate relative to the
    estimator's own estimate at its first visit of the place agrees with the truth's relative
    pose within the same thresholds. An estimator that relocalises from a map it built can come
    back only to where its map put the place; the map form counts that, and not dead reckoning,
    whose relative pose keeps the kidnap's jump (up to its drift since the first visit).

    With ``truth`` each kidnap also gets its landing kind, first familiar step and the counts
    in unvisited ground (see the module docstring and :class:`KidnapRecovery`). ``recovered``
    and ``steps_to_recover`` take any held stretch after ``k``, so for an unvisited landing they
    can count one before the first familiar step (a lucky pass, or a sensor other than the
    camera); ``steps_after_familiar`` counts only a held stretch that starts at or after it.

    Parameters
    ----------
    position_error : array_like, shape (n,)
        Position error per step (m).
    heading_error : array_like, shape (n,)
        Heading error per step (rad; the sign is ignored).
    kidnap_steps : sequence of int
        Steps ``k`` of the kidnappings, each in ``[0, n)``.
    position_threshold : float
        Position threshold (m, > 0), of the plain and the map form.
    heading_threshold : float
        Heading threshold (rad, > 0), of the plain and the map form.
    hold : int
        Steps the error must stay under the thresholds (>= 1).
    truth : array_like, shape (n, 3), optional
        The true pose after each step (m, m, rad): enables the landing fields, and with
        ``estimate`` the map form.
    estimate : array_like, shape (n, 3), optional
        The estimated pose after each step (m, m, rad); needs ``truth``.
    visit_radius : float
        Distance within which the robot is at a place it passed before (m, > 0).
    visit_heading : float or None
        Heading difference within which a place passed before is familiar (rad, > 0; None: at
        any heading, as a panorama sees it, :func:`visit_heading_for`); the map form finds the
        first visit by position only.
    relocalised : array_like, shape (n,), optional
        The estimator's ``relocalised`` flag per step (nonzero = flagged, NaN = not reported).
    jumps : array_like of bool, shape (n,), optional
        Steps whose estimate jumped farther from the truth than the odometry alone
        (:func:`analysis.evaluate.robustness.worsening_jumps`).

    Returns
    -------
    list of KidnapRecovery
        One per kidnapping, in step order.
    """
    pos = np.asarray(position_error, dtype=float).reshape(-1)
    head = np.abs(np.asarray(heading_error, dtype=float).reshape(-1))
    n = len(pos)
    if head.shape != pos.shape:
        raise ValueError(f"heading_error must have shape {pos.shape}, got {head.shape}")
    check_positive(_OWNER, "position_threshold", position_threshold)
    check_positive(_OWNER, "heading_threshold", heading_threshold)
    if not isinstance(hold, (int, np.integer)) or hold < 1:
        raise ValueError(f"hold must be an integer >= 1 step, got {hold!r}")
    steps = sorted(int(k) for k in kidnap_steps)
    for k in steps:
        if not 0 <= k < n:
            raise ValueError(f"kidnap step must be in [0, {n}), got {k}")
    check_positive(_OWNER, "visit_radius", visit_radius)
    if visit_heading is not None:
        check_positive(_OWNER, "visit_heading", visit_heading)
    tru = None
    if truth is not None:
        tru = np.asarray(truth, dtype=float)
        if tru.shape != (n, 3):
            raise ValueError(f"truth must have shape ({n}, 3) (x, y, theta), got {tru.shape}")
    est = None
    if estimate is not None:
        if tru is None:
            raise ValueError("estimate needs truth (the map form compares relative poses)")
        est = np.asarray(estimate, dtype=float)
        if est.shape != (n, 3):
            raise ValueError(f"estimate must have shape ({n}, 3) (x, y, theta), got {est.shape}")
    flags = _series("relocalised", relocalised, n)
    jumped = _series("jumps", jumps, n)
    plain = (pos < position_threshold) & (head < heading_threshold)
    out = []
    for idx, k in enumerate(steps):
        end = steps[idx + 1] if idx + 1 < len(steps) else n
        good = plain
        d2 = None
        if tru is not None and k > 0:
            d2 = _squared_distances(tru, k, end)
            if est is not None:
                good = plain.copy()
                off, turn = _map_disagreement(est, tru, k, end, d2 < visit_radius ** 2)
                with np.errstate(invalid="ignore"):
                    good[k:end] |= (off < position_threshold) & (turn < heading_threshold)
        hit = _first_held(good[k:end], hold)
        before = float(pos[k - 1]) if k > 0 else float("nan")
        if hit is None:
            base = dict(recovered=False, steps_to_recover=None, map_form=False)
        else:
            plain_hit = hit if good is plain else _first_held(plain[k:end], hold)
            base = dict(recovered=True, steps_to_recover=hit + 1, map_form=plain_hit is None)
        if tru is not None:
            base.update(_landing(tru, k, end, d2, good, hold, visit_radius, visit_heading, flags, jumped))
        out.append(KidnapRecovery(k, error_before_m=before, error_after_m=float(pos[k]), **base))
    return out


def _landing(tru, k, end, d2, good, hold, radius, heading, flags, jumped) -> dict:
    """The landing fields of one kidnap at ``k`` (the next at ``end``; ``d2`` its
    :func:`_squared_distances`, None when ``k`` is 0)."""
    familiar = np.zeros(end - k, dtype=bool) if d2 is None else _familiar(tru, k, end, d2, radius, heading)
    j = k + int(np.argmax(familiar)) if familiar.any() else None
    stop = end if j is None else j  # the unvisited ground: steps [k, stop)
    after = None
    if j is not None:
        hit = _first_held(good[j:end], hold)
        after = None if hit is None else hit + 1
    return {
        "landing": "visited" if j == k else "unvisited",
        "first_familiar": j,
        "steps_after_familiar": after,
        "unvisited_relocalisations": None if flags is None else int(np.count_nonzero(flags[k:stop])),
        "unvisited_false_jumps": None if jumped is None else int(np.count_nonzero(jumped[k:stop])),
    }
