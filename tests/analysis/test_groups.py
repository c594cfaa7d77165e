"""Sensing groups: naming, the floor row in every group, the user's order, no cross-group claims."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

from analysis.cli import main
from analysis.evaluate import groups
from analysis.report import family_tables, tables

#: A planted set, in the user's order (deliberately not alphabetical), with what each senses.
PLANTED = {
    "ratslam2": "camera+odometry",
    "ekf:nn": "anonymous-landmarks+odometry",
    "odometry": "odometry",
    "ekf": "landmarks+odometry",
    "ratslam": "camera+odometry",
    "odometry:no-covariance": "odometry",
}
FLOOR = ["odometry", "odometry:no-covariance"]


def test_group_names_follow_the_sensors():
    assert groups.group_name("odometry") == "odometry"
    assert groups.group_name("camera+odometry") == "odometry + camera"
    assert groups.group_name("anonymous-landmarks+odometry") == "odometry + landmarks (no ids)"
    assert groups.group_name("landmarks+odometry") == "odometry + landmarks (ids)"
    assert groups.group_name("") == groups.UNKNOWN
    assert groups.group_name(float("nan")) == groups.UNKNOWN
    assert groups.group_name("camera+landmarks+odometry") == "odometry + camera + landmarks (ids)"
    from ratslam2.core.interface import Sensor

    assert groups.sensors_text({Sensor.ODOMETRY, Sensor.CAMERA}) == "camera+odometry"


def _fixed_runs(sensors: bool = True) -> pd.DataFrame:
    rows = []
    for scenario in ("loop", "hall"):
        for i, (est, used) in enumerate(PLANTED.items()):
            for seed in range(2):
                rows.append({"estimator": est, "scenario": scenario, "seed": seed,
                             "ate_m": 1.0 + i + 0.1 * seed, "heading_rmse_deg": 1.0,
                             "final_error_m": 1.0, "kidnaps": 0, "kidnaps_recovered": 0,
                             "sensors": used if sensors else ""})
    return pd.DataFrame(rows)


def test_every_group_gets_the_floor_rows_and_keeps_the_given_order():
    summary = tables.group_summary(_fixed_runs())
    order = list(dict.fromkeys(summary["group"]))
    assert order == list(groups.GROUP_ORDER)
    for group in groups.GROUP_ORDER:
        block = summary[(summary.group == group) & (summary.scenario == "loop")]
        names = list(block.estimator)
        members = [e for e, s in PLANTED.items() if groups.group_name(s) == group]
        if group == groups.FLOOR_GROUP:
            assert names == FLOOR and not block.floor.any()
        else:  # members first, in the order given, then dead reckoning as the floor
            assert names == members + FLOOR
            assert list(block.floor) == [False] * len(members) + [True] * len(FLOOR)
    camera = summary[summary.group == "odometry + camera"]
    assert list(camera.estimator[camera.scenario == "hall"])[:2] == ["ratslam2", "ratslam"]
    # The floor rows repeat the floor's numbers; best is marked within a group.
    cells, best = tables.display_table(summary)
    assert "odometry (floor)" in set(cells.Estimator)
    camera_loop = (cells.Group == "odometry + camera") & (cells.Scenario == "loop")
    assert list(cells.Estimator[camera_loop & best["ATE (m)"]]) == ["ratslam2"]  # 1.0 m
    ids_loop = (cells.Group == "odometry + landmarks (ids)") & (cells.Scenario == "loop")
    # ekf (4.0 m) loses to the floor (3.0 m); ratslam2's 1.0 m is in another group
    assert list(cells.Estimator[ids_loop & best["ATE (m)"]]) == ["odometry (floor)"]


def test_an_explicit_order_is_kept_in_the_tables_and_markdown():
    summary = tables.group_summary(_fixed_runs(), ["ratslam", "ratslam2"])
    camera = summary[(summary.group == "odometry + camera") & (summary.scenario == "loop")]
    assert list(camera.estimator) == ["ratslam", "ratslam2"] + FLOOR
    md = tables.to_markdown(summary)
    assert [line for line in md.splitlines() if line.startswith("**")] == [
        f"**{g}**" for g in groups.GROUP_ORDER]
    assert md.index("| ratslam |") < md.index("| ratslam2 |")
    tex = tables.to_latex(summary)
    assert r"\emph{odometry + camera: loop}" in tex


def test_runs_without_sensors_are_unknown_and_not_grouped():
    summary = tables.group_summary(_fixed_runs(sensors=False))
    assert set(summary.group) == {groups.UNKNOWN} and not summary.floor.any()
    assert len(summary) == 2 * len(PLANTED)  # no floor repeated: nothing is known
    md = tables.to_markdown(summary)
    assert "**" not in md.split("\n")[0] and groups.UNKNOWN not in md


def _family_runs(names=("rooms", "kidnap"), worlds: int = 8) -> pd.DataFrame:
    """'ratslam2' beats 'ratslam' on ATE; 'ekf' beats everything (another group).

    ``names``: the families without and with kidnaps.
    """
    rng = np.random.default_rng(5)
    ate = {"ratslam2": 0.5, "ekf:nn": 0.3, "odometry": 2.0, "ekf": 0.05, "ratslam": 1.0,
           "odometry:no-covariance": 2.0}
    rows = []
    for family in names:
        for world in range(worlds):
            for seed in range(2):
                for est, used in PLANTED.items():
                    kid = family == names[1]
                    rows.append({
                        "estimator": est, "scenario": f"{family}:test:{world}", "seed": seed,
                        "family": family, "split": "test", "world": world, "sensors": used,
                        "ate_m": ate[est] + rng.normal(0, 0.01), "heading_rmse_deg": 1.0,
                        "final_error_m": ate[est], "kidnaps": int(kid),
                        "kidnaps_recovered": int(kid and est in ("ratslam2", "ekf")),
                        "false_jumps": 0, "divergences": 0,
                    })
    return pd.DataFrame(rows)


def test_paired_comparisons_stay_within_a_group_and_meet_the_floor():
    paired = family_tables.paired_table(_family_runs(), np.random.default_rng(0), list(PLANTED))
    of = {e: groups.group_name(s) for e, s in PLANTED.items()}
    for r in paired.itertuples():
        assert of[r.a] == r.group
        assert of[r.b] == r.group or (r.b in FLOOR and r.group != groups.FLOOR_GROUP)
    camera = paired[(paired.group == "odometry + camera") & (paired.family == "rooms")
                    & (paired.metric == "ate_m")]
    assert list(zip(camera.a, camera.b)) == [
        ("ratslam2", "ratslam"), ("ratslam2", "odometry"), ("ratslam2", "odometry:no-covariance"),
        ("ratslam", "odometry"), ("ratslam", "odometry:no-covariance")]
    assert camera.set_index(["a", "b"]).loc[("ratslam2", "ratslam"), "winner"] == "ratslam2"
    assert not ((paired.a == "ekf") & (paired.b == "ratslam2")).any()
    # Recovery is compared where the family has kidnaps, and only there.
    assert set(paired.metric[paired.family == "kidnap"]) == {"ate_m", "final_error_m",
                                                             "recovery_rate"}
    assert "recovery_rate" not in set(paired.metric[paired.family == "rooms"])
    rec = paired[(paired.family == "kidnap") & (paired.metric == "recovery_rate")
                 & (paired.group == "odometry + camera")].set_index(["a", "b"])
    assert rec.loc[("ratslam2", "ratslam"), "winner"] == "ratslam2"  # higher is better
    cells, _ = family_tables.paired_display_table(paired)
    assert "ratslam2 beats ratslam on Recovery rate" in set(cells.Verdict)


def test_family_summary_repeats_the_floor_in_each_group():
    summary = family_tables.summarise_families(_family_runs(), np.random.default_rng(0))
    rooms = summary[summary.family == "rooms"]
    assert list(dict.fromkeys(rooms.group)) == list(groups.GROUP_ORDER)
    nn = rooms[rooms.group == "odometry + landmarks (no ids)"]
    assert list(nn.estimator) == ["ekf:nn"] + FLOOR and list(nn.floor) == [False, True, True]
    floor_rows = rooms[rooms.estimator == "odometry"]
    assert floor_rows.ate_m_mean.nunique() == 1  # the same numbers in every group


def _report_rows(worlds: int = 8):
    """8 worlds: enough for a verdict among the camera group's pairs (2 worlds are not)."""
    fixed = _fixed_runs()
    fixed = fixed[fixed.scenario == "loop"].to_dict("records")
    # families that do not exist: their worlds' episodes cannot load, so no trajectory figures
    return fixed + _family_runs(("fam-open", "fam-kid"), worlds=worlds).to_dict("records")


