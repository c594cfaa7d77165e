"""The experience-map loop (ours; the ``default`` preset): recognise, close the loop, relocalise
between competing hypotheses, store. One estimator with its own state.

Every stored view is a node of a pose graph (:mod:`ratslam2.core.experience_map`), linked to the previous
node by the odometry between them; the estimate is the current node's pose composed with the
odometry since (:class:`ratslam2.model.map_tracker.MapTracker`, part of the loop's state). The
grid modules path-integrate the same odometry; with the map their belief is never spread (no
smoothing acts on a point), so the loop keeps it as its position in cells
(:attr:`MapLoopState.cells`, the labels' frame, :class:`ratslam2.model.grid_frame.GridFrame`)
and forms the module states only where they are used: to label a stored view, and for
read-outs. With a panoramic camera the map compares views at their best circular column shift
(a change of heading rolls the columns) and so recognises a place at any heading: the drift
gate looks at the nodes' positions only (the position block of the covariance), there is no
heading window, and a recognised node implies the robot at its place with the node's heading
turned by that shift, which the gate then tests whole, and which a loop closure's link and a
candidate place take; the memory's recall is unchanged. The estimate is the map pose, its
covariance the drift accumulated since the last closure. One step:

*Recognition near the belief.* The nodes made before the robot's wake that the drift model
allows (squared Mahalanobis distance ``nu^T (P + P_node + R)^-1 nu <= gate`` of the node's pose
from the map pose, with the covariance ``P`` since the last closure, the node's own and the
recognition noise ``R``) and whose heading is within ``hypotheses.heading`` are compared with the
view; the best, if its similarity reaches ``view_match``, is recognised and confirms the belief.
Unless it is the current node and within ``closure_contradiction`` (in units of the
relocalisation thresholds), it is a *loop closure*, made at the peak of the view match (the step
after it, as of the peak). If such nodes exist and none reaches ``hypotheses.miss_below``, the
belief is contradicted.

*Recall, only when the belief explains nothing.* The hippocampal-sensory memory recalls a grid
code for the view (Algorithm 3); the ``proposals`` nodes whose labels it supports most
(:meth:`ratslam2.core.experience_map.ExperienceMap.recalled_nodes`) are compared with it, and the best, if
it matches, is a candidate place (:mod:`ratslam2.model.kidnap_hypotheses`): local recognition found no match
among the nodes the gate *and* the heading window allow, so a recalled node inside the gate but
beyond the heading window (a belief whose heading is uncertain) is a candidate too. Every
candidate is tested on the view; the robot relocalises (a kidnap detected) only when one
candidate explains a sequence of views and the odometry between them and the belief does not.

*Storing.* A view that recognises no node is stored as a new node when the grid position has
moved ``policy.limits`` cells since the last store, never while the belief is in doubt.

*Plain poses* (``experience_map.place = "pose"``, the ablation of the grid code): a node is named
by its map pose, not by a grid label. Nothing is stored in the memory, the candidates come from
every stored view (``propose = "views"``), and the position the store limits are measured on is
the map pose in the grid's cells, not the grid's own position re-anchored to a node's label
after a closure or a relocalisation.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ratslam2.core.angles import wrap_angle
from ratslam2.core.experience_map import ExperienceMap
from ratslam2.core.interface import Pose2, Sensor, Step
from ratslam2.core.readouts import GaussianBelief
from ratslam2.core.se2 import between
from ratslam2.core.setup import SensorSetup
from ratslam2.model.grid_frame import GridFrame
from ratslam2.model.kidnap_hypotheses import Hypotheses, near_nodes
from ratslam2.model.loop_base import LoopSLAM, LoopStep
from ratslam2.model.loop_configs import MapLoopConfig
from ratslam2.model.map_tracker import MapTracker, squared_mahalanobis, squared_mahalanobis_xy
from ratslam2.model.presets import OURS
from ratslam2.model.recall import Recall
from ratslam2.model.sense import Sense

__all__ = ["MapLoopSLAM", "MapLoopState", "PendingClosure", "map_update"]


@dataclass(frozen=True)
class PendingClosure:
    """A loop closure waiting for the peak of its view match."""

    node: int  #: the recognised node
    match: float  #: its view similarity when recognised
    delta: np.ndarray  #: the odometry since the current node then (its frame)
    path: float  #: metres of it
    turn: float  #: radians of it
    var: np.ndarray  #: its variances (m^2, rad^2; :attr:`ratslam2.model.map_tracker.MapTracker.var`)
    facing: float = 0.0  #: the robot's heading relative to the node's then (rad; a panorama's view turn)


@dataclass
class MapLoopState:
    """One map-loop run's parts and step-to-step variables (made by :meth:`MapLoopSLAM.reset`)."""

    frame: GridFrame  #: metres <-> cells of the grid
    recall: Recall | None  #: the memory (None without a sense)
    sense: Sense | None  #: where the views come from (None: the robot has no such sensor)
    tracker: MapTracker  #: the experience map and the robot's place on it
    hypotheses: Hypotheses  #: the competing places
    #: the grid's position (continuous cells per axis, the labels' frame), the point its module
    #: states would concentrate on; with ``experience_map.place = "pose"``, after each step, the
    #: map pose in those cells
    cells: np.ndarray
    pose: Pose2  #: the map pose
    t: int = 0  #: steps taken
    last_store: np.ndarray | None = None  #: the grid's position at the last store
    pending: PendingClosure | None = None
    n_relocalisations: int = 0
    #: the number of nodes (a prefix of the map) whose label cells are known, and those cells
    #: (sorted flat indices into the grid code; :func:`_label_cells`)
    label_cells: tuple[int, np.ndarray] = (0, np.empty(0, dtype=np.int64))
    #: each of those nodes' label cell in each module, ``(k, M)`` flat indices into the grid code
    #: (:meth:`ratslam2.core.experience_map.ExperienceMap.label_rows`)
    label_rows: np.ndarray | None = None


