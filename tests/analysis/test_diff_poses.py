"""ratslam2 diff-poses: two results folders' per-step poses, run by run."""

import math

import numpy as np
import pandas as pd
import pytest

from analysis.cli import main
from analysis.gate.poses import by_estimator, pose_differences


def _folder(root, runs):
    """A results folder holding ``runs``: run id -> (estimator, (n, 3) poses)."""
    root.mkdir()
    pd.DataFrame({"run_id": list(runs), "estimator": [e for e, _ in runs.values()]}).to_csv(
        root / "runs.csv", index=False)
    for run_id, (_, poses) in runs.items():
        (root / "runs" / run_id).mkdir(parents=True)
        frame = pd.DataFrame(poses, columns=["x", "y", "theta"])
        frame.insert(0, "step", range(len(poses)))
        frame["true_x"] = 0.0
        frame.to_csv(root / "runs" / run_id / "trajectory.csv", index=False)
    return root


POSES = np.array([[0.0, 0.0, 0.1], [1.0, 0.5, 3.0], [2.0, 1.0, math.pi - 1e-9]])


def test_identical_folders_are_identical_bit_for_bit(tmp_path, capsys):
    runs = {"a__s__s0": ("a", POSES), "b__s__s0": ("b", POSES + 1.0)}
    before, after = _folder(tmp_path / "before", runs), _folder(tmp_path / "after", runs)
    assert main(["diff-poses", str(before), str(after)]) == 0
    assert "2 runs compared, 2 identical bit for bit; largest difference 0 m, 0 rad" in capsys.readouterr().out


def test_a_moved_step_is_found_with_its_size_and_a_heading_across_pi_is_not_a_jump(tmp_path, capsys):
    moved = POSES.copy()
    moved[1, :2] += (3e-4, 4e-4)  # 5e-4 m away
    moved[2, 2] = -math.pi + 1e-9  # the same heading, written on the other side of the cut
    before = _folder(tmp_path / "before", {"a__s__s0": ("a", POSES)})
    after = _folder(tmp_path / "after", {"a__s__s0": ("a", moved)})
    (diff,), only_before, only_after = pose_differences(before, after)
    assert not diff.identical and only_before == only_after == []
    assert diff.position_m == pytest.approx(5e-4)
    assert diff.heading_rad == pytest.approx(2e-9, abs=1e-12)
    assert main(["diff-poses", str(before), str(after)]) == 1
    assert "differs: a__s__s0" in capsys.readouterr().out
    assert main(["diff-poses", str(before), str(after), "--tolerance", "1e-3"]) == 0


def test_runs_only_one_folder_holds_fail_unless_allowed(tmp_path):
    before = _folder(tmp_path / "before", {"a__s__s0": ("a", POSES), "a__s__s1": ("a", POSES)})
    after = _folder(tmp_path / "after", {"a__s__s0": ("a", POSES), "a__t__s0": ("a", POSES)})
    diffs, only_before, only_after = pose_differences(before, after)
    assert [d.run_id for d in diffs] == ["a__s__s0"]
    assert only_before == ["a__s__s1"] and only_after == ["a__t__s0"]
    assert main(["diff-poses", str(before), str(after)]) == 1
    assert main(["diff-poses", str(before), str(after), "--allow-missing"]) == 0


def test_runs_of_different_lengths_differ(tmp_path):
    before = _folder(tmp_path / "before", {"a__s__s0": ("a", POSES)})
    after = _folder(tmp_path / "after", {"a__s__s0": ("a", POSES[:2])})
    table = by_estimator(pose_differences(before, after)[0])
    assert table.identical.tolist() == [0] and math.isinf(table.position_m.iloc[0])


@pytest.mark.parametrize("args, message", [
    (["--tolerance", "-1"], "--tolerance must be a finite number >= 0, got -1.0"),
    (["--tolerance", "nan"], "--tolerance must be a finite number >= 0, got nan"),
])
def test_bad_tolerance_is_one_line_and_exit_2(tmp_path, capsys, args, message):
    before = _folder(tmp_path / "before", {"a__s__s0": ("a", POSES)})
    assert main(["diff-poses", str(before), str(before), *args]) == 2
    err = capsys.readouterr().err.strip()
    assert err.endswith(message) and "\n" not in err


def test_a_folder_without_runs_is_one_line_and_exit_2(tmp_path, capsys):
    before = _folder(tmp_path / "before", {"a__s__s0": ("a", POSES)})
    assert main(["diff-poses", str(before), str(tmp_path / "none")]) == 2
    assert "no runs.csv (not a results folder)" in capsys.readouterr().err
