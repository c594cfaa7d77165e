"""``compare --record-belief`` (the belief file, each kind) and ``ratslam2 animate`` (frames, bad input)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from analysis.cli import main
from analysis.report.plots.animation import frame_steps
from analysis.run.belief_recording import (
    BELIEF_FILE,
    MAX_PARTICLES,
    BeliefRecorder,
    arena_grid,
    load_belief,
    rebin_mass,
    subsample_particles,
)
from analysis.run.estimators import EstimatorSpec, parse_estimator
from analysis.run.runner import RunSpec, run_many
from ratslam2.core.interface import (
    Estimate,
    Odometry,
    Pose2,
)
from ratslam2.core.readouts import GaussianBelief, GridBelief2D, ParticleBelief
from ratslam2.core.seeds import split_run_seed
from ratslam2.core.setup import CameraSetup, LandmarkSensorSetup, OdometryNoise, SensorSetup
from scenarios.episode import Episode, Kidnap

LANDMARKS = {0: (1.0, 4.0), 1: (4.0, 4.0), 2: (4.0, 1.0), 3: (1.0, 1.0)}


def _episode(n: int = 24, kidnap_at: int = 12, seed: int = 0) -> Episode:
    """An arc in a 5 m arena with camera images (noise), landmark readings and one kidnap."""
    rng = np.random.default_rng(seed)
    inc = np.tile([0.12, 0.0, 0.12], (n, 1))
    start = pose = Pose2(2.5, 1.5, 0.0)
    truth, kidnaps, rows = np.empty((n, 3)), [], []
    for i in range(n):
        if i == kidnap_at:
            pose = Pose2(1.5, 3.0, 0.0)
            kidnaps.append(Kidnap(i, pose))
        pose = pose.compose(Odometry(*inc[i], 0.1))
        truth[i] = pose.as_array()
        for lid, (lx, ly) in LANDMARKS.items():
            r = math.hypot(lx - pose.x, ly - pose.y)
            rows.append([i, lid, r, math.atan2(ly - pose.y, lx - pose.x) - pose.theta])
    odo = np.column_stack([inc + rng.normal(0, [0.004, 0.004, 0.008], inc.shape), np.full(n, 0.1)])
    return Episode(
        scenario="arc", spec_hash=f"arc-{seed}", seed=seed, spec={"name": "arc"},
        setup=SensorSetup(
            dt=0.1, bounds=(0.0, 0.0, 5.0, 5.0),
            odometry_noise=OdometryNoise(translation_floor=0.004, rotation_floor=0.008),
            landmark_sensor=LandmarkSensorSetup(8.0, 2 * math.pi, 0.05, 0.02),
            camera=CameraSetup(64, 48, math.radians(90)),
            landmark_map=LANDMARKS,
        ),
        initial_pose=start, times=0.1 * np.arange(1, n + 1), odometry=odo, truth=truth,
        landmarks=np.array(rows, dtype=float),
        images=rng.integers(0, 256, (n, 48, 64, 3), dtype=np.uint8),
        kidnaps=tuple(kidnaps),
    )


# RatSLAM 2.0's grid loop (the report's system) has a grid belief; with the experience map (ours)
# the grid is a point and the belief is the map pose's drift Gaussian
ESTIMATORS = {"ratslam2": "gaussian", "ratslam2:report": "grid", "mcl:augmented": "particles",
              "ekf:map": "gaussian", "odometry": "gaussian", "ratslam": "none"}


def _estimator(name: str) -> EstimatorSpec:
    """The estimator; RatSLAM 2.0 on a small scaffold (Table 3's takes seconds to build)."""
    if name.startswith("ratslam2"):
        small = {"scaffold": {"modules": [[3, 3, 3], [4, 4, 4]], "n_h": 100}}
        preset = name.partition(":")[2] or None
        return EstimatorSpec("ratslam2", preset=preset, params=small, label=name)
    return parse_estimator(name)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """The arc episode run by every estimator kind, with and without the belief recorded."""
    root = tmp_path_factory.mktemp("belief")
    path = str(_episode().save(root / "arc.npz"))
    specs = [RunSpec(_estimator(name), path, 0) for name in ESTIMATORS]
    run_many(specs, root / "plain", workers=1, progress=False)
    run_many(specs, root / "rec", workers=1, progress=False, record_belief=True)
    return root, path, {name: spec.run_id for name, spec in zip(ESTIMATORS, specs)}


def test_belief_file_written_only_with_the_flag_and_runs_are_otherwise_identical(recorded):
    root, _, ids = recorded
    for run_id in ids.values():
        plain, rec = root / "plain" / "runs" / run_id, root / "rec" / "runs" / run_id
        assert not (plain / BELIEF_FILE).exists()
        assert (rec / BELIEF_FILE).is_file()
        names = sorted(p.name for p in rec.iterdir() if p.name != BELIEF_FILE)
        assert sorted(p.name for p in plain.iterdir()) == names
        # the trajectory does not depend on the recording
        plain_rows = (plain / "trajectory.csv").read_text().split("\n")
        assert plain_rows == (rec / "trajectory.csv").read_text().split("\n")


def test_a_finished_run_without_belief_is_redone_when_asked(recorded, tmp_path):
    _, path, _ = recorded
    spec = RunSpec(parse_estimator("odometry"), path, 1)
    run_many([spec], tmp_path, workers=1, progress=False)
    folder = tmp_path / "runs" / spec.run_id
    assert not (folder / BELIEF_FILE).exists()
    run_many([spec], tmp_path, workers=1, progress=False, record_belief=True)
    assert (folder / BELIEF_FILE).is_file()


def test_each_estimator_records_its_kind(recorded):
    root, _, ids = recorded
    for name, kind in ESTIMATORS.items():
        belief = load_belief(root / "rec" / "runs" / ids[name] / BELIEF_FILE)
        assert belief.kind == kind, name
        assert belief.n_steps == 24
        at = belief.at(20)
        expected = {"grid": GridBelief2D, "particles": ParticleBelief, "gaussian": GaussianBelief}.get(kind)
        assert (at is None) if expected is None else isinstance(at, expected), name
    # the EKF's recorded covariance is its Estimate.covariance's position block
    ekf = load_belief(root / "rec" / "runs" / ids["ekf:map"] / BELIEF_FILE)
    np.testing.assert_allclose(ekf.arrays["cov"], ekf.arrays["pose_cov"][:, :2, :2], rtol=1e-6)
    mcl = load_belief(root / "rec" / "runs" / ids["mcl:augmented"] / BELIEF_FILE)
    assert mcl.arrays["particles_xy"].shape == (24, MAX_PARTICLES, 2)
    np.testing.assert_allclose(mcl.arrays["particles_w"].sum(axis=1), 1.0, rtol=1e-5)


def test_grid_rebinning_keeps_the_mass_and_finds_the_peak():
    xe, ye = np.linspace(-1, 6, 71), np.linspace(-1, 6, 71)  # 0.1 m cells
    d = np.zeros((70, 70))
    d[30, 42] = 0.7 / 0.01  # (x, y) = (3.25, 2.05)
    d[5, 5] = 0.3 / 0.01  # (x, y) = (-0.45, -0.45)
    belief = GridBelief2D(xe, ye, d)
    te, fe = arena_grid((0, 0, 5, 5), cells=10, margin=0.0)  # 0.5 m cells over the arena only
    mass, outside = rebin_mass(belief, te, fe)
    assert mass.shape == (10, 10)
    assert mass[4, 6] == pytest.approx(0.7)  # y 2.05 -> row 4, x 3.25 -> column 6
    assert outside == pytest.approx(0.3)


def test_particles_are_subsampled_by_weight():
    rng = np.random.default_rng(3)
    xy = rng.normal(size=(1000, 2))
    w = np.full(1000, 1e-6)
    w[7] = 1.0 - 999e-6
    picked, pw = subsample_particles(ParticleBelief(xy, w), k=50)
    assert len(picked) == 50 and pw.sum() == pytest.approx(1.0)
    assert (picked == xy[7]).all(axis=1).sum() >= 49  # nearly all mass on particle 7
    few, fw = subsample_particles(ParticleBelief(xy[:10], np.full(10, 0.1)), k=50)
    assert len(few) == 10 and np.allclose(fw, 0.1)


def test_recorder_refuses_a_belief_that_changes_kind():
    class Flip:
        kinds = [GaussianBelief([0, 0], np.eye(2)), ParticleBelief([[0, 0]], [1.0])]

        def belief(self):
            return self.kinds.pop(0)

    rec = BeliefRecorder(2, (0, 0, 1, 1))
    est, e = Flip(), Estimate(Pose2(0, 0, 0))
    rec.add(0, est, e)
    with pytest.raises(ValueError, match="changed kind"):
        rec.add(1, est, e)


@pytest.mark.parametrize("kind, args, match", [
    (GridBelief2D, ([0, 1], [0, 1], [[0.5]]), "integrate to 1"),
    (GridBelief2D, ([0, 1, 1], [0, 1], [[1.0, 0.0]]), "strictly increasing"),
    (GridBelief2D, ([0, 1], [0, 1], [[1.0, 0.0]]), "shape"),
    (ParticleBelief, ([[0, 0], [1, 1]], [0.2, 0.2]), "sum to 1"),
    (ParticleBelief, (np.zeros((0, 2)), np.zeros(0)), "at least one"),
    (GaussianBelief, ([0, 0], [[1, 0.5], [0, 1]]), "symmetric"),
    (GaussianBelief, ([0, 0], [[1, 0], [0, -1]]), "semi-definite"),
    (GaussianBelief, ([0, np.nan], np.eye(2)), "finite"),
])
def test_belief_kinds_validate(kind, args, match):
    with pytest.raises(ValueError, match=match):
        kind(*args)


def test_frame_steps_include_the_kidnap_and_the_last_step():
    steps = frame_steps(100, 10, [33])
    assert {0, 10, 32, 33, 90, 99} <= set(steps.tolist())
    assert len(frame_steps(1000)) <= 200 + 1
    with pytest.raises(ValueError, match="every"):
        frame_steps(10, 0)


def test_animate_renders_frames_of_a_short_run_to_gif(recorded, tmp_path, capsys):
    import shutil

    root, _, ids = recorded
    for name in ("ratslam2", "mcl:augmented", "ratslam"):
        run_dir = tmp_path / "runs" / ids[name]
        shutil.copytree(root / "rec" / "runs" / ids[name], run_dir)
        code = main(["animate", str(run_dir), "--every", "12", "--fps", "5"])
        assert code == 0, capsys.readouterr().err
        assert f"4 frames (24 steps) in {run_dir / 'animation.gif'}" in capsys.readouterr().out
        with Image.open(run_dir / "animation.gif") as im:  # the default output: beside the run
            assert im.n_frames == 4  # steps 0, 12 and the last, and 11 (before the kidnap)
            assert im.size == (880, 640)
            im.seek(2)
            frame = np.asarray(im.convert("RGB"))
        assert frame.std() > 10  # a drawn frame, not a blank one


def test_the_kidnap_shows_from_its_own_step_and_not_before(recorded):
    from analysis.report.plots.animation import animate_run
    from analysis.run.results import load_trajectory

    root, path, ids = recorded
    episode = Episode.load(path)
    (kidnap,) = episode.kidnaps
    trajectory = load_trajectory(root / "rec", ids["ekf:map"])
    steps = frame_steps(len(trajectory), 5, [kidnap.step])
    run = animate_run(episode, trajectory, None, steps, label="ekf:map")
    crosses = [a for a in run.figure.axes[0].lines if a.get_marker() == "X"]
    assert len(crosses) == 1
    shown = [step for step in steps if (run.draw(int(step)), crosses[0].get_visible())[1]]
    assert shown[0] == kidnap.step == 12  # the first frame with the kidnap is the kidnap's step
    assert shown == [s for s in steps if s >= kidnap.step]
    estimate = next(a for a in run.figure.axes[0].lines if a.get_label().startswith("estimate"))
    from analysis.report.plots.styles import estimator_style

    assert estimate.get_color() == estimator_style("ekf:map").color


def test_animate_writes_mp4_when_the_extra_is_installed(recorded, tmp_path):
    iio = pytest.importorskip("imageio.v3")
    pytest.importorskip("imageio_ffmpeg")
    root, _, ids = recorded
    out = tmp_path / "ekf.mp4"
    run_dir = root / "rec" / "runs" / ids["ekf:map"]
    assert main(["animate", str(run_dir), "--out", str(out), "--every", "12"]) == 0
    frames = iio.imread(out, index=None)
    assert frames.shape[0] == 4 and frames.shape[1:] == (640, 880, 3)


def test_animate_bad_input_is_one_line_exit_2(recorded, tmp_path, capsys):
    root, _, ids = recorded
    plain = root / "plain" / "runs" / ids["ratslam2"]
    rec = root / "rec" / "runs" / ids["ratslam2"]
    cases = [
        ([str(tmp_path)], "not a run folder"),
        ([str(plain), "--out", str(tmp_path / "a.gif")], "--record-belief"),
        ([str(rec), "--out", str(tmp_path / "a.avi")], "unknown format"),
        ([str(rec), "--out", str(tmp_path / "a.gif"), "--every", "0"], "--every"),
        ([str(rec), "--out", str(tmp_path / "a.gif"), "--fps", "0"], "--fps"),
    ]
    for argv, match in cases:
        assert main(["animate", *argv]) == 2, argv
        err = capsys.readouterr().err
        assert match in err and err.count("\n") == 1, err
    assert not list(tmp_path.glob("*.gif")) and not list(tmp_path.glob("*.avi"))
    broken = tmp_path / "runs" / "x"
    broken.mkdir(parents=True)
    (broken / "run.json").write_text('{"run_id": "x", "estimator": {}, "scenario": "s", "seed": 0, '
                                     '"spec_hash": "h"}')
    (broken / "trajectory.csv").write_text("step\n0\n")
    (broken / BELIEF_FILE).write_bytes(b"not a zip")
    assert main(["animate", str(broken)]) == 2
    err = capsys.readouterr().err
    assert "not a readable belief file" in err and err.count("\n") == 1


def test_animate_mp4_without_the_extra_names_it(recorded, tmp_path, capsys, monkeypatch):
    import sys

    root, _, ids = recorded
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)  # makes the import fail
    run_dir = root / "rec" / "runs" / ids["ekf:map"]
    assert main(["animate", str(run_dir), "--out", str(tmp_path / "a.mp4")]) == 2
    err = capsys.readouterr().err
    assert "ratslam2[animate]" in err and err.count("\n") == 1
    assert not (tmp_path / "a.mp4").exists()


