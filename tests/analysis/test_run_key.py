"""Runs are keyed by the code that made them: an edited estimator runs again, an unchanged tree
reuses every run, ``--rerun`` redoes them, and a run made before the key existed is stale."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from synthetic_episode import make_episode

from analysis.cli import main
from analysis.run.code_key import code_key, source_files

MODULE = '''
from ratslam2.core.interface import Estimate, Sensor
from keyed_helper import SCALE


class Keyed:
    name = "keyed"
    uses = frozenset({Sensor.ODOMETRY})
    config_class = None
    presets = {}

    def reset(self, initial_pose, seed, setup):
        self.pose = initial_pose

    def step(self, step):
        self.pose = self.pose.compose(step.odometry)
        return Estimate(self.pose)
'''


@pytest.fixture
def world(tmp_path, monkeypatch):
    (tmp_path / "keyed_mod.py").write_text(MODULE)
    (tmp_path / "keyed_helper.py").write_text("SCALE = 1.0\n")
    (tmp_path / "unrelated.py").write_text("X = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    ep = make_episode(n=20, kidnap_step=None, seed=0).save(tmp_path / "ep.npz")
    return tmp_path, ep


def _compare(tmp_path, ep, capsys, *extra):
    for name in ("keyed_mod", "keyed_helper"):
        sys.modules.pop(name, None)  # a fresh process would import the edited file
    capsys.readouterr()
    code = main(["compare", "--scenarios", str(ep), "--estimators", "keyed_mod:Keyed", "--seeds", "2",
                 "--workers", "1", "--no-progress", "--out", str(tmp_path / "out"), *extra])
    assert code == 0
    return [line for line in capsys.readouterr().out.splitlines() if line.startswith(("reusing", "running"))]


def _keys(tmp_path):
    return sorted(json.loads(p.read_text())["code_key"] for p in (tmp_path / "out" / "runs").glob("*/run.json"))


def test_unchanged_code_reuses_every_run_and_edited_code_runs_again(world, capsys):
    tmp_path, ep = world
    assert _compare(tmp_path, ep, capsys) == ["reusing 0 of 2 runs (finished before with the same configuration and code)"]
    first = _keys(tmp_path)
    assert _compare(tmp_path, ep, capsys)[0].startswith("reusing 2 of 2 runs")
    (tmp_path / "unrelated.py").write_text("X = 2  # an unrelated edit\n")
    assert _compare(tmp_path, ep, capsys)[0].startswith("reusing 2 of 2 runs")

    # the estimator's configuration is unchanged (it has none); its code changes
    source = (tmp_path / "keyed_mod.py").read_text()
    (tmp_path / "keyed_mod.py").write_text(source.replace("compose(step.odometry)",
                                                          "compose(step.odometry)  # edited"))
    line = _compare(tmp_path, ep, capsys)[0]
    assert line.startswith("reusing 0 of 2 runs") and "2 finished with this configuration but other code" in line
    second = _keys(tmp_path)
    assert len(set(second)) == 1 and set(second) != set(first)

    # a module it imports counts too
    (tmp_path / "keyed_helper.py").write_text("SCALE = 2.0  # edited\n")
    assert _compare(tmp_path, ep, capsys)[0].startswith("reusing 0 of 2")
    assert _compare(tmp_path, ep, capsys)[0].startswith("reusing 2 of 2")
    assert _compare(tmp_path, ep, capsys, "--rerun") == ["running all 2 runs again (--rerun)"]


def test_a_run_recorded_without_a_code_key_is_run_again(world, capsys):
    tmp_path, ep = world
    _compare(tmp_path, ep, capsys)
    for path in (tmp_path / "out" / "runs").glob("*/run.json"):
        record = json.loads(path.read_text())
        del record["code_key"]  # as written before runs carried one
        path.write_text(json.dumps(record))
    line = _compare(tmp_path, ep, capsys)[0]
    assert line.startswith("reusing 0 of 2") and "before runs carried a code key" in line
    assert len(_keys(tmp_path)) == 2


def test_the_code_key_follows_the_imports_of_project_code_only():
    files = source_files("baselines.ekf")
    assert {"baselines.ekf", "baselines.noise", "baselines.range_bearing", "ratslam2.core.se2", "ratslam2.core.interface"} <= set(files)
    assert not any(name.startswith(("analysis", "scenarios", "numpy", "filterpy", "os")) for name in files)
    assert "baselines.mcl" not in files  # another estimator's module is not part of the EKF's key
    assert code_key("baselines.ekf:EKF") == code_key("baselines.ekf:EKF")
    assert code_key("baselines.ekf:EKF") != code_key("baselines.mcl:MCL")


def test_source_files_reads_the_file_on_disk(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    (tmp_path / "keyed_one.py").write_text("A = 1\n")
    before = code_key("keyed_one:A")
    (tmp_path / "keyed_one.py").write_text("A = 22\n")
    assert code_key("keyed_one:A") != before
    assert Path(source_files("keyed_one")["keyed_one"]).name  # a digest, not empty
