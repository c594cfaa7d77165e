"""Sweeps: grid expansion and validation, resuming after an interruption, local pool vs Dask."""

from __future__ import annotations

import concurrent.futures as cf
import json
import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest

from analysis.run import sweep
from analysis.run.runner import run_one
from ratslam2.core.interface import Estimate, Pose2, Sensor


@dataclass(frozen=True)
class ScaledOdometryConfig:
    gain: float = 1.0  # multiplies the measured forward increment
    jitter: float = 0.0  # m: seeded noise added to each forward increment

    def __post_init__(self) -> None:
        if not (math.isfinite(self.gain) and self.gain > 0):
            raise ValueError(f"ScaledOdometryConfig.gain must be > 0, got {self.gain!r}")
        if not (math.isfinite(self.jitter) and self.jitter >= 0):
            raise ValueError(f"ScaledOdometryConfig.jitter must be >= 0, got {self.jitter!r}")


class ScaledOdometry:
    """A user's dead-reckoning estimator with a tunable parameter (for sweeps)."""

    config_class = ScaledOdometryConfig
    presets = {"default": ScaledOdometryConfig()}
    name = "scaled-odometry"
    uses = frozenset({Sensor.ODOMETRY})

    def __init__(self, config: ScaledOdometryConfig | None = None) -> None:
        self.config = config or ScaledOdometryConfig()

    def reset(self, initial_pose, seed, setup) -> None:
        self._pose = initial_pose
        self._rng = np.random.default_rng(seed)

    def step(self, step) -> Estimate:
        o = step.odometry
        dx = o.dx * self.config.gain + self._rng.normal(0.0, self.config.jitter)
        self._pose = self._pose.compose(type(o)(dx, o.dy, o.dtheta, o.dt))
        return Estimate(Pose2(self._pose.x, self._pose.y, self._pose.theta))


CLASS = f"{ScaledOdometry.__module__}:ScaledOdometry"


def _grid(episodes, gains=(0.9, 1.0, 1.1), seeds=(0, 1)):
    return sweep.expand_grid(
        {
            "name": "tiny",
            "scenarios": [str(p) for p in episodes],
            "seeds": list(seeds),
            "estimators": [
                {
                    "estimator": CLASS,
                    "label": "scaled g={gain}",
                    "params": {"jitter": 0.01},
                    "grid": {"gain": list(gains)},
                }
            ],
        }
    )


def _comparable(runs: pd.DataFrame) -> pd.DataFrame:
    """The result table without timing (machine-dependent), in a fixed order."""
    return runs.drop(columns=["ms_per_step"]).sort_values("run_id").reset_index(drop=True)


def test_grid_expands_to_the_product_with_labels(tiny_episodes):
    grid = _grid(tiny_episodes)
    assert len(grid) == 3 * 2 * 2 == len(grid.run_specs())
    assert [s.label for s in grid.estimators] == ["scaled g=0.9", "scaled g=1.0", "scaled g=1.1"]
    assert {s.params["gain"] for s in grid.estimators} == {0.9, 1.0, 1.1}
    assert all(s.params["jitter"] == 0.01 for s in grid.estimators)
    assert len({r.run_id for r in grid.run_specs()}) == len(grid)


def test_default_label_appends_grid_values(tiny_episodes):
    grid = sweep.expand_grid(
        {
            "scenarios": [str(tiny_episodes[0])],
            "seeds": 1,
            "estimators": [{"estimator": CLASS, "grid": {"gain": [2.0]}}],
        }
    )
    assert grid.estimators[0].label == "scaled-odometry[gain=2.0]"  # the class's name
    assert grid.seeds == (0,)


def test_unknown_estimator_name_is_named(tiny_episodes):
    with pytest.raises(ValueError, match="unknown estimator 'nope'; built-in: odometry"):
        sweep.expand_grid(
            {
                "scenarios": [str(tiny_episodes[0])],
                "seeds": 1,
                "estimators": [{"estimator": "nope"}],
            }
        )


@pytest.mark.parametrize(
    "change, message",
    [
        ({"grid": {"gian": [1.0]}}, "gian"),  # a misspelt parameter: config() rejects it
        ({"grid": {"gain": [-1.0]}}, "gain must be > 0"),  # out of range
        ({"grid": {"gain": 1.0}}, "non-empty list"),
        ({"bogus": 1}, "unknown key 'bogus'"),
        ({"params": 3}, r"params must be a table"),
        ({"grid": 3}, r"grid must be a table"),
        ({"grid": {"gain": [1.0]}, "label": "{gain.__class__.__mro__}"}, "placeholder"),
        ({"grid": {"gain": [1.0]}, "label": "{0}"}, "placeholder"),
        ({"grid": {"gain": [1.0] * 2, "jitter": [0.0] * 60000}}, "more than 100000"),
    ],
)
def test_bad_grid_fails_before_running(tiny_episodes, change, message):
    block = {"estimator": CLASS, **change}
    with pytest.raises(ValueError, match=message):
        sweep.expand_grid({"scenarios": [str(tiny_episodes[0])], "seeds": 1, "estimators": [block]})