@pytest.mark.parametrize("name", ["ratslam2", "mcl", "ekf:map"])
def test_belief_before_reset_is_refused_and_after_it_matches_the_estimate(name):
    from ratslam2.core.interface import NotResetError, restrict_step

    est = _estimator(name).build()
    with pytest.raises(NotResetError, match=r"\.belief called before reset"):
        est.belief()
    episode = _episode(n=6)
    est.reset(episode.initial_pose, split_run_seed(0).estimator, episode.setup)  # the runner's seed
    for i in range(6):
        estimate = est.step(restrict_step(episode.step(i), est.uses))
    belief = est.belief()
    if isinstance(belief, GaussianBelief):
        np.testing.assert_allclose(belief.mean, [estimate.pose.x, estimate.pose.y])
        np.testing.assert_allclose(belief.cov, estimate.covariance[:2, :2])
    elif isinstance(belief, ParticleBelief):
        mean = belief.weights @ belief.xy  # MCL's estimate is the weighted mean before resampling
        assert np.hypot(*(mean - [estimate.pose.x, estimate.pose.y])) < 0.2
    else:
        assert isinstance(belief, GridBelief2D)
        assert belief.mass().sum() == pytest.approx(1.0)
        # the grid's mode lies near the decoded position (cells of 1 / cells_per_metre)
        j, i = np.unravel_index(np.argmax(belief.density), belief.density.shape)
        xc = 0.5 * (belief.x_edges[i] + belief.x_edges[i + 1])
        yc = 0.5 * (belief.y_edges[j] + belief.y_edges[j + 1])
        truth = episode.truth[-1]
        assert np.hypot(xc - truth[0], yc - truth[1]) < 0.5