def test_a_report_of_too_few_worlds_says_so_in_one_line_per_family(results_factory, tmp_path):
    root = results_factory(_report_rows(worlds=2))
    out = tmp_path / "rep"
    assert main(["report", str(root), "--out", str(out)]) == 0
    md = (out / "report.md").read_text()
    assert md.count("2 worlds cannot give a verdict") == 2  # fam-open and fam-kid
    assert ": paired comparisons\n" not in md  # no table of verdicts that cannot be verdicts
    assert "too few worlds" in (out / "table-families-paired.md").read_text()


def test_report_has_a_section_per_group_unique_headings_and_the_family_tables(
    results_factory, tmp_path
):
    root = results_factory(_report_rows())
    out = tmp_path / "rep"
    assert main(["report", str(root), "--out", str(out)]) == 0
    md = (out / "report.md").read_text()
    headings = [line for line in md.splitlines() if re.match(r"#{1,6} ", line)]
    assert len(headings) == len(set(headings)), [h for h in headings if headings.count(h) > 1]
    sections = [h for h in headings if h.startswith("### Sensing group: ")]
    assert sections == [f"### Sensing group: {g}" for g in groups.GROUP_ORDER]
    for group in groups.GROUP_ORDER[1:]:
        assert f"#### {group}: fixed scenarios" in headings
        assert f"#### {group}: scenario families" in headings
        assert f"#### {group}: paired comparisons" in headings
        assert f"sense {group} only" in md
    assert "Wilcoxon" in md and "A = ratslam2, B = ratslam" in md
    assert "A = ekf, B = ratslam" not in md  # never across groups
    assert "[" in md.split("#### odometry + camera: scenario families")[1].split("####")[0]
    # the estimators in the order of runs.csv, not sorted; the floor labelled as such
    camera = md.split("#### odometry + camera: fixed scenarios")[1].split("####")[0]
    assert camera.index("| ratslam2 |") < camera.index("| ratslam |") < camera.index(
        "odometry (floor)")
    html = (out / "report.html").read_text()
    assert "Sensing group: odometry + landmarks (no ids)" in html and "p (Holm)" in html
    assert (out / "table-families-paired.md").is_file()


