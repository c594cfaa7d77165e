"""Scaffold experiments, CLI and plots on tiny sizes."""

import math

import numpy as np
import pandas as pd
import pytest

from analysis.cli import main
from analysis.experiments import ExperimentArgs
from analysis.experiments.scaffold_capacity import (
    MODULE_VARIANTS,
    VH_THETA,
    run_modules,
    vectorhash_config,
)
from analysis.experiments.scaffold_recall import run_init
from analysis.report.plots.scaffold_capacity import nh_needed_table
from ratslam2.model.grid import GridModules
from ratslam2.model.grid_scaffold import Scaffold, ScaffoldConfig, init_w_hg
from ratslam2.model.scaffold_threshold import sparse_active_fraction

REQUIRED = {"modules", "init", "n_h", "n_patterns", "frac_recovered", "mean_abs_h_error",
            "active_fraction", "run"}


def test_scaffold_init_quick_writes_csv_and_png(tmp_path):
    paths = run_init(ExperimentArgs(out=tmp_path, quick=True, runs=1))
    df = pd.read_csv(tmp_path / "scaffold-init.csv")
    assert REQUIRED <= set(df.columns)
    assert set(df.init) == {"sparse", "mean"} and set(df.w_gh) == {"pinv", "hebbian"}
    assert df.frac_recovered.between(0, 1).all()
    # a pseudoinverse over fewer patterns than cells interpolates: every pattern whose h is not
    # silent (all cells inactive, likely at 5 % activity and small N_h) comes back
    small = df[(df.w_gh == "pinv") & (df.n_h >= 80) & (df.n_patterns == 50)]
    assert (small.frac_recovered >= 0.9).all()
    full = df[(df.w_gh == "pinv") & (df.n_patterns == df.n_patterns_total)]
    assert full[full.n_h == 80].frac_recovered.mean() > full[full.n_h == 10].frac_recovered.mean()
    assert (tmp_path / "scaffold-init.png").stat().st_size > 10_000
    assert all(p.exists() for p in paths)


def test_scaffold_modules_quick_finds_nh_needed(tmp_path):
    run_modules(ExperimentArgs(out=tmp_path, quick=True, runs=1))
    needed = pd.read_csv(tmp_path / "scaffold-modules-needed.csv")
    assert set(needed.variant) == set(MODULE_VARIANTS)
    assert (needed.groupby("variant").size() == 4).all() and needed.nh_needed.notna().all()
    df = pd.read_csv(tmp_path / "scaffold-modules.csv")
    assert set(df[df.variant == "vectorhash"].w_gh) == {"hebbian"}
    assert set(df[df.variant == "report"].w_gh) == {"pinv"}
    # VectorHaSH's threshold 0.5 makes ~30-40 % of h active; the report's psi = 0.9 makes 10 %
    big = df[df.n_h >= 64].groupby("variant").active_fraction.mean()
    assert 0.25 < big["vectorhash"] < 0.45 and 0.05 < big["report"] < 0.15
    assert (tmp_path / "scaffold-modules.png").stat().st_size > 10_000
    with pytest.raises(ValueError, match="variants"):
        run_modules(ExperimentArgs(out=tmp_path, quick=True, runs=1, options={"variants": "nope"}))


@pytest.mark.parametrize("sizes", [((5,), (7,)), ((3, 3), (4, 4), (5, 5)),
                                   ((5,), (7,), (9,), (11,), (13,))])
def test_vectorhash_config_keeps_their_fixed_threshold(sizes):
    """VectorHaSH thresholds at 0.5 whatever M; the config must give that theta, and the realised
    active fraction must match the exact mixture law at that threshold."""
    gm = GridModules(sizes)
    cfg = vectorhash_config(gm)
    assert cfg.w_gh == "hebbian" and cfg.gamma == pytest.approx(math.exp(-0.4))
    _, theta = init_w_hg(cfg, np.random.default_rng(0))
    assert theta == pytest.approx(VH_THETA, abs=1e-12)
    sc = Scaffold.build(ScaffoldConfig(**{**cfg.__dict__, "n_h": 200}), np.random.default_rng(1))
    exact = sparse_active_fraction(VH_THETA, gm.n_modules, cfg.gamma)
    assert sc.expected_active_fraction == pytest.approx(exact)
    assert abs(sc.active_fraction - exact) < 0.04


def test_nh_needed_is_start_of_final_run_of_full_recoveries():
    rows = [dict(modules="a", init="sparse", w_gh="pinv", run=0, n_h=n, frac_recovered=f,
                 n_modules=2, n_patterns_total=10, dims=1, sweep="s")
            for n, f in [(8, 0.5), (16, 1.0), (24, 0.9), (32, 1.0), (40, 1.0)]]
    assert nh_needed_table(pd.DataFrame(rows)).nh_needed.tolist() == [32.0]


def test_scaffold_info_cli(capsys):
    assert main(["scaffold", "info", "--modules", "3x4,5x7", "--nh", "60", "--init", "mean"]) == 0
    out = capsys.readouterr().out
    assert "N_patts              420" in out and "fixed points" in out
    assert main(["scaffold", "info", "--modules", "3x4,6x7"]) == 2
    assert "axis 0" in capsys.readouterr().err
