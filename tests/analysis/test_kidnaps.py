"""Kidnaps scored by where they land: each field against a slow direct loop, the runs.csv
columns, and the family table's landing columns."""

import math
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from analysis.evaluate import kidnaps, metrics, robustness
from analysis.evaluate.scoring import score_kidnaps
from analysis.report.family_tables import LANDING_HEADERS, family_display_table, summarise_families
from analysis.run.results import RUNS_COLUMNS, load_runs, row_from_record, write_runs_csv
from ratslam2.core.interface import Pose2
from ratslam2.core.setup import CameraSetup
from scenarios.episode import Kidnap
from tests.analysis.synthetic_episode import make_episode

R, H = 0.5, math.radians(30.0)  # the visit radii of the runner's settings


def _direct(pos, head, truth, ks, hold, flags, jumps):
    """Slow loops over every step for the landing fields of each kidnap (plain threshold)."""
    out = []
    for idx, k in enumerate(ks):
        end = ks[idx + 1] if idx + 1 < len(ks) else len(pos)

        def familiar(t):
            for i in range(k):
                d = math.hypot(truth[t, 0] - truth[i, 0], truth[t, 1] - truth[i, 1])
                turn = abs((truth[t, 2] - truth[i, 2] + math.pi) % (2 * math.pi) - math.pi)
                if d < R and turn < H:
                    return True
            return False

        j = next((t for t in range(k, end) if familiar(t)), None)
        after = None
        if j is not None:
            for t in range(j, end):
                span = range(t, min(t + hold, end))
                if all(pos[u] < 0.5 and abs(head[u]) < math.radians(15) for u in span):
                    after = t - j + 1
                    break
        stop = end if j is None else j
        out.append({
            "landing": "visited" if j == k else "unvisited",
            "first_familiar": j,
            "steps_after_familiar": after,
            "unvisited_relocalisations": sum(bool(flags[t]) for t in range(k, stop)),
            "unvisited_false_jumps": sum(bool(jumps[t]) for t in range(k, stop)),
        })
    return out


def test_landing_fields_match_a_direct_loop_on_random_walks():
    rng = np.random.default_rng(21)
    for _ in range(150):
        n = int(rng.integers(6, 40))
        xy = np.cumsum(rng.normal(0, 0.3, (n, 2)), axis=0)
        truth = np.c_[xy, rng.choice([0.0, 0.3, 3.0], size=n)]
        pos = rng.choice([0.1, 1.0], size=n, p=[0.7, 0.3])
        head = np.radians(rng.choice([0.0, 20.0], size=n, p=[0.9, 0.1]))
        ks = sorted(set(rng.integers(1, n, size=int(rng.integers(1, 3))).tolist()))
        hold = int(rng.integers(1, 5))
        flags = rng.random(n) < 0.2
        jumps = rng.random(n) < 0.2
        # without the estimate the map form is off: the plain thresholds alone
        got = metrics.kidnap_recovery(pos, head, ks, hold=hold, truth=truth,
                                      relocalised=flags, jumps=jumps)
        for ev, expect in zip(got, _direct(pos, head, truth, ks, hold, flags, jumps)):
            assert {key: getattr(ev, key) for key in expect} == expect


def _out_and_back(n_out=20):
    """Drive east 0.1 m a step for ``n_out`` steps and back west along the same line."""
    x = np.r_[0.1 * np.arange(n_out), 0.1 * np.arange(n_out)[::-1]]
    theta = np.r_[np.zeros(n_out), np.full(n_out, math.pi)]
    return np.c_[x, np.zeros(2 * n_out), theta]


def test_a_kidnap_onto_a_place_passed_the_same_way_is_a_visited_landing():
    truth = np.zeros((30, 3))
    truth[:15, 0] = 0.1 * np.arange(15)
    truth[15:, 0] = 0.1 * np.arange(15)  # carried back to the start at step 15, same heading
    pos = np.r_[np.zeros(15), np.full(3, 1.5), np.zeros(12)]
    (ev,) = metrics.kidnap_recovery(pos, np.zeros(30), [15], truth=truth)
    assert ev.landing == "visited" and ev.first_familiar == 15
    assert ev.steps_after_familiar == ev.steps_to_recover == 4
    assert ev.unvisited_relocalisations is None and ev.unvisited_false_jumps is None  # not given