class _Done:
    """What one step of the loop did."""

    __slots__ = ("closure", "reset", "relocalised", "contradiction", "view_match", "stored")

    def __init__(self) -> None:
        self.closure = self.reset = self.relocalised = self.contradiction = 0.0
        self.view_match = self.stored = 0.0


class MapLoopSLAM(LoopSLAM):
    """The experience-map loop (module docstring); :class:`ratslam2.model.slam.RatSLAM2` builds it
    for a :class:`~ratslam2.model.loop_configs.MapLoopConfig`."""

    config_class = MapLoopConfig
    uses = frozenset({Sensor.ODOMETRY, Sensor.CAMERA})
    presets = {"default": OURS}

    def reset(self, initial_pose: Pose2, seed, setup: SensorSetup) -> None:
        cfg = self.config
        mc = cfg.experience_map
        frame, sense, recall = self._parts(seed, setup, lambda modules: GridFrame(modules, setup.bounds, cfg.belief))
        columns = None if sense is None else sense.columns  # views that roll with the heading
        map_ = ExperienceMap(mc.graph(), cfg.senses.size if sense is None else sense.size, keep_views=True,
                             columns=columns)
        noise = setup.odometry_noise if mc.drift_from_setup else None
        self._run = MapLoopState(
            frame=frame, recall=recall, sense=sense,
            tracker=MapTracker(map_, initial_pose.as_array(), noise=noise),
            hypotheses=Hypotheses(cfg.hypotheses, mc.view_match),
            cells=frame.cells(initial_pose.as_array()), pose=initial_pose)

    def advance(self, step: Step) -> LoopStep:
        run: MapLoopState = self._require("step")
        odo = step.odometry
        o = odo.as_array()
        run.tracker.propagate(o, self.config.experience_map)
        run.tracker.advance(o)
        run.cells = run.frame.shift_cells(run.cells, o)
        done = map_update(self.config, run, self._view(run, step), odo)
        run.tracker.record()  # what this step's estimate is composed from, for final_trajectory()
        run.t += 1
        m = run.tracker.pose()
        run.pose = Pose2(m[0], m[1], m[2])
        return LoopStep(
            run.pose, run.tracker.cov.copy(), run.recall.n_memories if run.recall else 0,
            stored=done.stored, reset=done.reset, relocalised=done.relocalised,
            contradiction=done.contradiction, loop_closure=done.closure, view_match=done.view_match,
            extra={"candidates": float(len(run.hypotheses.candidates))})

    # -- read-outs for plots and tests -----------------------------------------------------------
    @property
    def map(self) -> ExperienceMap:
        """The run's experience map."""
        return self._require("map").tracker.map

    def module_states(self) -> list[np.ndarray]:
        """The module states formed at the grid's position, each (lambda_x, lambda_y, lambda_theta)."""
        run = self._require("module_states")
        return run.frame.place(run.cells)

    def belief_xy(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The x-y belief of the module states at the grid's position over the coded range
        (:meth:`ratslam2.model.grid_frame.GridFrame.belief_xy`)."""
        run = self._require("belief_xy")
        return run.frame.belief_xy(run.frame.place(run.cells))

    def final_trajectory(self) -> np.ndarray:
        """The map's final estimate of every step's pose: each step's odometry since its node
        composed onto that node's relaxed pose (:meth:`MapTracker.final_trajectory`). Every
        online estimate has that form (a relocalisation puts the robot at a node and an offset
        from it; candidate places held against the belief do not move it), except before the
        first node, where a step keeps its online estimate (the start pose and the odometry)."""
        return self._require("final_trajectory").tracker.final_trajectory()

    def belief(self) -> GaussianBelief:
        """The map pose and the covariance of the drift since the last closure (the grid is a
        point here)."""
        run = self._require("belief")
        return GaussianBelief(run.tracker.pose()[:2], run.tracker.cov[:2, :2].copy())


def _label(run: MapLoopState, node: int) -> np.ndarray:
    """The grid position (cells) of ``node``'s label."""
    return run.tracker.map.labels[node].astype(float).copy()


def _relocate(run: MapLoopState, node: int, delta: np.ndarray, grid: bool) -> None:
    """Put the robot at ``node`` then ``delta`` on (its frame), and the grid with it (unless
    ``grid`` is False: places are plain poses)."""
    run.tracker.relocate(node, delta)
    if grid:
        run.cells = _label(run, node)
        if np.any(delta):
            run.cells = run.frame.shift_cells(run.cells, delta)
    run.pending = None


def _store(run: MapLoopState, s: np.ndarray, grid: bool) -> None:
    """Store the view ``s`` at the grid's position (Algorithm 5) and make it a node linked to the
    last one by the odometry since; without the ``grid``, only the node, named by its map pose."""
    if grid:
        states = run.frame.place(run.cells)
        run.recall.store(states, s)
        run.tracker.new_node(run.frame.label(states), run.t, s)
    else:
        run.tracker.new_node(run.tracker.pose(), run.t, s)
    run.last_store = run.cells.copy()


def _moved_since_store(run: MapLoopState, limits) -> bool:
    """Whether the grid's position is farther than ``limits`` (cells per axis) from the last store."""
    return run.last_store is None or bool(np.any(
        np.abs(run.frame.wrapped(run.cells, run.last_store)) > np.asarray(limits)))


@functools.lru_cache(maxsize=8)
def _recognition_cov(sigma: float, heading: float) -> np.ndarray:
    """The recognition's covariance ``diag(sigma^2, sigma^2, heading^2)`` (m^2, m^2, rad^2),
    made once per pair of values (read-only)."""
    r = np.diag([sigma ** 2, sigma ** 2, heading ** 2])
    r.flags.writeable = False
    return r


def _gated(run: MapLoopState, mc, usable: np.ndarray, heading_window: float | None) -> tuple[np.ndarray, np.ndarray]:
    """The usable nodes the drift model allows from the map pose (and within the heading
    window), with their innovations (node pose less map pose). With no window (None: views
    that roll, matched at any heading) the nodes' positions alone are gated, on the position
    block of the covariance; the heading a match implies is tested once it is known
    (:func:`_implied`)."""
    tr, m = run.tracker, run.tracker.map
    n = m.n
    pose = tr.pose()
    nu = m.poses[:n] - pose
    nu[:, 2] = (nu[:, 2] + math.pi) % (2.0 * math.pi) - math.pi
    covs = m.covs[:n]
    r2 = mc.recognition_sigma ** 2
    # a cheap bound first: d^2 <= gate * trace of the summed position covariances
    bound = mc.gate * (tr.cov[0, 0] + tr.cov[1, 1] + covs[:, 0, 0] + covs[:, 1, 1] + 2.0 * r2)
    close = np.einsum("ij,ij->i", nu[:, :2], nu[:, :2]) <= bound
    keep = usable & close if heading_window is None else usable & (np.abs(nu[:, 2]) <= heading_window) & close
    idx = np.nonzero(keep)[0]
    if idx.size == 0:
        return idx, nu[idx]
    r = _recognition_cov(mc.recognition_sigma, mc.recognition_heading)
    if heading_window is None:
        ok = squared_mahalanobis_xy(nu[idx, :2], (tr.cov + covs[idx] + r)[:, :2, :2]) <= mc.gate
        return idx[ok], nu[idx[ok]]
    ok = squared_mahalanobis(nu[idx], tr.cov + covs[idx] + r) <= mc.gate
    return idx[ok], nu[idx[ok]]


def map_update(config: MapLoopConfig, run: MapLoopState, s: np.ndarray | None, odometry) -> _Done:
    """One step of the loop, after the tracker and ``run.cells`` have moved by ``odometry``
    (:class:`ratslam2.core.interface.Odometry`); ``s`` is the view's sensory vector or None."""
    mc, hc, rc, pc = config.experience_map, config.hypotheses, config.relocalisation, config.policy
    tr, hyp = run.tracker, run.hypotheses
    grid = mc.place == "grid"  # else nodes are named by plain poses
    m = tr.map
    out = _Done()
    hyp.move(odometry.as_array())
    closing = None
    node = None
    facing = 0.0  # the robot's heading relative to the recognised node's (a panorama's view turn)
    if s is not None and m.n > 0:
        mean = run.recall.mean_view
        usable = m.steps[: m.n] < run.t - config.recall.wake_steps
        rolls = m.columns is not None  # a panorama: places are matched at any heading
        heading = math.pi if rolls else hc.heading  # the window of near nodes (pi: any)
        local, nu = _gated(run, mc, usable, None if rolls else hc.heading)
        node, match = m.best_view(local, s, mean=mean)
        explained = node is not None and match >= mc.view_match
        out.view_match = match
        far = False
        if explained:
            k = int(np.nonzero(local == node)[0][0])
            offset = nu[k]
            implied = _implied(m, node, s, mean)  # where the match puts the robot
            if rolls:  # the node's place, the heading its view's turn gives: the gate tests it whole
                facing = wrap_angle(float(implied[2] - m.poses[node, 2]))
                offset = implied - tr.pose()
                offset[2] = wrap_angle(offset[2])
                explained = _m2(run, mc, implied, node) <= mc.gate
        if explained:
            out.contradiction = rc.contradiction(offset)
            far = out.contradiction > mc.closure_contradiction
            if not far and node != tr.node and tr.node is not None:
                closing = node
        contradicted = False
        if not explained:  # the belief's own neighbourhood is mapped and looks different
            near = near_nodes(m.poses[: m.n], tr.pose(), hc.radius, heading, usable)
            contradicted = near.size > 0 and m.best_view(near, s, mean=mean)[1] < hc.miss_below
        hyp.belief(explained and not far, contradicted)
        if far:  # a node the drift allows, but farther than a closure bridges: a candidate
            hyp.propose(implied, node)
        if not explained or far:
            node = None
            if not explained and rc.enabled and (not grid or run.recall.learner.n_stored > 0):
                _propose(config, run, s, usable, mean)
            if hyp.candidates:
                def score_near(pose):
                    near = near_nodes(m.poses[: m.n], pose, hc.radius, heading, usable)
                    best, sim = m.best_view(near, s, mean=mean)
                    return best, sim, near.size > 0

                def gated(pose):
                    return _m2(run, mc, pose) <= mc.gate

                hyp.test(score_near)
                chosen = hyp.decide(gated)
                if chosen is not None:
                    there = m.poses[chosen.node]
                    kidnap = not gated(there)  # no drift the model allows explains the reset
                    _relocate(run, chosen.node, between(there, chosen.pose), grid)
                    hyp.clear()
                    out.reset = 1.0
                    out.relocalised = float(kidnap)
                    run.n_relocalisations += int(kidnap)
    # a closure waits while its match rises and is made, as of its best step, once it falls or
    # another node takes over
    pending = run.pending
    match = out.view_match
    if pending is not None and closing == pending.node and match > pending.match:
        pending = None  # still rising: replaced below
    elif pending is not None and not out.reset:
        tr.close_to(pending.node, pending.delta, pending.path, pending.turn, pending.var, pending.facing)
        if grid:
            run.cells = run.frame.shift_cells(_label(run, pending.node), tr.delta)
        out.closure = 1.0
    run.pending = None
    if closing is not None and closing != tr.node and not out.reset:
        run.pending = PendingClosure(closing, match, tr.delta.copy(), tr.path, tr.turn, tr.var.copy(), facing)
    if not grid:  # the position the store limits are measured on: the map pose, in cells
        run.cells = run.frame.cells(tr.pose())
    if s is not None and node is None and not hyp.doubt and not out.reset:
        if pc.store_policy == "always" or _moved_since_store(run, pc.limits):
            _store(run, s, grid)
            out.stored = 1.0
    return out


def _implied(m: ExperienceMap, node: int, s: np.ndarray, mean) -> np.ndarray:
    """The pose a recognition of ``node`` by the view ``s`` implies: the node's, turned by the
    view's heading relative to the node's stored view (:meth:`ExperienceMap.view_turn`; none
    for views that do not roll, whose match means the node's heading)."""
    pose = m.poses[node].copy()
    if m.columns is not None:
        pose[2] = wrap_angle(pose[2] + m.view_turn(node, s, mean))
    return pose


def _m2(run: MapLoopState, mc, pose: np.ndarray, node: int | None = None) -> float:
    """Squared Mahalanobis distance of ``pose`` from the map pose (with ``node``'s covariance)."""
    tr = run.tracker
    nu = np.asarray(pose, dtype=float) - tr.pose()
    nu[2] = wrap_angle(nu[2])
    r = _recognition_cov(mc.recognition_sigma, mc.recognition_heading)
    cov = tr.cov + r + (tr.map.covs[node] if node is not None else 0.0)
    return float(squared_mahalanobis(nu[None], cov[None])[0])


def _label_cells(run: MapLoopState, k: int) -> np.ndarray:
    """The grid cells (sorted flat indices into the grid code) of the labels of the map's first
    ``k`` nodes. Nodes are made in step order and a label never changes, so the nodes made
    before a step are a prefix of the map and the cells are kept in ``run.label_cells`` (and
    each node's cells in ``run.label_rows``), extended by the labels of the nodes that joined
    the prefix since."""
    known, cells = run.label_cells
    if k != known:
        m = run.tracker.map
        rows = m.label_rows(np.arange(known, k), run.frame.sizes, run.recall.scaffold.modules.offsets)
        cells = np.unique(np.concatenate([cells, rows.ravel()]))
        run.label_cells = (k, cells)
        run.label_rows = rows if run.label_rows is None else np.concatenate([run.label_rows, rows])
    return cells


def _propose(config: MapLoopConfig, run: MapLoopState, s: np.ndarray, usable: np.ndarray, mean) -> None:
    """Recall where the view was stored (Algorithm 3) and propose the best-matching recalled node
    as a candidate place (called when no node near the belief matches)."""
    mc = config.experience_map
    m = run.tracker.map
    # only nodes made before the robot's wake are proposed, so the wake needs no test of its own
    wake = config.recall.wake_steps
    if mc.propose == "views":  # the ablation: every node's view
        cand = np.flatnonzero(usable)
    else:  # the recalled code is needed only at the cells of those nodes' labels
        modules = run.recall.scaffold.modules
        k = m.made_before(run.t - wake).size
        cells = _label_cells(run, k)
        g = np.zeros(modules.n_g)
        g[cells] = run.recall.grid_at(s, cells)
        rows = run.label_rows[:k] if k else np.empty((0, len(modules.slices)), dtype=np.int64)
        cand = m.recalled_nodes(g, rows, modules.slices, mc.proposals)
    node, match = m.best_view(cand, s, mean=mean)
    if node is not None and match >= mc.view_match:
        run.hypotheses.propose(_implied(m, node, s, mean), node)