def test_report_of_old_results_says_the_sensors_are_unknown(results_factory, tmp_path):
    root = results_factory(_fixed_runs(sensors=False).drop(columns="sensors").to_dict("records"))
    out = tmp_path / "rep"
    assert main(["report", str(root), "--out", str(out)]) == 0
    md = (out / "report.md").read_text()
    assert "### Sensing group: unknown" in md and "not grouped" in md
    assert "uses unknown (not recorded)" in md


def test_runner_records_the_estimators_uses(tmp_path):
    from synthetic_episode import make_episode

    from analysis.run.estimators import EstimatorSpec
    from analysis.run.results import load_run, load_runs
    from analysis.run.runner import RunSpec, run_many

    path = str(make_episode(n=10).save(tmp_path / "e.npz"))
    spec = RunSpec(EstimatorSpec("odometry"), path, 0)
    run_many([spec], tmp_path / "out", workers=1, progress=False)
    assert load_run(tmp_path / "out", spec.run_id)["estimator"]["uses"] == ["odometry"]
    assert list(load_runs(tmp_path / "out").sensors) == ["odometry"]


def test_repeated_headings_are_numbered_so_none_repeats():
    from analysis.report.document import _unique_headings

    blocks = [("h3", "x: error per axis"), ("p", "x: error per axis"), ("h3", "x: error per axis"),
              ("h4", "x: error per axis (2)"), ("h3", "x: error per axis")]
    out = [p for k, p in _unique_headings(blocks) if k != "p"]
    assert len(out) == len(set(out)) == 4
    assert out[0] == "x: error per axis" and _unique_headings(blocks)[1] == blocks[1]
