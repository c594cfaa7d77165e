"""Configurations of RatSLAM 2.0's two loops: each holds the sections its loop reads, no more.

:class:`GridLoopConfig` configures the report's grid loop (:mod:`ratslam2.model.grid_loop`, the
``report`` preset); :class:`MapLoopConfig` the experience-map loop (ours,
:mod:`ratslam2.model.map_loop`, the ``default`` preset). Both extend :class:`RatSLAM2Config`, the
sections both loops read whole; where a section is read in part by the map loop, its section is
the part and the grid loop's extends it (:mod:`ratslam2.model.sections`), under the same key:

======================  ====================================  ==========================  ==========================
section                 what it configures                    grid loop                   map loop
======================  ====================================  ==========================  ==========================
``scaffold``            grid modules, hippocampal layer (T3)  ScaffoldConfig              ScaffoldConfig
``memory``              hippocampal-sensory learner (T1, A4)  MemoryConfig                MemoryConfig
``senses``              readings -> sensory vector            SensesConfig                SensesConfig
``attractor``           attractor dynamics (2.5)              AttractorConfig             -
``belief``              metres <-> cells, smoothing, decode   BeliefConfig                GridFrameConfig
``recall``              senses -> memory -> place (A3)        RecallConfig                WakeConfig
``policy``              merge and store (A2, erratum 9)       PolicyConfig                StoreConfig
``relocalisation``      contradiction, kidnap detector        RelocalisationConfig        ContradictionConfig
``experience_map``      pose graph of stored views (ours)     -                           ExperienceMapConfig
``hypotheses``          competing places (ours)               -                           HypothesesConfig
======================  ====================================  ==========================  ==========================

TOML and estimator ``[params]`` set a field by its section, e.g. ``[params.belief] smoothing =
"argmax"`` or, in a sweep grid, ``"belief.temperature" = [0.05, 0.1]``. A key the loop does not
read is refused in one line that says which loop reads it, or where it moved
(:meth:`RatSLAM2Config.check_keys`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import ClassVar

from ratslam2.core.config import RelocalisationKnob
from ratslam2.model.grid_scaffold import ScaffoldConfig
from ratslam2.model.kidnap_hypotheses import HypothesesConfig
from ratslam2.model.map_config import ExperienceMapConfig
from ratslam2.model.memory import MemoryConfig
from ratslam2.model.sections import (
    AttractorConfig,
    BeliefConfig,
    ContradictionConfig,
    GridFrameConfig,
    PolicyConfig,
    RecallConfig,
    RelocalisationConfig,
    StoreConfig,
    WakeConfig,
)
from ratslam2.model.senses import SensesConfig

__all__ = ["RatSLAM2Config", "GridLoopConfig", "MapLoopConfig", "TABLE3_SCAFFOLD", "leaf_keys"]

#: Table 3's scaffold: modules 5x5x5 and 8x8x8, N_h = 600, psi = 0.1 (90 % of h active; erratum 9).
TABLE3_SCAFFOLD = ScaffoldConfig(modules=((5, 5, 5), (8, 8, 8)), n_h=600, psi=0.1)

#: Keys that are no longer fields of either loop, and what to use instead.
_REMOVED = {
    "senses.whiten": "was removed: the loops fit no whitening (the memory experiments whiten their "
                     "data sets themselves)",
    "senses.whiten_eps": "was removed: the loops fit no whitening",
    "experience_map.enabled": "no longer picks the loop: the preset does (ratslam2: the map loop; "
                              "ratslam2:report: the grid loop)",
}


def leaf_keys(cls: type) -> tuple[str, ...]:
    """Every ``section.field`` of the configuration class ``cls``, in declaration order."""
    sections = {f.name: f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
                for f in dataclasses.fields(cls)}
    return tuple(f"{name}.{leaf.name}" for name, section in sections.items()
                 for leaf in dataclasses.fields(section))


def _dotted(data: Mapping, prefix: str = "") -> list[str]:
    out = []
    for key, value in data.items():
        full = f"{prefix}{key}"
        if isinstance(value, Mapping) and "." not in str(key):
            out.extend(_dotted(value, f"{full}."))
        else:
            out.append(full)
    return out


def _section(owner: str, name: str, value, cls) -> None:
    if type(value) is not cls:
        raise ValueError(f"{owner}.{name} must be a {cls.__name__} table, got {type(value).__name__}")


@dataclass(frozen=True)
class RatSLAM2Config:
    """The sections both loops read whole; the defaults are Table 3's."""

    scaffold: ScaffoldConfig = TABLE3_SCAFFOLD  #: Table 3 (modules must be 3-D: x, y, theta)
    memory: MemoryConfig = field(default_factory=MemoryConfig)  #: Table 1, Algorithm 4
    senses: SensesConfig = field(default_factory=SensesConfig)  #: readings -> sensory vector

    #: the loop's name in messages, and where the keys it does not read are read
    loop = "RatSLAM 2.0"
    _other_hint = ""
    #: keys that moved, or that this loop does not read for a reason of its own, and why
    _moved: ClassVar[Mapping[str, str]] = {}

    def __post_init__(self) -> None:
        o = type(self).__name__
        types = {"scaffold": ScaffoldConfig, "memory": MemoryConfig, "senses": SensesConfig,
                 **_SECTION_TYPES.get(type(self), {})}
        for f in dataclasses.fields(self):
            _section(o, f.name, getattr(self, f.name), types[f.name])
        if any(len(m) != 3 for m in self.scaffold.modules):
            raise ValueError(f"{o}.scaffold.modules must be 3-D (x, y, theta) modules, "
                             f"got {self.scaffold.modules}")

    @classmethod
    def check_keys(cls, params: Mapping, path: str = "params") -> None:
        """Refuse, in one line, a key of ``params`` (nested tables or dotted keys) that this loop
        does not read: one the other loop reads (saying which), or one that was removed or moved
        (saying where)."""
        mine = set(leaf_keys(cls))
        other = set(leaf_keys(MapLoopConfig if cls is GridLoopConfig else GridLoopConfig))
        for key in _dotted(params):
            if key in mine:
                continue
            note = cls._moved.get(key) or _REMOVED.get(key)
            if note is None and key in other:
                note = f"does nothing in the {cls.loop}; {cls._other_hint}"
            if note is not None:  # else unknown to both loops: from_mapping names the allowed keys
                raise ValueError(f"{path}.{key} {note}")


