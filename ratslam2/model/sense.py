"""A sense of RatSLAM 2.0: the part that turns a step's readings into a sensory vector.

The memory associates places with any sensory vector (:mod:`ratslam2.model.recall`); where the
vector comes from is a part handed to a loop. A :class:`Sense` is built for a run from the
configuration's ``senses`` section and the robot's :class:`ratslam2.core.setup.SensorSetup` by a
:data:`SenseFactory` (None: the robot has no such sensor, and the loop sees no views):

- :func:`ratslam2.model.senses.camera_sense`: the camera's image, grey or colour,
  area-downsampled and normalised; with a panoramic camera its views roll by column with the
  heading (:func:`ratslam2.core.panorama.is_panoramic`);
- :func:`ratslam2.model.range_sense.range_sense`: beacon ranges as a population code.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol, runtime_checkable

import numpy as np

from ratslam2.core.interface import Step
from ratslam2.core.setup import SensorSetup

__all__ = ["Sense", "SenseFactory"]


@runtime_checkable
class Sense(Protocol):
    """What a loop asks of a sense."""

    #: length of the sensory vector
    size: int
    #: the image columns a view is made of where a change of heading rolls them (a panoramic
    #: camera), else None
    columns: int | None

    def vector(self, step: Step) -> np.ndarray | None:
        """The step's sensory vector (``size``,), or None where the step brings no view."""


#: Builds a run's sense from the ``senses`` section and the robot's sensors (None: no sensor).
SenseFactory = Callable[[object, SensorSetup], "Sense | None"]
