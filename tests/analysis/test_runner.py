"""The runner: one run's folder and row, resume, pools and executors, failures leave nothing."""

from __future__ import annotations

import concurrent.futures as cf
import math

import numpy as np
import pandas as pd
import pytest
from synthetic_episode import make_episode

from analysis.evaluate import metrics
from analysis.run.estimators import EstimatorSpec
from analysis.run.results import (
    RUNS_COLUMNS,
    TRAJECTORY_COLUMNS,
    load_run,
    load_runs,
    load_trajectory,
    read_tum,
)
from analysis.run.runner import RunSpec, replay, run_many, run_one
from ratslam2.core.interface import Estimate, NotResetError, Odometry, Pose2, Sensor

ODO = EstimatorSpec("odometry")


@pytest.fixture
def episode_path(tmp_path):
    return str(make_episode().save(tmp_path / "eps" / "loop.npz"))


def _dead_reckon(episode):
    pose, out = episode.initial_pose, []
    for row in episode.odometry:
        pose = pose.compose(Odometry(*row))
        out.append(pose.as_array())
    return np.array(out)


def test_run_id_is_folder_safe_and_distinct():
    a = RunSpec(EstimatorSpec("odometry", "no-covariance"), "long-tour", 0)
    assert a.run_id == "odometry-no-covariance__long-tour__s0"
    b = RunSpec(ODO, "some/dir/my spec.toml", 2)
    c = RunSpec(ODO, "other/my spec.toml", 2)
    assert "/" not in b.run_id and " " not in b.run_id
    assert b.run_id != c.run_id
    with pytest.raises(ValueError, match="seed"):
        RunSpec(ODO, "x", -1)


def test_run_one_writes_a_complete_folder_and_scores_dead_reckoning(tmp_path, episode_path):
    episode = make_episode()
    spec = RunSpec(ODO, episode_path, 4)
    row = run_one(spec, tmp_path / "out")
    assert set(RUNS_COLUMNS) <= set(row)
    expected = _dead_reckon(episode)
    assert row["ate_m"] == pytest.approx(metrics.ate(expected, episode.truth))
    assert row["final_error_m"] == pytest.approx(metrics.final_error(expected, episode.truth))
    assert row["kidnaps"] == 1 and row["kidnaps_recovered"] == 0
    assert math.isnan(row["steps_to_recover"])
    assert row["estimator"] == "odometry" and row["seed"] == 4 and row["n_steps"] == len(episode)

    record = load_run(tmp_path / "out", spec.run_id)
    assert record["estimator"]["config"]["propagate_covariance"] is True
    assert record["spec_hash"] == episode.spec_hash
    assert all(isinstance(v, (int, float)) for v in record["metrics"].values())
    assert record["metrics"]["ate_se2_m"] <= record["metrics"]["ate_m"] + 1e-12
    assert set(record["provenance"]) >= {"git_commit", "git_dirty", "versions", "platform", "created_utc"}
    assert {"python", "numpy", "scipy", "pybullet", "filterpy", "gtsam", "ratslam2"} <= set(record["provenance"]["versions"])
    (event,) = record["kidnap_events"]
    assert event["step"] == 25 and event["recovered"] is False and event["steps_to_recover"] is None
    # The kidnap moved the robot back to the start; dead reckoning keeps going from where it was.
    assert event["error_after_m"] > 0.5 > event["error_before_m"]

    traj = load_trajectory(tmp_path / "out", spec.run_id)
    assert tuple(traj.columns[: len(TRAJECTORY_COLUMNS)]) == TRAJECTORY_COLUMNS
    np.testing.assert_allclose(traj[["x", "y"]].to_numpy(), expected[:, :2], atol=1e-12)
    assert traj["info_distance_m"].iloc[-1] == pytest.approx(np.hypot(*episode.odometry[:, :2].T).sum())
    _, est = read_tum(tmp_path / "out" / "runs" / spec.run_id / "estimate.tum")
    _, tru = read_tum(tmp_path / "out" / "runs" / spec.run_id / "truth.tum")
    assert metrics.ate(est, tru) == pytest.approx(row["ate_m"])
    assert not list((tmp_path / "out" / "runs").glob(".*"))  # no temporaries left


def _mtimes(out):
    return {p.parent.name: p.stat().st_mtime_ns for p in (out / "runs").glob("*/run.json")}


def test_run_many_resumes_skipping_finished_runs_and_redoes_partial_ones(tmp_path, episode_path):
    out = tmp_path / "out"
    other = str(make_episode(kidnap_step=None, seed=1).save(tmp_path / "eps" / "line.npz"))
    specs = [RunSpec(e, sc, s) for sc in (episode_path, other)
             for e in (ODO, EstimatorSpec("odometry", "no-covariance")) for s in range(2)]
    first = run_many(specs, out, workers=1, progress=False)
    assert list(first["run_id"]) == [s.run_id for s in specs]
    pd.testing.assert_frame_equal(first, load_runs(out))
    before = _mtimes(out)

    second = run_many(specs, out, workers=1, progress=False)
    pd.testing.assert_frame_equal(first, second)
    assert _mtimes(out) == before  # nothing was rerun

    # A run killed half-way: its folder lacks run.json (and a temporary lies beside it).
    victim = specs[1].run_id
    (out / "runs" / victim / "run.json").unlink()
    (out / "runs" / f".{victim}.tmp-dead").mkdir()
    third = run_many(specs, out, workers=1, progress=False)
    after = _mtimes(out)
    assert {k for k in after if after[k] != before.get(k)} == {victim}
    assert not (out / "runs" / f".{victim}.tmp-dead").exists()
    cols = [c for c in third.columns if c != "ms_per_step"]
    pd.testing.assert_frame_equal(first[cols], third[cols])


