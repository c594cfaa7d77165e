"""The shipped configurations of RatSLAM 2.0, listed once.

- ``report``: Table 3 of the report, relocalisation off: the system the report evaluated (the
  grid loop, :class:`ratslam2.model.loop_configs.GridLoopConfig`).
- ``default``: ours (the row ``ratslam2`` in tables; the map loop,
  :class:`ratslam2.model.loop_configs.MapLoopConfig`): the report's modules and memory with the
  experience map's loop closures and relocalisation after a kidnap. Why each setting differs
  from Table 3 is in ``docs/findings.md``.
- ``views``: ours with the hippocampal memory's recall replaced by a brute-force search over
  every stored view (``experience_map.propose = "views"``, classic RatSLAM's local view cells):
  the ablation that shows what the memory's recall adds to the map loop.
- ``poses``: ``views`` with the grid code's place labels replaced by plain poses
  (``experience_map.place = "pose"``: nodes named by their map pose, as the original RatSLAM's
  experiences by their pose-cell coordinates, and nothing stored in the memory): the map loop
  without VectorHaSH, the ablation that shows what the grid code adds beyond ``views``, and
  VectorHaSH as a whole beyond ``default``.
"""

from __future__ import annotations

from dataclasses import replace

from ratslam2.model.loop_configs import (
    TABLE3_SCAFFOLD,
    GridLoopConfig,
    MapLoopConfig,
    RatSLAM2Config,
)
from ratslam2.model.map_config import ExperienceMapConfig
from ratslam2.model.memory import MemoryConfig
from ratslam2.model.sections import ContradictionConfig, StoreConfig, WakeConfig
from ratslam2.model.senses import SensesConfig

__all__ = ["REPORT", "OURS", "VIEWS", "POSES", "PRESETS"]

#: Table 3 of the report, relocalisation off.
REPORT = GridLoopConfig()

#: Ours.
OURS = MapLoopConfig(
    scaffold=replace(TABLE3_SCAFFOLD, psi=0.9),  # Table 2's psi: 10 % of h active
    memory=MemoryConfig(learn_views=False),  # the map loop never recalls a view from a place
    # with a panorama, the front end `ratslam2 experiment front-end` chose on the textured panoramic
    # rooms and aliased tune worlds 0-4: 24 columns of the upper 60 % (docs/findings.md)
    senses=SensesConfig(rows=8, cols=12, colour=True, panoramic_cols=24, panoramic_crop=(0.0, 0.6)),
    recall=WakeConfig(wake_steps=20),
    policy=StoreConfig(store_policy="on-change"),  # a new memory per cell moved
    relocalisation=ContradictionConfig(enabled=True, distance=1.5),
    experience_map=ExperienceMapConfig(enabled=True, closure_contradiction=0.7, drift_from_setup=True,
                                       solve_above=1.0),
)

#: Ours with every stored view a candidate instead of those the memory recalls (an ablation).
VIEWS = replace(OURS, experience_map=replace(OURS.experience_map, propose="views"))

#: Ours without the grid code: every stored view a candidate and nodes named by plain poses (an ablation).
POSES = replace(VIEWS, experience_map=replace(VIEWS.experience_map, place="pose"))

#: Every preset by name; ``default`` is what a bare ``ratslam2`` builds.
PRESETS: dict[str, RatSLAM2Config] = {"default": OURS, "report": REPORT, "views": VIEWS, "poses": POSES}
