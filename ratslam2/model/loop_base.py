"""What RatSLAM 2.0's two loops share: the estimator's frame and the result of a step.

:class:`LoopSLAM` is the base of :class:`ratslam2.model.grid_loop.GridLoopSLAM` and
:class:`ratslam2.model.map_loop.MapLoopSLAM`: the configuration, the run's parts built from the
seed and the robot's sensors (the scaffold, a sense handed in, :mod:`ratslam2.model.sense`, and
the memory, :mod:`ratslam2.model.recall`), the step's sensory vector and the common read-outs.
:class:`LoopStep` is what one step of either loop did; its :meth:`LoopStep.estimate` is the
step's :class:`ratslam2.core.interface.Estimate`.

``Estimate.info`` holds ``contradiction``, ``relocalised`` (0/1), ``reset`` (0/1),
``loop_closure`` (0/1), ``view_match`` (the best view similarity of the step), ``n_memories``
and ``stored`` (0/1); the grid loop adds ``familiarity``, ``entropy`` (nats, summed over
modules) and ``certainty``, the map loop ``candidates`` (places held against the belief).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ratslam2.core.config import estimator_config
from ratslam2.core.interface import Estimate, NotResetError, Pose2, Sensor, Step
from ratslam2.core.setup import SensorSetup
from ratslam2.model.grid_frame import GridFrame
from ratslam2.model.loop_configs import RatSLAM2Config
from ratslam2.model.recall import Recall, scaffold_for
from ratslam2.model.sense import Sense, SenseFactory
from ratslam2.model.senses import camera_sense

__all__ = ["LoopSLAM", "LoopStep"]


@dataclass(frozen=True)
class LoopStep:
    """What one step of either loop did: the estimate and its ``info``."""

    pose: Pose2  #: the estimate
    cov: np.ndarray  #: its covariance (m^2, rad^2)
    n_memories: int  #: views stored since reset
    stored: float = 0.0  #: 1 when the step's view was stored
    reset: float = 0.0  #: 1 when the belief was put at another place
    relocalised: float = 0.0  #: 1 when that reset was a detected kidnap
    contradiction: float = 0.0  #: how far a recognised place is from the belief (thresholds)
    loop_closure: float = 0.0  #: 1 when a loop was closed
    view_match: float = 0.0  #: the best view similarity of the step
    extra: Mapping[str, float] = field(default_factory=dict)  #: the loop's own read-outs

    def estimate(self) -> Estimate:
        """The :class:`ratslam2.core.interface.Estimate` of the step."""
        info = {"loop_closure": self.loop_closure, "reset": self.reset, "view_match": self.view_match,
                "contradiction": self.contradiction, "relocalised": self.relocalised,
                "n_memories": float(self.n_memories), "stored": self.stored, **self.extra}
        return Estimate(self.pose, self.cov, info)


class LoopSLAM:
    """What RatSLAM 2.0's loops share behind :class:`ratslam2.core.interface.Estimator`.

    A subclass sets ``config_class`` and ``presets`` and implements :meth:`reset` and
    :meth:`advance`. ``sense`` builds a run's sense from the ``senses`` section and the robot's
    sensors (:mod:`ratslam2.model.sense`; the camera's by default).
    """

    config_class: type = RatSLAM2Config
    name = "ratslam2"
    uses = frozenset({Sensor.ODOMETRY, Sensor.CAMERA})
    presets: Mapping[str, RatSLAM2Config] = {}

    def __init__(self, config: RatSLAM2Config | None = None, sense: SenseFactory = camera_sense) -> None:
        self.config = estimator_config(type(self).__name__, self.config_class, config,
                                       default=self.presets["default"])
        self._sense_factory = sense
        self._run = None

    def _require(self, method: str):
        if self._run is None:
            raise NotResetError(type(self).__name__, method)
        return self._run

    def _parts(self, seed, setup: SensorSetup, frame_of, place: str | None = None
               ) -> tuple[GridFrame, Sense | None, Recall | None]:
        """The run's grid frame (``frame_of(modules)``), sense and recall, from the scaffold
        drawn from ``seed``."""
        cfg = self.config
        ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        scaffold = scaffold_for(cfg.scaffold, ss)
        frame = frame_of(scaffold.modules)
        sense = self._sense_factory(cfg.senses, setup)
        recall = None if sense is None else Recall(scaffold, frame, cfg.memory, sense.size, cfg.policy.store,
                                                   place)
        return frame, sense, recall

    @staticmethod
    def _view(run, step: Step) -> np.ndarray | None:
        """The step's sensory vector (it joins the running mean view), or None without a view."""
        if run.sense is None:
            return None
        v = run.sense.vector(step)
        return None if v is None else run.recall.see(v)

    def step(self, step: Step) -> Estimate:
        return self.advance(step).estimate()

    def advance(self, step: Step) -> LoopStep:
        """One step of the loop (the subclass's)."""
        raise NotImplementedError

    def reset(self, initial_pose: Pose2, seed, setup: SensorSetup) -> None:
        raise NotImplementedError

    @property
    def state(self):
        """The run's state (:class:`ratslam2.model.grid_loop.GridLoopState` or
        :class:`ratslam2.model.map_loop.MapLoopState`), for read-outs and tests."""
        return self._require("state")

    @property
    def n_relocalisations(self) -> int:
        """Relocalisations (detected kidnaps) since :meth:`reset`."""
        return self._require("n_relocalisations").n_relocalisations

    @property
    def n_memories(self) -> int:
        """Views stored in the memory since :meth:`reset`."""
        run = self._require("n_memories")
        return 0 if run.recall is None else run.recall.n_memories
