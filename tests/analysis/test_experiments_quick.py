"""Every experiment's ``--quick`` form end to end through the CLI, on tiny sizes.

Each test runs ``ratslam2 experiment NAME --quick`` and checks what it must write: the files, the
columns, values in range, one claim the figure makes and that every PNG opens. Experiments with
family worlds run on two tiny kinematic families written here (80-160 steps a world), recorded
into a cache of the test's own. The closure, memory and scaffold-init/modules experiments have
their quick runs in their own test modules; :func:`test_every_experiment_has_a_quick_test` keeps
the list whole.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.image import imread

from analysis.cli import main
from analysis.experiments import all_experiments

#: experiment -> the test that runs its quick form
QUICK_TESTS = {
    "closure-ceiling": "tests/analysis/test_closure_experiment.py",
    "memory-pinv": "tests/analysis/test_memory_experiment.py",
    "memory-hebbian": "tests/analysis/test_memory_experiment.py",
    "scaffold-init": "tests/analysis/test_scaffold_experiment.py",
    "scaffold-modules": "tests/analysis/test_scaffold_experiment.py",
    "scaffold-shape": "test_scaffold_shape_quick",
    "seed-slam": "test_seed_slam_quick",
    "kidnap-curve": "test_kidnap_curve_quick",
    "map-form-check": "test_map_form_check_quick",
    "plaza-reference": "test_plaza_reference_quick",
    "front-end": "test_front_end_quick",
}

_FAMILY = """name = "{name}"
description = "Tiny kinematic loops (tests)"

[arena]
width = [6.0, 7.0]
height = [6.0, 7.0]

[pillars]
count = [2, 3]
margin = 1.0
min_spacing = 2.0

[route]
kind = "loops"
steps = [80, 100]
revisit = 0.5
min_leg = 1.5

[kidnap]
kinds = ["{kind}"]
at = [0.5, 0.6]

[robot]
modes = ["kinematic"]

