"""The RatSLAM 2.0 estimator: the main loop of the report (Algorithm 2) behind the common interface.

The belief about the pose is held in ``M`` three-dimensional grid modules (x, y, theta), each a
categorical distribution over its cells (report section 2.2). One step does:

1. **Velocity shift** (section 2.4, Algorithm 6, erratum 5). The odometry ``(dx, dy)`` is in the
   robot frame of the previous pose; it is rotated into the world frame with the heading the
   estimator believes *before* the step: the decoded heading of the current belief (the circular
   mean of the full-range theta marginal around its peak; erratum 6), which is exactly the frame
   the odometry was measured in. The report's ``v cos(theta) k_x`` is the special case
   ``dy = 0``. The world-frame motion is converted to cells with ``k_x = k_y`` (cells per metre)
   and ``k_theta = R_theta / (2 pi)`` (cells per radian), and every module is shifted by the same
   number of cells (a cell is the same length in every module: module ``m`` holds the phase
   ``x mod lambda_x^(m)`` of the position in cells), by :func:`ratshift` or :func:`integer_shift`.
2. **Smoothing** (section 2.5): RatSLAM's attractor dynamics (optional), then argmax, softmax,
   polynomial or none (:func:`ratslam2.dynamics.smooth`).
3. **Recall from the senses**: the camera image becomes a sensory vector ``s``
   (:mod:`ratslam2.senses`); ``h_bar = W_hs s``, ``g_bar = ReLU(W_gh h_bar)`` (Algorithm 3).
4. **Certainty** of the shifted belief (eq. 10): the smallest, over modules and axes, of the mass
   within ``k`` cells of the circular mean.
5. **Merge** (Algorithm 8): additive ``g' + g_bar`` or multiplicative ``g' * g_bar``, module by
   module, then each module renormalised. ``g_bar`` is first normalised per module (so the two
   beliefs weigh alike); a module whose merged mass is zero keeps the prediction. Our addition,
   ``merge = "pull"``: every module is shifted (ratshift) by the same ``w * (p - b)`` cells, where
   ``p`` is the recalled place (sub-cell peak of the full-range marginal) and ``b`` the belief.
   Module-wise merges can move one module by a cell and leave the other, and the Chinese
   remainder of such a pair lies far away (16 cells for lambda = 5, 8: a 144 degree or 5.8 m
   jump, seen on ``long-tour``); one common shift keeps the modules consistent. The merge can be
   gated to views that are familiar (``merge_familiarity``) and recall a place near the belief
   (``merge_contradiction``), so an aliased view far away does not drag the belief.
6. **Store** (Algorithm 5): hard (module-wise argmax of the belief) or soft (the belief itself)
   grid state ``g``, its hippocampal state ``h = ReLU(W_hg g - theta)`` associated with ``s`` by
   the hippocampal-sensory learner (:mod:`ratslam2.memory`).
7. **Decode** per axis: the scaffold's Chinese-remainder marginal over the full range (erratum 7),
   then a circular mean (erratum 6) in a window around its peak, back to metres and radians. The
   decode is done once a step and reused as the next step's heading.

**Reading of Algorithm 2 (erratum 9).** The report's loop is ambiguous; this is what is done:

- ``store_policy = "always"``: if the certainty of the shifted belief ``g'`` is at least
  ``p_threshold``, the belief is corrected by the senses, ``g = merge(g', g_bar)``, and the pair
  ``(g, s)`` is stored (lines 14-16). Otherwise (lines 18-19) ``uncertain = "literal"`` does what
  the text says: ``g = merge(g', g_prev)`` with the belief of the previous step, and the recalled
  ``g_bar`` is stored with ``s`` (the uncertain belief is not trusted to label the view);
  ``uncertain = "sensory"`` instead merges with the senses as in the certain branch and stores
  nothing.
- ``store_policy = "on-change"``: the belief is corrected by the senses every step,
  ``g = merge(g', g_bar)`` (taken literally, lines 22-26 would never move the belief when the
  motion of one step is below the limits), and ``(g, s)`` is stored only when the mean belief has
  moved by more than ``limits`` (cells, per axis) since the last store. ``store_order`` says
  whether the merged belief (``"merge-then-store"``, default) or the prediction ``g'``
  (``"store-then-merge"``, the order of lines 24-25) is stored.

**Kidnap detection and relocalisation** (our addition: the remedy of the report's section 4).
For each view the place it recalls is cleaned up by the scaffold, ``g* = denoise(g_bar)``, and
the view stored at that place is recalled, ``s* = W_sh ReLU(W_hg g* - theta)``. The
*familiarity* of the view is the cosine similarity of ``s`` and ``s*``, both taken relative to
the running mean of the views seen so far (close to 1 when the view was stored at the place it
recalls, near 0 for a view never seen; without the centring, any two views of one world are
similar), and the *contradiction* is the
distance between that place and the belief, in units of the thresholds (``> 1`` contradicts).
When ``steps`` familiar views (familiarity >= ``familiarity``) recall contradicting places inside
the arena (the coded range has a margin around it, and a place there cannot be real) that
agree with each other once moved by the odometry (unfamiliar views in between are neutral; the
candidate expires after ``patience`` steps without support or as soon as a familiar view agrees
with the belief), the belief is reset to the last recalled place (``relocalised = 1``). While a
candidate is pending nothing is stored, so a kidnapped robot does not write views under a wrong
belief.

**The experience map** (our addition, ``experience_map.enabled``; the ``ratslam2`` preset). The
loop above can only pull the belief back to the labels of the first visits, which carry the drift
of that visit. With the map (:mod:`ratslam2.experience`, RatSLAM's experience map), every stored
view is also a node of a pose graph, linked to the previous node by the odometry between them;
the memory's recall proposes nodes, a node's own view confirms one, and recognising it adds a
loop-closure link and relaxes the graph (least squares), so the error a loop closes is spread
back over the loop. The estimate is then the current node's pose composed with the odometry
since; the grid belief is snapped to a recognised node's label and keeps the labels' frame. A
recognition the map's drift model cannot explain resets the pose after a streak, as above, and
is flagged ``relocalised`` (a kidnap); one it can explain but that is too far for a closure
resets without being flagged. See :meth:`RatSLAM2._map_step`. Views recalled from the last
``wake_steps`` steps are the robot's own wake (:meth:`RatSLAM2._in_wake`) and are ignored.

``Estimate.info`` holds ``familiarity``, ``contradiction``, ``relocalised`` (0/1), ``n_memories``,
``entropy`` (nats, summed over modules), ``certainty``, ``stored`` (0/1), and for the map
``loop_closure`` (0/1), ``reset`` (0/1: any reset, a relocalisation or not) and ``view_match``
(the recognised node's view similarity; 0 without the map).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ratslam2.angles import wrap_angle
from ratslam2.config import check_integer, check_positive
from ratslam2.experience import ExperienceMap, ExperienceMapConfig, between, compose
from ratslam2.dynamics import (
    SMOOTHINGS,
    attractor_kernels,
    gaussian_circulant,
    integer_shift,
    peak_mean,
    ratshift,
    smooth,
)
from ratslam2.grid import GridModules, circular_mean_cells
from ratslam2.interface import Estimate, Pose2, Sensor, SensorSetup, Step, validate_step
from ratslam2.memory import KINDS as MEMORY_KINDS
from ratslam2.memory import MemoryConfig, make_learner
from ratslam2.scaffold import Scaffold, ScaffoldConfig
from ratslam2.senses import Senses, SensesConfig

__all__ = [
    "AttractorConfig",
    "RelocalisationConfig",
    "RatSLAM2Config",
    "RatSLAM2",
    "merge_beliefs",
    "local_mean",
    "crt_mean",
]

_SHIFTS = ("ratshift", "integer")
_MERGES = ("additive", "multiplicative", "pull")
_STORES = ("hard", "soft")
_POLICIES = ("always", "on-change")
_UNCERTAIN = ("literal", "sensory")
_ORDERS = ("merge-then-store", "store-then-merge")
_RECALL = ("relu", "denoised")
_DECODES = ("crt-mean", "local-mean", "circular", "argmax")


def _choice(owner: str, name: str, value, allowed) -> None:
    if value not in allowed:
        raise ValueError(f"{owner}.{name} must be one of {', '.join(allowed)}, got {value!r}")


@dataclass(frozen=True)
class AttractorConfig:
    """RatSLAM's attractor dynamics after each shift (section 2.5; Table 3's values).

    ``sigma_xy``, ``sigma_theta``: Gaussian excitation widths (cells, > 0); ``inhibition``: the
    global inhibition constant (>= 0); ``delta_gamma``: half-width of the orientation kernel
    (cells, >= 0).
    """

    enabled: bool = True
    sigma_xy: float = 0.3
    sigma_theta: float = 0.3
    inhibition: float = 0.004
    delta_gamma: int = 1

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ValueError(f"attractor.enabled must be true or false, got {self.enabled!r}")
        check_positive("attractor", "sigma_xy", self.sigma_xy)
        check_positive("attractor", "sigma_theta", self.sigma_theta)
        check_positive("attractor", "inhibition", self.inhibition, allow_zero=True)
        check_integer("attractor", "delta_gamma", self.delta_gamma, unit="cells")


@dataclass(frozen=True)
class RelocalisationConfig:
    """Kidnap detection and relocalisation (our addition; see the module docstring).

    Parameters
    ----------
    enabled : bool
    familiarity : float
        Cosine similarity of a view and the view recalled at the place it evokes above which the
        view counts as familiar, in (-1, 1].
    distance : float
        Position contradiction threshold (m, > 0).
    heading : float
        Heading contradiction threshold (rad, > 0).
    steps : int
        Familiar, contradicting, mutually consistent views needed (>= 1). Unfamiliar views in
        between neither count nor break the count; a familiar view that agrees with the belief,
        or ``patience`` steps without support, drops the candidate.
    patience : int
        Steps a candidate place survives without a supporting view (>= 1).
    consistency : float
        How far (m) the recalled place may move, beyond the odometry, between the views of a
        streak (> 0); the heading tolerance is ``consistency_heading`` (rad, > 0).
    """

    enabled: bool = False
    familiarity: float = 0.85
    distance: float = 1.0
    heading: float = 0.8
    steps: int = 4
    patience: int = 5
    consistency: float = 0.5
    consistency_heading: float = 0.6

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise ValueError(f"relocalisation.enabled must be true or false, got {self.enabled!r}")
        f = self.familiarity
        if not (isinstance(f, (int, float)) and -1.0 < f <= 1.0):
            raise ValueError(f"relocalisation.familiarity must be in (-1, 1], got {f!r}")
        for name in ("distance", "heading", "consistency", "consistency_heading"):
            check_positive("relocalisation", name, getattr(self, name))
        for name in ("steps", "patience"):
            check_integer("relocalisation", name, getattr(self, name), minimum=1)


@dataclass(frozen=True)
class RatSLAM2Config:
    """Configuration of :class:`RatSLAM2` (report Table 3 and sections 2.4-2.7).

    Scaffold (Table 3): ``modules`` (lambda, per-axis pairwise coprime, e.g. ``"5x5x5,8x8x8"``),
    ``n_h`` (N_h), ``init`` ("sparse" | "mean"), ``psi`` (inactive fraction of h; erratum 9: 0.1
    in Table 3 means 90 % of h active), ``gamma``, ``calibration``.

    Dynamics: ``shift`` ("ratshift" | "integer"), ``smoothing`` (one of argmax, softmax,
    polynomial, subcell-argmax, none), ``temperature`` (tau, > 0), ``exponent`` (kappa, > 0),
    ``subcell_window`` (cells, for subcell-argmax), ``attractor``.

    Merging and storing: ``merge`` ("additive" | "multiplicative" | "pull"), ``sensory_weight`` (weight of
    the recalled belief in the additive merge, in [0, 1]; 0.5 is the report's plain sum; for
    "pull" the fraction of the way to the recalled place moved per step),
    ``sensory_floor`` (added to the peak-normalised recalled belief before a multiplicative merge,
    >= 0; 0 is the report's plain product), ``merge_familiarity`` (merge only views at least this
    familiar; -1 merges every view, as the report), ``recall_grid`` ("relu": ``ReLU(W_gh h_bar)``
    as Algorithm 3; "denoised": the module-wise argmax of it), ``store`` ("hard" | "soft"),
    ``store_policy`` ("always" | "on-change"), ``uncertain`` and ``store_order`` (erratum 9, see
    the module docstring), ``limits`` (cells per axis for "on-change", >= 0), ``certainty_k``
    (cells, >= 0) and ``p_threshold`` (in [0, 1]) of eq. 10. ``merge_contradiction`` (None or > 0,
    in units of the relocalisation thresholds): merge only views whose recalled place is at most
    this far from the belief. ``store_familiarity`` (None or in (-1, 1]): store only views less
    familiar than this (novel places), so a place keeps the label of its first, least drifted
    visit instead of being relabelled with a later, more drifted belief. ``pull_heading``: whether
    the "pull" merge corrects the heading too (else only x and y).

    Memory: ``memory`` (a :data:`ratslam2.memory.KINDS` name), ``epsilon`` (Table 1's epsilon for
    both directions), ``forgetting`` (Algorithm 4), ``h_mean`` (for the centred Hebbian kinds).

    Senses: ``senses`` (:class:`ratslam2.senses.SensesConfig`: rows, cols, normalisation,
    whitening).

    Units: ``cells_per_metre`` (k_x = k_y; None derives it from the arena: the full range of the
    modules, ``R = prod lambda``, spans the arena plus ``margin`` (a fraction of its size) on each
    side); ``k_theta = R_theta / (2 pi)`` always, so the heading axis closes the circle.

    Decoding: ``decode`` ("local-mean": mean within ``decode_window`` cells of the peak of the
    full-range marginal; "circular": the circular mean of the whole marginal (erratum 6);
    "argmax"; "crt-mean": per-module sub-cell means combined by :func:`crt_mean`).

    ``familiarity_centred``: measure familiarity on views minus the running mean view (see the
    module docstring). ``relocalisation``: :class:`RelocalisationConfig`.

    Experience map: ``experience_map`` (:class:`ratslam2.experience.ExperienceMapConfig`; when
    enabled, recognition, closures, resets and storing follow :meth:`RatSLAM2._map_step`, and the
    merge settings above, ``merge_familiarity`` and ``store_familiarity`` are not used;
    ``merge_contradiction`` bounds a closure), ``wake_steps`` (>= 0; 0 is off: views recalling a
    place stored only in the last this many steps are ignored).
    """

    modules: tuple = ((5, 5, 5), (8, 8, 8))
    n_h: int = 600
    init: str = "sparse"
    psi: float = 0.1
    gamma: float = 0.1
    calibration: str = "closed-form"
    shift: str = "ratshift"
    smoothing: str = "softmax"
    temperature: float = 0.01
    exponent: float = 2.0
    subcell_window: int = 2
    attractor: AttractorConfig = field(default_factory=AttractorConfig)
    merge: str = "multiplicative"
    sensory_weight: float = 0.5
    sensory_floor: float = 0.0
    merge_familiarity: float = -1.0
    merge_contradiction: float | None = None
    store_familiarity: float | None = None
    pull_heading: bool = True
    wake_steps: int = 0
    experience_map: ExperienceMapConfig = field(default_factory=ExperienceMapConfig)
    familiarity_centred: bool = True
    recall_grid: str = "relu"
    recall_sigma: float = 1.0
    place_decode: str = "winner-take-all"
    store: str = "hard"
    store_policy: str = "always"
    uncertain: str = "literal"
    store_order: str = "merge-then-store"
    limits: tuple = (1.0, 1.0, 1.0)
    certainty_k: float = 1.0
    p_threshold: float = 0.5
    memory: str = "iterative-pinv"
    epsilon: float = 0.1
    forgetting: bool = False
    h_mean: float | None = None
    senses: SensesConfig = field(default_factory=SensesConfig)
    cells_per_metre: float | None = None
    margin: float = 0.1
    decode: str = "local-mean"
    decode_window: int = 2
    relocalisation: RelocalisationConfig = field(default_factory=RelocalisationConfig)

    def __post_init__(self) -> None:
        o = "RatSLAM2Config"
        try:
            scaffold = self.scaffold_config()
        except ValueError as exc:
            raise ValueError(f"{o}: {exc}") from None
        object.__setattr__(self, "modules", tuple(tuple(int(v) for v in m) for m in scaffold.modules))
        if any(len(m) != 3 for m in self.modules):
            raise ValueError(f"{o}.modules must be 3-D (x, y, theta) modules, got {self.modules}")
        _choice(o, "shift", self.shift, _SHIFTS)
        _choice(o, "smoothing", self.smoothing, SMOOTHINGS)
        check_positive(o, "temperature", self.temperature)
        check_positive(o, "exponent", self.exponent)
        check_integer(o, "subcell_window", self.subcell_window, unit="cells")
        _choice(o, "merge", self.merge, _MERGES)
        if not (isinstance(self.sensory_weight, (int, float)) and 0.0 <= self.sensory_weight <= 1.0):
            raise ValueError(f"{o}.sensory_weight must be in [0, 1], got {self.sensory_weight!r}")
        check_positive(o, "sensory_floor", self.sensory_floor, allow_zero=True)
        if not (isinstance(self.merge_familiarity, (int, float)) and -1.0 <= self.merge_familiarity <= 1.0):
            raise ValueError(f"{o}.merge_familiarity must be in [-1, 1], got {self.merge_familiarity!r}")
        if self.merge_contradiction is not None:
            check_positive(o, "merge_contradiction", self.merge_contradiction)
        if self.store_familiarity is not None and not (
                isinstance(self.store_familiarity, (int, float)) and -1.0 < self.store_familiarity <= 1.0):
            raise ValueError(f"{o}.store_familiarity must be in (-1, 1] or None, got {self.store_familiarity!r}")
        check_integer(o, "wake_steps", self.wake_steps, unit="steps")
        if not isinstance(self.pull_heading, bool):
            raise ValueError(f"{o}.pull_heading must be true or false, got {self.pull_heading!r}")
        _choice(o, "recall_grid", self.recall_grid, _RECALL)
        check_positive(o, "recall_sigma", self.recall_sigma)
        _choice(o, "place_decode", self.place_decode, ("winner-take-all", "marginal"))
        _choice(o, "store", self.store, _STORES)
        _choice(o, "store_policy", self.store_policy, _POLICIES)
        _choice(o, "uncertain", self.uncertain, _UNCERTAIN)
        _choice(o, "store_order", self.store_order, _ORDERS)
        limits = tuple(float(v) for v in self.limits) if isinstance(self.limits, (tuple, list)) else ()
        if len(limits) != 3 or not all(math.isfinite(v) and v >= 0 for v in limits):
            raise ValueError(f"{o}.limits must be 3 numbers >= 0 (cells: x, y, theta), got {self.limits!r}")
        object.__setattr__(self, "limits", limits)
        check_positive(o, "certainty_k", self.certainty_k, allow_zero=True)
        if not (isinstance(self.p_threshold, (int, float)) and 0.0 <= self.p_threshold <= 1.0):
            raise ValueError(f"{o}.p_threshold must be in [0, 1], got {self.p_threshold!r}")
        _choice(o, "memory", self.memory, MEMORY_KINDS)
        try:
            self.memory_config()
        except ValueError as exc:
            raise ValueError(f"{o}: {exc}") from None
        if not isinstance(self.senses, SensesConfig):
            raise ValueError(f"{o}.senses must be a SensesConfig table, got {type(self.senses).__name__}")
        if self.cells_per_metre is not None:
            check_positive(o, "cells_per_metre", self.cells_per_metre)
        if not (isinstance(self.margin, (int, float)) and 0.0 <= self.margin <= 1.0):
            raise ValueError(f"{o}.margin must be in [0, 1] (fraction of the arena), got {self.margin!r}")
        _choice(o, "decode", self.decode, _DECODES)
        check_integer(o, "decode_window", self.decode_window, unit="cells")
        if not isinstance(self.attractor, AttractorConfig):
            raise ValueError(f"{o}.attractor must be an AttractorConfig table")
        if not isinstance(self.experience_map, ExperienceMapConfig):
            raise ValueError(f"{o}.experience_map must be an ExperienceMapConfig table")
        if not isinstance(self.relocalisation, RelocalisationConfig):
            raise ValueError(f"{o}.relocalisation must be a RelocalisationConfig table")
        if not isinstance(self.familiarity_centred, bool):
            raise ValueError(f"{o}.familiarity_centred must be true or false, got {self.familiarity_centred!r}")
        if not isinstance(self.forgetting, bool):
            raise ValueError(f"{o}.forgetting must be true or false, got {self.forgetting!r}")

    def scaffold_config(self) -> ScaffoldConfig:
        return ScaffoldConfig(
            modules=self.modules, n_h=self.n_h, init=self.init, psi=self.psi, gamma=self.gamma,
            calibration=self.calibration,
        )

    def memory_config(self) -> MemoryConfig:
        return MemoryConfig(
            kind=self.memory, epsilon_hs=self.epsilon, epsilon_sh=self.epsilon,
            forgetting=self.forgetting, h_mean=self.h_mean,
        )


# --- pure kernels -------------------------------------------------------------------------------
def merge_beliefs(
    predicted: list[np.ndarray],
    recalled: list[np.ndarray],
    method: str,
    *,
    sensory_weight: float = 0.5,
    sensory_floor: float = 0.0,
) -> list[np.ndarray]:
    """Algorithm 8, module by module, each result normalised to sum to one.

    ``recalled`` module states are first normalised (additive) or divided by their peak
    (multiplicative) so the two beliefs weigh alike; additive gives
    ``(1 - w) g' + w g_bar``, multiplicative ``g' * (g_bar + floor)``. A module whose result has no
    mass (or no recalled mass to use) keeps the predicted state.

    The plain product (floor 0, the report's) is a contest decided where ``g_bar`` is zero:
    ``ReLU(W_gh h_bar)`` is exactly zero on about half the cells, and a softmax-smoothed ``g'``
    is zero nowhere (at tau = 0.01 the cell a shift of ``f`` cells left behind keeps about
    ``e^{-|2f - 1| / tau}``). When ``g_bar`` is zero at the prediction's peak but not at that cell
    (the place the last view was stored at, which a similar view recalls), the product moves the
    module back to it; with argmax smoothing (exact zeros) it has no mass and the prediction is
    kept. Module by module, one module can move back and the other not, and the Chinese remainder
    of the pair is far away (both seen with the ``report`` preset on seed-kidnap).
    """
    out = []
    for p, r in zip(predicted, recalled):
        r = np.maximum(np.asarray(r, dtype=float), 0.0)
        if method == "additive":
            total = r.sum()
            m = (1.0 - sensory_weight) * p + (sensory_weight * r / total if total > 0 else 0.0)
        else:
            peak = r.max()
            m = p * ((r / peak if peak > 0 else 0.0) + sensory_floor)
        mass = m.sum()
        out.append(m / mass if mass > 0 and math.isfinite(mass) else p)
    return out


def local_mean(p: np.ndarray, window: int) -> float:
    """Mean (cells) of ``p`` on its circle around its peak: :func:`ratslam2.dynamics.peak_mean`."""
    return peak_mean(p, window)


def crt_mean(module_marginals: list[np.ndarray], window: int = 2) -> float:
    """Continuous Chinese-remainder decode of one axis from per-module sub-cell means.

    Each module ``m`` gives its local mean ``mu_m`` (:func:`local_mean`, a phase in
    ``[0, lambda_m)``). For every integer candidate ``k`` of the full range ``[0, R)`` the
    position each module implies near ``k`` is ``c_m(k) = k + wrap(mu_m - k, lambda_m)``; the
    candidate whose modules agree best (smallest spread of ``c_m(k)``) wins and the decode is the
    mean of its ``c_m(k)``, modulo ``R``. Unlike the peak of the product marginal (erratum 7),
    this is not fooled by the ghost modes that sub-cell (two-cell) module states create in the
    product: ``(0.5, 0.5)`` in every module makes four equal peaks, only one of which the
    modules agree on.
    """
    lams = np.array([p.shape[-1] for p in module_marginals], dtype=float)
    mus = np.array([local_mean(p, window) for p in module_marginals])
    total = int(np.prod(lams))
    k = np.arange(total, dtype=float)[:, None]
    c = k + (mus[None, :] - k + lams / 2.0) % lams - lams / 2.0  # (R, M)
    spread = c.max(axis=1) - c.min(axis=1)
    best = int(np.argmin(spread))
    return float(np.mean(c[best]) % total)


def _entropy(states: list[np.ndarray]) -> float:
    total = 0.0
    for s in states:
        p = s[s > 0]
        total -= float(np.sum(p * np.log(p)))
    return total


_SCAFFOLDS: dict = {}
_SCAFFOLDS_KEPT = 4


def _scaffold_for(config: ScaffoldConfig, seed: np.random.SeedSequence) -> Scaffold:
    """The scaffold drawn from ``seed``, built once per (config, seed) and shared read-only.

    Building one (all ``N_patts`` patterns streamed through a QR) takes seconds; a sweep resets
    many estimators with the same seed and scaffold configuration. The scaffold is immutable and
    a deterministic function of (config, seed), so sharing it changes no result.
    """
    key = (config, tuple(np.atleast_1d(seed.entropy).tolist()) if seed.entropy is not None else None,
           tuple(seed.spawn_key), seed.pool_size)
    hit = _SCAFFOLDS.pop(key, None)
    if hit is None:
        hit = Scaffold.build(config, np.random.default_rng(seed))
        for array in (hit.W_hg, hit.W_gh):
            array.flags.writeable = False  # shared between estimators: nobody may change it
    _SCAFFOLDS[key] = hit  # most recently used last
    while len(_SCAFFOLDS) > _SCAFFOLDS_KEPT:
        _SCAFFOLDS.pop(next(iter(_SCAFFOLDS)))
    return hit


# --- the estimator ------------------------------------------------------------------------------
class RatSLAM2:
    """RatSLAM 2.0 (report section 2.7) behind :class:`ratslam2.interface.Estimator`.

    See the module docstring for the loop, the reading of Algorithm 2 (erratum 9) and the kidnap
    detection. Construct with a :class:`RatSLAM2Config` (or a preset from :attr:`presets`); all
    state is made in :meth:`reset`.
    """

    config_class = RatSLAM2Config
    name = "ratslam2"
    uses = frozenset({Sensor.ODOMETRY, Sensor.CAMERA})
    presets: dict[str, RatSLAM2Config] = {}

    def __init__(self, config: RatSLAM2Config | None = None) -> None:
        if config is None:
            config = self.presets.get("default", RatSLAM2Config())
        if not isinstance(config, RatSLAM2Config):
            raise ValueError(f"config must be a RatSLAM2Config, got {type(config).__name__}")
        self.config = config

    # -- set-up ------------------------------------------------------------------------------
    def reset(self, initial_pose: Pose2, seed, setup: SensorSetup) -> None:
        cfg = self.config
        ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        self.scaffold_ = _scaffold_for(cfg.scaffold_config(), ss)
        self.modules_: GridModules = self.scaffold_.modules
        self._w_hg_t = np.ascontiguousarray(self.scaffold_.W_hg.T)  # rows: grid cells
        self.ranges_ = np.asarray(self.modules_.ranges, dtype=float)
        self._cell_index = [np.arange(int(r), dtype=float) for r in self.ranges_]
        self._sizes = [tuple(s) for s in self.modules_.sizes]
        self._offsets = [int(o) for o in self.modules_.offsets]
        self._ranges_int = [int(r) for r in self.ranges_]
        self._crt_index = [[np.arange(r) % size[axis] for size in self._sizes]
                           for axis, r in enumerate(self._ranges_int)]
        # x = sum_m phase_m * c_m mod R with c_m = 1 mod lambda_m and 0 mod the others
        self._crt_coef = []
        for axis, r in enumerate(self._ranges_int):
            lams = [size[axis] for size in self._sizes]
            self._crt_coef.append([(r // lam) * pow(r // lam, -1, lam) % r if lam > 1 else 0 for lam in lams])
        sizes = {n for size in self.modules_.sizes for n in size}
        self._phasors = {n: (np.exp(2j * np.pi * np.arange(n) / n), np.arange(n, dtype=float)) for n in sizes}
        x0, y0, x1, y1 = setup.bounds
        self._bounds = (x0, y0, x1, y1)
        span = max(x1 - x0, y1 - y0)
        if cfg.cells_per_metre is None:
            k_xy = min(self.ranges_[0], self.ranges_[1]) / (span * (1.0 + 2.0 * cfg.margin))
        else:
            k_xy = float(cfg.cells_per_metre)
        self.scale_ = np.array([k_xy, k_xy, self.ranges_[2] / (2.0 * np.pi)])  # cells per m, m, rad
        self.origin_ = np.array([x0 - cfg.margin * span, y0 - cfg.margin * span, 0.0])
        self.kernels_ = (
            [attractor_kernels(s, cfg.attractor.sigma_xy, cfg.attractor.sigma_theta,
                               cfg.attractor.inhibition, cfg.attractor.delta_gamma)
             for s in self.modules_.sizes]
            if cfg.attractor.enabled else [None] * self.modules_.n_modules
        )
        self.blur_ = [tuple(gaussian_circulant(n, cfg.recall_sigma) for n in size)
                      for size in self.modules_.sizes]
        self.senses_ = None
        self.learner_ = None
        if setup.camera is not None:
            self.senses_ = Senses(cfg.senses, (setup.camera.height, setup.camera.width))
            self.learner_ = make_learner(cfg.memory_config(), cfg.senses.size, self.scaffold_.n_h)
        self._shift = ratshift if cfg.shift == "ratshift" else integer_shift
        self.states_ = self._place(self._cells(initial_pose.as_array()))
        self.pose_ = initial_pose
        self._last_store_cells: np.ndarray | None = None
        self._streak = 0
        self._age = 0
        self._candidate: np.ndarray | None = None  # recalled pose (m, m, rad) of the streak
        self._recalled_fine: np.ndarray | None = None  # sub-cell recalled place (cells), "pull"
        self.n_memories_ = 0
        self._t = 0  # steps taken
        # the stored views as a pose graph (the wake test needs their labels and steps too)
        self.map_ = (ExperienceMap(cfg.experience_map, cfg.senses.size, keep_views=cfg.experience_map.enabled)
                     if cfg.experience_map.enabled or cfg.wake_steps else None)
        self._node: int | None = None  # the map node the robot was last at ...
        self._anchor = initial_pose.as_array()  # ... or, with none, this pose
        self._delta = np.zeros(3)  # the odometry since, in the node's frame
        self._path = 0.0  # m and rad of it
        self._turn = 0.0
        self._cov = np.zeros((3, 3))  # of the map pose, accumulated since the last closure
        self._pending = None  # a loop closure waiting for the peak of its view match
        self.n_relocalisations_ = 0
        self._n_views = 0
        self._mean_view = np.zeros(cfg.senses.size)

    # -- unit conversions -----------------------------------------------------------------------
    def _cells(self, pose: np.ndarray) -> np.ndarray:
        """World pose (m, m, rad) to continuous cells in ``[0, R)`` per axis."""
        c = (np.asarray(pose, dtype=float) - self.origin_) * self.scale_
        return np.mod(c, self.ranges_)

    def _pose(self, cells: np.ndarray) -> np.ndarray:
        p = np.asarray(cells, dtype=float) / self.scale_ + self.origin_
        p[2] = wrap_angle(p[2])
        return p

    def _place(self, cells: np.ndarray) -> list[np.ndarray]:
        """Module states concentrated at (continuous) cell position ``cells``: a one-hot state
        at the origin shifted there by ratshift, so the linear mean sits exactly at ``cells``."""
        out = []
        for size in self.modules_.sizes:
            s = np.zeros(size)
            s[0, 0, 0] = 1.0
            out.append(ratshift(s, np.mod(cells, size)))
        return out

    # -- decoding -------------------------------------------------------------------------------
    def _axis_marginals(self, states: list[np.ndarray], safe: bool = False) -> list[list[np.ndarray]]:
        """``out[axis][m]``: module ``m``'s normalised marginal along ``axis``.

        With ``safe``, a module without mass gives uniform marginals."""
        out: list[list[np.ndarray]] = [[], [], []]
        for s in states:
            total = s.sum()
            if safe and not total > 0:
                s = np.ones_like(s)
                total = s.sum()
            sx = s.sum(axis=2)
            out[0].append(sx.sum(axis=1) / total)
            out[1].append(sx.sum(axis=0) / total)
            out[2].append(s.sum(axis=(0, 1)) / total)
        return out

    def _full_marginal(self, axis: int, margs: list[np.ndarray]) -> np.ndarray:
        """:func:`ratslam2.grid.full_range_marginal` (erratum 7) with the index arrays
        ``k mod lambda`` precomputed; uniform where the modules share no support."""
        p = margs[0][self._crt_index[axis][0]]
        for m, idx in zip(margs[1:], self._crt_index[axis][1:]):
            p = p * m[idx]
        total = p.sum()
        if total > 0 and math.isfinite(total):
            return p / total
        return np.full(p.shape[-1], 1.0 / p.shape[-1])

    def _decode_cells(self, states: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
        """Decoded cell position per axis and the variance (cells^2) of each marginal.

        Per axis: the scaffold's full-range Chinese-remainder marginal (erratum 7,
        :func:`ratslam2.grid.full_range_marginal`), then its (local) circular mean (erratum 6).
        """
        cfg = self.config
        cells = np.empty(3)
        var = np.empty(3)
        for axis, margs in enumerate(self._axis_marginals(states)):
            p = self._full_marginal(axis, margs)
            n = p.shape[-1]
            if cfg.decode == "argmax":
                mu = float(np.argmax(p))
            elif cfg.decode == "circular":
                mu = float(circular_mean_cells(p, n))
            elif cfg.decode == "crt-mean":
                mu = crt_mean(margs, cfg.decode_window)
            else:
                mu = local_mean(p, cfg.decode_window)
            d = (self._cell_index[axis] - mu + n / 2.0) % n - n / 2.0
            cells[axis] = mu
            var[axis] = float(p @ (d * d)) + 1.0 / 12.0
        return cells, var

    def belief_xy(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The decoded x-y belief over the whole coded range, for plots.

        Returns
        -------
        xs : numpy.ndarray, shape (R_x,)
            Cell centres along x (m).
        ys : numpy.ndarray, shape (R_y,)
            Cell centres along y (m).
        p : numpy.ndarray, shape (R_x, R_y)
            ``p(x, y) ∝ prod_m p_m(x mod lambda_x^(m), y mod lambda_y^(m))`` (the 2-D form of
            erratum 7, each module's theta marginalised first), summing to one.
        """
        rx, ry = int(self.ranges_[0]), int(self.ranges_[1])
        kx, ky = np.arange(rx), np.arange(ry)
        p = np.ones((rx, ry))
        for s, (lx, ly, _) in zip(self.states_, self.modules_.sizes):
            pm = s.sum(axis=2)
            p = p * pm[np.ix_(kx % lx, ky % ly)]
        total = p.sum()
        p = p / total if total > 0 else np.full((rx, ry), 1.0 / (rx * ry))
        xs = kx / self.scale_[0] + self.origin_[0]
        ys = ky / self.scale_[1] + self.origin_[1]
        return xs, ys, p

    def module_states(self) -> list[np.ndarray]:
        """Copies of the current module states, each (lambda_x, lambda_y, lambda_theta)."""
        return [s.copy() for s in self.states_]

    # -- the loop ----------------------------------------------------------------------------
    def _recall(self, s_vec: np.ndarray):
        """Sensory recall: g_bar module states, the recalled place (cells) and the familiarity."""
        sc = self.scaffold_
        h_bar = self.learner_.recall_h(s_vec)
        g_raw = np.maximum(sc.grid_from_hippocampal(h_bar), 0.0)
        raw_states = self.modules_.split(g_raw)
        self._recalled_raw = raw_states
        if self.config.place_decode == "marginal":
            # The recalled place is the peak of the full-range marginal of each axis (erratum 7).
            # A view stored at neighbouring places recalls a blend of their codes; module-wise
            # winner-take-all can then take one module's phase from one place and another's from
            # the next, and the Chinese remainder of such a mix is far from both.
            fulls = [self._full_marginal(axis, margs)
                     for axis, margs in enumerate(self._axis_marginals(raw_states, safe=True))]
            place = np.array([float(np.argmax(p)) for p in fulls])
            phases = [np.mod(place.astype(np.int64), size) for size in self._sizes]
            # the sub-cell place the "pull" merge moves the belief towards
            self._recalled_fine = np.array([local_mean(p, self.config.decode_window) for p in fulls])
        else:  # Algorithm 3's DENOISE: module-wise winner-take-all, then the Chinese remainder
            phases = [np.array(np.unravel_index(int(np.argmax(g_raw[sl])), size))
                      for sl, size in zip(self.modules_.slices, self._sizes)]
            place = self._crt_cells(phases)
            self._recalled_fine = place
        # the clean code g* of the recalled place, as the indices of its active cells
        cols = np.array([off + np.ravel_multi_index(tuple(int(v) for v in ph), size)
                         for ph, size, off in zip(phases, self._sizes, self._offsets)])
        s_star = self.learner_.recall_s(self._hippocampal_cols(cols))
        if self.config.familiarity_centred:
            # views of one world resemble each other (cos ~0.8-0.95 between far places); the
            # running mean view removes what they share, so only place-specific detail counts
            a, b = s_vec - self._mean_view, s_star - self._mean_view
        else:
            a, b = s_vec, s_star
        na, nb = float(np.linalg.norm(a)), float(np.linalg.norm(b))
        familiarity = float(a @ b) / (na * nb) if na > 0 and nb > 0 else 0.0
        if self.config.recall_grid == "denoised":
            # a blurred one-hot state: the outer product of the circulants' columns at the phase
            recalled = []
            for phase, (bx, by, bt) in zip(phases, self.blur_):
                a, b, c = (int(v) for v in phase)
                recalled.append(bx[:, a][:, None, None] * by[:, b][None, :, None] * bt[:, c][None, None, :])
        else:
            recalled = raw_states
        return recalled, place, familiarity

    def _hippocampal_onehot(self, g: np.ndarray) -> np.ndarray:
        """``ReLU(W_hg g - theta)`` for a one-hot-per-module ``g``: a sum of M columns."""
        return self._hippocampal_cols(np.flatnonzero(g))

    def _hippocampal_cols(self, cols: np.ndarray) -> np.ndarray:
        """``ReLU(W_hg g - theta)`` for the ``g`` whose active cells are ``cols``."""
        return np.maximum(self._w_hg_t[cols].sum(axis=0) - self.scaffold_.theta, 0.0)

    def _store(self, states: list[np.ndarray], s_vec: np.ndarray) -> None:
        if self.config.store == "hard":
            # Algorithm 5: argmax smoothing (the scaffold's module-wise DENOISE) before storing;
            # the one-hot code is kept as the indices of its active cells
            cols = np.array([off + int(np.argmax(s)) for s, off in zip(states, self._offsets)])
            h = self._hippocampal_cols(cols)
        else:
            h = self.scaffold_.hippocampal(self.modules_.flatten(states))
        self.learner_.learn(s_vec, h)
        self.n_memories_ += 1
        if self.map_ is not None:  # a new node, linked to the last by the odometry since
            label = self._crt_cells([np.array(np.unravel_index(int(np.argmax(s)), size))
                                     for s, size in zip(states, self._sizes)])
            new = self.map_.add(self._map_pose(), label, self._t, s_vec, cov=self._cov)
            if self._node is not None:
                self.map_.link(self._node, new, self._delta, self._path, self._turn, closure=False)
            self._arrive(new)

    def _map_pose(self) -> np.ndarray:
        """The experience map's pose: the current node's (or the anchor's) composed with the
        odometry since."""
        base = self.map_.poses[self._node] if self._node is not None else self._anchor
        return compose(base, self._delta)

    def _arrive(self, node: int | None, anchor: np.ndarray | None = None) -> None:
        self._node = node
        if anchor is not None:
            self._anchor = anchor
        self._delta = np.zeros(3)
        self._path = self._turn = 0.0

    def _crt_cells(self, phases: list[np.ndarray]) -> np.ndarray:
        """The cell (per axis, in [0, R)) whose module phases are ``phases`` (Chinese remainder)."""
        return np.array([float(sum(int(ph[axis]) * c for ph, c in zip(phases, self._crt_coef[axis]))
                               % self._ranges_int[axis]) for axis in range(3)])

    def _in_wake(self, place: np.ndarray) -> bool:
        """Whether ``place`` (cells) is the label of a view stored in the last ``wake_steps`` steps
        and of none stored before.

        Consecutive views of one passage are alike, so a view recalls the place stored a few steps
        back; pulling the belief there would drag it behind the robot every step (seen as a
        steady 1 cm a step lag on ``square-loop`` with the "pull" merge). Only places stored
        before the wake are evidence of where the robot is.
        """
        before = self._t - self.config.wake_steps
        return (self.map_.in_wake(place, self._wrapped_cells, self._t, self.config.wake_steps)
                and self.map_.candidates(place, self._wrapped_cells, before).size == 0)

    def _merge(self, predicted, recalled, target=None):
        cfg = self.config
        if cfg.merge == "pull":
            if target is None:
                return predicted
            # one shift for every module: the modules stay consistent with each other, so the
            # Chinese-remainder decode cannot jump (module-wise merges can move one module by a
            # cell and not the other: a jump of 16 cells with lambda = 5, 8)
            # The shifted state spreads over one more cell per axis; it is smoothed again (the
            # point smoother) so the next step's shift starts from a compact state, as it does
            # without a pull: the sub-cell argmax of a state spread over most of a small module
            # takes each module's mean separately and they can disagree.
            offset, weight = target
            return [smooth(ratshift(st, np.mod(weight * offset, size)), cfg.smoothing,
                           temperature=cfg.temperature, exponent=cfg.exponent, window=cfg.subcell_window)
                    for st, size in zip(predicted, self._sizes)]
        return merge_beliefs(predicted, recalled, cfg.merge, sensory_weight=cfg.sensory_weight,
                             sensory_floor=cfg.sensory_floor)

    def _certainty(self, states: list[np.ndarray]) -> float:
        """Eq. 10 per module and axis; the smallest mass within ``certainty_k`` of the mean."""
        k = self.config.certainty_k + 1e-12
        worst = 1.0
        for s in states:
            total = s.sum()
            sx = s.sum(axis=2)
            margs = (sx.sum(axis=1) / total, sx.sum(axis=0) / total, s.sum(axis=(0, 1)) / total)
            if margs[0].shape == margs[1].shape == margs[2].shape:  # cubic module: all axes at once
                groups = [np.stack(margs)]
            else:
                groups = [m[None, :] for m in margs]
            for p in groups:
                n = p.shape[-1]
                phasor, idx = self._phasors[n]
                mu = (n / (2.0 * np.pi) * np.angle(p @ phasor)) % n
                diff = (idx[None, :] - mu[:, None] + n / 2.0) % n - n / 2.0
                worst = min(worst, float(np.where(np.abs(diff) <= k, p, 0.0).sum(axis=1).min()))
        return worst

    def _wrapped_cells(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        r = self.ranges_
        return (np.asarray(a) - np.asarray(b) + r / 2.0) % r - r / 2.0

    def _propagate(self, odo) -> None:
        """First-order propagation of the map pose's covariance by one odometry step (the
        experience map's drift model, :meth:`ratslam2.experience.ExperienceMapConfig.odometry_variance`)."""
        mc = self.config.experience_map
        th = float(self._map_pose()[2])
        c, s = math.cos(th), math.sin(th)
        wx, wy = c * odo.dx - s * odo.dy, s * odo.dx + c * odo.dy
        f = np.array([[1.0, 0.0, -wy], [0.0, 1.0, wx], [0.0, 0.0, 1.0]])
        var_xy, var_theta = mc.odometry_variance(math.hypot(odo.dx, odo.dy), abs(odo.dtheta))
        self._cov = f @ self._cov @ f.T + np.diag([var_xy, var_xy, var_theta])

    def _snap(self, node: int) -> list[np.ndarray]:
        """Arrive at ``node`` and put the grid belief at its label, so the grid's frame stays
        that of the labels around it; the drift since is forgotten."""
        self._arrive(node)
        self._cov = self.map_.covs[node].copy()  # as uncertain as the robot was there
        self._candidate, self._streak = None, 0
        self._pending = None
        return self._place(self.map_.labels[node])

    def _close(self, pending) -> list[np.ndarray]:
        """Close the loop to a node recognised some steps ago: ``pending`` is (node, match, the
        odometry, path and turn since the current node at that step, and the step)."""
        node, _, delta, path_then, turn_then, _ = pending
        since = between(delta, self._delta)  # the motion since then, in the frame of then
        path_since, turn_since = self._path - path_then, self._turn - turn_then
        self.map_.link(self._node, node, delta, path_then, turn_then, closure=True)
        self.map_.solve()
        heading = float(compose(self.map_.poses[self._node], delta)[2])  # the chain's, solved
        states = self._snap(node)
        # the robot was at the node's place then; its heading is the chain's (a label's heading is
        # a 9 degree cell, and views recognise a place over a range of headings)
        self._delta = compose(np.array([0.0, 0.0, wrap_angle(heading - self.map_.poses[node, 2])]), since)
        self._path, self._turn = path_since, turn_since
        return states

    def _map_step(self, predicted, place, s_vec, odo, certainty):
        """One step of the experience-map loop (``experience_map.enabled``): recognise, close
        the loop or reset, store.

        *Recognition.* The grid code the hippocampal-sensory memory recalls for the view
        proposes the ``proposals`` nodes (made before the wake) whose labels it supports most
        (:meth:`ratslam2.experience.ExperienceMap.recalled_nodes`); the one whose stored view is
        most like the view is recognised if the similarity reaches ``view_match``.

        *Gating.* The innovation ``nu`` is the node's pose less the robot's (the current node's
        pose composed with the odometry since); its Mahalanobis distance
        ``m2 = nu^T (P + P_node + R)^-1 nu`` uses the covariance ``P`` accumulated since the last
        closure (:meth:`_propagate`; at a closure it becomes the node's), the covariance the
        robot had when it made the node, and the recognition noise ``R``.

        - ``contradiction <= merge_contradiction`` and ``m2 <= gate``: a *loop closure*, made at
          the peak of the view match (the step after it, ``loop_closure = 1``, as of the peak).
          The link (current node -> node, odometry since) is added, the graph solved, the robot
          put at the node's place (keeping the chain's heading) and the grid at the node's label.
        - otherwise, with ``relocalisation.enabled``: evidence for a *reset*, counted as in the
          grid loop (``steps`` consistent recognitions within ``patience``). Once enough, the
          robot is put at the node *without* a link (a kidnap breaks the odometry; drift this
          large is better forgotten than forced into the graph). The reset is a *relocalisation*
          (a kidnap detected) when ``m2 > gate``: no drift the model allows explains it.

        *Storing.* A view that recognises no node is stored (a new node, linked to the last by
        the odometry since), on change or always as ``store_policy`` says, never while a reset is
        pending; a recognised view keeps its node's label.
        """
        cfg = self.config
        mc, rc = cfg.experience_map, cfg.relocalisation
        closure = reset = relocalised = contradiction = 0.0
        states = predicted
        if self._candidate is not None:  # the candidate moves with the robot
            self._candidate = compose(self._candidate, odo.as_array())
            self._age += 1
            if self._age > rc.patience:
                self._candidate, self._streak = None, 0
        node, match, closing = None, 0.0, None
        before = self._t - cfg.wake_steps
        if mc.propose == "views" and s_vec is not None:  # the ablation: every node's view
            node, match = self.map_.best_view(self.map_.made_before(before), s_vec, mean=self._mean_view)
        elif place is not None:
            cand = self.map_.recalled_nodes(self._recalled_raw, self._sizes, before, mc.proposals)
            node, match = self.map_.best_view(cand, s_vec, mean=self._mean_view)
        if match < mc.view_match:
            node = None
        if node is not None and node != self._node:
            there = self.map_.poses[node]
            nu = there - self._map_pose()
            nu[2] = wrap_angle(nu[2])
            contradiction = max(math.hypot(nu[0], nu[1]) / rc.distance, abs(nu[2]) / rc.heading)
            r = np.diag([mc.recognition_sigma ** 2] * 2 + [mc.recognition_heading ** 2])
            # relative to the node: the robot's and the node's uncertainty (each since its last
            # closure; a node made after a long unclosed drive is as uncertain as the drive)
            m2 = float(nu @ np.linalg.solve(self._cov + self.map_.covs[node] + r, nu))
            limit = 1.0 if cfg.merge_contradiction is None else cfg.merge_contradiction
            if contradiction <= limit and m2 <= mc.gate and self._node is not None:
                closing = node
            elif rc.enabled:
                if self._candidate is not None:
                    d = there - self._candidate
                    if math.hypot(d[0], d[1]) > rc.consistency or abs(wrap_angle(d[2])) > rc.consistency_heading:
                        self._streak = 0  # a different place: start again from this one
                self._streak += 1
                self._candidate, self._age = there.copy(), 0
                if self._streak >= rc.steps:
                    states = self._snap(node)
                    reset = 1.0
                    relocalised = float(m2 > mc.gate)
                    self.n_relocalisations_ += int(relocalised)
        elif node is not None:  # a familiar view of the current node: the belief is confirmed
            self._candidate, self._streak = None, 0
        # A loop is closed at the peak of the view match, not as it first passes view_match: then
        # the node is still ahead (8 cm on average on square-loop, a bias every closure repeats).
        # The candidate waits while its match rises and is closed, as of its best step, once it
        # falls or another node takes over.
        pending = self._pending
        if pending is not None and closing == pending[0] and match > pending[1]:
            pending = None  # still rising: replaced below
        elif pending is not None:
            states = self._close(pending)
            closure = 1.0
        self._pending = None
        if closing is not None and closing != self._node and not reset:
            self._pending = (closing, match, self._delta.copy(), self._path, self._turn, self._t)
        stored = 0.0
        decoded = None
        if s_vec is not None and self._candidate is None:
            novel = node is None  # a recognised view keeps its node's label
            if reset:
                novel = True  # the place the robot was carried to: label the view there
            if cfg.store_policy == "always":
                moved = certainty >= cfg.p_threshold
            else:
                now, now_var = self._decode_cells(states)
                decoded = (states, now, now_var)
                moved = (self._last_store_cells is None or np.any(
                    np.abs(self._wrapped_cells(now, self._last_store_cells)) > np.asarray(cfg.limits)))
            if novel and (moved or reset):
                self._store(states, s_vec)
                stored = 1.0
                if decoded is not None:
                    self._last_store_cells = decoded[1]
        return states, stored, decoded, closure, reset, relocalised, contradiction, match

    def step(self, step: Step) -> Estimate:
        step = validate_step(step)
        cfg = self.config
        odo = step.odometry
        prev_states = self.states_
        if self.map_ is not None:
            if cfg.experience_map.enabled:
                self._propagate(odo)
            self._delta = compose(self._delta, odo.as_array())
            self._path += math.hypot(odo.dx, odo.dy)
            self._turn += abs(odo.dtheta)

        # 1-2. shift by the odometry, rotated with the believed heading (errata 5, 6); smooth.
        th = self.pose_.theta
        c, s = math.cos(th), math.sin(th)
        world = np.array([c * odo.dx - s * odo.dy, s * odo.dx + c * odo.dy, odo.dtheta])
        shift = world * self.scale_
        predicted = [
            smooth(self._shift(st, shift), cfg.smoothing, temperature=cfg.temperature,
                   exponent=cfg.exponent, kernels=k, window=cfg.subcell_window)
            for st, k in zip(prev_states, self.kernels_)
        ]
        certainty = self._certainty(predicted)

        familiarity = 0.0
        contradiction = 0.0
        relocalised = 0.0
        stored = 0.0
        states = predicted
        decoded = None  # (states, cells, var) once the final belief has been decoded
        have_view = step.image is not None and self.senses_ is not None
        s_vec = self.senses_.vector(step.image) if have_view else None
        if have_view:
            self._n_views += 1
            self._mean_view += (s_vec - self._mean_view) / self._n_views
        recalled = None
        place = None
        pull = None  # (offset of the recalled place from the belief (cells), weight): "pull" merge
        if have_view and self.learner_.n_stored > 0:
            recalled, place, familiarity = self._recall(s_vec)
            if cfg.wake_steps and self._in_wake(place):
                recalled, place = None, None  # the robot's own wake: no evidence (see _in_wake)

        closure = reset = view_match = 0.0
        if cfg.experience_map.enabled:
            states, stored, decoded, closure, reset, relocalised, contradiction, view_match = self._map_step(
                predicted, place, s_vec, odo, certainty)
        else:
            # kidnap detection (our addition; off in the report's configuration)
            rc = cfg.relocalisation
            if self._candidate is not None:  # the candidate place moves with the robot
                self._candidate = Pose2.from_array(self._candidate).compose(odo).as_array()
                self._age += 1
                if self._age > rc.patience:
                    self._candidate, self._streak = None, 0
            supported = False
            if place is not None:
                # the belief after the shift, taken as the previous decoded pose moved by the odometry
                pred_cells = self._cells(self.pose_.compose(odo).as_array())
                offset = self._wrapped_cells(self._recalled_fine, pred_cells)
                if not cfg.pull_heading:
                    offset[2] = 0.0
                pull = (offset, cfg.sensory_weight)
                diff = self._wrapped_cells(place, pred_cells) / self.scale_
                contradiction = max(math.hypot(diff[0], diff[1]) / rc.distance, abs(diff[2]) / rc.heading)
                here = self._pose(place)
                x0, y0, x1, y1 = self._bounds
                inside = x0 <= here[0] <= x1 and y0 <= here[1] <= y1
                if rc.enabled and familiarity >= rc.familiarity and inside:
                    if contradiction > 1.0:
                        if self._candidate is not None:
                            d = here - self._candidate
                            if (math.hypot(d[0], d[1]) > rc.consistency
                                    or abs(wrap_angle(d[2])) > rc.consistency_heading):
                                self._streak = 0  # a different place: start again from this one
                        self._streak += 1
                        self._candidate, self._age = here, 0
                        supported = True
                    else:  # a familiar view confirms the belief: no kidnap
                        self._candidate, self._streak = None, 0
            # While a candidate is pending nothing is stored: a kidnapped robot must not label
            # views with its wrong belief.
            suspect = self._candidate is not None
            place_now = self._cells(self._candidate) if supported else None

            if supported and self._streak >= rc.steps:
                place = place_now
                states = self._place(place)
                relocalised = 1.0
                self.n_relocalisations_ += 1
                self._streak = 0
                self._candidate = None
                if have_view:
                    self._store(states, s_vec)
                    stored = 1.0
                    self._last_store_cells = place
            elif have_view:
                use_senses = recalled is not None and familiarity >= cfg.merge_familiarity and (
                    cfg.merge_contradiction is None or contradiction <= cfg.merge_contradiction)
                # store only novel views: a familiar view keeps the label of its first, least drifted
                # visit instead of being relabelled with today's more drifted belief
                novel = recalled is None or cfg.store_familiarity is None or familiarity < cfg.store_familiarity
                may_store = not suspect and novel
                if cfg.store_policy == "always":
                    if certainty >= cfg.p_threshold or cfg.uncertain == "sensory":
                        if use_senses:
                            states = self._merge(predicted, recalled, pull)
                        if may_store and certainty >= cfg.p_threshold:
                            self._store(states, s_vec)
                            stored = 1.0
                    else:  # lines 18-19 of Algorithm 2, literally
                        states = self._merge(predicted, prev_states)
                        if may_store and recalled is not None:
                            self._store(recalled, s_vec)
                            stored = 1.0
                else:
                    merged = self._merge(predicted, recalled, pull) if use_senses else predicted
                    now, now_var = self._decode_cells(merged)
                    decoded = (merged, now, now_var)
                    moved = (self._last_store_cells is None or np.any(
                        np.abs(self._wrapped_cells(now, self._last_store_cells)) > np.asarray(cfg.limits)))
                    if may_store and moved:
                        self._store(merged if cfg.store_order == "merge-then-store" else predicted, s_vec)
                        stored = 1.0
                        self._last_store_cells = now
                    states = merged

        if not cfg.experience_map.enabled:
            reset = relocalised
        self.states_ = states
        self._t += 1
        if decoded is not None and decoded[0] is states:
            cells, var = decoded[1], decoded[2]  # decode once a step
        else:
            cells, var = self._decode_cells(states)
        pose = self._pose(cells)
        self.pose_ = Pose2(pose[0], pose[1], pose[2])  # the grid's belief, in the labels' frame
        out = self.pose_
        if cfg.experience_map.enabled:
            m = self._map_pose()
            out = Pose2(m[0], m[1], m[2])
        cov = np.diag(var / self.scale_**2)
        info = {
            "loop_closure": closure,
            "reset": reset,
            "view_match": view_match,
            "familiarity": familiarity,
            "contradiction": contradiction,
            "relocalised": relocalised,
            "n_memories": float(self.n_memories_),
            "entropy": _entropy(states),
            "certainty": certainty,
            "stored": stored,
        }
        return Estimate(out, cov, info)


#: Table 3 of the report, relocalisation off: the system the report evaluated.
REPORT = RatSLAM2Config()

#: Our default: the report's scaffold and memory, with settings that track sub-cell motion and
#: relocalise after a kidnap.
OURS = replace(
    REPORT,
    psi=0.9,  # 10 % of h active (Table 2's value): sparse h keeps places apart in the memory
    smoothing="subcell-argmax",
    subcell_window=2,
    decode="crt-mean",
    attractor=AttractorConfig(enabled=False),
    # one common shift towards the recalled place (positions only: the heading labels carry the
    # early heading error, and pulling the heading to them made long-tour drift faster), for
    # familiar views recalling a place within 0.7 x 1.5 m of the belief; the module-wise
    # multiplicative merge jumped by a CRT period (5.8 m / 144 deg) on long-tour
    merge="pull",
    sensory_weight=0.3,
    sensory_floor=1.0,
    merge_familiarity=0.9,
    merge_contradiction=0.7,
    pull_heading=False,
    store_familiarity=0.85,  # store novel views only: a place keeps its first, least drifted label
    recall_grid="denoised",
    place_decode="marginal",
    senses=SensesConfig(rows=8, cols=12, colour=True),
    store_policy="on-change",  # a new memory per cell moved: fewer, less redundant stores
    # 1.5 m: drift of 1-1.5 m from the labels is common on long-tour; seed-kidnap's jump is ~2 m
    relocalisation=RelocalisationConfig(enabled=True, distance=1.5),
    # the estimate comes from RatSLAM's experience map: stored views as a pose graph whose loop
    # closures correct the drift the labels carry (see _map_step); views of the last 20 steps
    # are the robot's own wake, not evidence
    experience_map=ExperienceMapConfig(enabled=True),
    wake_steps=20,
)

RatSLAM2.presets = {"default": OURS, "report": REPORT, "ratslam2": OURS}
