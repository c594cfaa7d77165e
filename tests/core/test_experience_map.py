"""The experience map: the pose-graph solve against scipy's nonlinear least squares, the map, and
the final trajectory composed from its relaxed nodes."""

import math

import numpy as np
import pytest
from scipy.optimize import least_squares

from ratslam2.core.angles import wrap_angle
from ratslam2.core.experience_map import ExperienceGraphConfig, ExperienceMap, Trail
from ratslam2.core.pose_graph import solve_pose_graph
from ratslam2.core.se2 import compose


def _between(a, b):
    c, s = math.cos(a[2]), math.sin(a[2])
    d = b[:2] - a[:2]
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], wrap_angle(b[2] - a[2])])


def _loop(n, rng, closures=((None, 0),), sigma=(0.05, 0.05, 0.03)):
    """A circle of ``n`` poses, its odometry links with noise, and closure links (exact)."""
    ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
    truth = np.stack([3 * np.cos(ang), 3 * np.sin(ang), wrap_angle(ang + np.pi / 2)], axis=1)
    i, j = list(range(n - 1)), list(range(1, n))
    rel = [_between(truth[a], truth[b]) + rng.normal(0, sigma) for a, b in zip(i, j)]
    var_xy, var_th = [sigma[0] ** 2] * (n - 1), [sigma[2] ** 2] * (n - 1)
    for a, b in closures:
        a = n - 1 if a is None else a
        i.append(a)
        j.append(b)
        rel.append(_between(truth[a], truth[b]))
        var_xy.append(0.01 ** 2)
        var_th.append(0.01 ** 2)
    dead = [truth[0]]
    for k in range(n - 1):
        dead.append(compose(dead[-1], rel[k]))
    return truth, np.array(dead), np.array(i), np.array(j), np.array(rel), np.array(var_xy), np.array(var_th)


def _scipy_solution(start, i, j, rel, var_xy, var_th):
    def residuals(x):
        p = np.vstack([start[0], x.reshape(-1, 3)])
        out = []
        for a, b, z, vx, vt in zip(i, j, rel, var_xy, var_th):
            e = _between(p[a], p[b]) - z
            e[2] = wrap_angle(e[2])
            out += [e[0] / math.sqrt(vx), e[1] / math.sqrt(vx), e[2] / math.sqrt(vt)]
        return np.array(out)

    x = least_squares(residuals, start[1:].ravel(), xtol=1e-12, ftol=1e-12, gtol=1e-12).x
    return np.vstack([start[0], x.reshape(-1, 3)])


@pytest.mark.parametrize("lago_above", [0.0, 10.0])  # always LAGO first / never
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_solve_matches_scipy_nonlinear_least_squares(seed, lago_above):
    rng = np.random.default_rng(seed)
    truth, dead, i, j, rel, vxy, vth = _loop(16, rng, closures=((None, 0), (4, 11)))
    ours = solve_pose_graph(dead, i, j, rel, vxy, vth, lago_above=lago_above)
    ref = _scipy_solution(dead, i, j, rel, vxy, vth)
    diff = ours - ref
    diff[:, 2] = wrap_angle(diff[:, 2])
    assert np.abs(diff).max() < 1e-6
    np.testing.assert_array_equal(ours[0], dead[0])  # node 0 is held


@pytest.mark.parametrize("fixed", [(0,), (0, 5)])
def test_normal_equations_are_those_of_the_whitened_residuals_jacobian(fixed):
    """J^T J (+ the 1e-9 regulariser) and J^T e of the Gauss-Newton step against a direct loop:
    the whitened residual of every link stacked, and its Jacobian over the free nodes by central
    differences."""
    from ratslam2.core.pose_graph import _normal_equations, _Pattern

    rng = np.random.default_rng(7)
    truth, dead, i, j, rel, vxy, vth = _loop(9, rng, closures=((None, 0), (2, 6), (6, 2)))
    poses = dead + rng.normal(0, 0.1, dead.shape)
    sig = np.stack([1 / np.sqrt(vxy), 1 / np.sqrt(vxy), 1 / np.sqrt(vth)], axis=1)
    free = [k for k in range(len(poses)) if k not in fixed]
    col = np.full(len(poses), -1)
    col[free] = np.arange(len(free))

    def residual(x):
        p = poses.copy()
        p[free] = x.reshape(-1, 3)
        out = []
        for a, b, z, w in zip(i, j, rel, sig):
            e = _between(p[a], p[b]) - z
            e[2] = wrap_angle(e[2])
            out.append(e * w)
        return np.concatenate(out)

    x0 = poses[free].ravel()
    jac = np.empty((3 * len(i), x0.size))
    for k in range(x0.size):
        step = np.zeros(x0.size)
        step[k] = 1e-6
        jac[:, k] = (residual(x0 + step) - residual(x0 - step)) / 2e-6
    h, g = _normal_equations(poses, i, j, rel, sig, _Pattern(i, j, col, len(free)))
    np.testing.assert_allclose(h.toarray(), jac.T @ jac + 1e-9 * np.eye(x0.size), rtol=1e-6, atol=1e-3)
    np.testing.assert_allclose(g, jac.T @ residual(x0), rtol=1e-6, atol=1e-4)