def test_the_same_place_seen_from_the_other_side_is_unvisited_until_the_robot_turns():
    truth = _out_and_back()  # 0..19 east, 20..39 west over the same line
    truth = np.r_[truth, np.c_[0.1 * np.arange(10), np.zeros(10), np.zeros(10)]]  # 40..49 east again
    n = len(truth)
    pos = np.r_[np.zeros(20), np.full(25, 2.0), np.zeros(5)]
    flags = np.zeros(n)
    flags[[22, 33, 44]] = 1.0  # two in unvisited ground, one after the first familiar step
    jumps = np.zeros(n, dtype=bool)
    jumps[[25, 47]] = True
    (ev,) = metrics.kidnap_recovery(pos, np.zeros(n), [20], truth=truth, relocalised=flags, jumps=jumps)
    # westward over the eastward track is new ground for a camera; heading east again at 40 is not
    assert ev.landing == "unvisited" and ev.first_familiar == 40
    assert ev.unvisited_relocalisations == 2 and ev.unvisited_false_jumps == 1
    assert ev.recovered and ev.steps_to_recover == 26  # under the threshold from step 45
    assert ev.steps_after_familiar == 6
    # with the heading ignored the landing is on visited ground
    (blind,) = metrics.kidnap_recovery(pos, np.zeros(n), [20], truth=truth, visit_heading=math.pi + 0.1)
    assert blind.landing == "visited" and blind.first_familiar == 20


def test_a_lucky_pass_before_the_first_familiar_step_does_not_count_from_it():
    truth = _out_and_back()
    truth = np.r_[truth, np.c_[0.1 * np.arange(10), np.zeros(10), np.zeros(10)]]
    n = len(truth)
    pos = np.r_[np.zeros(20), np.full(5, 2.0), np.zeros(6), np.full(19, 2.0)]  # right at 25..30 only
    (ev,) = metrics.kidnap_recovery(pos, np.zeros(n), [20], truth=truth)
    assert ev.recovered and ev.steps_to_recover == 6  # the old meaning: any held stretch after k
    assert ev.first_familiar == 40 and ev.steps_after_familiar is None


def test_a_kidnap_that_never_comes_back_to_known_ground():
    truth = np.c_[0.1 * np.arange(30), np.zeros(30), np.zeros(30)]
    truth[15:, 1] = 5.0  # moved 5 m sideways, never back
    (ev,) = metrics.kidnap_recovery(np.zeros(30), np.zeros(30), [15], truth=truth,
                                    relocalised=np.r_[np.zeros(20), np.ones(10)])
    assert ev.landing == "unvisited" and ev.first_familiar is None and ev.steps_after_familiar is None
    assert ev.unvisited_relocalisations == 10  # to the end: all of it is unvisited ground
    d = ev.to_dict()
    assert d["landing"] == "unvisited" and d["first_familiar"] is None
    assert d["unvisited_relocalisations"] == 10 and d["unvisited_false_jumps"] is None


def test_landing_arguments_are_validated_and_the_metrics_module_re_exports():
    assert metrics.KidnapRecovery is kidnaps.KidnapRecovery
    assert metrics.kidnap_recovery is kidnaps.kidnap_recovery
    with pytest.raises(ValueError, match=r"truth must have shape \(5, 3\)"):
        metrics.kidnap_recovery(np.zeros(5), np.zeros(5), [2], truth=np.zeros((5, 2)))
    with pytest.raises(ValueError, match="visit_heading"):
        metrics.kidnap_recovery(np.zeros(5), np.zeros(5), [2], truth=np.zeros((5, 3)), visit_heading=0.0)
    with pytest.raises(ValueError, match=r"relocalised must have shape \(5,\)"):
        metrics.kidnap_recovery(np.zeros(5), np.zeros(5), [2], relocalised=np.zeros(4))


