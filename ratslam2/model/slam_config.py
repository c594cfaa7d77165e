"""Configuration of the RatSLAM 2.0 estimator: one frozen dataclass with a section per concept.

:class:`RatSLAM2Config` nests one section per part of a step, in the order data flows through
it (``docs/design.md``):

======================  ===========================================  ==========================
section                 what it configures                           module
======================  ===========================================  ==========================
``scaffold``            grid modules, hippocampal layer (Table 3)    :mod:`ratslam2.model.scaffold`
``memory``              hippocampal-sensory learner (Table 1, Alg 4) :mod:`ratslam2.model.memory`
``senses``              camera image -> sensory vector               :mod:`ratslam2.model.senses`
``attractor``           RatSLAM's attractor dynamics (section 2.5)   :mod:`ratslam2.model.dynamics`
``belief``              shift, smoothing, units, decode (2.2-2.5)    :mod:`ratslam2.model.belief`
``recall``              senses -> memory -> place                    :mod:`ratslam2.model.recall`
``policy``              Algorithm 2's merge and store (erratum 9)    :mod:`ratslam2.model.policy`
``relocalisation``      the kidnap detector (ours)                   :mod:`ratslam2.model.relocalise`
``experience_map``      pose graph of stored views (ours)            :mod:`ratslam2.core.experience_map`
======================  ===========================================  ==========================

Each field's comment gives its unit and source: a table of the report, an erratum
(``docs/errata.md``) or "ours" (an addition of this project). TOML and estimator ``[params]``
set a field by its section, e.g. ``[params.belief] smoothing = "argmax"`` or, in a sweep grid,
``"belief.temperature" = [0.05, 0.1]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ratslam2.core.config import RelocalisationKnob, check_integer, check_positive
from ratslam2.model.dynamics import SMOOTHINGS
from ratslam2.model.hypotheses import HypothesesConfig
from ratslam2.model.map_config import ExperienceMapConfig
from ratslam2.model.memory import MemoryConfig
from ratslam2.model.scaffold import ScaffoldConfig
from ratslam2.model.senses import SensesConfig

__all__ = [
    "AttractorConfig",
    "BeliefConfig",
    "RecallConfig",
    "PolicyConfig",
    "RelocalisationConfig",
    "RatSLAM2Config",
    "TABLE3_SCAFFOLD",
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


def _section(owner: str, name: str, value, cls) -> None:
    if not isinstance(value, cls):
        raise ValueError(f"{owner}.{name} must be a {cls.__name__} table, got {type(value).__name__}")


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
class BeliefConfig:
    """The grid belief: smoothing after the ratshift, metres <-> cells, decoding.

    The shift itself is Algorithm 6 (erratum 5) and has no options.
    """

    #: smoother after the shift (section 2.5): argmax, softmax, polynomial, subcell-argmax (ours)
    #: or none
    smoothing: str = "softmax"
    temperature: float = 0.01  #: softmax temperature tau (> 0; the report states none; ours)
    exponent: float = 2.0  #: polynomial exponent kappa (> 0; the report states none; ours)
    subcell_window: int = 2  #: half-width of subcell-argmax's local mean (cells, >= 0; ours)
    #: k_x = k_y (cells per metre, > 0); None: the modules' full range R spans the arena plus
    #: ``margin`` on each side (ours; the report does not say how metres become cells)
    cells_per_metre: float | None = None
    margin: float = 0.1  #: coded margin around the arena (fraction of its size, in [0, 1]; ours)
    #: "local-mean": circular mean within ``decode_window`` cells of the peak of the full-range
    #: marginal (errata 6, 7); "crt-mean": per-module local means combined by
    #: :func:`ratslam2.model.grid.crt_mean` (ours)
    decode: str = "local-mean"
    decode_window: int = 2  #: half-width of the decode's local mean (cells, >= 0; ours)

    def __post_init__(self) -> None:
        o = "belief"
        _choice(o, "smoothing", self.smoothing, SMOOTHINGS)
        check_positive(o, "temperature", self.temperature)
        check_positive(o, "exponent", self.exponent)
        check_integer(o, "subcell_window", self.subcell_window, unit="cells")
        if self.cells_per_metre is not None:
            check_positive(o, "cells_per_metre", self.cells_per_metre)
        if not (isinstance(self.margin, (int, float)) and 0.0 <= self.margin <= 1.0):
            raise ValueError(f"{o}.margin must be in [0, 1] (fraction of the arena), got {self.margin!r}")
        _choice(o, "decode", self.decode, ("local-mean", "crt-mean"))
        check_integer(o, "decode_window", self.decode_window, unit="cells")


@dataclass(frozen=True)
class RecallConfig:
    """Senses -> memory -> place (Algorithm 3)."""

    #: how the recalled grid state becomes a place: "winner-take-all" (Algorithm 3's DENOISE,
    #: module by module, then the Chinese remainder) or "marginal" (the peak of the full-range
    #: marginal of each axis, erratum 7; ours, see docs/findings.md)
    place: str = "winner-take-all"
    #: views recalling a place stored only in the last this many steps are the robot's own wake
    #: and are ignored (steps, >= 0; 0 is off; ours, docs/findings.md)
    wake_steps: int = 0

    def __post_init__(self) -> None:
        _choice("recall", "place", self.place, ("winner-take-all", "marginal"))
        check_integer("recall", "wake_steps", self.wake_steps, unit="steps")


@dataclass(frozen=True)
class PolicyConfig:
    """Algorithm 2's merge and store (our reading of it: erratum 9, :mod:`ratslam2.model.policy`)."""

    merge: str = "multiplicative"  #: Algorithm 8: "additive" or "multiplicative"
    store: str = "hard"  #: Algorithm 5: "hard" (module-wise argmax of the belief) or "soft"
    store_policy: str = "always"  #: Algorithm 2: "always" or "on-change" (erratum 9)
    #: movement of the mean belief since the last store that makes "on-change" store (cells per
    #: axis x, y, theta, >= 0; Algorithm 2's limits, values ours)
    limits: tuple = (1.0, 1.0, 1.0)
    certainty_k: float = 1.0  #: eq. 10's window half-width k (cells, >= 0; value ours)
    p_threshold: float = 0.5  #: eq. 10's certainty threshold (in [0, 1]; value ours)

    def __post_init__(self) -> None:
        o = "policy"
        _choice(o, "merge", self.merge, ("additive", "multiplicative"))
        _choice(o, "store", self.store, ("hard", "soft"))
        _choice(o, "store_policy", self.store_policy, ("always", "on-change"))
        limits = tuple(float(v) for v in self.limits) if isinstance(self.limits, (tuple, list)) else ()
        if len(limits) != 3 or not all(math.isfinite(v) and v >= 0 for v in limits):
            raise ValueError(f"{o}.limits must be 3 numbers >= 0 (cells: x, y, theta), got {self.limits!r}")
        object.__setattr__(self, "limits", limits)
        check_positive(o, "certainty_k", self.certainty_k, allow_zero=True)
        _unit_interval(o, "p_threshold", self.p_threshold, 0.0, low_open=False)