def test_a_huge_seed_count_is_refused_before_anything_is_allocated(tiny_episodes):
    with pytest.raises(ValueError, match="seeds as a count must be in 1..100000"):
        sweep.expand_grid(
            {"scenarios": [str(tiny_episodes[0])], "seeds": 100000000000,
             "estimators": [{"estimator": CLASS}]}
        )


def test_a_hostile_grid_name_cannot_place_the_default_output_outside_results(
    tiny_episodes, tmp_path, monkeypatch, capsys
):
    from analysis.cli import main

    grid = tmp_path / "g.toml"
    grid.write_text(
        f'name = "../../../../escaped"\nscenarios = ["{tiny_episodes[0]}"]\nseeds = 1\n'
        f'[[estimators]]\nestimator = "{CLASS}"\n'
    )
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    assert main(["sweep", str(grid), "--workers", "1", "--no-progress"]) == 0
    made = [p for p in tmp_path.rglob("runs.csv")]
    assert len(made) == 1 and (work / "results" / "sweeps") in made[0].parents


def test_grid_file_resolves_episode_paths_relative_to_itself(tiny_episodes, tmp_path):
    grid_file = tiny_episodes[0].parent / "g.toml"
    grid_file.write_text(
        f'scenarios = ["{tiny_episodes[0].name}"]\nseeds = 2\n'
        f'[[estimators]]\nestimator = "{CLASS}"\n'
    )
    grid = sweep.load_grid(grid_file)
    assert grid.name == "g" and grid.scenarios == (str(tiny_episodes[0].resolve()),)


def test_report_grid_ships_and_names_the_report_parameters():
    from importlib import resources

    from ratslam2.core.config import load_toml

    data = load_toml(resources.files("analysis") / "sweeps" / "report-grid.toml")
    names = set()
    for block in data["estimators"]:
        assert block["estimator"] == "ratslam2" and block["preset"] == "report"
        names |= set(sweep._flatten(block.get("params", {}))) | set(sweep._flatten(block.get("grid", {})))
    assert names == {
        "belief.smoothing",
        "belief.temperature",
        "belief.exponent",
        "policy.merge",
        "policy.store",
        "policy.store_policy",
        "scaffold.psi",
    }
    grid = sweep.load_grid(resources.files("analysis") / "sweeps" / "report-grid.toml")
    assert len(grid.estimators) == 24
    by_label = {spec.label: spec.config() for spec in grid.estimators}
    cfg = by_label["ratslam2 store=soft on-change psi=0.9"]
    assert (cfg.policy.store, cfg.policy.store_policy, cfg.scaffold.psi) == ("soft", "on-change", 0.9)
    assert (cfg.belief.smoothing, cfg.belief.temperature) == ("softmax", 0.1)  # the block's params
    assert cfg.scaffold.modules == ((5, 5, 5), (8, 8, 8))  # the rest is the report preset


class _Interrupting(cf.Executor):
    """Runs the first ``allow`` runs, then behaves as if Ctrl-C hit during the next one."""

    def __init__(self, allow: int | None) -> None:
        self.allow = allow
        self.runs_submitted = 0
        self._pool = cf.ThreadPoolExecutor(max_workers=1)

    def submit(self, fn, *args, **kwargs):
        if fn is run_one:
            self.runs_submitted += 1
            if self.allow is not None and self.runs_submitted > self.allow:

                def interrupted():
                    raise KeyboardInterrupt

                return self._pool.submit(interrupted)
        return self._pool.submit(fn, *args, **kwargs)

    def shutdown(self, wait=True, **kwargs):
        self._pool.shutdown(wait=wait)


def test_interrupted_sweep_resumes_without_redoing_or_losing_runs(tiny_episodes, tmp_path):
    grid = _grid(tiny_episodes)
    out = tmp_path / "out"
    first = _Interrupting(allow=5)
    with pytest.raises(KeyboardInterrupt):
        sweep.run_sweep(grid, out, executor=first, progress=False)
    first.shutdown()
    done = sorted(p.parent.name for p in (out / "runs").glob("*/run.json"))
    assert len(done) == 5
    stamps = {r: (out / "runs" / r / "run.json").stat().st_mtime_ns for r in done}

    second = _Interrupting(allow=None)
    runs = sweep.run_sweep(grid, out, executor=second, progress=False)
    second.shutdown()
    assert second.runs_submitted == len(grid) - 5  # nothing redone
    assert len(runs) == len(grid) and runs["run_id"].is_unique  # nothing lost
    assert set(runs["run_id"]) == {s.run_id for s in grid.run_specs()}
    assert {r: (out / "runs" / r / "run.json").stat().st_mtime_ns for r in done} == stamps
    on_disk = pd.read_csv(out / "runs.csv")
    assert len(on_disk) == len(grid)

    # the resumed folder holds the same numbers as one uninterrupted pass
    fresh = sweep.run_sweep(grid, tmp_path / "fresh", executor=_Interrupting(None), progress=False)
    pd.testing.assert_frame_equal(_comparable(runs), _comparable(fresh), check_dtype=False)


