"""The experience-map loop (ours; ``experience_map.enabled``): recognise, close the loop,
relocalise between competing hypotheses, store.

Every stored view is a node of a pose graph (:mod:`ratslam2.core.experience_map`), linked to the previous
node by the odometry between them; the estimate is the current node's pose composed with the
odometry since (:class:`ratslam2.model.tracking.MapTracker`). The grid modules path-integrate the same
odometry; with the map their belief is never spread (no smoothing acts on a point), so the loop
keeps it as its position in cells (``RunState.cells``, the labels' frame) and forms the module
states only where they are used: to label a stored view, and for read-outs. One step:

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
it matches, is a candidate place (:mod:`ratslam2.model.hypotheses`): local recognition found no match
among the nodes the gate *and* the heading window allow, so a recalled node inside the gate but
beyond the heading window (a belief whose heading is uncertain) is a candidate too. Every
candidate is tested on the view; the robot relocalises (a kidnap detected) only when one
candidate explains a sequence of views and the odometry between them and the belief does not.

*Storing.* A view that recognises no node is stored as a new node when the grid position has
moved ``policy.limits`` cells since the last store, never while the belief is in doubt.
"""

from __future__ import annotations

import math

import numpy as np

from ratslam2.core.angles import wrap_angle
from ratslam2.core.se2 import between, compose
from ratslam2.model.hypotheses import near_nodes
from ratslam2.model.relocalise import contradiction as contradiction_of
from ratslam2.model.run_state import PendingClosure, RunState
from ratslam2.model.tracking import squared_mahalanobis

__all__ = ["MapStep", "map_update"]


class MapStep:
    """What one step of the loop did (the estimator's ``info``)."""

    __slots__ = ("closure", "reset", "relocalised", "contradiction", "view_match", "stored")

    def __init__(self) -> None:
        self.closure = self.reset = self.relocalised = self.contradiction = 0.0
        self.view_match = self.stored = 0.0


def _arrive(run: RunState, node: int, delta: np.ndarray | None = None) -> None:
    """Put the robot at ``node`` (then ``delta`` on, in its frame) and the grid at its label."""
    tr = run.tracker
    tr.arrive(node)
    tr.cov = tr.map.covs[node].copy()  # as uncertain as the robot was there
    run.cells = tr.map.labels[node].astype(float).copy()
    if delta is not None and np.any(delta):
        tr.delta = np.asarray(delta, dtype=float).copy()
        run.cells = run.shift_cells(run.cells, delta)
    run.pending = None


def _close(run: RunState, pending: PendingClosure) -> None:
    """Close the loop to a node recognised some steps ago (``pending``, as of then)."""
    tr = run.tracker
    since = between(pending.delta, tr.delta)  # the motion since then, in the frame of then
    path_since, turn_since = tr.path - pending.path, tr.turn - pending.turn
    var_since = tr.var - pending.var
    heading = tr.close(pending.node, pending.delta, pending.path, pending.turn, pending.var)
    _arrive(run, pending.node)
    # the robot was at the node's place then; its heading is the chain's (a label's heading is a
    # 9 degree cell, and views recognise a place over a range of headings)
    tr.delta = compose(tr.heading_offset(pending.node, heading), since)
    run.cells = run.shift_cells(run.cells, tr.delta)
    tr.path, tr.turn, tr.var = path_since, turn_since, var_since


def _gated(run: RunState, mc, usable: np.ndarray, heading_window: float) -> tuple[np.ndarray, np.ndarray]:
    """The usable nodes the drift model allows from the map pose (and within the heading
    window), with their innovations (node pose less map pose)."""
    tr, m = run.tracker, run.tracker.map
    n = m.n
    pose = tr.pose()
    nu = m.poses[:n] - pose
    nu[:, 2] = (nu[:, 2] + math.pi) % (2.0 * math.pi) - math.pi
    covs = m.covs[:n]
    r2 = mc.recognition_sigma ** 2
    # a cheap bound first: d^2 <= gate * trace of the summed position covariances
    bound = mc.gate * (tr.cov[0, 0] + tr.cov[1, 1] + covs[:, 0, 0] + covs[:, 1, 1] + 2.0 * r2)
    keep = usable & (np.abs(nu[:, 2]) <= heading_window) & (np.einsum("ij,ij->i", nu[:, :2], nu[:, :2]) <= bound)
    idx = np.flatnonzero(keep)
    if idx.size == 0:
        return idx, nu[idx]
    r = np.diag([r2, r2, mc.recognition_heading ** 2])
    ok = squared_mahalanobis(nu[idx], tr.cov + covs[idx] + r) <= mc.gate
    return idx[ok], nu[idx[ok]]


