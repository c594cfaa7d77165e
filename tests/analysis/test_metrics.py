"""Trajectory metrics: closed forms, invariances, evo cross-checks, kidnap recovery logic."""

import math

import numpy as np
import pytest

from analysis.evaluate import metrics, robustness
from analysis.run.tum import read_tum, tum_text
from ratslam2.core.se2 import between, compose


def _random_walk(rng, n=200):
    th = np.cumsum(rng.normal(0, 0.2, n))
    x = np.cumsum(0.1 * np.cos(th))
    y = np.cumsum(0.1 * np.sin(th))
    return np.column_stack([x, y, (th + np.pi) % (2 * np.pi) - np.pi])


def test_constant_offset_gives_ate_equal_to_offset():
    truth = _random_walk(np.random.default_rng(0))
    est = truth + np.array([0.3, -0.4, 0.0])
    assert metrics.ate(est, truth) == pytest.approx(0.5)
    assert metrics.final_error(est, truth) == pytest.approx(0.5)
    assert metrics.heading_rmse(est, truth) == pytest.approx(0.0, abs=1e-12)


def test_se2_alignment_removes_a_random_rigid_transform():
    rng = np.random.default_rng(1)
    truth = _random_walk(rng)
    phi, t = rng.uniform(-np.pi, np.pi), rng.normal(0, 5, 2)
    est = metrics.apply_se2(truth, phi, t)
    assert metrics.ate(est, truth) > 1.0  # unaligned, the frame change is an error
    assert metrics.ate(est, truth, align="se2") == pytest.approx(0.0, abs=1e-9)
    assert metrics.heading_rmse(est, truth, align="se2") == pytest.approx(0.0, abs=1e-9)
    phi_hat, t_hat = metrics.align_se2(est[:, :2], truth[:, :2])
    back = metrics.apply_se2(est, phi_hat, t_hat)
    np.testing.assert_allclose(back[:, :2], truth[:, :2], atol=1e-9)


def test_se2_alignment_never_increases_the_error():
    rng = np.random.default_rng(2)
    truth = _random_walk(rng)
    est = truth + rng.normal(0, 0.3, truth.shape)
    assert metrics.ate(est, truth, align="se2") <= metrics.ate(est, truth) + 1e-12


def test_heading_error_is_wrapped():
    truth = np.array([[0.0, 0.0, math.pi - 0.01]])
    est = np.array([[0.0, 0.0, -math.pi + 0.01]])
    np.testing.assert_allclose(metrics.error_series(est, truth)[0, 2], 0.02, atol=1e-12)
    assert metrics.heading_rmse(est, truth) == pytest.approx(0.02)


def test_error_series_axes():
    truth = np.zeros((3, 3))
    est = np.array([[1.0, 2.0, 0.5], [0.0, -1.0, -0.5], [3.0, 0.0, 0.0]])
    np.testing.assert_allclose(metrics.error_series(est, truth), est)
    np.testing.assert_allclose(metrics.position_errors(est, truth), [math.sqrt(5), 1.0, 3.0])


def test_rpe_zero_for_a_rigidly_moved_trajectory_and_known_for_a_scaled_one():
    rng = np.random.default_rng(3)
    truth = _random_walk(rng)
    moved = metrics.apply_se2(truth, 0.7, [3.0, -1.0])
    assert metrics.rpe(moved, truth, delta=5) == pytest.approx(0.0, abs=1e-9)
    # Scaling positions by (1 + a) scales every relative translation: RPE = a * RMS step length.
    a = 0.1
    scaled = truth.copy()
    scaled[:, :2] *= 1 + a
    steps = np.linalg.norm(np.diff(truth[:, :2], axis=0), axis=1)
    assert metrics.rpe(scaled, truth, delta=1) == pytest.approx(a * np.sqrt(np.mean(steps**2)))


def _evo_traj(poses):
    from evo.core.trajectory import PoseTrajectory3D

    xyz = np.column_stack([poses[:, 0], poses[:, 1], np.zeros(len(poses))])
    quat = np.column_stack([np.cos(poses[:, 2] / 2), np.zeros(len(poses)), np.zeros(len(poses)), np.sin(poses[:, 2] / 2)])
    return PoseTrajectory3D(positions_xyz=xyz, orientations_quat_wxyz=quat, timestamps=np.arange(len(poses), dtype=float))


