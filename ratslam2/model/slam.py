"""The RatSLAM 2.0 estimator: the report's main loop (Algorithm 2) behind the common interface.

Two loops, chosen by ``experience_map.enabled``:

*The grid loop* (the report's system, the ``report`` preset), one step in the order data flows:

1. **Predict** (:mod:`ratslam2.model.belief`): shift every grid module by the odometry, rotated into
   the world with the heading believed before the step (section 2.4, Algorithm 6, errata 5-6),
   and smooth (section 2.5); its certainty (eq. 10).
2. **Recall** (:mod:`ratslam2.model.recall`): the view's sensory vector, the grid state and place the
   memory recalls for it (Algorithm 3), and how familiar the view is. A place stored only in the
   robot's wake is no evidence.
3. **Update**: Algorithm 2's merge and store as this project reads it (:mod:`ratslam2.model.policy`,
   erratum 9), with the kidnap detector of :mod:`ratslam2.model.relocalise` when relocalisation is on.
4. **Decode** (:mod:`ratslam2.model.belief`): the full-range Chinese-remainder marginal per axis
   (erratum 7) and its local circular mean (erratum 6).

*The experience-map loop* (ours, the ``default`` preset; :mod:`ratslam2.model.map_loop`): the map pose
moves by the odometry and the grid's position with it; a view is compared with the nodes the
drift model allows near the belief (a loop closure when one matches); only when none does, the
memory recalls where the view was stored and proposes a far place as a candidate, and the robot
relocalises when one candidate explains a sequence of views and the belief does not
(:mod:`ratslam2.model.hypotheses`). With a panoramic camera (:func:`ratslam2.core.panorama.is_panoramic`)
the map compares views at their best circular column shift (a change of heading rolls the
columns); the memory's recall is unchanged. The estimate is the map pose (:mod:`ratslam2.model.tracking`), its
covariance the drift accumulated since the last closure.

``Estimate.info`` holds ``contradiction``, ``relocalised`` (0/1), ``reset`` (0/1),
``loop_closure`` (0/1), ``view_match`` (the best view similarity of the step), ``n_memories``
and ``stored`` (0/1); the grid loop adds ``familiarity``, ``entropy`` (nats, summed over modules)
and ``certainty``, the map loop ``candidates`` (places held against the belief).

Configuration: :class:`ratslam2.model.slam_config.RatSLAM2Config`; presets: :mod:`ratslam2.model.presets`.
"""

from __future__ import annotations

import numpy as np

from ratslam2.core.config import estimator_config
from ratslam2.core.experience_map import ExperienceMap
from ratslam2.core.interface import (
    Estimate,
    NotResetError,
    Pose2,
    Sensor,
    Step,
)
from ratslam2.core.panorama import is_panoramic
from ratslam2.core.readouts import GaussianBelief, GridBelief2D
from ratslam2.core.setup import SensorSetup
from ratslam2.model.belief import GridBelief, entropy
from ratslam2.model.hypotheses import Hypotheses
from ratslam2.model.map_loop import map_update
from ratslam2.model.policy import grid_update
from ratslam2.model.presets import PRESETS
from ratslam2.model.recall import Recall, in_wake, scaffold_for
from ratslam2.model.relocalise import KidnapDetector
from ratslam2.model.run_state import RunState
from ratslam2.model.slam_config import RatSLAM2Config
from ratslam2.model.tracking import MapTracker

__all__ = ["RatSLAM2", "RatSLAM2Config"]