def test_consistent_graph_is_a_fixed_point_and_an_odometry_chain_is_left_alone():
    rng = np.random.default_rng(4)
    truth, _, i, j, rel, vxy, vth = _loop(12, rng, sigma=(1e-12, 1e-12, 1e-12))
    out = solve_pose_graph(truth, i, j, rel, vxy, vth)
    diff = out - truth
    diff[:, 2] = wrap_angle(diff[:, 2])
    assert np.abs(diff).max() < 1e-9
    # without a closure the dead-reckoned chain already satisfies every link
    _, dead, i, j, rel, vxy, vth = _loop(12, rng, closures=())
    chain = solve_pose_graph(dead, i, j, rel, vxy, vth)
    assert np.abs(wrap_angle(chain - dead)).max() < 1e-9


def test_a_loop_closure_removes_most_of_the_drift():
    errors = []
    for seed in range(8):
        truth, dead, i, j, rel, vxy, vth = _loop(30, np.random.default_rng(seed))
        out = solve_pose_graph(dead, i, j, rel, vxy, vth)
        errors.append([np.hypot(*(p[:, :2] - truth[:, :2]).T).mean() for p in (dead, out)])
    before, after = np.mean(errors, axis=0)
    assert after < 0.6 * before


def _wrapped(ranges):
    ranges = np.asarray(ranges, dtype=float)
    return lambda a, b: (np.asarray(a) - np.asarray(b) + ranges / 2) % ranges - ranges / 2


def test_map_grows_and_finds_nodes_by_label_and_view():
    m = ExperienceMap(ExperienceGraphConfig(), n_s=4, keep_views=True)
    wrapped = _wrapped([40, 40, 40])
    rng = np.random.default_rng(1)
    views = rng.normal(size=(100, 4))
    for k in range(100):  # past the initial capacity
        node = m.add(np.array([k * 0.1, 0.0, 0.0]), np.array([k % 40, 5, 0]), step=k, view=views[k])
        if k:
            m.link(k - 1, node, np.array([0.1, 0.0, 0.0]), 0.1, 0.0, closure=False)
    assert m.n == 100 and m.n_links == 99
    # labels within a cell of 39 on a 40-cell circle are 38, 39 and 0: nodes 38-40 and 78-80
    np.testing.assert_array_equal(m.candidates(np.array([39, 5, 0]), wrapped, before=100), [0, 38, 39, 40, 78, 79, 80])
    np.testing.assert_array_equal(m.candidates(np.array([39.5, 5, 0]), wrapped, before=60), [0, 39, 40])
    np.testing.assert_array_equal(m.candidates(np.array([0, 5, 0]), wrapped, before=100), [0, 1, 39, 40, 41, 79, 80, 81])
    node, score = m.best_view(m.candidates(np.array([39, 5, 0]), wrapped, before=100), views[78])
    assert node == 78 and score == pytest.approx(1.0)
    assert m.best_view(m.candidates(np.array([20, 20, 20]), wrapped, before=100), views[0]) == (None, 0.0)
    np.testing.assert_array_equal(m.made_before(3), [0, 1, 2])
    assert m.in_wake(np.array([99, 5, 0]) % 40, wrapped, now=100, wake=5)
    assert not m.in_wake(np.array([10, 5, 0]), wrapped, now=100, wake=5)


