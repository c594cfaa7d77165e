"""RatSLAM 2.0 behind the common interface: the family of its two loops.

RatSLAM 2.0 runs one of two loops, each its own estimator class with its own configuration and
run state (:mod:`ratslam2.model.loop_base` holds what they share):

- *the grid loop* (the report's system, Algorithm 2; the ``report`` preset):
  :class:`ratslam2.model.grid_loop.GridLoopSLAM`, configured by
  :class:`ratslam2.model.loop_configs.GridLoopConfig`;
- *the experience-map loop* (ours; the ``default`` preset):
  :class:`ratslam2.model.map_loop.MapLoopSLAM`, configured by
  :class:`ratslam2.model.loop_configs.MapLoopConfig`.

:class:`RatSLAM2` is the family the registry names ``ratslam2``: its presets hold both loops'
configurations, and ``RatSLAM2(config)`` builds the loop that ``config`` configures.
"""

from __future__ import annotations

from collections.abc import Mapping

from ratslam2.core.config import estimator_config
from ratslam2.model.grid_loop import GridLoopSLAM
from ratslam2.model.loop_base import LoopSLAM
from ratslam2.model.loop_configs import GridLoopConfig, MapLoopConfig, RatSLAM2Config
from ratslam2.model.map_loop import MapLoopSLAM
from ratslam2.model.presets import PRESETS
from ratslam2.model.sense import SenseFactory
from ratslam2.model.senses import camera_sense

__all__ = ["RatSLAM2"]


class RatSLAM2(LoopSLAM):
    """RatSLAM 2.0 (report section 2.7) behind :class:`ratslam2.core.interface.Estimator`.

    ``RatSLAM2(config)`` builds the loop ``config`` configures: a :class:`GridLoopSLAM` for a
    :class:`~ratslam2.model.loop_configs.GridLoopConfig`, a :class:`MapLoopSLAM` for a
    :class:`~ratslam2.model.loop_configs.MapLoopConfig` (the ``default`` preset when None);
    ``sense`` builds a run's sense (:mod:`ratslam2.model.sense`; the camera's).
    """

    config_class: type = RatSLAM2Config
    presets: Mapping[str, RatSLAM2Config] = PRESETS

    def __new__(cls, config: RatSLAM2Config | None = None, sense: SenseFactory = camera_sense):
        config = estimator_config("RatSLAM2", RatSLAM2Config, config, default=PRESETS["default"])
        if isinstance(config, GridLoopConfig):
            return GridLoopSLAM(config, sense)
        if isinstance(config, MapLoopConfig):
            return MapLoopSLAM(config, sense)
        raise ValueError(f"RatSLAM2 needs a GridLoopConfig or a MapLoopConfig, got {type(config).__name__}")
