"""Algorithm 2's merge and store, as this project reads them (erratum 9): the grid loop.

This is the loop of the report's configuration (no experience map). After the prediction ``g'``
(:meth:`ratslam2.model.belief.GridBelief.predict`) and, for a view, the recall ``g_bar``
(:mod:`ratslam2.model.recall`):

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
:class:`ratslam2.model.relocalise.KidnapDetector`; one that agrees drops its candidate. Once the
streak is long enough the belief is put at the candidate place and the view stored there.
"""

from __future__ import annotations

import math

import numpy as np

from ratslam2.model.relocalise import contradiction as contradiction_of
from ratslam2.model.run_state import RunState, store_view

__all__ = ["merge_beliefs", "grid_update"]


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


def grid_update(config, run: RunState, predicted, previous, recollection, s, odometry, certainty):
    """One step of the grid loop after the prediction.

    Parameters
    ----------
    config : ratslam2.model.slam_config.RatSLAM2Config
    run : RunState
    predicted, previous : list of numpy.ndarray
        ``g'`` and the previous step's belief.
    recollection : ratslam2.model.recall.Recollection or None
        What the view recalls (None: no view, an empty memory, or the robot's wake).
    s : numpy.ndarray or None
        The sensory vector (None without a view).
    odometry : ratslam2.core.interface.Odometry
    certainty : float
        Eq. 10 of ``predicted``.

    Returns
    -------
    states, stored, decoded, relocalised, contradiction
        ``decoded`` is ``(states, cells, var)`` when the final belief was decoded, else None.
    """
    rc, pc, b = config.relocalisation, config.policy, run.belief
    detector = run.detector
    detector.move(odometry)
    states, stored, decoded, relocalised, contradiction = predicted, 0.0, None, 0.0, 0.0
    supported = False
    if recollection is not None:
        # the belief after the shift: the previous decoded pose moved by the odometry
        expected = b.cells(run.pose.compose(odometry).as_array())
        contradiction = contradiction_of(b.wrapped(recollection.place, expected) / b.scale,
                                         rc.distance, rc.heading)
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
            store_view(run, states, s)
            stored = 1.0
            run.last_store = place
        return states, stored, decoded, relocalised, contradiction
    if s is None:
        return states, stored, decoded, relocalised, contradiction
    may_store = not detector.pending  # a suspected kidnap: do not label views with the belief
    recalled = None if recollection is None else recollection.states
    if pc.store_policy == "always":
        if certainty >= pc.p_threshold:
            if recalled is not None:
                states = merge_beliefs(predicted, recalled, pc.merge)
            if may_store:
                store_view(run, states, s)
                stored = 1.0
        else:  # lines 18-19 of Algorithm 2, literally
            states = merge_beliefs(predicted, previous, pc.merge)
            if may_store and recalled is not None:
                store_view(run, recalled, s)
                stored = 1.0
    else:
        states = merge_beliefs(predicted, recalled, pc.merge) if recalled is not None else predicted
        now, var = b.decode(states)
        decoded = (states, now, var)
        if may_store and run.moved_since_store(now, pc.limits):
            store_view(run, states, s)
            stored = 1.0
            run.last_store = now
    return states, stored, decoded, relocalised, contradiction