def test_a_closure_link_moves_the_map_towards_the_truth():
    # a straight drive out and back whose odometry over-reports the way back: recognising the
    # start closes the loop and pulls the far end in
    m = ExperienceMap(ExperienceGraphConfig(), n_s=1, keep_views=False)
    m.add(np.zeros(3), np.zeros(3), 0, None)
    pose = np.zeros(3)
    for k in range(1, 22):
        step = np.array([0.5, 0.0, 0.0]) if k <= 10 else np.array([0.55, 0.0, 0.0])
        if k == 11:
            step = np.array([0.0, 0.0, math.pi])
        pose = compose(pose, step)
        m.add(pose, np.array([k, 0, 0]), k, None)
        m.link(k - 1, k, step, float(np.hypot(*step[:2])), abs(step[2]), closure=False)
    assert m.poses[21, 0] == pytest.approx(-0.5)  # dead reckoning ends 0.5 m past the start
    m.link(21, 0, np.array([0.0, 0.0, math.pi]), 0.0, 0.0, closure=True)
    m.solve()
    assert abs(m.poses[21, 0]) < 0.1 and m.n_closures == 1
    assert abs(m.poses[10, 0] - 5.0) < 0.3  # the far end moves in only as far as the odometry allows
    np.testing.assert_array_equal(m.poses[0], np.zeros(3))


def test_config_names_the_bad_field():
    with pytest.raises(ValueError, match="experience_graph.drift must be"):
        ExperienceGraphConfig(drift=0.0)
    with pytest.raises(ValueError, match="experience_graph.solve_above must be"):
        ExperienceGraphConfig(solve_above=-1.0)
    v_xy, v_th = ExperienceGraphConfig().odometry_variance(2.0, 1.0)
    assert v_xy > ExperienceGraphConfig().odometry_variance(1.0, 1.0)[0] and v_th > 0
    assert ExperienceGraphConfig(drift=0.5).odometry_variance(2.0, 0.0)[0] == pytest.approx(1e-4 + 1.0)


def test_the_map_reads_its_own_config_only():
    """The map runs on an ExperienceGraphConfig: no field of either RatSLAM's own configuration."""
    import dataclasses

    from baselines.ratslam.experiences import ExperienceConfig

    graph = {f.name for f in dataclasses.fields(ExperienceGraphConfig)}
    assert graph == {"recognition_sigma", "recognition_heading", "drift", "drift_turn", "heading_drift",
                     "heading_drift_path", "label_tolerance", "solve_above"}
    assert type(ExperienceConfig().map_config()) is ExperienceGraphConfig


def test_recalled_nodes_reads_a_blended_code_at_the_labels_it_came_from():
    # modules (4, 4, 4) and (5, 5, 5): R = 20 cells per axis; two places whose codes blend
    sizes = [(4, 4, 4), (5, 5, 5)]
    offsets, slices = [0, 64], (slice(0, 64), slice(64, 189))
    m = ExperienceMap(ExperienceGraphConfig(), n_s=1, keep_views=False)
    labels = [np.array([3, 7, 11]), np.array([14, 2, 5]), np.array([9, 9, 9])]
    for k, lab in enumerate(labels):
        m.add(np.zeros(3), lab, step=k, view=None)
    rows = m.label_rows(np.arange(3), sizes, offsets)

    def code(lab):
        out = []
        for size in sizes:
            g = np.zeros(size)
            g[tuple(int(v) % n for v, n in zip(lab, size))] = 1.0
            out.append(g)
        return out

    def flat(states):
        return np.concatenate([g.ravel() for g in states])

    one = code(labels[1])
    assert m.recalled_nodes(flat(one), rows, slices, k=1).tolist() == [1]
    # each module leans to another of the two places, as a recalled blend's modules can
    (a0, a1), (b0, b1) = code(labels[0]), code(labels[1])
    blend = [0.5 * a0 + 0.45 * b0, 0.45 * a1 + 0.5 * b1]
    assert sorted(m.recalled_nodes(flat(blend), rows, slices, k=2).tolist()) == [0, 1]
    # the peak of the blend's full-range marginal (erratum 7), axis by axis, is a ghost: module 0's
    # phase of one place with module 1's of the other, no node's label
    from ratslam2.model.grid_marginals import full_range_marginal
    peak = [int(np.argmax(full_range_marginal([g.sum(axis=tuple(a for a in range(3) if a != axis)) for g in blend])))
            for axis in range(3)]
    assert not any(np.array_equal(peak, lab) for lab in labels)
    assert m.recalled_nodes(flat(blend), rows[:1], slices, k=2).tolist() == [0]  # the first node only
    assert m.recalled_nodes(np.zeros(189), rows, slices, k=2).size == 0  # no support anywhere


