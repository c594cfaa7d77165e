"""``ratslam2 import bag`` end to end: a bag written with rosbags becomes an episode that
``ratslam2 compare`` replays; bad input is one line and exit code 2."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("rosbags")

from analysis.cli import main  # noqa: E402
from analysis.run.results import load_runs  # noqa: E402
from scenarios.episode import Episode  # noqa: E402

_spec = importlib.util.spec_from_file_location(
    "bag_writer", Path(__file__).parents[1] / "scenarios" / "bag_writer.py")
bag_writer = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(bag_writer)

TOPICS = ["--odometry", "/odom", "--image", "/camera", "--truth", "/truth"]


@pytest.fixture
def bag(tmp_path):
    s = bag_writer.stream(n=15)
    return bag_writer.write_bag(tmp_path / "drive.bag", "ros1", bag_writer.stream_topics("ros1", s))


def test_import_then_compare_replays_the_bag(tmp_path, bag, capsys):
    out = tmp_path / "episodes" / "drive.npz"
    assert main(["import", "bag", str(bag), *TOPICS, "--landmarks", "/landmarks",
                 "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "14 steps" in printed and "5 images" in printed and str(out) in printed
    ep = Episode.load(out)
    assert len(ep) == 14 and ep.scenario == "drive" and len(ep.images) == 5
    results = tmp_path / "results"
    assert main(["compare", "--scenarios", str(out), "--estimators", "odometry", "--seeds", "1",
                 "--out", str(results), "--workers", "1", "--no-progress"]) == 0
    runs = load_runs(results)
    assert len(runs) == 1 and runs.n_steps.iloc[0] == 14
    # the bag's odometry is exact and the truth starts where the estimator does: no error
    np.testing.assert_allclose(runs.ate_m, 0.0, atol=1e-6)
    assert str(out) in capsys.readouterr().out
    # the figures draw an imported episode from its setup's bounds (it has no scenario spec)
    png = tmp_path / "drive.png"
    assert main(["scenarios", "show", str(out), "--out", str(png)]) == 0 and png.stat().st_size > 0
    assert main(["report", str(results)]) == 0
    assert "figures/trajectories_drive.png" in (results / "report" / "report.md").read_text()


def test_out_folder_and_name_stay_inside_the_folder(tmp_path, bag, capsys):
    folder = tmp_path / "eps"
    folder.mkdir()
    assert main(["import", "bag", str(bag), *TOPICS, "--out", str(folder),
                 "--name", "../../escape"]) == 0
    written = [p for p in tmp_path.rglob("*.npz")]
    assert len(written) == 1 and written[0].parent == folder
    assert Episode.load(written[0]).scenario == "../../escape"


def test_images_imported_at_the_size_asked_for(tmp_path, bag):
    out = tmp_path / "small.npz"
    assert main(["import", "bag", str(bag), *TOPICS, "--image-size", "4x3", "--out", str(out)]) == 0
    ep = Episode.load(out)
    assert ep.images.shape[1:] == (3, 4, 3)
    assert (ep.setup.camera.width, ep.setup.camera.height) == (4, 3)


def test_odometry_noise_from_a_calibration(tmp_path, bag):
    from scenarios.odometry_model import load_calibration, shipped_calibrations

    name = shipped_calibrations()[0]
    out = tmp_path / "cal.npz"
    assert main(["import", "bag", str(bag), *TOPICS, "--odometry-noise", name,
                 "--out", str(out)]) == 0
    assert Episode.load(out).setup.odometry_noise == load_calibration(name).noise


def _fails(capsys, argv, *fragments):
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("ratslam2: error:")
    for f in fragments:
        assert f in err, err


def test_bad_input_is_one_line_exit_2(tmp_path, bag, capsys):
    out = tmp_path / "x.npz"
    _fails(capsys, ["import", "bag", str(tmp_path / "missing.bag"), *TOPICS, "--out", str(out)],
           "no such file")
    junk = tmp_path / "junk.bag"
    junk.write_bytes(b"\x00" * 64)
    _fails(capsys, ["import", "bag", str(junk), *TOPICS, "--out", str(out)], "not a ROS 1 or ROS 2 bag")
    _fails(capsys, ["import", "bag", str(bag), "--odometry", "/wheels", "--image", "/camera",
                    "--truth", "/truth", "--out", str(out)],
           "no odometry topic '/wheels'", "/odom (nav_msgs/msg/Odometry)")
    _fails(capsys, ["import", "bag", str(bag), "--odometry", "/odom", "--image", "/truth",
                    "--truth", "/truth", "--out", str(out)],
           "image topic '/truth' has type nav_msgs/msg/Odometry")
    _fails(capsys, ["import", "bag", str(bag), *TOPICS, "--odometry-noise", "no-such-calibration",
                    "--out", str(out)], "unknown odometry calibration")
    _fails(capsys, ["import", "bag", str(bag), *TOPICS, "--camera-fov", "0", "--out", str(out)],
           "BagImportConfig.camera_field_of_view")
    for size in ("4by3", "0x3", "4x", "4x3.5"):
        _fails(capsys, ["import", "bag", str(bag), *TOPICS, "--image-size", size, "--out", str(out)],
               "--image-size must be WIDTHxHEIGHT", repr(size))
    _fails(capsys, ["import", "bag", str(bag), *TOPICS, "--max-truth-gap", "0", "--out", str(out)],
           "BagImportConfig.max_truth_gap")
    assert not out.exists()
    s = bag_writer.stream(n=6)
    stamps = s["odo_ns"].copy()
    stamps[3] = stamps[1]
    backwards = bag_writer.write_bag(tmp_path / "back.bag", "ros1",
                                     bag_writer.stream_topics("ros1", {**s, "odo_ns_header": stamps}))
    _fails(capsys, ["import", "bag", str(backwards), *TOPICS, "--out", str(out)],
           "odometry topic '/odom': stamps must increase, message 3")
    assert not out.exists()
    for role, key in (("odometry", "odo"), ("truth", "truth")):
        s = bag_writer.stream(n=6)
        s[key] = s[key].copy()
        s[key][3, 0] = np.nan
        nan_bag = bag_writer.write_bag(tmp_path / f"nan-{role}.bag", "ros1", bag_writer.stream_topics("ros1", s))
        _fails(capsys, ["import", "bag", str(nan_bag), *TOPICS, "--out", str(out)],
               f"{role} message 3", "not finite")
        assert not out.exists()


def test_a_missing_argument_is_a_usage_error(capsys, bag):
    with pytest.raises(SystemExit) as exc:
        main(["import", "bag", str(bag), "--odometry", "/odom"])
    assert exc.value.code == 2
    assert "--image" in capsys.readouterr().err
