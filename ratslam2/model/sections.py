"""The sections of RatSLAM 2.0's configurations, one frozen dataclass per part of a step.

A section that both loops read in part is split by what each reads: the map loop's section holds
the fields it reads, and the grid loop's section extends it with the fields only the grid loop
reads (same TOML keys in both). The two loops' configurations compose these sections
(:mod:`ratslam2.model.loop_configs`):

=====================  ==========================  ==========================  ==============================
section                map loop                    grid loop                   module
=====================  ==========================  ==========================  ==============================
``attractor``          -                           :class:`AttractorConfig`    :mod:`ratslam2.model.smoothing`
``belief``             :class:`GridFrameConfig`    :class:`BeliefConfig`       :mod:`ratslam2.model.grid_belief`
``recall``             :class:`WakeConfig`         :class:`RecallConfig`       :mod:`ratslam2.model.recall`
``policy``             :class:`StoreConfig`        :class:`PolicyConfig`       :mod:`ratslam2.model.grid_loop`
``relocalisation``     :class:`ContradictionConfig` :class:`RelocalisationConfig` :mod:`ratslam2.model.kidnap_streak`
=====================  ==========================  ==========================  ==============================

Each field's comment gives its unit and source: a table of the report, an erratum
(``docs/errata.md``) or "ours" (an addition of this project).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ratslam2.core.config import check_integer, check_positive
from ratslam2.model.smoothing import SMOOTHINGS

__all__ = [
    "AttractorConfig",
    "GridFrameConfig",
    "BeliefConfig",
    "WakeConfig",
    "RecallConfig",
    "StoreConfig",
    "PolicyConfig",
    "ContradictionConfig",
    "RelocalisationConfig",
]


def _choice(owner: str, name: str, value, allowed) -> None:
    if value not in allowed:
        raise ValueError(f"{owner}.{name} must be one of {', '.join(allowed)}, got {value!r}")


def _bool(owner: str, name: str, value) -> None:
    if not isinstance(value, bool):
        raise ValueError(f"{owner}.{name} must be true or false, got {value!r}")


def _unit_interval(owner: str, name: str, value, low: float, low_open: bool) -> None:
    ok = isinstance(value, (int, float)) and not isinstance(value, bool)
    ok = ok and (low < value <= 1.0 if low_open else low <= value <= 1.0)
    if not ok:
        bracket = "(" if low_open else "["
        raise ValueError(f"{owner}.{name} must be in {bracket}{low:g}, 1], got {value!r}")


@dataclass(frozen=True)
class AttractorConfig:
    """RatSLAM's attractor dynamics after each shift (section 2.5; values of Table 3)."""

    enabled: bool = True  #: run the dynamics before the smoother (Table 3: on; ours: off)
    sigma_xy: float = 0.3  #: excitation width along x and y (cells, > 0; Table 3)
    sigma_theta: float = 0.3  #: excitation width along theta (cells, > 0; Table 3)
    inhibition: float = 0.004  #: global inhibition constant (>= 0; Table 3)
    delta_gamma: int = 1  #: half-width of the orientation kernel (cells, >= 0; Table 3)

    def __post_init__(self) -> None:
        _bool("attractor", "enabled", self.enabled)
        check_positive("attractor", "sigma_xy", self.sigma_xy)
        check_positive("attractor", "sigma_theta", self.sigma_theta)
        check_positive("attractor", "inhibition", self.inhibition, allow_zero=True)
        check_integer("attractor", "delta_gamma", self.delta_gamma, unit="cells")


@dataclass(frozen=True)
class GridFrameConfig:
    """Metres <-> cells of the grid modules (:class:`ratslam2.model.grid_frame.GridFrame`)."""

    #: k_x = k_y (cells per metre, > 0); None: the modules' full range R spans the arena plus
    #: ``margin`` on each side (ours; the report does not say how metres become cells)
    cells_per_metre: float | None = None
    margin: float = 0.1  #: coded margin around the arena (fraction of its size, in [0, 1]; ours)

    def __post_init__(self) -> None:
        if self.cells_per_metre is not None:
            check_positive("belief", "cells_per_metre", self.cells_per_metre)
        if not (isinstance(self.margin, (int, float)) and 0.0 <= self.margin <= 1.0):
            raise ValueError(f"belief.margin must be in [0, 1] (fraction of the arena), got {self.margin!r}")


@dataclass(frozen=True)
class BeliefConfig(GridFrameConfig):
    """The grid belief: the frame, smoothing after the ratshift, decoding (the grid loop).

    The shift itself is Algorithm 6 (erratum 5) and has no options.
    """

    #: smoother after the shift (section 2.5): argmax, softmax, polynomial, subcell-argmax (ours)
    #: or none
    smoothing: str = "softmax"
    temperature: float = 0.01  #: softmax temperature tau (> 0; the report states none; ours)
    exponent: float = 2.0  #: polynomial exponent kappa (> 0; the report states none; ours)
    subcell_window: int = 2  #: half-width of subcell-argmax's local mean (cells, >= 0; ours)
    #: "local-mean": circular mean within ``decode_window`` cells of the peak of the full-range
    #: marginal (errata 6, 7); "crt-mean": per-module local means combined by
    #: :func:`ratslam2.model.grid_marginals.crt_mean` (ours)
    decode: str = "local-mean"
    decode_window: int = 2  #: half-width of the decode's local mean (cells, >= 0; ours)

    def __post_init__(self) -> None:
        super().__post_init__()
        o = "belief"
        _choice(o, "smoothing", self.smoothing, SMOOTHINGS)
        check_positive(o, "temperature", self.temperature)
        check_positive(o, "exponent", self.exponent)
        check_integer(o, "subcell_window", self.subcell_window, unit="cells")
        _choice(o, "decode", self.decode, ("local-mean", "crt-mean"))
        check_integer(o, "decode_window", self.decode_window, unit="cells")