def test_changed_configuration_is_rerun(tmp_path, episode_path):
    out = tmp_path / "out"
    run_many([RunSpec(ODO, episode_path, 0)], out, workers=1, progress=False)
    before = _mtimes(out)
    tweaked = EstimatorSpec("odometry", params={"initial_sigma_xy": 0.2}, label="odometry")
    run_many([RunSpec(tweaked, episode_path, 0)], out, workers=1, progress=False)
    assert _mtimes(out) != before
    assert load_run(out, RunSpec(ODO, episode_path, 0).run_id)["estimator"]["params"] == {"initial_sigma_xy": 0.2}


def test_runs_csv_keeps_rows_of_earlier_requests(tmp_path, episode_path):
    out = tmp_path / "out"
    run_many([RunSpec(ODO, episode_path, 0)], out, workers=1, progress=False)
    table = run_many([RunSpec(ODO, episode_path, 1)], out, workers=1, progress=False)
    assert list(table["seed"]) == [1]
    assert sorted(load_runs(out)["seed"]) == [0, 1]


def _strip(df):
    return df.drop(columns=["ms_per_step"]).sort_values("run_id").reset_index(drop=True)


def test_process_pool_and_dask_executor_give_the_inline_table(tmp_path, episode_path):
    specs = [RunSpec(ODO, episode_path, s) for s in range(3)]
    inline = run_many(specs, tmp_path / "a", workers=1, progress=False)
    pooled = run_many(specs, tmp_path / "b", workers=2, progress=False)
    pd.testing.assert_frame_equal(_strip(inline), _strip(pooled))
    with cf.ThreadPoolExecutor(2) as ex:
        threaded = run_many(specs, tmp_path / "c", executor=ex, progress=False)
    pd.testing.assert_frame_equal(_strip(inline), _strip(threaded))

    distributed = pytest.importorskip("distributed")
    with distributed.Client(processes=False, n_workers=1, threads_per_worker=2, dashboard_address=None) as client:
        dasked = run_many(specs, tmp_path / "d", executor=client.get_executor(), progress=False)
    pd.testing.assert_frame_equal(_strip(inline), _strip(dasked))


def test_nan_odometry_fails_in_one_line_and_writes_nothing(tmp_path):
    ep = make_episode()
    ep.odometry[7, 0] = np.nan
    path = str(ep.save(tmp_path / "nan.npz"))
    out = tmp_path / "out"
    with pytest.raises(ValueError, match=r"step 7: .*Odometry.dx must be a finite number") as info:
        run_many([RunSpec(ODO, path, 0)], out, workers=1, progress=False)
    assert "\n" not in str(info.value)
    assert not out.exists()


def test_failing_estimator_in_a_pool_fails_in_one_line_and_leaves_no_folder(tmp_path, episode_path):
    out = tmp_path / "out"
    bad = EstimatorSpec("synthetic_episode:ExplodingEstimator")
    specs = [RunSpec(bad, episode_path, 0), RunSpec(bad, episode_path, 1)]
    with pytest.raises(ValueError, match=r"step 3: ZeroDivisionError: boom") as info:
        run_many(specs, out, workers=2, progress=False)
    assert "\n" not in str(info.value)
    assert not (out / "runs.csv").exists()
    assert not list(out.glob("runs/*"))


def test_distinct_runs_with_one_id_are_refused(tmp_path, episode_path):
    a = RunSpec(EstimatorSpec("odometry", label="dr"), episode_path, 0)
    b = RunSpec(EstimatorSpec("odometry", "no-covariance", label="dr"), episode_path, 0)
    with pytest.raises(ValueError, match="share the id"):
        run_many([a, b], tmp_path / "out", workers=1, progress=False)


class SeeingOdometry:
    """Dead reckoning that records what each step carried (class attribute ``seen``)."""

    name = "seeing"
    uses = frozenset({Sensor.ODOMETRY})
    config_class = None
    presets = {}
    seen: list = []

    def reset(self, initial_pose, seed, setup):
        self.pose = initial_pose

    def step(self, step):
        if not hasattr(self, "pose"):
            raise NotResetError("SeeingOdometry")
        type(self).seen.append((step.image is not None, len(step.landmarks), step.odometry.dx))
        self.pose = self.pose.compose(step.odometry)
        return Estimate(self.pose)


class SeeingEverything(SeeingOdometry):
    name = "seeing-all"
    uses = frozenset(Sensor)


