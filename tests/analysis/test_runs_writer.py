"""runs.csv in batches: few merges, the same table as one merge per run, nothing of others lost."""

from __future__ import annotations

import numpy as np
from synthetic_episode import make_episode

from analysis.run import runs_writer
from analysis.run.estimators import EstimatorSpec
from analysis.run.results import load_runs, update_runs_csv
from analysis.run.rows import RUNS_COLUMNS
from analysis.run.runner import RunSpec, run_many
from analysis.run.runs_writer import RunsCsvWriter


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _row(k: int) -> dict:
    row = {c: float(k) for c in RUNS_COLUMNS}
    row.update(run_id=f"r{k:03d}", estimator=f"e{k % 3}", scenario="tiny", seed=k % 2, spec_hash="h",
               git_commit="g", family="", split="", world=np.nan, sensors="odometry")
    return row


def _folders(out, n):
    for k in range(n):
        (out / "runs" / f"r{k:03d}").mkdir(parents=True, exist_ok=True)
        (out / "runs" / f"r{k:03d}" / "run.json").write_text("{}")


def test_rows_are_merged_in_batches_into_the_table_one_merge_per_row_makes(tmp_path):
    one, batched = tmp_path / "one", tmp_path / "batched"
    _folders(one, 60)
    _folders(batched, 60)
    clock = Clock()
    writer = RunsCsvWriter(batched, clock=clock)
    for k in range(60):
        update_runs_csv(one, [_row(k)])
        if k == 30:
            update_runs_csv(one, [_row(3) | {"ate_m": 99.0}])  # a row replaced: it stays in place
            writer.add([_row(3) | {"ate_m": 99.0}])
        clock.now += 0.25  # a run every 0.25 s
        writer.add([_row(k)])
    writer.flush()
    assert writer.merges <= 60 * 0.25 / runs_writer.FLUSH_EVERY_S + 1
    assert (batched / "runs.csv").read_bytes() == (one / "runs.csv").read_bytes()


def test_a_concurrent_writers_rows_between_merges_are_kept(tmp_path):
    _folders(tmp_path, 10)
    clock = Clock()
    writer = RunsCsvWriter(tmp_path, clock=clock)
    writer.add([_row(0), _row(1)])  # not merged yet: too soon
    assert not (tmp_path / "runs.csv").exists()
    update_runs_csv(tmp_path, [_row(5)])  # another compare on the same folder
    clock.now += runs_writer.FLUSH_EVERY_S
    writer.add([_row(2)])  # merged now
    assert sorted(load_runs(tmp_path)["run_id"]) == ["r000", "r001", "r002", "r005"]


def test_a_slow_merge_spaces_the_next_ones(tmp_path, monkeypatch):
    _folders(tmp_path, 5)
    clock = Clock()
    real = runs_writer.update_runs_csv

    def slow(out, rows):
        clock.now += 1.0  # a merge that takes 1 s
        return real(out, rows)

    monkeypatch.setattr(runs_writer, "update_runs_csv", slow)
    writer = RunsCsvWriter(tmp_path, clock=clock)
    clock.now = runs_writer.FLUSH_EVERY_S
    writer.add([_row(0)])
    assert writer.merges == 1
    clock.now += runs_writer.FLUSH_SHARE * 1.0 - 0.5
    writer.add([_row(1)])
    assert writer.merges == 1  # within FLUSH_SHARE times the last merge's duration
    clock.now += 0.5
    writer.add([_row(2)])
    assert writer.merges == 2


def test_run_many_lists_every_run_in_request_order(tmp_path):
    path = str(make_episode(20, kidnap_step=None).save(tmp_path / "ep.npz"))
    specs = [RunSpec(EstimatorSpec("odometry"), path, s) for s in (3, 1, 2)]
    table = run_many(specs, tmp_path / "out", workers=1, progress=False)
    assert list(table["run_id"]) == [s.run_id for s in specs]
    assert list(load_runs(tmp_path / "out")["run_id"]) == [s.run_id for s in specs]