def test_grid_params_reach_the_estimator(tiny_episodes, tmp_path):
    """Each configuration's record holds its own gain, and different gains give different errors."""
    grid = _grid(tiny_episodes)
    out = tmp_path / "o"
    runs = sweep.run_sweep(grid, out, executor=_Interrupting(None), progress=False)
    for run_id, label in zip(runs.run_id, runs.estimator):
        record = json.loads((out / "runs" / run_id / "run.json").read_text())
        assert record["estimator"]["config"] == {"gain": float(label.split("=")[1]), "jitter": 0.01}
    ate = runs.groupby("estimator")["ate_m"].mean()
    assert ate.nunique() == 3


def test_local_pool_and_dask_cluster_give_identical_tables(tiny_episodes, tmp_path):
    distributed = pytest.importorskip("distributed")
    from analysis.report.tables import summarise

    grid = _grid(tiny_episodes, gains=(0.95, 1.05), seeds=(0, 1))
    local = sweep.run_sweep(grid, tmp_path / "local", executor="local", workers=2, progress=False)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    ) as cluster:
        dask = sweep.run_sweep(
            grid,
            tmp_path / "dask",
            executor="dask",
            address=cluster.scheduler_address,
            progress=False,
        )
    pd.testing.assert_frame_equal(_comparable(local), _comparable(dask), check_dtype=False)
    # --executor dask without --address: the sweep starts its own LocalCluster of processes
    own = sweep.run_sweep(grid, tmp_path / "own", executor="dask", workers=1, progress=False)
    pd.testing.assert_frame_equal(_comparable(local), _comparable(own), check_dtype=False)
    a = summarise(local).drop(
        columns=[c for c in summarise(local).columns if c.startswith("ms_per_step")]
    )
    b = summarise(dask).drop(
        columns=[c for c in summarise(dask).columns if c.startswith("ms_per_step")]
    )
    pd.testing.assert_frame_equal(a, b)
    for run_id in local.run_id:  # per-step trajectories agree bit for bit
        ta = pd.read_csv(tmp_path / "local" / "runs" / run_id / "trajectory.csv")
        tb = pd.read_csv(tmp_path / "dask" / "runs" / run_id / "trajectory.csv")
        pd.testing.assert_frame_equal(ta, tb)


def test_address_without_dask_is_an_error(tiny_episodes, tmp_path):
    with pytest.raises(ValueError, match="--address needs --executor dask"):
        sweep.run_sweep(_grid(tiny_episodes), tmp_path, executor="local", address="tcp://x:1")


def test_the_sweeps_own_dask_cluster_listens_on_loopback_only(tiny_episodes, tmp_path, monkeypatch):
    import distributed

    seen = {}

    class Recording(distributed.LocalCluster):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            seen["scheduler"] = self.scheduler_address
            seen["dashboard"] = self.dashboard_link

    monkeypatch.setattr(distributed, "LocalCluster", Recording)
    grid = _grid(tiny_episodes, gains=(1.0,), seeds=(0,))
    sweep.run_sweep(grid, tmp_path / "own", executor="dask", workers=1, progress=False)
    assert seen["scheduler"].startswith("tcp://127.0.0.1:")
    assert "://127.0.0.1:" in seen["dashboard"]
    with pytest.raises(ValueError, match="--dashboard needs --executor dask"):
        sweep.run_sweep(grid, tmp_path / "x", dashboard_address="0.0.0.0:8787", progress=False)


def test_nested_config_sections_are_named_by_dotted_paths_in_params_and_grid():
    block = {"estimator": "ratslam2", "preset": "report", "label": "T={temperature} {merge}",
             "params": {"belief": {"smoothing": "softmax"}},
             "grid": {"belief.temperature": [0.1, 0.5], "policy": {"merge": ["additive"]}}}
    grid = sweep.expand_grid({"scenarios": ["tiny"], "seeds": 1, "estimators": [block]})
    assert [s.label for s in grid.estimators] == ["T=0.1 additive", "T=0.5 additive"]
    cfg = grid.estimators[1].config()
    assert (cfg.belief.smoothing, cfg.belief.temperature, cfg.policy.merge) == ("softmax", 0.5, "additive")
    assert cfg.belief.decode == "local-mean"  # the rest of the section is the preset's
    clash = {**block, "params": {"belief": {"temperature": 0.2}}}
    with pytest.raises(ValueError, match="both in params and in grid"):
        sweep.expand_grid({"scenarios": ["tiny"], "seeds": 1, "estimators": [clash]})
    wrong = {**block, "label": "", "grid": {"belief.temprature": [0.1]}}
    with pytest.raises(ValueError, match="temprature"):
        sweep.expand_grid({"scenarios": ["tiny"], "seeds": 1, "estimators": [wrong]})