def test_animate_records_into_no_cache_a_results_file_names(tmp_path, capsys):
    """A belief.npz whose episode cache names a folder elsewhere: animate refuses instead of
    recording the episode there; --cache still works."""
    import numpy as np

    cache = tmp_path / "cache"
    assert main(["compare", "--scenarios", "tiny", "--estimators", "odometry", "--seeds", "1",
                 "--record-belief", "--cache", str(cache), "--out", str(tmp_path / "out"),
                 "--workers", "1", "--no-progress"]) == 0
    run = next((tmp_path / "out" / "runs").iterdir())
    with np.load(run / BELIEF_FILE) as data:
        arrays = {k: data[k] for k in data.files}
    elsewhere = tmp_path / "elsewhere"
    arrays["meta_episode_cache"] = np.array(str(elsewhere))
    with open(run / BELIEF_FILE, "wb") as fh:
        np.savez(fh, **arrays)
    capsys.readouterr()
    assert main(["animate", str(run), "--out", str(tmp_path / "a.gif")]) == 2
    err = capsys.readouterr().err
    assert "does not hold the run's episode" in err and err.count("\n") == 1
    assert not elsewhere.exists() and not (tmp_path / "a.gif").exists()
    assert main(["animate", str(run), "--out", str(tmp_path / "a.gif"), "--cache", str(cache)]) == 0
