"""A non-visual sense for RatSLAM 2.0: beacon ranges as a population code.

RatSLAM 2.0's memory associates places with any sensory vector (:mod:`ratslam2.model.recall`). Here
the vector is made from range-only beacon readings (:class:`ratslam2.core.interface.RangeObservation`):
each beacon has ``units`` range-tuned units with Gaussian tuning curves whose centres tile
``[0, max_range]`` evenly, of width ``w`` equal to the centres' spacing; a beacon's latest
reading (bias removed) drives its units

.. math::

    a_{b,u} = \\exp\\left(-\\tfrac12 \\left(\\frac{r_b - c_u}{w}\\right)^2\\right),

and the concatenation over beacons, scaled to unit length, is the view. Readings come one
beacon at a time, so a beacon's latest reading is held for :data:`HOLD_S` seconds; a step yields
a view only when it brought a new reading and at least :data:`MIN_BEACONS` beacons are held (else
there is no view, as a step without an image has none). Beacons take their slots in the order
they are first read (their positions are never used: this is SLAM).

:func:`range_sense` builds it for a run (a :data:`ratslam2.model.sense.SenseFactory`): the
configuration's ``senses`` section sizes the vector, ``rows`` the number of beacon slots and
``cols`` the units per beacon (``colour`` off); the robot's range sensor gives the tuning's
range and bias. :class:`ratslam2.model.range_slam.RangeRatSLAM2` is the map loop handed it.
"""

from __future__ import annotations

import numpy as np

from ratslam2.core.config import check_integer, check_positive
from ratslam2.core.interface import Step
from ratslam2.core.setup import SensorSetup
from ratslam2.model.senses import SensesConfig

__all__ = ["HOLD_S", "MIN_BEACONS", "population_code", "RangeSenses", "range_sense"]


#: How long a beacon's latest reading stays in the view (s; ours, chosen on Plaza1).
HOLD_S = 2.0
#: Beacons held for a step to have a view (ours, chosen on Plaza1).
MIN_BEACONS = 3


def population_code(ranges, held, centres, width: float) -> np.ndarray:
    """The unit-length view of ``ranges`` (B,) where ``held`` (B,) is True; zeros elsewhere.

    Returns a vector of ``B * len(centres)`` entries (beacon-major).
    """
    r = np.asarray(ranges, dtype=float)
    c = np.asarray(centres, dtype=float)
    a = np.exp(-0.5 * ((r[:, None] - c[None, :]) / width) ** 2)
    a[~np.asarray(held, dtype=bool)] = 0.0
    v = a.ravel()
    n = float(np.linalg.norm(v))
    return v / n if n > 0 else v


class RangeSenses:
    """The latest reading of each beacon and the view made from them (module docstring)."""

    def __init__(self, n_beacons: int, units: int, max_range: float, range_bias: float = 0.0) -> None:
        check_integer("RangeSenses", "n_beacons", n_beacons, minimum=1)
        check_integer("RangeSenses", "units", units, minimum=2)
        check_positive("RangeSenses", "max_range", max_range)
        self.centres = np.linspace(0.0, max_range, units)
        self.width = float(self.centres[1] - self.centres[0])
        self.bias = float(range_bias)
        self.slots: dict[int, int] = {}
        self.latest = np.zeros(n_beacons)
        self.when = np.full(n_beacons, -np.inf)
        self.size = n_beacons * units  #: length of the view
        self.columns = None  #: a range view does not roll with the heading

    def vector(self, step: Step) -> np.ndarray | None:
        """Take the step's readings; the view, or None where the step has none."""
        fresh = False
        for obs in step.ranges:
            if obs.id is None:
                continue
            slot = self.slots.get(obs.id)
            if slot is None:
                if len(self.slots) >= len(self.latest):
                    continue  # more beacons than slots: the extra ones are not sensed
                slot = self.slots[obs.id] = len(self.slots)
            self.latest[slot] = obs.range - self.bias
            self.when[slot] = step.t
            fresh = True
        held = step.t - self.when <= HOLD_S
        if not fresh or held.sum() < MIN_BEACONS:
            return None
        return population_code(self.latest, held, self.centres, self.width)


def range_sense(config: SensesConfig, setup: SensorSetup) -> RangeSenses:
    """The range sense of a run: ``config.rows`` beacon slots of ``config.cols`` units tuned over
    the range sensor's ``max_range`` (100 m without one), its bias removed."""
    if config.colour:
        raise ValueError("the range sense needs senses.colour false (rows = beacons, cols = units)")
    sensor = setup.range_sensor
    max_range = sensor.max_range if sensor is not None else 100.0
    bias = sensor.range_bias if sensor is not None else 0.0
    return RangeSenses(config.rows, config.cols, max_range, bias)