def test_worsening_jumps_are_the_robustness_false_jumps_without_a_kidnap():
    rng = np.random.default_rng(3)
    n = 60
    odo = np.c_[np.full(n, 0.1), np.zeros(n), rng.normal(0, 0.05, n)]
    truth = np.cumsum(odo, axis=0)  # near enough for the test: a reference trajectory
    est = truth + np.where(rng.random((n, 1)) < 0.1, rng.normal(0, 1.0, (n, 3)), 0.0)
    jumps = robustness.worsening_jumps(est, truth, odo, np.zeros(3))
    rob = robustness.robustness(est, truth, odo, np.zeros(3), [])
    assert jumps.any() and rob.false_jumps == int(jumps.sum())


# ------------------------------------------------------------------------------ runs.csv


def _record(events):
    return {
        "run_id": "r", "estimator": {"label": "e"}, "scenario": "kidnap:test:3", "seed": 0,
        "metrics": {"ate_m": 1.0, "heading_rmse_deg": 1.0, "final_error_m": 1.0, "rpe_m": 0.1,
                    "ms_per_step": 1.0, "n_steps": 100},
        "spec_hash": "h", "provenance": {"git_commit": "c"}, "kidnap_events": events,
    }


def _event(step, landing, after, reloc=0, jumps=0):
    recovered = after is not None
    return {"step": step, "recovered": recovered, "steps_to_recover": after, "error_before_m": 0.1,
            "error_after_m": 3.0, "map_form": False, "landing": landing, "first_familiar": step,
            "steps_after_familiar": after, "unvisited_relocalisations": reloc,
            "unvisited_false_jumps": jumps}


def test_runs_csv_has_the_landing_columns_and_reads_them_back(tmp_path):
    new = ("kidnaps_visited", "kidnaps_visited_recovered", "kidnaps_unvisited",
           "kidnaps_unvisited_recovered", "steps_after_familiar", "steps_after_familiar_visited",
           "unvisited_relocalisations", "unvisited_false_jumps")
    assert set(new) <= set(RUNS_COLUMNS)
    row = row_from_record(_record([_event(10, "visited", 4), _event(50, "unvisited", 10, 2, 1),
                                   _event(80, "unvisited", None, 1, 0)]))
    assert (row["kidnaps_visited"], row["kidnaps_visited_recovered"]) == (1, 1)
    assert (row["kidnaps_unvisited"], row["kidnaps_unvisited_recovered"]) == (2, 1)
    assert row["steps_after_familiar"] == pytest.approx(7.0)
    assert row["steps_after_familiar_visited"] == pytest.approx(4.0)
    assert (row["unvisited_relocalisations"], row["unvisited_false_jumps"]) == (3, 1)
    old = {k: v for k, v in _event(10, "visited", 4).items()
           if k in ("step", "recovered", "steps_to_recover", "error_before_m", "error_after_m")}
    old_row = row_from_record(_record([old]))  # a record made before the landing fields
    assert old_row["kidnaps"] == 1 and all(math.isnan(old_row[c]) for c in new)
    none_row = row_from_record(_record([]))
    assert none_row["kidnaps_visited"] == 0 and math.isnan(none_row["steps_after_familiar"])
    write_runs_csv(tmp_path, [row, old_row | {"run_id": "old"}])
    back = load_runs(tmp_path).set_index("run_id")
    assert back.loc["r", "kidnaps_unvisited_recovered"] == 1
    assert back.loc["r", "steps_after_familiar"] == pytest.approx(7.0)
    assert np.isnan(back.loc["old", "kidnaps_visited"])


# ------------------------------------------------------------------------------ family table