class RatSLAM2:
    """RatSLAM 2.0 (report section 2.7) behind :class:`ratslam2.core.interface.Estimator`.

    Construct with a :class:`RatSLAM2Config` (or a preset from :attr:`presets`; the ``default``
    preset when None); every run's state is made by :meth:`reset`.
    """

    config_class = RatSLAM2Config
    name = "ratslam2"
    uses = frozenset({Sensor.ODOMETRY, Sensor.CAMERA})
    presets: dict[str, RatSLAM2Config] = PRESETS

    def __init__(self, config: RatSLAM2Config | None = None) -> None:
        self.config = config = estimator_config("RatSLAM2", RatSLAM2Config, config,
                                                default=self.presets["default"])
        self._run: RunState | None = None

    def reset(self, initial_pose: Pose2, seed, setup: SensorSetup) -> None:
        cfg = self.config
        ss = seed if isinstance(seed, np.random.SeedSequence) else np.random.SeedSequence(seed)
        scaffold = scaffold_for(cfg.scaffold, ss)
        belief = GridBelief(scaffold.modules, setup.bounds, cfg.belief, cfg.attractor)
        recall = self._make_recall(scaffold, belief, setup)
        mc = cfg.experience_map
        tracker = None
        if mc.enabled or cfg.recall.wake_steps:  # the wake test needs the nodes
            columns = cfg.senses.cols if is_panoramic(setup.camera) else None  # views roll with heading
            map_ = ExperienceMap(mc.graph(), cfg.senses.size, keep_views=mc.enabled, columns=columns)
            noise = setup.odometry_noise if mc.drift_from_setup else None
            tracker = MapTracker(map_, initial_pose.as_array(), noise=noise)
        start = belief.cells(initial_pose.as_array())
        self._run = RunState(
            belief=belief, recall=recall, detector=KidnapDetector(cfg.relocalisation), tracker=tracker,
            bounds=tuple(setup.bounds), states=None if mc.enabled else belief.place(start),
            pose=initial_pose, cells=start if mc.enabled else None,
            hypotheses=Hypotheses(cfg.hypotheses, mc.view_match) if mc.enabled else None,
        )

    # -- where the sensory vector comes from (a subclass may give another sense) ----------------
    def _make_recall(self, scaffold, belief: GridBelief, setup: SensorSetup) -> Recall | None:
        """The run's senses-to-memory pathway: the camera's, or None without a camera."""
        if setup.camera is None:
            return None
        return Recall(self.config, scaffold, belief, (setup.camera.height, setup.camera.width))

    def _sensory_vector(self, run: RunState, step: Step) -> np.ndarray | None:
        """The step's sensory vector (it joins the running mean view), or None without a view."""
        if step.image is None or run.recall is None:
            return None
        return run.recall.see(step.image)

    def _state(self, method: str = "step") -> RunState:
        if self._run is None:
            raise NotResetError(type(self).__name__, method)
        return self._run

    def step(self, step: Step) -> Estimate:
        run = self._state()
        if self.config.experience_map.enabled:
            return self._map_step(run, step)
        return self._grid_step(run, step)

    def _map_step(self, run: RunState, step: Step) -> Estimate:
        """One step with the experience map (:mod:`ratslam2.model.map_loop`)."""
        cfg = self.config
        odo = step.odometry
        o = odo.as_array()
        run.tracker.propagate(o, cfg.experience_map)
        run.tracker.advance(o)
        run.cells = run.shift_cells(run.cells, o)
        s = self._sensory_vector(run, step)
        done = map_update(cfg, run, s, odo)
        run.t += 1
        m = run.tracker.pose()
        run.pose = Pose2(m[0], m[1], m[2])
        info = {
            "loop_closure": done.closure,
            "reset": done.reset,
            "view_match": done.view_match,
            "contradiction": done.contradiction,
            "relocalised": done.relocalised,
            "candidates": float(len(run.hypotheses.candidates)),
            "n_memories": float(run.n_memories),
            "stored": done.stored,
        }
        return Estimate(run.pose, run.tracker.cov.copy(), info)

    def _grid_step(self, run: RunState, step: Step) -> Estimate:
        """One step of the report's grid loop (:mod:`ratslam2.model.policy`)."""
        cfg = self.config
        odo = step.odometry
        if run.tracker is not None:
            run.tracker.advance(odo.as_array())
        previous = run.states
        predicted = run.belief.predict(previous, odo, run.pose.theta)
        certainty = run.belief.certainty(predicted, cfg.policy.certainty_k)

        s = self._sensory_vector(run, step)
        recollection, familiarity = None, 0.0
        if s is not None and run.recall.learner.n_stored > 0:
            recollection = run.recall.recall(s)
            familiarity = recollection.familiarity
            wake = cfg.recall.wake_steps
            if wake and in_wake(run.tracker.map, run.belief, recollection.place, run.t, wake):
                recollection = None  # the robot's own wake: no evidence

        states, stored, decoded, relocalised, contradiction = grid_update(
            cfg, run, predicted, previous, recollection, s, odo, certainty)
        run.states = states
        run.t += 1
        if decoded is not None and decoded[0] is states:
            cells, var = decoded[1], decoded[2]  # decode once a step
        else:
            cells, var = run.belief.decode(states)
        pose = run.belief.pose(cells)
        run.pose = Pose2(pose[0], pose[1], pose[2])
        cov = np.diag(var / run.belief.scale ** 2)
        info = {
            "loop_closure": 0.0,
            "reset": relocalised,
            "view_match": 0.0,
            "familiarity": familiarity,
            "contradiction": contradiction,
            "relocalised": relocalised,
            "n_memories": float(run.n_memories),
            "entropy": entropy(states),
            "certainty": certainty,
            "stored": stored,
        }
        return Estimate(run.pose, cov, info)

    # -- read-outs for plots and tests -----------------------------------------------------------
    def module_states(self) -> list[np.ndarray]:
        """Copies of the current module states, each (lambda_x, lambda_y, lambda_theta)."""
        return [s.copy() for s in self._state("module_states").grid_states()]

    def belief_xy(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The x-y belief over the coded range: :meth:`ratslam2.model.belief.GridBelief.belief_xy`."""
        run = self._state("belief_xy")
        return run.belief.belief_xy(run.grid_states())

    def belief(self) -> GridBelief2D | GaussianBelief:
        """The belief over position. The grid loop: :meth:`belief_xy` as a
        :class:`ratslam2.core.readouts.GridBelief2D` (cells centred on its cell centres, density in
        1/m²). With the experience map: the map pose and the covariance of the drift since the
        last closure, a :class:`ratslam2.core.readouts.GaussianBelief` (the grid is a point there)."""
        run = self._state("belief")
        if run.cells is not None:
            m = run.tracker.pose()
            return GaussianBelief(m[:2], run.tracker.cov[:2, :2].copy())
        xs, ys, p = run.belief.belief_xy(run.states)
        x_edges = _edges(xs, 1.0 / run.belief.scale[0])
        y_edges = _edges(ys, 1.0 / run.belief.scale[1])
        return GridBelief2D(x_edges, y_edges, p.T / np.outer(np.diff(y_edges), np.diff(x_edges)))

    @property
    def n_relocalisations(self) -> int:
        """Relocalisations (detected kidnaps) since :meth:`reset`."""
        return self._state("n_relocalisations").n_relocalisations


def _edges(centres: np.ndarray, width: float) -> np.ndarray:
    """Edges of equal cells of ``width`` centred on ``centres``."""
    return np.append(centres - 0.5 * width, centres[-1] + 0.5 * width)
