"""The grid loop: the report's RatSLAM 2.0 (Algorithm 2), one estimator with its own state.

One step, in the order data flows:

1. **Predict** (:class:`ratslam2.model.grid_belief.GridBelief`): shift every grid module by the
   odometry, rotated into the world with the heading believed before the step (section 2.4,
   Algorithm 6, errata 5-6), and smooth (section 2.5); its certainty (eq. 10).
2. **Recall** (:mod:`ratslam2.model.recall`): the view's sensory vector (the sense handed in,
   :mod:`ratslam2.model.sense`), the grid state and place the memory recalls for it
   (Algorithm 3), and how familiar the view is. A place stored only in the robot's wake is no
   evidence (:class:`ratslam2.model.recall.WakeLabels`).
3. **Update**: Algorithm 2's merge and store as this project reads them (erratum 9), below,
   with the kidnap detector of :mod:`ratslam2.model.kidnap_streak` when relocalisation is on.
4. **Decode** (:class:`ratslam2.model.grid_belief.GridBelief`): the full-range
   Chinese-remainder marginal per axis (erratum 7) and its local circular mean (erratum 6).

The update, after the prediction ``g'`` and, for a view, the recall ``g_bar``:

- ``store_policy = "always"``: if the certainty of ``g'`` (eq. 10) is at least ``p_threshold``,
  the belief is corrected by the senses, ``g = merge(g', g_bar)``, and ``(g, s)`` is stored
  (lines 14-16). Otherwise (lines 18-19, literally) ``g = merge(g', g_prev)`` with the belief
  of the previous step, and the recalled ``g_bar`` is stored with ``s`` (the uncertain belief is
  not trusted to label the view).
- ``store_policy = "on-change"``: the belief is corrected by the senses every step (taken
  literally, lines 22-26 would never move it when one step's motion is below the limits), and
  the merged belief is stored only when its decode has moved by more than ``limits`` cells on
  some axis since the last store.

With an empty memory nothing is merged. The merge is Algorithm 8 (:func:`merge_beliefs`).

With ``relocalisation.enabled`` (ours), a familiar view (familiarity >= ``familiarity``) whose
place lies inside the arena and contradicts the belief supports the
:class:`ratslam2.model.kidnap_streak.KidnapDetector`; one that agrees drops its candidate. Once the
streak is long enough the belief is put at the candidate place and the view stored there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ratslam2.core.interface import Pose2, Sensor, Step
from ratslam2.core.readouts import GridBelief2D
from ratslam2.core.setup import SensorSetup
from ratslam2.model.grid_belief import GridBelief, entropy
from ratslam2.model.kidnap_streak import KidnapDetector
from ratslam2.model.loop_base import LoopSLAM, LoopStep
from ratslam2.model.loop_configs import GridLoopConfig
from ratslam2.model.presets import REPORT
from ratslam2.model.recall import Recall, WakeLabels
from ratslam2.model.sense import Sense

__all__ = ["GridLoopSLAM", "GridLoopState", "merge_beliefs"]


@dataclass
class GridLoopState:
    """One grid-loop run's parts and step-to-step variables (made by :meth:`GridLoopSLAM.reset`)."""

    belief: GridBelief  #: the grid's frame, smoothers and decode
    recall: Recall | None  #: the memory (None without a sense)
    sense: Sense | None  #: where the views come from (None: the robot has no such sensor)
    detector: KidnapDetector
    wake: WakeLabels | None  #: the stored views' labels, with ``recall.wake_steps``
    bounds: tuple  #: the arena (m)
    states: list  #: the module states of the belief
    pose: Pose2  #: the decoded pose
    t: int = 0  #: steps taken
    last_store: np.ndarray | None = None  #: the decoded cells at the last "on-change" store
    n_relocalisations: int = 0


class GridUpdate(NamedTuple):
    """What the update after the prediction did."""

    states: list  #: the belief's module states after it
    stored: float  #: 1 when the view was stored
    decoded: tuple | None  #: ``(states, cells, var)`` when the final belief was decoded, else None
    relocalised: float  #: 1 when the kidnap detector relocalised
    contradiction: float  #: of the recalled place (thresholds)