@dataclass(frozen=True)
class WakeConfig:
    """The robot's own wake: views just stored are no evidence of where it is (ours)."""

    #: views recalling a place stored only in the last this many steps are the robot's own wake
    #: and are ignored (steps, >= 0; 0 is off; ours, docs/findings.md)
    wake_steps: int = 0

    def __post_init__(self) -> None:
        check_integer("recall", "wake_steps", self.wake_steps, unit="steps")


@dataclass(frozen=True)
class RecallConfig(WakeConfig):
    """Senses -> memory -> place (Algorithm 3), the grid loop's."""

    #: how the recalled grid state becomes a place: "winner-take-all" (Algorithm 3's DENOISE,
    #: module by module, then the Chinese remainder) or "marginal" (the peak of the full-range
    #: marginal of each axis, erratum 7; ours, see docs/findings.md)
    place: str = "winner-take-all"
    #: a recalled place is a wake view's when its label is within this many cells per axis
    #: (cells, >= 0; ours)
    wake_tolerance: float = 1.0

    def __post_init__(self) -> None:
        super().__post_init__()
        _choice("recall", "place", self.place, ("winner-take-all", "marginal"))
        check_positive("recall", "wake_tolerance", self.wake_tolerance, allow_zero=True)


@dataclass(frozen=True)
class StoreConfig:
    """How a view is stored (Algorithm 5) and when (Algorithm 2; erratum 9)."""

    store: str = "hard"  #: Algorithm 5: "hard" (module-wise argmax of the belief) or "soft"
    store_policy: str = "always"  #: Algorithm 2: "always" or "on-change" (erratum 9)
    #: movement of the grid position since the last store that makes "on-change" store (cells per
    #: axis x, y, theta, >= 0; Algorithm 2's limits, values ours)
    limits: tuple = (1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        o = "policy"
        _choice(o, "store", self.store, ("hard", "soft"))
        _choice(o, "store_policy", self.store_policy, ("always", "on-change"))
        limits = tuple(float(v) for v in self.limits) if isinstance(self.limits, (tuple, list)) else ()
        if len(limits) != 3 or not all(math.isfinite(v) and v >= 0 for v in limits):
            raise ValueError(f"{o}.limits must be 3 numbers >= 0 (cells: x, y, theta), got {self.limits!r}")
        object.__setattr__(self, "limits", limits)


@dataclass(frozen=True)
class PolicyConfig(StoreConfig):
    """Algorithm 2's merge and store (our reading of it: erratum 9, :mod:`ratslam2.model.grid_loop`)."""

    merge: str = "multiplicative"  #: Algorithm 8: "additive" or "multiplicative"
    certainty_k: float = 1.0  #: eq. 10's window half-width k (cells, >= 0; value ours)
    p_threshold: float = 0.5  #: eq. 10's certainty threshold (in [0, 1]; value ours)

    def __post_init__(self) -> None:
        super().__post_init__()
        _choice("policy", "merge", self.merge, ("additive", "multiplicative"))
        check_positive("policy", "certainty_k", self.certainty_k, allow_zero=True)
        _unit_interval("policy", "p_threshold", self.p_threshold, 0.0, low_open=False)


@dataclass(frozen=True)
class ContradictionConfig:
    """When a recognised place contradicts the belief, and whether the loop relocalises (ours:
    the remedy of the report's section 4, erratum 10)."""

    enabled: bool = False  #: detect kidnaps and relocalise (report: off)
    distance: float = 1.0  #: position contradiction threshold (m, > 0)
    heading: float = 0.8  #: heading contradiction threshold (rad, > 0)

    def __post_init__(self) -> None:
        _bool("relocalisation", "enabled", self.enabled)
        for name in ("distance", "heading"):
            check_positive("relocalisation", name, getattr(self, name))

    def contradiction(self, offset) -> float:
        """How far a place is from the belief, in units of the thresholds: ``max(|(dx, dy)| /
        distance, |dtheta| / heading)`` for the world-frame ``offset`` (m, m, rad); > 1
        contradicts."""
        return max(math.hypot(offset[0], offset[1]) / self.distance, abs(offset[2]) / self.heading)


@dataclass(frozen=True)
class RelocalisationConfig(ContradictionConfig):
    """The grid loop's kidnap detector (:mod:`ratslam2.model.kidnap_streak`)."""

    #: cosine similarity of a view and the view stored at the place it recalls above which the
    #: view counts as familiar (in (-1, 1])
    familiarity: float = 0.85
    steps: int = 4  #: familiar, contradicting, mutually consistent views needed (>= 1)
    patience: int = 5  #: steps a candidate place survives without a supporting view (>= 1)
    consistency: float = 0.5  #: how far the place may move beyond the odometry in a streak (m, > 0)
    consistency_heading: float = 0.6  #: the same for the heading (rad, > 0)

    def __post_init__(self) -> None:
        super().__post_init__()
        _unit_interval("relocalisation", "familiarity", self.familiarity, -1.0, low_open=True)
        for name in ("consistency", "consistency_heading"):
            check_positive("relocalisation", name, getattr(self, name))
        for name in ("steps", "patience"):
            check_integer("relocalisation", name, getattr(self, name), minimum=1)