def _family_runs():
    rows = []
    for world in range(3):
        for seed in (0, 1):
            rows.append({
                "estimator": "e", "scenario": f"kidnap:test:{world}", "seed": seed, "ate_m": 1.0,
                "heading_rmse_deg": 1.0, "final_error_m": 1.0, "kidnaps": 2, "kidnaps_recovered": 1,
                "kidnaps_visited": 1, "kidnaps_visited_recovered": int(world > 0),
                "kidnaps_unvisited": 1, "kidnaps_unvisited_recovered": 0,
                "steps_after_familiar_visited": 10.0 * (world + 1) if world > 0 else np.nan,
                "steps_after_familiar": 99.0,
                "unvisited_relocalisations": int(seed == 1), "unvisited_false_jumps": 0,
                "false_jumps": 0, "divergences": 0,
            })
    return pd.DataFrame(rows)


def test_the_family_table_shows_the_kidnaps_by_landing():
    summary = summarise_families(_family_runs(), np.random.default_rng(0))
    row = summary.iloc[0]
    assert (row.kidnaps_visited, row.kidnaps_visited_recovered) == (6, 4)
    assert row.visited_rate == pytest.approx(4 / 6) and row.visited_low < 4 / 6 < row.visited_high
    assert row.visited_steps_median == pytest.approx(25.0)  # of 20, 20, 30, 30
    assert (row.kidnaps_unvisited, row.kidnaps_unvisited_recovered, row.unvisited_relocalisations) == (6, 0, 3)
    cells, _ = family_display_table(summary)
    assert cells.iloc[0][LANDING_HEADERS["visited"]].startswith("4/6, ")
    assert cells.iloc[0][LANDING_HEADERS["unvisited"]] == "0/6"
    assert cells.iloc[0][LANDING_HEADERS["wrong"]] == "3"
    assert "Kidnaps recovered" in cells.columns  # the old column stays
    old = summarise_families(_family_runs().drop(columns=[c for c in _family_runs() if "visited" in c
                                                          or c.startswith("steps_after")]),
                             np.random.default_rng(0))
    assert family_display_table(old)[0].iloc[0][LANDING_HEADERS["visited"]] == "–"


def _turned_back_episode(camera):
    """East along y = 0 for 20 steps, then kidnapped back to x = 1 m facing west, driving west
    over the same line: every landing place was passed, at the opposite heading."""
    n = 30
    truth = np.zeros((n, 3))
    truth[:20, 0] = 0.1 * (np.arange(20) + 1)
    truth[20:, 0] = 1.0 - 0.1 * np.arange(10)
    truth[20:, 2] = math.pi
    ep = make_episode(n=n, kidnap_step=None)
    return replace(ep, truth=truth, kidnaps=(Kidnap(20, Pose2(1.0, 0.0, math.pi)),),
                   setup=replace(ep.setup, camera=camera))


def test_a_panorama_lands_on_a_place_passed_at_the_opposite_heading_where_a_forward_camera_does_not():
    panorama = CameraSetup(96, 20, 2.0 * math.pi)
    forward = CameraSetup(64, 48, math.radians(90.0))
    assert kidnaps.visit_heading_for(panorama, H) is None and kidnaps.visit_heading_for(forward, H) == H
    assert kidnaps.visit_heading_for(None, H) == H
    for camera, landing, familiar in ((panorama, "visited", 20), (forward, "unvisited", None), (None, "unvisited", None)):
        ep = _turned_back_episode(camera)
        (ev,) = score_kidnaps(ep, ep.truth.copy())
        assert (ev.landing, ev.first_familiar) == (landing, familiar), camera
        assert ev.recovered  # a perfect estimate, either way
    # the heading-free test is the position test alone, at every step
    ep = _turned_back_episode(panorama)
    got = kidnaps.familiar_steps(ep.truth, 20, 30, R, None)
    want = [any(math.hypot(*(ep.truth[t, :2] - ep.truth[i, :2])) < R for i in range(20)) for t in range(20, 30)]
    assert got.tolist() == want and any(want) and not kidnaps.familiar_steps(ep.truth, 20, 30, R, H).any()
