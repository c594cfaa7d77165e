"""Two ``compare`` processes writing one results folder at once lose nothing."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
from synthetic_episode import make_episode

ROOT = Path(__file__).resolve().parents[2]


def _compare(out, scenarios, estimators):
    cmd = [sys.executable, "-m", "analysis", "compare", "--scenarios", *scenarios,
           "--estimators", *estimators, "--seeds", "2", "--out", str(out), "--workers", "1",
           "--no-progress"]
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{ROOT / 'tests' / 'analysis'}"}
    return subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)


def test_two_concurrent_compares_on_one_folder_keep_every_run_once(tmp_path):
    scenarios = [
        str(make_episode(n=60, kidnap_step=30, seed=k, name=f"e{k}").save(tmp_path / f"e{k}.npz"))
        for k in range(2)
    ]
    slow = ["synthetic_episode:SlowOdometry"]
    fast = ["odometry", "odometry:no-covariance"]
    for trial in range(3):
        out = tmp_path / f"out{trial}"
        # one slow set beside one fast set, and (trial 2) both asking for the same runs
        second = slow if trial == 2 else fast
        procs = [_compare(out, scenarios, slow), _compare(out, scenarios, second)]
        errors = [p.communicate(timeout=300)[1] for p in procs]
        assert [p.returncode for p in procs] == [0, 0], errors
        runs = pd.read_csv(out / "runs.csv")
        labels = {"slow-odometry" if e == slow[0] else e for e in {*slow, *second}}
        expected = {(e, s, seed) for e in labels for s in scenarios for seed in (0, 1)}
        got = list(zip(runs.estimator, runs.scenario, runs.seed))
        assert len(got) == len(set(got)), "a run appears twice"
        assert set(got) == expected, f"trial {trial}: lost {expected - set(got)}"
        folders = {p.name for p in (out / "runs").iterdir()}
        assert folders == set(runs.run_id), "a temporary or stray folder is left"


def _children(pid: int) -> set[int]:
    out = set()
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            out.add(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


def test_pool_workers_exit_when_compare_is_killed(tmp_path):
    import signal
    import time

    scenarios = [
        str(make_episode(n=4000, kidnap_step=None, seed=k, name=f"e{k}").save(tmp_path / f"e{k}.npz"))
        for k in range(2)
    ]
    cmd = [sys.executable, "-m", "analysis", "compare", "--scenarios", *scenarios, "--estimators",
           "synthetic_episode:SlowOdometry", "--seeds", "2", "--out", str(tmp_path / "out"),
           "--workers", "2", "--no-progress"]
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{ROOT / 'tests' / 'analysis'}"}
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 60
        workers: set[int] = set()
        while len(workers) < 2 and time.monotonic() < deadline:
            workers = {c for c in _children(proc.pid) if _alive(c)}
            time.sleep(0.1)
        assert len(workers) >= 2, "the pool never started"
        time.sleep(2.0)  # the episodes load in well under this; the workers are in their 16 s runs
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        deadline = time.monotonic() + 3
        while any(_alive(w) for w in workers) and time.monotonic() < deadline:
            time.sleep(0.1)
        assert not any(_alive(w) for w in workers), "pool workers outlived their parent"
    finally:
        if proc.poll() is None:
            proc.kill()
