"""The experience-map loop (ours; ``experience_map.enabled``): recognise, close the loop or reset,
store.

The grid loop can only pull the belief back to the labels of the first visits, which carry the
drift of that visit. Here every stored view is also a node of a pose graph
(:mod:`ratslam2.experience`), linked to the previous node by the odometry between them; the
estimate is the current node's pose composed with the odometry since
(:class:`ratslam2.tracking.MapTracker`). One step:

*Recognition.* The grid code the memory recalls for the view proposes the ``proposals`` nodes
(made before the robot's wake) whose labels it supports most
(:meth:`ratslam2.experience.ExperienceMap.recalled_nodes`); the one whose stored view is most
like the view is recognised if the similarity reaches ``view_match``.

*Gating.* The innovation ``nu`` is the node's pose less the map pose; its squared Mahalanobis
distance ``m2 = nu^T (P + P_node + R)^-1 nu`` uses the covariance ``P`` accumulated since the
last closure, the covariance the robot had when it made the node, and the recognition noise
``R``.

- ``contradiction <= closure_contradiction`` and ``m2 <= gate``: a *loop closure*, made at the
  peak of the view match (the step after it, as of the peak: ``docs/findings.md``). The link
  (current node -> node, odometry then) is added, the graph solved, the robot put at the node's
  place (keeping the chain's heading) and the grid at the node's label.
- otherwise, with ``relocalisation.enabled``: support for the
  :class:`ratslam2.relocalise.KidnapDetector`. Once enough, the robot is put at the node without
  a link (a kidnap breaks the odometry). The reset is a *relocalisation* (a kidnap detected) when
  ``m2 > gate``: no drift the model allows explains it.

*Storing.* A view that recognises no node is stored (a new node), on change or always as
``store_policy`` says, never while a reset is pending; a recognised view keeps its node's label.
"""

from __future__ import annotations

import numpy as np

from ratslam2.angles import wrap_angle
from ratslam2.relocalise import contradiction as contradiction_of
from ratslam2.run_state import PendingClosure, RunState, store_view
from ratslam2.se2 import between, compose

__all__ = ["map_update"]


def _snap(run: RunState, node: int) -> list[np.ndarray]:
    """Arrive at ``node`` and put the grid belief at its label, so the grid's frame stays that
    of the labels around it; the drift since is forgotten."""
    tr = run.tracker
    tr.arrive(node)
    tr.cov = tr.map.covs[node].copy()  # as uncertain as the robot was there
    run.detector.clear()
    run.pending = None
    return run.belief.place(tr.map.labels[node])


def _close(run: RunState, pending: PendingClosure) -> list[np.ndarray]:
    """Close the loop to a node recognised some steps ago (``pending``, as of then)."""
    tr = run.tracker
    since = between(pending.delta, tr.delta)  # the motion since then, in the frame of then
    path_since, turn_since = tr.path - pending.path, tr.turn - pending.turn
    heading = tr.close(pending.node, pending.delta, pending.path, pending.turn)
    states = _snap(run, pending.node)
    # the robot was at the node's place then; its heading is the chain's (a label's heading is a
    # 9 degree cell, and views recognise a place over a range of headings)
    tr.delta = compose(tr.heading_offset(pending.node, heading), since)
    tr.path, tr.turn = path_since, turn_since
    return states


def map_update(config, run: RunState, predicted, recollection, s, odometry, certainty):
    """One step of the experience-map loop after the prediction (arguments as
    :func:`ratslam2.policy.grid_update`).

    Returns
    -------
    states, stored, decoded, closure, reset, relocalised, contradiction, view_match
    """
    mc, rc, pc = config.experience_map, config.relocalisation, config.policy
    tr, detector = run.tracker, run.detector
    m = tr.map
    closure = reset = relocalised = contradiction = 0.0
    states = predicted
    detector.move(odometry)
    node, match, closing = None, 0.0, None
    before = run.t - config.recall.wake_steps
    mean_view = run.recall.mean_view if run.recall is not None else 0.0
    if mc.propose == "views" and s is not None:  # the ablation: every node's view
        node, match = m.best_view(m.made_before(before), s, mean=mean_view)
    elif recollection is not None:
        cand = m.recalled_nodes(recollection.states, run.belief.sizes, before, mc.proposals)
        node, match = m.best_view(cand, s, mean=mean_view)
    if match < mc.view_match:
        node = None
    if node is not None and node != tr.node:
        there = m.poses[node]
        nu = there - tr.pose()
        nu[2] = wrap_angle(nu[2])
        contradiction = contradiction_of(nu, rc.distance, rc.heading)
        r = np.diag([mc.recognition_sigma ** 2] * 2 + [mc.recognition_heading ** 2])
        # relative to the node: the robot's and the node's uncertainty (each since its last
        # closure; a node made after a long unclosed drive is as uncertain as the drive)
        m2 = float(nu @ np.linalg.solve(tr.cov + m.covs[node] + r, nu))
        if contradiction <= mc.closure_contradiction and m2 <= mc.gate and tr.node is not None:
            closing = node
        elif rc.enabled and detector.support(there):
            states = _snap(run, node)
            reset = 1.0
            relocalised = float(m2 > mc.gate)
            run.n_relocalisations += int(relocalised)
    elif node is not None:  # a familiar view of the current node: the belief is confirmed
        detector.clear()
    # a closure waits while its match rises and is made, as of its best step, once it falls or
    # another node takes over
    pending = run.pending
    if pending is not None and closing == pending.node and match > pending.match:
        pending = None  # still rising: replaced below
    elif pending is not None:
        states = _close(run, pending)
        closure = 1.0
    run.pending = None
    if closing is not None and closing != tr.node and not reset:
        run.pending = PendingClosure(closing, match, tr.delta.copy(), tr.path, tr.turn)
    stored = 0.0
    decoded = None
    if s is not None and not detector.pending:
        novel = node is None or bool(reset)  # a recognised view keeps its node's label
        if pc.store_policy == "always":
            moved = certainty >= pc.p_threshold
        else:
            now, var = run.belief.decode(states)
            decoded = (states, now, var)
            moved = run.moved_since_store(now, pc.limits)
        if novel and (moved or reset):
            store_view(run, states, s)
            stored = 1.0
            if decoded is not None:
                run.last_store = decoded[1]
    return states, stored, decoded, closure, reset, relocalised, contradiction, match