def map_update(config, run: RunState, s: np.ndarray | None, odometry) -> MapStep:
    """One step of the experience-map loop, after the tracker and ``run.cells`` have moved by
    ``odometry`` (:class:`ratslam2.core.interface.Odometry`); ``s`` is the view's sensory vector or
    None."""
    mc, hc, rc, pc = config.experience_map, config.hypotheses, config.relocalisation, config.policy
    tr, hyp = run.tracker, run.hypotheses
    m = tr.map
    out = MapStep()
    hyp.move(odometry.as_array())
    closing = None
    node = None
    if s is not None and m.n > 0:
        mean = run.recall.mean_view
        usable = m.steps[: m.n] < run.t - config.recall.wake_steps
        local, nu = _gated(run, mc, usable, hc.heading)
        node, match = m.best_view(local, s, mean=mean)
        explained = node is not None and match >= mc.view_match
        out.view_match = match
        far = False
        if explained:
            k = int(np.flatnonzero(local == node)[0])
            out.contradiction = contradiction_of(nu[k], rc.distance, rc.heading)
            far = out.contradiction > mc.closure_contradiction
            if not far and node != tr.node and tr.node is not None:
                closing = node
        contradicted = False
        if not explained:  # the belief's own neighbourhood is mapped and looks different
            near = near_nodes(m.poses[: m.n], tr.pose(), hc.radius, hc.heading, usable)
            contradicted = near.size > 0 and m.best_view(near, s, mean=mean)[1] < hc.miss_below
        hyp.belief(explained and not far, contradicted)
        if far:  # a node the drift allows, but farther than a closure bridges: a candidate
            hyp.propose(m.poses[node], node)
        if not explained or far:
            node = None
            if not explained and rc.enabled and run.recall.learner.n_stored > 0:
                _propose(config, run, s, usable, mean)
            if hyp.candidates:
                def score_near(pose):
                    near = near_nodes(m.poses[: m.n], pose, hc.radius, hc.heading, usable)
                    best, sim = m.best_view(near, s, mean=mean)
                    return best, sim, near.size > 0

                def gated(pose):
                    return _m2(run, mc, pose) <= mc.gate

                hyp.test(score_near)
                chosen = hyp.decide(gated)
                if chosen is not None:
                    there = m.poses[chosen.node]
                    kidnap = not gated(there)  # no drift the model allows explains the reset
                    _arrive(run, chosen.node, between(there, chosen.pose))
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
        _close(run, pending)
        out.closure = 1.0
    run.pending = None
    if closing is not None and closing != tr.node and not out.reset:
        run.pending = PendingClosure(closing, match, tr.delta.copy(), tr.path, tr.turn, tr.var.copy())
    if s is not None and node is None and not hyp.doubt and not out.reset:
        if pc.store_policy == "always" or run.moved_since_store(run.cells, pc.limits):
            run.store(s)
            out.stored = 1.0
    return out


def _m2(run: RunState, mc, pose: np.ndarray, node: int | None = None) -> float:
    """Squared Mahalanobis distance of ``pose`` from the map pose (with ``node``'s covariance)."""
    tr = run.tracker
    nu = np.asarray(pose, dtype=float) - tr.pose()
    nu[2] = wrap_angle(nu[2])
    r = np.diag([mc.recognition_sigma ** 2] * 2 + [mc.recognition_heading ** 2])
    cov = tr.cov + r + (tr.map.covs[node] if node is not None else 0.0)
    return float(squared_mahalanobis(nu[None], cov[None])[0])


def _propose(config, run: RunState, s: np.ndarray, usable: np.ndarray, mean) -> None:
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
        cells = np.unique(m.label_rows(m.made_before(run.t - wake), run.belief.sizes, modules.offsets))
        g = np.zeros(modules.n_g)
        g[cells] = run.recall.grid_at(s, cells)
        cand = m.recalled_nodes(modules.split(g), run.belief.sizes, run.t - wake, mc.proposals)
    node, match = m.best_view(cand, s, mean=mean)
    if node is not None and match >= mc.view_match:
        run.hypotheses.propose(m.poses[node], node)
