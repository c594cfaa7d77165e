"""RatSLAM 2.0's competing place hypotheses (the map loop's kidnap logic) on a synthetic camera world."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ratslam2.core.interface import Pose2
from ratslam2.model.kidnap_hypotheses import Hypotheses, HypothesesConfig, near_nodes
from ratslam2.model.slam import RatSLAM2
from tests.model import synthetic_views as world

LAP = int(round(4 * world.SIDE / world.SPEED))


def _run(steps, truth):
    est = RatSLAM2(RatSLAM2.presets["default"])
    est.reset(Pose2(1.0, 1.0, 0.0), 7, world.setup())
    out = np.empty((len(steps), 3))
    infos = []
    for i, s in enumerate(steps):
        e = est.step(s)
        out[i] = e.pose.as_array()
        infos.append(e.info)
    err = np.hypot(*(out[:, :2] - truth[:, :2]).T)
    return est, out, err, infos


def test_near_nodes_matches_a_direct_loop():
    rng = np.random.default_rng(3)
    poses = np.c_[rng.uniform(0, 5, (200, 2)), rng.uniform(-math.pi, math.pi, 200)]
    usable = rng.random(200) < 0.8
    pose = np.array([2.5, 2.5, 3.0])
    got = near_nodes(poses, pose, 1.2, 0.7, usable)
    want = [k for k in range(200) if usable[k] and math.hypot(*(poses[k, :2] - pose[:2])) <= 1.2
            and abs((poses[k, 2] - pose[2] + math.pi) % (2 * math.pi) - math.pi) <= 0.7]
    assert got.tolist() == want


def test_a_candidate_is_dropped_when_the_belief_explains_a_view_and_held_back_by_a_rival():
    cfg = HypothesesConfig(min_support=2, min_nodes=1, min_path=0.0, long_path=0.1, min_misses=1)
    h = Hypotheses(cfg, view_match=0.9)
    h.propose(np.array([5.0, 5.0, 0.0]), node=3)
    h.propose(np.array([1.0, 1.0, 0.0]), node=8)
    for _ in range(3):
        h.move(np.array([0.1, 0.0, 0.0]))
        h.test(lambda pose: (3 if pose[0] > 3 else 8, 0.95, True))
    assert len(h.candidates) == 2 and h.decide() is None  # two places explain the views alike
    h.belief(explained=True, contradicted=False)
    assert h.candidates == [] and h.decide() is None


def test_a_correction_waits_for_support_over_correction_path_metres():
    cfg = HypothesesConfig(min_support=2, min_nodes=1, correction_path=0.45)
    h = Hypotheses(cfg, view_match=0.9)
    h.propose(np.array([1.0, 1.0, 0.0]), node=8)
    decided = []
    for _ in range(8):  # 0.1 m a step, each view explained at node 8
        h.move(np.array([0.1, 0.0, 0.0]))
        h.test(lambda pose: (8, 0.95, True))
        decided.append(h.decide(gated=lambda pose: True) is not None)
    # support 2 from the second step on; the path passes 0.45 m only at the fifth
    assert decided == [False, False, False, False, True, True, True, True]
    assert h.decide(gated=lambda pose: False) is None  # as a kidnap it needs the belief's misses


def test_a_look_alike_place_neither_jumps_nor_loses_the_belief():
    # the robot first passes cells (4..5, 2) heading east; later, on the east side, two cells
    # heading north look exactly like them; then the views tell the places apart again
    aliases = {(14, 4 + k, 1): (4 + k, 2, 0) for k in range(2)}
    truth = world.circuit(LAP + LAP // 2)
    steps = world.steps(truth, Pose2(1.0, 1.0, 0.0), aliases, np.random.default_rng(0))
    est, _, err, infos = _run(steps, truth)
    at_alias = [i for i, p in enumerate(truth) if (int(p[0] // 0.5), int(p[1] // 0.5), 1) in aliases]
    assert at_alias, "the route must pass the look-alike cells"
    assert max(info["candidates"] for info in infos[at_alias[0]:at_alias[-1] + 5]) >= 1  # seen
    assert sum(info["relocalised"] for info in infos) == 0
    assert err.max() < 0.5  # no jump
    assert infos[at_alias[-1] + 40]["candidates"] == 0  # the look-alike given up


def test_a_kidnap_to_a_place_passed_mid_route_is_recovered():
    n_before = LAP + LAP // 2  # a lap and a half: the robot is on the top side
    landing_arc = 3.0  # then it is put back on the bottom side, mapped on the first lap
    before = world.circuit(n_before)
    after = world.circuit(LAP // 2, start=landing_arc)
    truth = np.vstack([before, after])
    landing = Pose2(*world.circuit(1, start=landing_arc - world.SPEED)[0])
    steps = world.steps(truth, Pose2(1.0, 1.0, 0.0), {}, np.random.default_rng(1), jumps={n_before: landing})
    est, _, err, infos = _run(steps, truth)
    assert err[n_before] > 3.0  # kidnapped
    assert sum(info["relocalised"] for info in infos[n_before:]) == 1
    assert sum(info["relocalised"] for info in infos[:n_before]) == 0
    back = np.flatnonzero(err[n_before:] < 0.5)
    assert back.size and back[0] < 40 and err[n_before + back[0]:].max() < 0.5


@pytest.mark.slow
def test_twenty_thousand_steps_stay_bounded():
    n = 20_000
    truth = world.circuit(n)
    steps = world.steps(truth, Pose2(1.0, 1.0, 0.0), {}, np.random.default_rng(2))
    est, out, err, infos = _run(steps, truth)
    assert np.all(np.isfinite(out))
    assert sum(info["relocalised"] for info in infos) == 0
    # the error stays bounded (about a quarter of a 0.5 m view cell), it does not grow with time
    assert err.max() < 1.0 and err[-2000:].mean() < 0.35
    assert err[-2000:].mean() < 2.5 * err[2 * LAP:2 * LAP + 2000].mean()
    # revisits recognise the map's nodes: after two laps the map no longer grows
    assert infos[-1]["n_memories"] <= infos[2 * LAP]["n_memories"] + 5


def test_a_node_the_gate_allows_but_the_heading_window_excludes_is_proposed():
    # after a lap the belief is put at a mapped node with its heading 1.2 rad off and very
    # uncertain: the node is inside the drift gate, outside the heading window of local
    # recognition, and its own view must still make it a candidate
    truth = world.circuit(LAP + 10)
    steps = world.steps(truth, Pose2(1.0, 1.0, 0.0), {}, np.random.default_rng(4))
    est, _, _, _ = _run(steps, truth)
    from ratslam2.core.interface import Odometry
    from ratslam2.model.map_loop import map_update

    run = est.state
    m = run.tracker.map
    node = int(np.flatnonzero(m.steps[: m.n] < LAP // 2)[-1])
    run.tracker.arrive(node)
    run.tracker.delta = np.array([0.0, 0.0, 1.2])
    run.tracker.cov = np.diag([0.5 ** 2, 0.5 ** 2, 1.0 ** 2])
    run.hypotheses.clear()
    s = run.recall.see(run.sense.senses.vector(world.view(truth[m.steps[node]], {})))
    map_update(est.config, run, s, Odometry(0.0, 0.0, 0.0))
    assert [c.node for c in run.hypotheses.candidates] == [node]