[sensors.camera]
width = 32
height = 24
"""


@pytest.fixture
def tiny_families(tmp_path, monkeypatch):
    """Paths of two tiny families, one with a kidnap to a visited place in every world and one
    without kidnaps; episodes are recorded into ``tmp_path/cache``."""
    monkeypatch.setenv("RATSLAM2_CACHE", str(tmp_path / "cache"))
    paths = {}
    for name, kind in (("tinykidnap", "visited"), ("tinyclean", "none")):
        paths[name] = tmp_path / f"{name}.toml"
        paths[name].write_text(_FAMILY.format(name=name, kind=kind))
    return paths


def _run(capsys, name, out, *extra) -> list[str]:
    code = main(["experiment", name, "--quick", "--out", str(out), *extra])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    return printed.out.splitlines()


def _pngs_open(paths) -> None:
    pngs = [p for p in paths if p.suffix == ".png"]
    assert pngs
    for png in pngs:
        image = imread(png)
        assert image.ndim == 3 and min(image.shape[:2]) > 200  # a drawn figure, not an empty file


def test_every_experiment_has_a_quick_test():
    assert set(all_experiments()) == set(QUICK_TESTS)
    root = Path(__file__).resolve().parents[2]
    for name, where in QUICK_TESTS.items():
        if where.endswith(".py"):  # a module that runs it: its quick form is named there
            assert "quick=True" in (root / where).read_text(), name
        else:
            assert callable(globals().get(where)), name


def test_seed_slam_quick(tmp_path, capsys):
    from analysis.experiments.seed_slam import grid

    out = tmp_path / "seed"
    printed = _run(capsys, "seed-slam", out)
    names = {"steps.csv", "summary.csv", "fig13_14_smoothing.png", "fig15_16_polynomial.png",
             "fig17_18_softmax.png", "recovery.png"}
    assert {p.rsplit("/", 1)[-1] for p in printed} == names
    steps = pd.read_csv(out / "steps.csv")
    configs = grid(quick=True)
    assert steps["config"].nunique() == len(configs) == 26  # the report's grid and our two
    assert len(steps) == len(configs) * 35 and set(steps["seed"]) == {0}
    assert steps["kidnap"].sum() == len(configs) and set(steps.loc[steps["kidnap"] == 1, "step"]) == {25}
    assert np.isfinite(steps[["err_x", "err_y", "err_theta"]].to_numpy()).all()
    assert steps["mass_at_truth"].between(0.0, 1.0 + 1e-9).all()
    assert set(steps["relocalised"]) <= {0.0, 1.0}
    # the grid loop reads out a familiarity (a cosine), the map loop has none
    grid_loop = ~steps["experience_map"]
    assert steps.loc[grid_loop, "familiarity"].between(-1.0, 1.0).all()
    assert steps.loc[~grid_loop, "familiarity"].isna().all()
    summary = pd.read_csv(out / "summary.csv").set_index("config")
    assert len(summary) == len(configs)
    # the report: no configuration of its grid recovers from the kidnap; ours relocalises
    report = summary[~summary["experience_map"]]
    assert (report["recovered_fraction"] == 0).all() and (report["relocalisations_per_run"] == 0).all()
    assert summary.loc["ratslam2 preset", "recovered_fraction"] == 1.0
    assert summary.loc["ratslam2 preset, no relocalisation", "recovered_fraction"] == 0.0
    _pngs_open([out / n for n in names])


def test_scaffold_shape_quick(tmp_path, capsys):
    out = tmp_path / "shape"
    _run(capsys, "scaffold-shape", out)
    df = pd.read_csv(out / "scaffold-shape.csv")
    assert set(df["modules"]) == {"12,5", "3x4,4x5"} and set(df["dims"]) == {1, 2}
    assert df["frac_recovered"].between(0, 1).all() and df["frac_recovered_l1"].between(0, 1).all()
    assert (df["n_patterns"] == df["n_patterns_total"]).all()  # quick learns every pattern
    # more hippocampal cells recover more of the patterns (Fig. 3)
    by_nh = df.groupby(["modules", "n_h"])["frac_recovered"].mean().unstack("n_h")
    assert (by_nh[80] >= by_nh[10]).all() and (by_nh[80] > by_nh[10]).any()
    assert (out / "scaffold-shape-summary.txt").read_text().startswith(f"{len(df)} points")
    _pngs_open([out / "scaffold-shape.png"])


def test_kidnap_curve_quick(tmp_path, capsys, tiny_families):
    out = tmp_path / "curve"
    _run(capsys, "kidnap-curve", out, "--set", f"kidnap_families={tiny_families['tinykidnap']}",
         "--set", f"clean_families={tiny_families['tinyclean']}", "--set", "worlds=1",
         "--set", "estimators=visual-graph", "--set", "values=6,2")
    curve = pd.read_csv(out / "curve.csv")
    assert set(curve["split"]) == {"tune", "test"} and set(curve["value"]) == {6, 2}
    assert (curve["kidnap_runs"] == 1).all() and (curve["visited"] == 1).all()  # one world, one seed
    assert (curve["clean_runs"] == 1).all()
    assert curve["recovery"].between(0, 1).all()
    assert (curve["recovery_lo"] <= curve["recovery"]).all() and (curve["recovery"] <= curve["recovery_hi"]).all()
    assert (curve["false_jumps_per_km"] >= 0).all()
    chosen = pd.read_csv(out / "chosen.csv")
    assert chosen.to_dict("records") == [{"estimator": "visual-graph", "knob": "closure.relocalise_after",
                                          "value": chosen["value"].iloc[0], "preset_value": 6}]
    assert chosen["value"].iloc[0] in (6, 2)
    assert "| visual-graph |" in (out / "table.md").read_text()
    assert len(list((out / "runs" / "runs").iterdir())) == 2 * 2 * 2  # values x worlds x splits
    _pngs_open([out / "kidnap_curve.png"])


def test_map_form_check_quick(tmp_path, capsys, tiny_families):
    out = tmp_path / "map"
    printed = _run(capsys, "map-form-check", out, "--set", f"families={tiny_families['tinykidnap']}")
    table = pd.read_csv(out / "map_form_check.csv")
    assert len(table) == 2 and set(table["landing"]) == {"visited"}  # quick: 2 worlds, 1 seed
    assert not table["recovered"].any() and not table["map_form"].any()
    assert (table["jump_m"] > 0).all() and table["closest_map"].gt(0).all()
    assert "dead reckoning credited: 0" in printed[0]
    _pngs_open([out / "map_form_check.png"])


def test_plaza_reference_quick(tmp_path, capsys):
    out = tmp_path / "plaza"
    _run(capsys, "plaza-reference", out, "--set", "steps=700")
    table = pd.read_csv(out / "plaza_reference.csv").set_index("estimator")
    assert set(table["log"]) == {"plaza2"} and (table["steps"] == 700).all()
    assert list(table.index) == ["odometry", "range-graph", "range-graph:reference",
                                 "range-graph+reference-odometry"]
    assert (table["ate_m"] > 0).all() and (table["ms_per_step"] > 0).all()
    # by step 700 the beacons are placed and the ranges pull ours well under dead reckoning
    assert table.loc["range-graph", "ate_m"] < 0.8 * table.loc["odometry", "ate_m"]
    assert np.isnan(table.loc["odometry", "beacon_error_m"])
    assert table.loc["range-graph", "beacon_error_m"] < 10.0
    _pngs_open([out / "plaza_reference.png"])


def test_plaza_reference_refuses_a_bad_step_count(tmp_path, capsys):
    assert main(["experiment", "plaza-reference", "--quick", "--out", str(tmp_path / "p"),
                 "--set", "steps=1"]) == 2
    assert "steps must be >= 2" in capsys.readouterr().err
    assert not (tmp_path / "p").exists()


def test_front_end_quick(tmp_path, capsys, monkeypatch):
    from analysis.experiments.front_end import candidates

    monkeypatch.setenv("RATSLAM2_CACHE", str(tmp_path / "cache"))
    family = tmp_path / "tinyloop.toml"  # longer loops that come back: same-place pairs to score
    family.write_text(_FAMILY.format(name="tinyloop", kind="none").replace("steps = [80, 100]", "steps = [220, 240]")
                      .replace("revisit = 0.5", "revisit = 0.9"))
    out = tmp_path / "front"
    _run(capsys, "front-end", out, "--set", f"families={family}", "--set", "worlds=2",
         "--set", "appearances=plain", "--set", "cameras=forward")
    worlds = pd.read_csv(out / "worlds.csv")
    labels = [label for label, _ in candidates()]
    assert len(labels) == 12 and labels[0] == "8x12 crop 0-1 centre vector"  # the preset's first
    assert sorted(set(worlds["descriptor"])) == sorted(labels) and set(worlds["world"]) == {0, 1}
    assert worlds["recall_fm"].between(0, 1).all() and (worlds["n_same"] > 0).all()
    chosen = pd.read_csv(out / "chosen.csv").iloc[0]
    best = worlds.groupby("descriptor", sort=False)["recall_fm"].mean()
    assert best[chosen["candidate"]] == best.max()  # one slice: the best mean over its worlds
    assert f"**{chosen['candidate']}**" in (out / "table.md").read_text()
    _pngs_open([out / "front_end.png"])
    # the choice as an estimator file: the ratslam2 preset with exactly the chosen senses
    from analysis.run.estimators import parse_estimator

    spec = parse_estimator(str(out / "chosen.toml"))
    senses = spec.config().senses
    assert spec.label == "ratslam2-front-end" and spec.estimator == "ratslam2"
    assert (senses.rows, senses.cols, senses.crop, senses.centre) == (
        chosen["rows"], chosen["cols"], (chosen["crop_top"], chosen["crop_bottom"]), chosen["centre"])
    # ... with either camera: the preset's own panoramic senses do not replace the chosen ones
    import math

    from ratslam2.core.setup import CameraSetup

    wide = senses.for_camera(CameraSetup(96, 20, 2 * math.pi))
    assert (wide.rows, wide.cols, wide.crop) == (chosen["rows"], chosen["cols"],
                                                 (chosen["crop_top"], chosen["crop_bottom"]))
    # the thresholds reported: the median over the worlds of the similarity at 0.1 % false
    # matches, of the chosen candidate and of the preset's senses; the file keeps the preset's
    for label, column in ((chosen["candidate"], "threshold_fm"), (labels[0], "preset_threshold_fm")):
        thresholds = worlds.loc[worlds["descriptor"] == label, "threshold_fm"]
        assert chosen[column] == pytest.approx(round(float(np.median(thresholds)), 3))
    from ratslam2.model.presets import PRESETS

    assert spec.config().experience_map.view_match == PRESETS["default"].experience_map.view_match