@dataclass(frozen=True)
class RelocalisationConfig:
    """Kidnap detection and relocalisation (ours: the remedy of the report's section 4, erratum 10).

    See :mod:`ratslam2.model.relocalise`.
    """

    enabled: bool = False  #: detect kidnaps and relocalise (report: off)
    #: cosine similarity of a view and the view stored at the place it recalls above which the
    #: view counts as familiar (in (-1, 1]; grid loop only)
    familiarity: float = 0.85
    distance: float = 1.0  #: position contradiction threshold (m, > 0)
    heading: float = 0.8  #: heading contradiction threshold (rad, > 0)
    steps: int = 4  #: familiar, contradicting, mutually consistent views needed (>= 1)
    patience: int = 5  #: steps a candidate place survives without a supporting view (>= 1)
    consistency: float = 0.5  #: how far the place may move beyond the odometry in a streak (m, > 0)
    consistency_heading: float = 0.6  #: the same for the heading (rad, > 0)

    def __post_init__(self) -> None:
        _bool("relocalisation", "enabled", self.enabled)
        _unit_interval("relocalisation", "familiarity", self.familiarity, -1.0, low_open=True)
        for name in ("distance", "heading", "consistency", "consistency_heading"):
            check_positive("relocalisation", name, getattr(self, name))
        for name in ("steps", "patience"):
            check_integer("relocalisation", name, getattr(self, name), minimum=1)