def test_label_rows_index_the_labels_cells_and_a_code_read_only_there_ranks_alike():
    sizes = [(4, 4, 4), (5, 5, 5)]
    offsets = [0, 64]
    rng = np.random.default_rng(5)
    m = ExperienceMap(ExperienceGraphConfig(), n_s=1, keep_views=False)
    labels = rng.integers(0, 20, size=(30, 3))
    for k, lab in enumerate(labels):
        m.add(np.zeros(3), lab, step=k, view=None)
    rows = m.label_rows(np.arange(30), sizes, offsets)
    for r, lab in zip(rows, labels):  # a direct loop over the modules' cells
        for mod, (size, off) in enumerate(zip(sizes, offsets)):
            x, y, t = (int(v) % n for v, n in zip(lab, size))
            assert r[mod] == off + (x * size[1] + y) * size[2] + t
    full = rng.random(64 + 125) ** 4  # a recalled code, non-negative
    states = [full[:64].reshape(sizes[0]), full[64:].reshape(sizes[1])]
    part = np.zeros_like(full)
    cells = np.unique(rows)
    part[cells] = full[cells]
    slices = (slice(0, 64), slice(64, 189))
    top = m.recalled_nodes(full, rows, slices, k=8)
    assert m.recalled_nodes(part, rows, slices, k=8).tolist() == top.tolist()
    # a direct loop: each node's support read from the modules' 3-D states at its label
    support = [math.prod(float(g[tuple(int(v) % n for v, n in zip(lab, size))]) / float(g.max())
                         for g, size in zip(states, sizes)) for lab in labels]
    assert top.tolist() == sorted(range(30), key=lambda i: -support[i])[:8]


def _compose_by_hand(pose, offset):
    c, s = math.cos(pose[2]), math.sin(pose[2])
    theta = math.atan2(math.sin(pose[2] + offset[2]), math.cos(pose[2] + offset[2]))
    return np.array([pose[0] + c * offset[0] - s * offset[1], pose[1] + s * offset[0] + c * offset[1], theta])


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_the_final_trajectory_composes_each_steps_offset_onto_its_nodes_relaxed_pose(seed):
    # a random walk that makes a node every four steps (and now and then between) and closes a loop to an early node at
    # steps 30 and 55 (solving the map); the trail records (node, offset) each step; after the
    # last solve every step's final pose is its offset composed onto its node's pose, one by one
    rng = np.random.default_rng(seed)
    origin = np.array([1.0, 2.0, 0.3])
    m = ExperienceMap(ExperienceGraphConfig(), n_s=1, keep_views=False)
    trail = Trail(origin)
    node, offset, path, recorded, made = None, np.zeros(3), 0.0, [], []
    for step in range(70):
        u = np.array([rng.uniform(0.05, 0.2), rng.normal(0, 0.01), rng.normal(0, 0.3)])
        offset = compose(offset, u)
        path += float(np.hypot(u[0], u[1]))
        if step in (30, 55) and m.n > 4:  # a closure to an early node, the map solved
            target = int(rng.integers(0, m.n - 3))
            m.link(node, target, offset + rng.normal(0, 0.2, 3), path, 0.1, closure=True)
            m.solve()
            node, offset, path = target, np.zeros(3), 0.0
        elif step % 4 == 3 or (step > 3 and rng.random() < 0.1):  # a new node at the map pose
            base = origin if node is None else m.poses[node]
            new = m.add(compose(base, offset), np.zeros(3), step, None)
            made.append(m.poses[new].copy())
            if node is not None:
                m.link(node, new, offset, path, 0.1, closure=False)
            node, offset, path = new, np.zeros(3), 0.0
        trail.append(node, offset)
        recorded.append((node, offset.copy()))
    assert m.n_closures == 2
    assert np.abs(m.poses[: m.n, :2] - np.array(made)[:, :2]).max() > 0.05  # the solves moved nodes
    got = trail.trajectory(m.poses[: m.n])
    want = np.array([_compose_by_hand(origin if k is None else m.poses[k], d) for k, d in recorded])
    assert got.shape == (len(recorded), 3) and len(trail) == len(recorded)
    np.testing.assert_allclose(got, want, atol=1e-12)
    assert np.all((got[:, 2] > -math.pi) & (got[:, 2] <= math.pi))
    assert recorded[0][0] is None  # the first steps are before any node: relative to the origin


def test_a_trail_of_no_steps_is_empty_and_one_past_the_map_is_refused():
    trail = Trail(np.zeros(3))
    assert trail.trajectory(np.empty((0, 3))).shape == (0, 3)
    trail.append(None, np.array([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(trail.trajectory(np.empty((0, 3))), [[1.0, 0.0, 0.0]])
    trail.append(2, np.zeros(3))
    with pytest.raises(ValueError, match="a step is at node 2, the map holds 2"):
        trail.trajectory(np.zeros((2, 3)))