@dataclass(frozen=True)
class GridLoopConfig(RatSLAM2Config):
    """Configuration of the report's grid loop (:class:`ratslam2.model.grid_loop.GridLoopSLAM`);
    the defaults are Table 3 (the ``report`` preset)."""

    attractor: AttractorConfig = field(default_factory=AttractorConfig)
    belief: BeliefConfig = field(default_factory=BeliefConfig)
    recall: RecallConfig = field(default_factory=RecallConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)
    relocalisation: RelocalisationConfig = field(default_factory=RelocalisationConfig)

    loop = "grid loop (ratslam2:report)"
    _moved = {"experience_map.label_tolerance": "moved to recall.wake_tolerance in the grid loop"}
    _other_hint = "the map loop (ratslam2) reads it"

    def __post_init__(self) -> None:
        super().__post_init__()
        if not self.memory.learn_views:
            raise ValueError("GridLoopConfig.memory.learn_views = false: the grid loop's familiarity "
                             "test recalls a view from a place")

    def relocalisation_knob(self) -> RelocalisationKnob:
        """The setting that sets how readily this configuration relocalises:
        ``relocalisation.steps``, the consistent contradicting views of the kidnap detector,
        switched on at every swept point (the ``report`` preset has it off, so the preset itself
        is a point apart)."""
        return RelocalisationKnob("relocalisation.steps", (12, 8, 6, 4, 3, 2), readier="lower",
                                  unit="views", fixed=(("relocalisation.enabled", True),))


@dataclass(frozen=True)
class MapLoopConfig(RatSLAM2Config):
    """Configuration of the experience-map loop (ours, :class:`ratslam2.model.map_loop.MapLoopSLAM`;
    the ``default`` preset sets the values it ships with)."""

    belief: GridFrameConfig = field(default_factory=GridFrameConfig)
    recall: WakeConfig = field(default_factory=WakeConfig)
    policy: StoreConfig = field(default_factory=StoreConfig)
    relocalisation: ContradictionConfig = field(default_factory=ContradictionConfig)
    #: the pose graph of stored views (:mod:`ratslam2.core.experience_map`; ours; ``enabled`` must
    #: be true and ``label_tolerance`` is the grid loop's, both kept by that shared class)
    experience_map: ExperienceMapConfig = field(default_factory=lambda: ExperienceMapConfig(enabled=True))
    #: competing places of the map's relocalisation (:mod:`ratslam2.model.kidnap_hypotheses`; ours)
    hypotheses: HypothesesConfig = field(default_factory=HypothesesConfig)

    loop = "map loop (ratslam2)"
    _moved = {"recall.wake_tolerance": "does nothing in the map loop (it never tests labels for the "
                                       "wake; the grid loop ratslam2:report reads it)",
              "experience_map.label_tolerance": "does nothing in the map loop (the grid loop's wake "
                                                "test reads recall.wake_tolerance)"}
    _other_hint = "the grid loop (ratslam2:report) reads it"

    def __post_init__(self) -> None:
        super().__post_init__()
        mc = self.experience_map
        if mc.enabled is not True:
            raise ValueError("MapLoopConfig.experience_map.enabled must be true: the map loop is the loop "
                             "with the map (the grid loop is ratslam2:report)")
        if mc.label_tolerance != ExperienceMapConfig.label_tolerance:
            raise ValueError("MapLoopConfig.experience_map.label_tolerance does nothing in the map loop; "
                             "leave it at its default")

    def relocalisation_knob(self) -> RelocalisationKnob:
        """The setting that sets how readily this configuration relocalises:
        ``hypotheses.long_path``, the metres of consistent support that relocalise a belief no
        view contradicts (in unmapped ground, as after the report's kidnap back to the start);
        lower relocalises sooner."""
        return RelocalisationKnob("hypotheses.long_path", (8.0, 6.0, 4.0, 3.0, 2.5, 2.0, 1.5, 1.0),
                                  readier="lower", unit="m")


#: The section classes of each loop's configuration, by field (checked exactly: a grid loop's
#: section given to the map loop would carry fields the map loop does not read).
_SECTION_TYPES = {
    GridLoopConfig: {"attractor": AttractorConfig, "belief": BeliefConfig, "recall": RecallConfig,
                     "policy": PolicyConfig, "relocalisation": RelocalisationConfig},
    MapLoopConfig: {"belief": GridFrameConfig, "recall": WakeConfig, "policy": StoreConfig,
                    "relocalisation": ContradictionConfig, "experience_map": ExperienceMapConfig,
                    "hypotheses": HypothesesConfig},
}