#: Table 3's scaffold: modules 5x5x5 and 8x8x8, N_h = 600, psi = 0.1 (90 % of h active; erratum 9).
TABLE3_SCAFFOLD = ScaffoldConfig(modules=((5, 5, 5), (8, 8, 8)), n_h=600, psi=0.1)


@dataclass(frozen=True)
class RatSLAM2Config:
    """Configuration of :class:`ratslam2.model.slam.RatSLAM2`; the defaults are Table 3 (the ``report``
    preset). See the module docstring for the sections."""

    scaffold: ScaffoldConfig = TABLE3_SCAFFOLD  #: Table 3 (modules must be 3-D: x, y, theta)
    memory: MemoryConfig = field(default_factory=MemoryConfig)  #: Table 1, Algorithm 4
    senses: SensesConfig = field(default_factory=SensesConfig)  #: camera -> sensory vector
    attractor: AttractorConfig = field(default_factory=AttractorConfig)
    belief: BeliefConfig = field(default_factory=BeliefConfig)
    recall: RecallConfig = field(default_factory=RecallConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    relocalisation: RelocalisationConfig = field(default_factory=RelocalisationConfig)
    experience_map: ExperienceMapConfig = field(default_factory=ExperienceMapConfig)
    #: competing places of the map's relocalisation (:mod:`ratslam2.model.hypotheses`; ours)
    hypotheses: HypothesesConfig = field(default_factory=HypothesesConfig)

    def __post_init__(self) -> None:
        o = "RatSLAM2Config"
        for name, cls in (("scaffold", ScaffoldConfig), ("memory", MemoryConfig), ("senses", SensesConfig),
                          ("attractor", AttractorConfig), ("belief", BeliefConfig),
                          ("recall", RecallConfig), ("policy", PolicyConfig),
                          ("relocalisation", RelocalisationConfig),
                          ("experience_map", ExperienceMapConfig), ("hypotheses", HypothesesConfig)):
            _section(o, name, getattr(self, name), cls)
        if not self.memory.learn_views and not self.experience_map.enabled:
            raise ValueError(f"{o}.memory.learn_views = false needs experience_map.enabled: the grid "
                             "loop's familiarity test recalls a view from a place")
        if any(len(m) != 3 for m in self.scaffold.modules):
            raise ValueError(f"{o}.scaffold.modules must be 3-D (x, y, theta) modules, "
                             f"got {self.scaffold.modules}")

    def relocalisation_knob(self) -> RelocalisationKnob:
        """The setting that sets how readily this configuration relocalises.

        The map loop: ``hypotheses.long_path``, the metres of consistent support that relocalise
        a belief no view contradicts (in unmapped ground, as after the report's kidnap back to
        the start); lower relocalises sooner. The grid loop: ``relocalisation.steps``, the
        consistent contradicting views of the kidnap detector, switched on at every swept point
        (the ``report`` preset has it off, so the preset itself is a point apart)."""
        if self.experience_map.enabled:
            return RelocalisationKnob("hypotheses.long_path", (8.0, 6.0, 4.0, 3.0, 2.5, 2.0, 1.5, 1.0),
                                      readier="lower", unit="m")
        return RelocalisationKnob("relocalisation.steps", (12, 8, 6, 4, 3, 2), readier="lower",
                                  unit="views", fixed=(("relocalisation.enabled", True),))
