"""A results folder that was edited, corrupted or made hostile: one-line errors naming the file,
and never a read outside the folder."""

from __future__ import annotations

import pandas as pd
import pytest

from analysis.cli import main
from analysis.run.results import load_run, load_runs, load_trajectory


def _rows():
    return [
        {"estimator": "odometry", "scenario": "s", "seed": seed, "ate_m": 1.0 + seed,
         "heading_rmse_deg": 2.0, "final_error_m": 1.0}
        for seed in (0, 1)
    ]


def _report(root, tmp_path, capsys):
    code = main(["report", str(root), "--out", str(tmp_path / "rep")])
    return code, capsys.readouterr().err


def test_a_run_id_that_leads_outside_the_folder_is_refused(results_factory, tmp_path, capsys):
    root = results_factory(_rows())
    secret = tmp_path / "secret"
    (secret / "x").mkdir(parents=True)
    (secret / "x" / "run.json").write_text("{}")
    runs = pd.read_csv(root / "runs.csv")
    runs.loc[0, "run_id"] = "../../secret/x"
    runs.to_csv(root / "runs.csv", index=False)
    code, err = _report(root, tmp_path, capsys)
    assert code == 2 and err.count("\n") == 1 and "outside" in err
    with pytest.raises(ValueError, match="outside"):
        load_run(root, "../../secret/x")
    with pytest.raises(ValueError, match="outside"):
        load_trajectory(root, "/etc")


@pytest.mark.parametrize(
    "damage, expected",
    [
        (lambda root: (root / "runs.csv").write_bytes(b"\xff\xfe\x00garbage\n\x00\x01"), "runs.csv"),
        (lambda root: (root / "runs.csv").write_text('a,b\n"unclosed\n'), "runs.csv"),
        (lambda root: pd.read_csv(root / "runs.csv").drop(columns="ate_m")
         .to_csv(root / "runs.csv", index=False), "missing column 'ate_m'"),
        (lambda root: next((root / "runs").glob("*/run.json")).write_text("{not json"), "run.json"),
        (lambda root: next((root / "runs").glob("*/trajectory.csv")).write_bytes(b"\xff\xfe\x00\x01"),
         "trajectory.csv"),
    ],
)
def test_a_damaged_results_file_is_a_one_line_error_naming_it(
    results_factory, tmp_path, capsys, damage, expected
):
    root = results_factory(_rows())
    damage(root)
    code, err = _report(root, tmp_path, capsys)
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err and expected in err
    assert not (tmp_path / "rep").exists()


def test_an_intact_folder_loads(results_factory):
    root = results_factory(_rows())
    runs = load_runs(root)
    assert len(runs) == 2 and set(runs.seed) == {0, 1}