def test_ate_matches_evo_ape():
    from evo.core.metrics import APE, PoseRelation, StatisticsType

    rng = np.random.default_rng(4)
    truth = _random_walk(rng)
    est = truth + np.cumsum(rng.normal(0, 0.02, truth.shape), axis=0)
    ape = APE(PoseRelation.translation_part)
    ape.process_data((_evo_traj(truth), _evo_traj(est)))
    assert metrics.ate(est, truth) == pytest.approx(ape.get_statistic(StatisticsType.rmse), rel=1e-9)


def test_aligned_ate_matches_evo_umeyama_alignment():
    from evo.core.metrics import APE, PoseRelation, StatisticsType

    rng = np.random.default_rng(5)
    truth = _random_walk(rng)
    est = metrics.apply_se2(truth + rng.normal(0, 0.05, truth.shape), 0.4, [1.0, 2.0])
    ref_traj, est_traj = _evo_traj(truth), _evo_traj(est)
    est_traj.align(ref_traj, correct_scale=False)
    ape = APE(PoseRelation.translation_part)
    ape.process_data((ref_traj, est_traj))
    assert metrics.ate(est, truth, align="se2") == pytest.approx(ape.get_statistic(StatisticsType.rmse), rel=1e-6)


@pytest.mark.parametrize("delta", [1, 7])
def test_rpe_matches_evo_rpe(delta):
    from evo.core.metrics import RPE, PoseRelation, StatisticsType, Unit

    rng = np.random.default_rng(6)
    truth = _random_walk(rng)
    est = truth + np.cumsum(rng.normal(0, 0.02, truth.shape), axis=0)
    r = RPE(PoseRelation.translation_part, delta=delta, delta_unit=Unit.frames, all_pairs=True)
    r.process_data((_evo_traj(truth), _evo_traj(est)))
    assert metrics.rpe(est, truth, delta=delta) == pytest.approx(r.get_statistic(StatisticsType.rmse), rel=1e-9)
    rot = RPE(PoseRelation.rotation_angle_rad, delta=delta, delta_unit=Unit.frames, all_pairs=True)
    rot.process_data((_evo_traj(truth), _evo_traj(est)))
    np.testing.assert_allclose(
        np.abs(metrics.relative_pose_errors(est, truth, delta)[:, 2]), rot.error, atol=1e-9
    )


def test_tum_export_reads_back_through_evo_and_gives_the_same_ate(tmp_path):
    from evo.core.metrics import APE, PoseRelation, StatisticsType
    from evo.tools.file_interface import read_tum_trajectory_file

    rng = np.random.default_rng(7)
    truth = _random_walk(rng, 50)
    est = truth + rng.normal(0, 0.1, truth.shape)
    times = 0.1 * np.arange(50)
    (tmp_path / "truth.tum").write_text(tum_text(times, truth))
    (tmp_path / "est.tum").write_text(tum_text(times, est))
    ref = read_tum_trajectory_file(tmp_path / "truth.tum")
    got = read_tum_trajectory_file(tmp_path / "est.tum")
    np.testing.assert_allclose(ref.timestamps, times)
    ape = APE(PoseRelation.translation_part)
    ape.process_data((ref, got))
    assert metrics.ate(est, truth) == pytest.approx(ape.get_statistic(StatisticsType.rmse), rel=1e-12)
    _, back = read_tum(tmp_path / "est.tum")
    np.testing.assert_allclose(metrics.error_series(back, est), 0.0, atol=1e-12)


def test_bad_inputs_raise_value_error_naming_the_problem():
    truth = np.zeros((5, 3))
    with pytest.raises(ValueError, match="same shape"):
        metrics.ate(np.zeros((4, 3)), truth)
    with pytest.raises(ValueError, match="align"):
        metrics.ate(truth, truth, align="sim3")
    with pytest.raises(ValueError, match="delta"):
        metrics.rpe(truth, truth, delta=0)
    with pytest.raises(ValueError, match="finite"):
        metrics.ate(np.full((5, 3), np.nan), truth)


# ---------------------------------------------------------------------- kidnap recovery


def _recover(pos, head=None, kidnaps=(2,), **kw):
    pos = np.asarray(pos, dtype=float)
    head = np.zeros_like(pos) if head is None else np.radians(head)
    return metrics.kidnap_recovery(pos, head, kidnaps, **kw)


