"""Data association for range-bearing readings without identities: gates, nearest neighbour, JCBB.

Given the readings ``z`` (K, 2) of one step, the predicted readings ``zhat`` (L, 2) of L candidate
landmarks and the Jacobians ``H`` (L, 2, n) of those predictions with respect to a state with
covariance ``P`` (n, n), the innovation of reading k paired with landmark j is
``y_kj = z_k - zhat_j`` (bearing wrapped) with covariance ``S_j = H_j P H_j^T + R``, and its
squared Mahalanobis distance ``d2_kj = y_kj^T S_j^{-1} y_kj`` is chi-square with 2 degrees of
freedom when the pairing is right.

- :func:`nearest_neighbour`: each reading to the landmark with the smallest ``d2`` inside the
  individual gate, resolved globally (pairs taken in increasing ``d2``, each landmark and each
  reading used at most once).
- :func:`jcbb`: joint compatibility branch and bound (Neira & Tardós 2001): the hypothesis (a
  one-to-one pairing of some readings with landmarks) with the most pairings whose *joint*
  innovation passes the chi-square gate with ``2 m`` degrees of freedom (m pairings), every pair
  also individually compatible; among hypotheses with as many pairings, the smallest joint ``d2``.
  The correlation between the innovations (all depend on the same robot pose) is what makes one
  joint test stronger than K independent ones.
- :func:`unassigned_kind`: for SLAM, which unpaired readings start a new landmark (nothing within
  the larger rejection gate) and which are dropped as ambiguous (within the rejection gate of some
  landmark but not paired with one).

References
----------
J. Neira, J. D. Tardós, "Data association in stochastic mapping using the joint compatibility
test", IEEE Trans. Robotics and Automation 17(6), 2001.
Y. Bar-Shalom, T. E. Fortmann, *Tracking and Data Association*, Academic Press 1988 (gating).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.linalg import block_diag
from scipy.stats import chi2

from ratslam2.core.angles import wrap_angle
from ratslam2.core.config import check_choice, check_integer, check_range
from ratslam2.core.interface import Sensor
from ratslam2.core.setup import SensorSetup

__all__ = [
    "AssociationConfig",
    "chi2_quantile",
    "METHODS",
    "innovations",
    "mahalanobis_table",
    "nearest_neighbour",
    "joint_mahalanobis",
    "jcbb",
    "unassigned_kind",
    "landmark_uses",
    "check_identities",
    "NEW",
    "DROPPED",
]

#: ``"known"``: the readings' ids are used (no association); ``"nn"``: nearest neighbour;
#: ``"jcbb"``: joint compatibility branch and bound (:func:`jcbb`; EKF only).
METHODS = ("known", "nn", "jcbb")

#: Former values of ``method`` and what they are called now.
RENAMED_METHODS = {"jcbc": "jcbb"}

#: :func:`unassigned_kind` codes.
NEW, DROPPED = -2, -3


@dataclass(frozen=True)
class AssociationConfig:
    """How an estimator pairs readings with landmarks (the ``association`` section).

    Parameters
    ----------
    method : str
        ``"known"`` (the readings' ids; the estimator then uses ``Sensor.LANDMARKS``), ``"nn"``
        or ``"jcbb"`` (it then uses ``Sensor.ANONYMOUS_LANDMARKS``).
    gate_probability : float
        chi-square(2) quantile of the individual gate on ``d2``, in (0, 1) (0.99: a right
        pairing fails it 1 % of the time; Bar-Shalom & Fortmann's usual choice).
    new_landmark_probability : float
        chi-square(2) quantile of the larger rejection gate, in [gate_probability, 1) (SLAM): an
        unpaired reading starts a new landmark only when no landmark is within it, otherwise
        it is dropped as ambiguous (ours: 0.99999, i.e. ``d2`` > 23).
    joint_probability : float
        chi-square(2m) quantile of JCBB's joint gate, in (0, 1) (Neira & Tardós use 0.95-0.99).
    max_nodes : int
        Most hypotheses JCBB visits in one step (>= 1); it returns the best found so far
        beyond that (a bound on the worst case; ours).
    """

    method: str = "known"
    gate_probability: float = 0.99
    new_landmark_probability: float = 0.99999
    joint_probability: float = 0.99
    max_nodes: int = 10_000

    def __post_init__(self) -> None:
        if isinstance(self.method, str) and self.method in RENAMED_METHODS:
            raise ValueError(f"AssociationConfig.method {self.method!r} is now called "
                             f"{RENAMED_METHODS[self.method]!r}")
        check_choice("AssociationConfig", "method", self.method, METHODS)
        for name in ("gate_probability", "joint_probability"):
            check_range("AssociationConfig", name, getattr(self, name), 0.0, 1.0, low_open=True, high_open=True)
        check_range("AssociationConfig", "new_landmark_probability", self.new_landmark_probability,
                    self.gate_probability, 1.0, high_open=True)
        check_integer("AssociationConfig", "max_nodes", self.max_nodes, minimum=1)

    @property
    def known(self) -> bool:
        return self.method == "known"

    @property
    def gate(self) -> float:
        """The individual gate on ``d2``."""
        return chi2_quantile(self.gate_probability, 2)

    @property
    def new_landmark_gate(self) -> float:
        """The rejection gate on ``d2`` beyond which a reading starts a new landmark."""
        return chi2_quantile(self.new_landmark_probability, 2)


@lru_cache(maxsize=64)
def chi2_quantile(probability: float, dof: int) -> float:
    """``scipy.stats.chi2.ppf(probability, dof)``, computed once per pair of arguments."""
    return float(chi2.ppf(probability, dof))


@lru_cache(maxsize=64)
def _joint_limits(probability: float, count: int) -> np.ndarray:
    """JCBB's joint gates ``chi2.ppf(probability, 2 m)`` for ``m = 1 .. count`` (read-only)."""
    limits = chi2.ppf(probability, 2 * np.arange(1, count + 1))
    limits.flags.writeable = False
    return limits


def innovations(z, zhat) -> np.ndarray:
    """``y[k, j] = z[k] - zhat[j]`` with the bearing wrapped, shape (K, L, 2)."""
    z = np.asarray(z, dtype=float).reshape(-1, 2)
    zhat = np.asarray(zhat, dtype=float).reshape(-1, 2)
    y = z[:, None, :] - zhat[None, :, :]
    y[..., 1] = wrap_angle(y[..., 1])
    return y


def mahalanobis_table(z, zhat, S) -> np.ndarray:
    """``d2[k, j] = y_kj^T S_j^{-1} y_kj`` for readings (K, 2), predictions (L, 2), S (L, 2, 2)."""
    y = innovations(z, zhat)
    S = np.asarray(S, dtype=float).reshape(-1, 2, 2)
    if y.shape[1] == 0:
        return np.zeros((y.shape[0], 0))
    Sinv = np.linalg.inv(S)  # (L, 2, 2)
    return np.einsum("kli,lij,klj->kl", y, Sinv, y)


def nearest_neighbour(d2, gate: float) -> np.ndarray:
    """Global nearest-neighbour pairing: landmark index per reading, -1 where unpaired.

    Pairs ``(k, j)`` with ``d2[k, j] <= gate`` are taken in increasing ``d2``; a pair is kept
    when neither its reading nor its landmark has been taken.
    """
    d2 = np.asarray(d2, dtype=float)
    out = np.full(d2.shape[0], -1, dtype=int)
    if d2.size == 0:
        return out
    ks, js = np.nonzero(d2 <= gate)
    order = np.argsort(d2[ks, js], kind="stable")
    used = set()
    for k, j in zip(ks[order], js[order]):
        if out[k] < 0 and j not in used:
            out[k] = j
            used.add(j)
    return out


def joint_mahalanobis(z, zhat, H, P, R, assignment) -> float:
    """Joint ``d2`` of a hypothesis (landmark index per reading, -1 unpaired); 0 with no pairs.

    ``y = [y_{k, a_k}]`` stacked over the paired readings, ``S = H_a P H_a^T + diag(R, ..., R)``.
    """
    a = np.asarray(assignment, dtype=int)
    ks = np.flatnonzero(a >= 0)
    if ks.size == 0:
        return 0.0
    js = a[ks]
    y = innovations(z, zhat)[ks, js].reshape(-1)
    Hs = np.asarray(H, dtype=float)[js].reshape(2 * ks.size, -1)
    S = Hs @ np.asarray(P, dtype=float) @ Hs.T + block_diag(*[np.asarray(R, dtype=float)] * ks.size)
    return float(y @ np.linalg.solve(S, y))


def jcbb(z, zhat, H, P, R, gate: float, joint_probability: float, max_nodes: int = 10_000) -> np.ndarray:
    """Joint compatibility branch and bound: landmark index per reading, -1 where unpaired.

    Parameters
    ----------
    z : array_like, shape (K, 2)
        The readings ``(range, bearing)``.
    zhat : array_like, shape (L, 2)
        Predicted readings of the candidate landmarks.
    H : array_like, shape (L, 2, n)
        Jacobian of each prediction with respect to the state.
    P : array_like, shape (n, n)
        State covariance.
    R : array_like, shape (2, 2)
        Reading noise covariance.
    gate : float
        Individual gate on ``d2`` (each pair of a hypothesis must pass it).
    joint_probability : float
        The joint gate is ``chi2.ppf(joint_probability, 2 m)`` for ``m`` pairs.
    max_nodes : int
        Search budget; the best hypothesis found within it is returned.

    Returns
    -------
    numpy.ndarray of int, shape (K,)
        The hypothesis with the most pairings that is jointly compatible; ties are broken by the
        smaller joint ``d2``.
    """
    z = np.asarray(z, dtype=float).reshape(-1, 2)
    zhat = np.asarray(zhat, dtype=float).reshape(-1, 2)
    K, L = len(z), len(zhat)
    best = np.full(K, -1, dtype=int)
    if K == 0 or L == 0:
        return best
    H = np.asarray(H, dtype=float).reshape(L, 2, -1)
    R = np.asarray(R, dtype=float)
    Hall = H.reshape(2 * L, -1)
    C = Hall @ np.asarray(P, dtype=float) @ Hall.T  # (2L, 2L): covariance of all predictions
    S = np.stack([C[2 * j:2 * j + 2, 2 * j:2 * j + 2] for j in range(L)]) + R
    y_all = innovations(z, zhat)  # (K, L, 2)
    d2 = np.einsum("kli,lij,klj->kl", y_all, np.linalg.inv(S), y_all)
    candidates = [[int(j) for j in np.argsort(d2[k]) if d2[k, j] <= gate] for k in range(K)]
    limits = _joint_limits(float(joint_probability), K)
    state = {"n": 0, "d2": np.inf, "nodes": 0}
    current = np.full(K, -1, dtype=int)
    noise: dict[int, np.ndarray] = {}  # m -> R repeated m times down the diagonal

    def joint(pairs_k, pairs_j) -> float:
        idx = np.ravel([[2 * j, 2 * j + 1] for j in pairs_j])
        m = len(pairs_j)
        if m not in noise:
            noise[m] = block_diag(*[R] * m)
        Sj = C[np.ix_(idx, idx)] + noise[m]
        y = y_all[pairs_k, pairs_j].reshape(-1)
        return float(y @ np.linalg.solve(Sj, y))

    def search(k: int, pairs_k: list, pairs_j: list, d2_now: float) -> None:
        state["nodes"] += 1
        m = len(pairs_k)
        if k == K:
            if m > state["n"] or (m == state["n"] and d2_now < state["d2"]):
                state["n"], state["d2"] = m, d2_now
                best[:] = current
            return
        if state["nodes"] > max_nodes:
            return
        remaining = K - k
        for j in candidates[k]:
            if j in pairs_j:
                continue
            # a joint d2 never falls when a pair is added, so d2 >= best prunes equal counts
            if m + remaining < state["n"] or (m + remaining == state["n"] and d2_now >= state["d2"]):
                return
            d2_new = joint(pairs_k + [k], pairs_j + [j])
            if d2_new <= limits[m]:
                current[k] = j
                search(k + 1, pairs_k + [k], pairs_j + [j], d2_new)
                current[k] = -1
        if m + remaining - 1 > state["n"] or (m + remaining - 1 == state["n"] and d2_now < state["d2"]):
            search(k + 1, pairs_k, pairs_j, d2_now)

    search(0, [], [], 0.0)
    return best


def unassigned_kind(d2, assignment, new_landmark_gate: float) -> np.ndarray:
    """For SLAM: the assignment with each unpaired reading marked :data:`NEW` or :data:`DROPPED`.

    An unpaired reading is NEW when every landmark's ``d2`` exceeds ``new_landmark_gate`` (or
    there are no landmarks), else DROPPED (near a landmark, yet not paired with it: ambiguous).
    """
    d2 = np.asarray(d2, dtype=float)
    out = np.asarray(assignment, dtype=int).copy()
    far = np.ones(d2.shape[0], dtype=bool) if d2.shape[1] == 0 else np.all(d2 > new_landmark_gate, axis=1)
    out[(out < 0) & far] = NEW
    out[(out < 0) & ~far] = DROPPED
    return out


def landmark_uses(association: AssociationConfig) -> frozenset:
    """The sensors of a landmark estimator with this association: ids when ``known``, else none."""
    kind = Sensor.LANDMARKS if association.known else Sensor.ANONYMOUS_LANDMARKS
    return frozenset({Sensor.ODOMETRY, kind})


def check_identities(owner: str, config_name: str, preset: str, association: AssociationConfig,
                     setup: SensorSetup) -> None:
    """Refuse known association when the landmark sensor withholds identities (one line).

    ``preset`` names the estimator's anonymous twin in the message, e.g. ``"ekf:nn"``.
    """
    sensor = setup.landmark_sensor
    if association.known and sensor is not None and not sensor.identities:
        raise ValueError(
            f"{owner} with {config_name}.association.method = 'known' needs landmark ids, but the "
            "landmark sensor gives none (identities = false); use association.method 'nn' "
            f"(preset {preset})"
        )
