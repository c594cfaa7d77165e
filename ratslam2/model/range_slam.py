"""RatSLAM 2.0 sensing beacon ranges: the map loop handed the range sense.

:class:`RangeRatSLAM2` is :class:`ratslam2.model.map_loop.MapLoopSLAM` whose views come from
:func:`ratslam2.model.range_sense.range_sense` instead of the camera (the registry's
``ratslam2-ranges``).
"""

from __future__ import annotations

from dataclasses import replace

from ratslam2.core.interface import Sensor
from ratslam2.model.loop_configs import MapLoopConfig
from ratslam2.model.map_loop import MapLoopSLAM
from ratslam2.model.presets import OURS
from ratslam2.model.range_sense import range_sense
from ratslam2.model.senses import SensesConfig

__all__ = ["RangeRatSLAM2", "RANGES"]

#: The range sense's shipped configuration: ours with four beacon slots of 64 units each (1.6 m
#: apart over the Plaza sensor's 100 m) and relocalisation off (no kidnaps in a robot log; with
#: it on, Plaza1's ATE was worse); chosen on Plaza1 (docs/findings.md).
RANGES = replace(OURS, senses=SensesConfig(rows=4, cols=64, colour=False),
                 relocalisation=replace(OURS.relocalisation, enabled=False))


class RangeRatSLAM2(MapLoopSLAM):
    """RatSLAM 2.0 with beacon ranges as its sense (a population code per beacon) instead of a camera."""

    name = "ratslam2-ranges"
    uses = frozenset({Sensor.ODOMETRY, Sensor.RANGES})
    presets = {"default": RANGES}

    def __init__(self, config: MapLoopConfig | None = None) -> None:
        super().__init__(config, sense=range_sense)