def test_recovery_counts_steps_until_the_error_stays_under_the_threshold():
    #         0    1    2    3    4    5    6    7    8    9   10   11
    pos = [0.1, 0.1, 3.0, 2.0, 0.2, 0.9, 0.3, 0.2, 0.1, 0.1, 0.1, 0.2]
    (ev,) = _recover(pos, hold=3)
    assert ev.recovered
    assert ev.steps_to_recover == 5  # steps 2..6: step 4 dips but 5 is bad again; 6,7,8 hold
    assert ev.error_before_m == pytest.approx(0.1)
    assert ev.error_after_m == pytest.approx(3.0)


def test_recovery_needs_the_heading_too():
    pos = [0.1, 0.1, 0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
    head = [0, 0, 40, 20, 10, 10, 10, 10]
    (ev,) = _recover(pos, head, hold=2)
    assert ev.steps_to_recover == 3  # heading under 15 degrees from step 4


def test_recovery_near_the_end_needs_all_remaining_steps_under():
    pos = [0.1, 0.1, 3.0, 3.0, 0.1, 0.1]
    (ev,) = _recover(pos, hold=5)
    assert ev.recovered and ev.steps_to_recover == 3
    (ev,) = _recover([0.1, 0.1, 3.0, 0.1, 0.1, 3.0], hold=5)
    assert not ev.recovered and ev.steps_to_recover is None


def test_recovery_must_happen_before_the_next_kidnap():
    pos = [0.1, 0.1, 3.0, 3.0, 3.0, 3.0, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]
    first, second = _recover(pos, kidnaps=(2, 6), hold=2)
    assert not first.recovered
    assert second.recovered and second.steps_to_recover == 1
    assert second.error_before_m == pytest.approx(3.0)


def test_dead_reckoning_like_error_never_recovers():
    pos = np.r_[np.zeros(10), np.linspace(5, 6, 20)]
    (ev,) = _recover(pos, kidnaps=(10,))
    assert not ev.recovered
    assert ev.to_dict() == {"step": 10, "recovered": False, "steps_to_recover": None,
                            "error_before_m": 0.0, "error_after_m": 5.0, "map_form": False}


def test_recovery_matches_a_direct_loop_on_random_series():
    rng = np.random.default_rng(8)
    for _ in range(200):
        n = int(rng.integers(3, 30))
        pos = rng.choice([0.1, 1.0], size=n, p=[0.7, 0.3])
        ks = sorted(set(rng.integers(0, n, size=int(rng.integers(1, 3))).tolist()))
        hold = int(rng.integers(1, 6))
        got = metrics.kidnap_recovery(pos, np.zeros(n), ks, hold=hold)
        for ev, k in zip(got, ks):
            end = next((j for j in ks if j > k), n)
            expect = None
            for j in range(k, end):
                span = pos[j:min(j + hold, end)]
                if np.all(span < 0.5):
                    expect = j - k + 1
                    break
            assert ev.steps_to_recover == expect
            assert ev.recovered == (expect is not None)


def test_recovery_validates_its_arguments():
    with pytest.raises(ValueError, match="kidnap step"):
        _recover([0.1, 0.2], kidnaps=(5,))
    with pytest.raises(ValueError, match="hold"):
        _recover([0.1, 0.2], kidnaps=(1,), hold=0)


# ------------------------------------------------------------------ robustness counts


def _tour(n=120, seed=5):
    """A true trajectory from the initial pose and its exact robot-frame increments."""
    from ratslam2.core import se2

    rng = np.random.default_rng(seed)
    inc = np.column_stack([np.full(n, 0.1), np.zeros(n), rng.normal(0.0, 0.05, n)])
    start = np.array([1.0, 2.0, 0.3])
    truth = np.empty((n, 3))
    pose = start
    for i in range(n):
        pose = se2.compose(pose, inc[i])
        truth[i] = pose
    return start, truth, inc


def _dead_reckoning(start, inc):
    from ratslam2.core import se2

    out = np.empty((len(inc), 3))
    pose = start
    for i in range(len(inc)):
        pose = se2.compose(pose, inc[i])
        out[i] = pose
    return out


def test_a_deliberately_jumping_estimator_is_caught_and_a_correct_one_is_not():
    start, truth, inc = _tour()
    rng = np.random.default_rng(0)
    odo = inc + rng.normal(0.0, [0.005, 0.005, 0.005], inc.shape)
    correct = _dead_reckoning(start, odo)  # follows its odometry: never jumps
    r = robustness.robustness(correct, truth, odo, start, [])
    assert (r.false_jumps, r.divergences) == (0, 0)
    assert math.isnan(r.false_relocalisations)  # no flag reported
    # Jump 3 m sideways at steps 40 and 80 (each time then following the odometry again).
    jumping = correct.copy()
    jumping[40:, 1] += 3.0
    jumping[80:, 0] += 3.0
    r = robustness.robustness(jumping, truth, odo, start, [])
    assert r.false_jumps == 2
    # A jump back onto the truth (a loop closure that corrects drift) is not false.
    drifted = _dead_reckoning(start, inc + np.array([0.0, 0.01, 0.0]))
    corrected = drifted.copy()
    corrected[60:] = truth[60:]
    assert robustness.unexplained_motion(corrected, inc, start)[60] > robustness.JUMP_M
    assert robustness.robustness(corrected, truth, inc, start, []).false_jumps == 0


def test_a_kidnap_does_not_count_as_a_false_jump():
    start, truth, inc = _tour()
    k = 50
    kidnapped = truth.copy()
    kidnapped[k:, :2] += np.array([4.0, -1.0])  # the robot is carried away before step k
    dead = _dead_reckoning(start, inc)  # does not see the kidnap: no jump
    relocalising = dead.copy()
    relocalising[k + 6:] = kidnapped[k + 6:]  # jumps onto the truth six steps later
    wrong_way = dead.copy()
    wrong_way[k + 3:, 0] -= 3.0  # jumps the wrong way, three steps after the kidnap
    for est in (dead, relocalising, wrong_way):
        assert robustness.robustness(est, kidnapped, inc, start, [k]).false_jumps == 0
    # Without the kidnap in the record the same wrong-way jump is false.
    assert robustness.robustness(wrong_way, truth, inc, start, []).false_jumps == 1
    # ... and after the window it is false too.
    late = dead.copy()
    late[k + robustness.KIDNAP_WINDOW_STEPS:, 0] -= 3.0
    assert robustness.robustness(late, kidnapped, inc, start, [k]).false_jumps == 1


def test_false_relocalisations_are_flags_no_kidnap_explains():
    start, truth, inc = _tour()
    flags = np.zeros(len(truth))
    flags[[55, 100]] = 1.0  # 5 steps after the kidnap at 50, and 50 steps after it
    flags[10] = np.nan  # a step without the flag
    r = robustness.robustness(truth, truth, inc, start, [50], flags)
    assert (r.relocalisations, r.false_relocalisations) == (2.0, 1.0)
    assert r.to_dict()["false_relocalisations"] == 1
    # the first flag after a kidnap answers it however late (the shipped kidnap-revisit's
    # relocalisation comes 27 steps after its kidnap); a second one later is false
    late = np.zeros(len(truth))
    late[[20, 50 + robustness.KIDNAP_WINDOW_STEPS + 2, 95]] = 1.0
    r = robustness.robustness(truth, truth, inc, start, [50], late)
    assert (r.relocalisations, r.false_relocalisations) == (3.0, 2.0)  # steps 20 and 95
    # each of two kidnaps has its own answer; one flag cannot answer both
    two = np.zeros(len(truth))
    two[[90, 91]] = 1.0
    assert robustness.robustness(truth, truth, inc, start, [30, 60], two).false_relocalisations == 1.0
    assert "false_relocalisations" not in robustness.robustness(truth, truth, inc, start, []).to_dict()


def test_divergences_are_sustained_stretches_not_started_by_a_kidnap():
    start, truth, inc = _tour(n=200)
    est = truth.copy()
    hold = robustness.DIVERGENCE_STEPS
    est[20:20 + hold, 0] += 5.0          # lost for exactly `hold` steps: one divergence
    est[60:60 + hold - 1, 0] += 5.0      # one step short: none
    est[100:100 + 3 * hold, 0] += 5.0    # lost, starting 2 steps after a kidnap at 98: explained
    r = robustness.robustness(est, truth, inc, start, [98])
    assert r.divergences == 1
    assert robustness.robustness(est, truth, inc, start, []).divergences == 2
    # An error hovering about the threshold is one divergence until it stays under for `hold` steps.
    hover = truth.copy()
    hover[10:10 + hold, 0] += 5.0
    hover[10 + hold + 3:10 + 3 * hold, 0] += 5.0  # back under for 3 steps only: the same divergence
    hover[10 + 4 * hold:10 + 5 * hold, 0] += 5.0  # under for `hold` steps first: a new one
    assert robustness.robustness(hover, truth, inc, start, []).divergences == 2


def test_after_kidnap_window_and_bad_input():
    mask = robustness.after_kidnap(10, [2, 8], window=3)
    np.testing.assert_array_equal(np.flatnonzero(mask), [2, 3, 4, 8, 9])
    with pytest.raises(ValueError, match="kidnap step"):
        robustness.after_kidnap(10, [10])
    start, truth, inc = _tour(n=10)
    with pytest.raises(ValueError, match="odometry"):
        robustness.robustness(truth, truth, inc[:5], start, [])
    with pytest.raises(ValueError, match="jump_m"):
        robustness.robustness(truth, truth, inc, start, [], jump_m=0.0)


class JumpingEstimator:
    """Dead reckoning that jumps 3 m sideways at step 10 and flags that step ``relocalised``."""

    name = "jumping"
    uses = frozenset()
    config_class = None
    presets: dict = {}

    def reset(self, initial_pose, seed, setup):
        self._pose = initial_pose
        self._n = 0

    def step(self, step):
        from ratslam2.core.interface import Estimate, Pose2

        self._pose = self._pose.compose(step.odometry)
        self._n += 1
        if self._n == 11:
            self._pose = Pose2(self._pose.x, self._pose.y + 3.0, self._pose.theta)
        return Estimate(self._pose, info={"relocalised": float(self._n == 11)})


def test_the_runner_scores_robustness_for_any_estimator(tmp_path):
    from synthetic_episode import make_episode

    from analysis.run.estimators import EstimatorSpec
    from analysis.run.runner import RunSpec, run_one

    path = str(make_episode(n=40, kidnap_step=None, seed=0).save(tmp_path / "loop.npz"))
    jumping = run_one(RunSpec(EstimatorSpec("test_metrics:JumpingEstimator"), path, 0), tmp_path / "out")
    assert (jumping["false_jumps"], jumping["relocalisations"], jumping["false_relocalisations"]) == (1, 1, 1)
    dead = run_one(RunSpec(EstimatorSpec("odometry"), path, 0), tmp_path / "out")
    assert dead["false_jumps"] == 0 and math.isnan(dead["false_relocalisations"])
    assert dead["family"] == "" and math.isnan(dead["world"])


def test_association_scores_by_map_id_and_by_majority_purity():
    from analysis.evaluate.metrics import association_scores

    truth = [5, 5, 7, 7, 7, 9]
    # map ids: right, right, wrong (5), right, dropped, right -> 4 of 6 right, 1 of 6 dropped
    correct, dropped = association_scores([5, 5, 5, 7, np.nan, 9], truth, "map")
    assert correct == pytest.approx(4 / 6) and dropped == pytest.approx(1 / 6)
    # own labels: label 0 holds ids {5, 5, 7} (majority 5), label 1 holds {7, 7}, label 2 {9}:
    # the reading of 7 under label 0 is the only wrong one
    correct, dropped = association_scores([0, 0, 0, 1, 1, 2], truth, "own")
    assert correct == pytest.approx(5 / 6) and dropped == 0.0
    # a consistent relabelling is perfect by purity, wrong by map id
    assert association_scores([1, 1, 2, 2, 2, 3], truth, "own")[0] == 1.0
    assert association_scores([1, 1, 2, 2, 2, 3], truth, "map")[0] == 0.0
    assert np.isnan(association_scores([], [], "own")[0])
    with pytest.raises(ValueError, match="one entry per reading"):
        association_scores([1], [1, 2])


def _rel(a, b):
    """Pose ``b`` in the frame of pose ``a``, written out."""
    c, s = math.cos(a[2]), math.sin(a[2])
    dx, dy = b[0] - a[0], b[1] - a[1]
    return c * dx + s * dy, -s * dx + c * dy, b[2] - a[2]


def _map_form_direct(est, truth, k, end, hold, thr=0.5, head_thr=math.radians(15), radius=0.5):
    """A slow direct loop for recovery with the map form: at each step, plain (error under the
    thresholds) or back where the estimator's own first-visit estimate puts the place."""
    ok = []
    for j in range(k, end):
        e = (est[j, 0] - truth[j, 0], est[j, 1] - truth[j, 1])
        de = abs((est[j, 2] - truth[j, 2] + math.pi) % (2 * math.pi) - math.pi)
        good = math.hypot(*e) < thr and de < head_thr
        for i in range(k):
            if math.hypot(truth[j, 0] - truth[i, 0], truth[j, 1] - truth[i, 1]) < radius:
                re, rt = _rel(est[i], est[j]), _rel(truth[i], truth[j])
                dt = abs((re[2] - rt[2] + math.pi) % (2 * math.pi) - math.pi)
                good = good or (math.hypot(re[0] - rt[0], re[1] - rt[1]) < thr and dt < head_thr)
                break
        ok.append(good)
    for j in range(len(ok)):
        need = min(hold, len(ok) - j)
        if all(ok[j:j + need]):
            return j + 1
    return None


def _scored(est, truth, ks, **kw):
    err = metrics.error_series(est, truth)
    return metrics.kidnap_recovery(np.hypot(err[:, 0], err[:, 1]), err[:, 2], ks, truth=truth,
                                   estimate=est, **kw)


def test_map_form_credits_a_return_to_where_the_estimator_put_the_place():
    # the robot drives x = 0..9 (0.5 m a step) while its estimate drifts 0.1 m north a step; at
    # step 10 it is carried back to x = 1 and drives on east
    truth = np.zeros((20, 3))
    truth[:10, 0] = 0.5 * np.arange(10)
    truth[10:, 0] = 1.0 + 0.5 * np.arange(10)
    drift = np.c_[np.zeros(20), 0.1 * np.arange(20), np.zeros(20)]
    # an estimator that snaps back, after three lost steps, to its own first-visit estimate
    mapper = truth + np.r_[drift[:10], np.tile([6.0, 0.0, 0.0], (3, 1)),
                           drift[2:9] + [0.0, 0.05, 0.0]]
    ev, = _scored(mapper, truth, [10])
    # its first-visit error at x = 2.5.. is 0.5 m or more: not under the plain threshold
    assert ev.recovered and ev.map_form and ev.steps_to_recover == 4
    # dead reckoning: the estimate carries on from x = 4.5 as if never moved
    odo = truth.copy()
    odo[10:, 0] = 4.5 + 0.5 * np.arange(1, 11)
    ev, = _scored(odo, truth, [10])
    assert not ev.recovered and not ev.map_form
    # a relative heading off by 20 degrees is not where the map put the place
    turned = mapper.copy()
    turned[13:, 2] += math.radians(20)
    ev, = _scored(turned, truth, [10])
    assert not ev.recovered


def test_map_form_matches_a_direct_loop_on_random_walks():
    rng = np.random.default_rng(13)
    credited = 0
    for _ in range(200):
        n = int(rng.integers(6, 40))
        truth = np.c_[np.cumsum(rng.normal(0, 0.4, (n, 2)), axis=0), rng.uniform(-3, 3, n)]
        k = int(rng.integers(1, n))
        # the map: the truth moved by one rigid transform (drift), plus noise; some steps lost
        frame = np.r_[rng.normal(0, 1.0, 2), rng.normal(0, 0.3)]
        est = compose(frame, truth) + rng.normal(0, 0.1, (n, 3))
        est[rng.random(n) < 0.3] += [3.0, 0.0, 0.0]
        hold = int(rng.integers(1, 5))
        ev, = _scored(est, truth, [k], hold=hold)
        assert ev.steps_to_recover == _map_form_direct(est, truth, k, n, hold)
        err = metrics.error_series(est, truth)
        plain, = metrics.kidnap_recovery(np.hypot(err[:, 0], err[:, 1]), err[:, 2], [k], hold=hold)
        assert ev.map_form == (ev.recovered and not plain.recovered)
        credited += ev.map_form
    assert credited > 20  # the loop exercised the map form, not only the plain one


def test_dead_reckoning_through_a_kidnap_is_never_credited_by_the_map_form():
    rng = np.random.default_rng(5)
    for _ in range(100):
        n, k = 60, int(rng.integers(20, 40))
        inc = np.c_[rng.uniform(0.1, 0.3, n), np.zeros(n), rng.normal(0, 0.2, n)]
        truth = np.zeros((n, 3))
        for t in range(1, n):
            truth[t] = compose(truth[t - 1], inc[t])
        # carried back to an earlier pose (a jump of 1 m or more), then driving on as before it
        back = int(rng.integers(1, k - 8))
        landing = truth[back]
        if np.hypot(*(landing[:2] - truth[k - 1, :2])) < 1.0:
            continue
        for t in range(k, n):
            truth[t] = compose(landing if t == k else truth[t - 1], inc[t])
        odo = np.zeros((n, 3))  # the odometry (1 % noise) composed, blind to the jump
        for t in range(1, n):
            true_inc = between(truth[t - 1], truth[t]) if t != k else inc[t]
            odo[t] = compose(odo[t - 1], true_inc * (1 + rng.normal(0, 0.01, 3)))
        ev, = _scored(odo, truth, [k])
        assert not ev.map_form