def merge_beliefs(predicted: list[np.ndarray], recalled: list[np.ndarray], method: str) -> list[np.ndarray]:
    """Algorithm 8, module by module, each result normalised to sum to one.

    ``recalled`` module states are first normalised (additive) or divided by their peak
    (multiplicative) so the two beliefs weigh alike: additive gives ``(g' + g_bar) / 2``,
    multiplicative ``g' * g_bar``. A module whose result has no mass (or no recalled mass to
    use) keeps the predicted state. Why the plain product can move a module back by a cell is
    in ``docs/findings.md``.
    """
    out = []
    for p, r in zip(predicted, recalled):
        r = np.maximum(np.asarray(r, dtype=float), 0.0)
        if method == "additive":
            total = r.sum()
            m = 0.5 * p + (0.5 * r / total if total > 0 else 0.0)
        else:
            peak = r.max()
            m = p * (r / peak if peak > 0 else 0.0)
        mass = m.sum()
        out.append(m / mass if mass > 0 and math.isfinite(mass) else p)
    return out


class GridLoopSLAM(LoopSLAM):
    """The report's grid loop (module docstring); :class:`ratslam2.model.slam.RatSLAM2` builds it
    for a :class:`~ratslam2.model.loop_configs.GridLoopConfig`."""

    config_class = GridLoopConfig
    uses = frozenset({Sensor.ODOMETRY, Sensor.CAMERA})
    presets = {"default": REPORT}

    def reset(self, initial_pose: Pose2, seed, setup: SensorSetup) -> None:
        cfg = self.config
        belief, sense, recall = self._parts(
            seed, setup, lambda modules: GridBelief(modules, setup.bounds, cfg.belief, cfg.attractor),
            place=cfg.recall.place)
        wake = WakeLabels(cfg.recall.wake_tolerance) if cfg.recall.wake_steps else None
        self._run = GridLoopState(
            belief=belief, recall=recall, sense=sense, detector=KidnapDetector(cfg.relocalisation),
            wake=wake, bounds=tuple(setup.bounds), states=belief.place(belief.cells(initial_pose.as_array())),
            pose=initial_pose)

    def advance(self, step: Step) -> LoopStep:
        run: GridLoopState = self._require("step")
        cfg = self.config
        odo = step.odometry
        previous = run.states
        predicted = run.belief.predict(previous, odo, run.pose.theta)
        certainty = run.belief.certainty(predicted, cfg.policy.certainty_k)

        s = self._view(run, step)
        recollection, familiarity = None, 0.0
        if s is not None and run.recall.learner.n_stored > 0:
            recollection = run.recall.recall(s)
            familiarity = recollection.familiarity
            wake = cfg.recall.wake_steps
            if wake and run.wake.in_wake(recollection.place, run.belief.wrapped, run.t, wake):
                recollection = None  # the robot's own wake: no evidence

        done = _update(cfg, run, predicted, previous, recollection, s, odo, certainty)
        states = run.states = done.states
        run.t += 1
        if done.decoded is not None and done.decoded[0] is states:
            cells, var = done.decoded[1], done.decoded[2]  # decode once a step
        else:
            cells, var = run.belief.decode(states)
        pose = run.belief.pose(cells)
        run.pose = Pose2(pose[0], pose[1], pose[2])
        return LoopStep(
            run.pose, np.diag(var / run.belief.scale ** 2), run.recall.n_memories if run.recall else 0,
            stored=done.stored, reset=done.relocalised, relocalised=done.relocalised,
            contradiction=done.contradiction,
            extra={"familiarity": familiarity, "entropy": entropy(states), "certainty": certainty})

    # -- read-outs for plots and tests -----------------------------------------------------------
    def module_states(self) -> list[np.ndarray]:
        """Copies of the current module states, each (lambda_x, lambda_y, lambda_theta)."""
        return [s.copy() for s in self._require("module_states").states]

    def belief_xy(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The x-y belief over the coded range: :meth:`ratslam2.model.grid_frame.GridFrame.belief_xy`."""
        run = self._require("belief_xy")
        return run.belief.belief_xy(run.states)

    def belief(self) -> GridBelief2D:
        """:meth:`belief_xy` as a :class:`ratslam2.core.readouts.GridBelief2D` (cells centred on
        its cell centres, density in 1/m²)."""
        run = self._require("belief")
        xs, ys, p = run.belief.belief_xy(run.states)
        x_edges = _edges(xs, 1.0 / run.belief.scale[0])
        y_edges = _edges(ys, 1.0 / run.belief.scale[1])
        return GridBelief2D(x_edges, y_edges, p.T / np.outer(np.diff(y_edges), np.diff(x_edges)))


def _edges(centres: np.ndarray, width: float) -> np.ndarray:
    """Edges of equal cells of ``width`` centred on ``centres``."""
    return np.append(centres - 0.5 * width, centres[-1] + 0.5 * width)


def _store(run: GridLoopState, states: list[np.ndarray], s: np.ndarray) -> None:
    """Store the view ``s`` with the belief ``states`` (Algorithm 5), and its label for the wake."""
    run.recall.store(states, s)
    if run.wake is not None:
        run.wake.add(run.belief.label(states), run.t)


def _moved_since_store(run: GridLoopState, cells: np.ndarray, limits) -> bool:
    """Whether ``cells`` is farther than ``limits`` (cells per axis) from the last store."""
    return run.last_store is None or bool(np.any(
        np.abs(run.belief.wrapped(cells, run.last_store)) > np.asarray(limits)))


def _update(config: GridLoopConfig, run: GridLoopState, predicted, previous, recollection, s, odometry,
            certainty: float) -> GridUpdate:
    """The update after the prediction ``predicted`` (``g'``) of the belief ``previous``:
    ``recollection`` is what the view ``s`` recalls (None: no view, an empty memory, or the
    robot's wake) and ``certainty`` eq. 10 of ``predicted`` (module docstring)."""
    rc, pc, b = config.relocalisation, config.policy, run.belief
    detector = run.detector
    detector.move(odometry)
    states, stored, decoded, relocalised, contradiction = predicted, 0.0, None, 0.0, 0.0
    supported = False
    if recollection is not None:
        # the belief after the shift: the previous decoded pose moved by the odometry
        expected = b.cells(run.pose.compose(odometry).as_array())
        contradiction = rc.contradiction(b.wrapped(recollection.place, expected) / b.scale)
        here = b.pose(recollection.place)
        x0, y0, x1, y1 = run.bounds
        inside = x0 <= here[0] <= x1 and y0 <= here[1] <= y1  # the margin holds no real place
        if rc.enabled and recollection.familiarity >= rc.familiarity and inside:
            if contradiction > 1.0:
                supported = detector.support(here)
            else:  # a familiar view confirms the belief: no kidnap
                detector.clear()
    if supported:  # relocalise at the candidate and label the view there
        place = b.cells(detector.candidate)
        states = b.place(place)
        relocalised = 1.0
        run.n_relocalisations += 1
        detector.clear()
        if s is not None:
            _store(run, states, s)
            stored = 1.0
            run.last_store = place
        return GridUpdate(states, stored, decoded, relocalised, contradiction)
    if s is None:
        return GridUpdate(states, stored, decoded, relocalised, contradiction)
    may_store = not detector.pending  # a suspected kidnap: do not label views with the belief
    recalled = None if recollection is None else recollection.states
    if pc.store_policy == "always":
        if certainty >= pc.p_threshold:
            if recalled is not None:
                states = merge_beliefs(predicted, recalled, pc.merge)
            if may_store:
                _store(run, states, s)
                stored = 1.0
        else:  # lines 18-19 of Algorithm 2, literally
            states = merge_beliefs(predicted, previous, pc.merge)
            if may_store and recalled is not None:
                _store(run, recalled, s)
                stored = 1.0
    else:
        states = merge_beliefs(predicted, recalled, pc.merge) if recalled is not None else predicted
        now, var = b.decode(states)
        decoded = (states, now, var)
        if may_store and _moved_since_store(run, now, pc.limits):
            _store(run, states, s)
            stored = 1.0
            run.last_store = now
    return GridUpdate(states, stored, decoded, relocalised, contradiction)