def _episode_with_images_and_landmarks():
    import dataclasses

    ep = make_episode(n=12, kidnap_step=None)
    images = np.random.default_rng(0).integers(0, 256, size=(12, 4, 6, 3), dtype=np.uint8)
    landmarks = np.array([[k, 1, 2.0, 0.1] for k in range(12)], dtype=float)
    return dataclasses.replace(ep, images=images, landmarks=landmarks)


def test_an_odometry_only_estimator_never_sees_an_image_or_a_landmark(monkeypatch):
    ep = _episode_with_images_and_landmarks()
    monkeypatch.setattr(SeeingOdometry, "seen", [])
    replay(EstimatorSpec(f"{__name__}:SeeingOdometry"), ep, 0)
    assert SeeingOdometry.seen == [(False, 0, dx) for dx in ep.odometry[:, 0]]
    monkeypatch.setattr(SeeingOdometry, "seen", [])  # the subclass appends to the same list
    replay(EstimatorSpec(f"{__name__}:SeeingEverything"), ep, 0)
    assert SeeingOdometry.seen == [(True, 1, dx) for dx in ep.odometry[:, 0]]


def test_a_users_class_name_labels_its_rows(tmp_path, episode_path):
    run_many([RunSpec(EstimatorSpec(f"{__name__}:SeeingOdometry"), episode_path, 0)], tmp_path / "out",
             workers=1, progress=False)
    assert list(load_runs(tmp_path / "out")["estimator"]) == ["seeing"]


def test_each_step_is_validated_once_when_built(monkeypatch):
    from ratslam2.core.interface import Step

    calls = []
    original = Step.__post_init__

    def counting(step):
        calls.append(step.t)
        return original(step)

    monkeypatch.setattr(Step, "__post_init__", counting)
    ep = make_episode(n=9, kidnap_step=None)
    replay(ODO, ep, 0)  # odometry only: restricting each step drops its image and readings
    assert calls == list(ep.times)


def test_estimator_gets_the_third_spawned_seed(tmp_path, episode_path, monkeypatch):
    from baselines.odometry import DeadReckoning

    seen = []
    original = DeadReckoning.reset

    def spy(self, pose, seed, setup):
        seen.append((pose, seed))
        return original(self, pose, seed, setup)

    monkeypatch.setattr(DeadReckoning, "reset", spy)
    run_one(RunSpec(ODO, episode_path, 9), tmp_path / "out")
    (pose, seed), = seen
    assert pose == Pose2(1.0, 1.0, 0.0)
    assert seed.entropy == 9 and seed.spawn_key == (2,)


def _landmark_episode(identities: bool = True):
    """The contract's synthetic world as a recorded Episode (true ids kept in the table)."""
    from dataclasses import replace

    from ratslam2.core.contract import synthetic_episode
    from scenarios.episode import Episode

    syn = synthetic_episode(60, 2)
    setup = replace(syn.setup, camera=None,
                    landmark_sensor=replace(syn.setup.landmark_sensor, identities=identities))
    rows = [[k, o.id, o.range, o.bearing] for k, s in enumerate(syn.steps) for o in s.landmarks]
    return Episode(
        scenario="synthetic-landmarks", spec_hash=f"lm-{identities}", seed=0, spec={"name": "lm"},
        setup=setup, initial_pose=syn.initial_pose, times=np.array([s.t for s in syn.steps]),
        odometry=np.array([[*s.odometry.as_array(), s.odometry.dt] for s in syn.steps]),
        truth=syn.truth, landmarks=np.array(rows, dtype=float).reshape(-1, 4),
    )


def test_association_correct_is_scored_for_estimators_that_associate(tmp_path):
    path = str(_landmark_episode().save(tmp_path / "lm.npz"))
    specs = [RunSpec(EstimatorSpec("ekf", p), path, 0) for p in ("map", "map-nn", "nn")]
    table = run_many(specs, tmp_path / "out", workers=1, progress=False).set_index("estimator")
    assert math.isnan(table.loc["ekf:map", "association_correct"])
    assert 0.9 < table.loc["ekf:map-nn", "association_correct"] <= 1.0
    assert 0.9 < table.loc["ekf:nn", "association_correct"] <= 1.0
    record = load_run(tmp_path / "out", specs[1].run_id)
    assert 0.0 <= record["metrics"]["association_dropped"] < 0.1


def test_an_episode_without_identities_hides_ids_and_a_known_id_estimator_fails_at_reset(tmp_path):
    ep = _landmark_episode(identities=False)
    assert all(o.id is None for s in ep.steps() for o in s.landmarks)
    path = str(ep.save(tmp_path / "blind.npz"))
    with pytest.raises(ValueError, match="building the estimator: ValueError: EKF with EKFConfig.association"):
        run_one(RunSpec(EstimatorSpec("ekf", "map"), path, 0), tmp_path / "out")
    row = run_one(RunSpec(EstimatorSpec("ekf", "map-nn"), path, 0), tmp_path / "out")
    assert row["association_correct"] > 0.9
