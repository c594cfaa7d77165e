"""The shipped configurations of RatSLAM 2.0, listed once.

- ``report``: Table 3 of the report, relocalisation off: the system the report evaluated.
- ``default``: ours (the row ``ratslam2`` in tables): the report's modules and memory with
  settings that track sub-cell motion, the experience map's loop closures, and relocalisation
  after a kidnap. Why each setting differs from Table 3 is in ``docs/findings.md``.
"""

from __future__ import annotations

from dataclasses import replace

from ratslam2.model.map_config import ExperienceMapConfig
from ratslam2.model.memory import MemoryConfig
from ratslam2.model.senses import SensesConfig
from ratslam2.model.slam_config import (
    TABLE3_SCAFFOLD,
    AttractorConfig,
    BeliefConfig,
    PolicyConfig,
    RatSLAM2Config,
    RecallConfig,
    RelocalisationConfig,
)

__all__ = ["REPORT", "OURS", "PRESETS"]

#: Table 3 of the report, relocalisation off.
REPORT = RatSLAM2Config()

#: Ours.
OURS = RatSLAM2Config(
    scaffold=replace(TABLE3_SCAFFOLD, psi=0.9),  # Table 2's psi: 10 % of h active
    memory=MemoryConfig(learn_views=False),  # the map loop never recalls a view from a place
    senses=SensesConfig(rows=8, cols=12, colour=True),
    attractor=AttractorConfig(enabled=False),
    belief=BeliefConfig(smoothing="subcell-argmax", subcell_window=2, decode="crt-mean"),
    recall=RecallConfig(place="marginal", wake_steps=20),
    policy=PolicyConfig(store_policy="on-change"),  # a new memory per cell moved
    relocalisation=RelocalisationConfig(enabled=True, distance=1.5),
    experience_map=ExperienceMapConfig(enabled=True, closure_contradiction=0.7, drift_from_setup=True,
                                        solve_above=1.0),
)

#: Every preset by name; ``default`` is what a bare ``ratslam2`` builds.
PRESETS: dict[str, RatSLAM2Config] = {"default": OURS, "report": REPORT}
