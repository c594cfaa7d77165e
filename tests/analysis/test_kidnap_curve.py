"""The kidnap-recovery operating curve: the knobs the estimators declare, the runs of a sweep,
the points scored from runs.csv rows of a synthetic estimator with a known trade-off, and the
choice on tune."""

import dataclasses

import numpy as np
import pandas as pd
import pytest

from analysis.evaluate import kidnap_curve as kc
from analysis.report.kidnap_curve import (
    TABLE_HEADERS,
    curve_table_markdown,
    report_blocks,
    section_markdown,
)
from analysis.run.estimators import EstimatorSpec, parse_estimator
from ratslam2.core.config import RelocalisationKnob

CAMERA_ONLY = ["ratslam", "visual-graph", "ratslam2", "ratslam2:report"]


def _field(config, path):
    for part in path.split("."):
        config = getattr(config, part)
    return config


@pytest.mark.parametrize("name", CAMERA_ONLY)
def test_every_camera_only_estimator_declares_a_knob_that_sets_a_real_field(name):
    (est,) = kc.curve_estimators([parse_estimator(name)])
    knob = est.knob
    assert knob.readier in ("lower", "higher") and len(knob.values) >= 4
    assert any(np.isclose(float(v), float(est.preset_value)) for v in knob.values)
    # values run from the most reluctant to the readiest
    order = np.sign(np.diff(np.asarray(knob.values, dtype=float)))
    assert set(order) == {-1.0 if knob.readier == "lower" else 1.0}
    for v in knob.values[:2]:
        config = est.point(v).config()
        assert _field(config, knob.path) == v
        for path, fixed in knob.fixed:
            assert _field(config, path) == fixed


def test_a_config_without_a_knob_is_refused_by_name():
    with pytest.raises(ValueError, match="'odometry' declares no relocalisation knob"):
        kc.curve_estimators([EstimatorSpec("ekf", label="odometry")])


def test_a_knob_is_validated():
    with pytest.raises(ValueError, match="RelocalisationKnob.readier"):
        RelocalisationKnob("a.b", (1, 2), readier="sooner")
    with pytest.raises(ValueError, match="RelocalisationKnob.values"):
        RelocalisationKnob("a.b", (), readier="lower")


def test_the_sweep_runs_every_value_on_every_world_and_seed():
    (est,) = kc.curve_estimators([parse_estimator("visual-graph")])
    runs = kc.curve_runs([est], ["kidnap:tune:0", "rooms:tune:0"], [0, 1], values={"visual-graph": [8, 3]})
    assert len(runs) == 2 * 2 * 2
    labels = {r.estimator.label for r in runs}
    assert labels == {"visual-graph@8", "visual-graph@3"}
    assert {r.estimator.params["closure.relocalise_after"] for r in runs} == {8, 3}


@dataclasses.dataclass(frozen=True)
class _Knob:
    path: str = "detector.threshold"
    values: tuple = (4, 3, 2, 1)
    readier: str = "lower"
    fixed: tuple = ()

    def params(self, value):
        return {self.path: value}


def _synthetic_runs(split):
    """runs.csv rows of a synthetic estimator whose threshold t trades recovery for false
    relocalisations: of 10 visited kidnaps it recovers 10 - 2t; of 20 clean runs, 4 - t falsely
    relocalise (flagged), one more false jump in each of t runs that flag nothing."""
    rows = []
    for t in (4, 3, 2, 1):
        label = f"synth@{t}"
        for i in range(10):
            rows.append({"estimator": label, "scenario": f"kidnap:{split}:{i}", "seed": 0,
                         "kidnaps": 1, "kidnaps_visited": 1,
                         "kidnaps_visited_recovered": int(i < 10 - 2 * t),
                         "steps_after_familiar_visited": float(3 * t) if i < 10 - 2 * t else np.nan,
                         "false_relocalisations": 0.0, "false_jumps": 0.0})
        for i in range(20):
            rows.append({"estimator": label, "scenario": f"rooms:{split}:{i}", "seed": 0,
                         "kidnaps": 0, "kidnaps_visited": np.nan, "kidnaps_visited_recovered": np.nan,
                         "steps_after_familiar_visited": np.nan,
                         "false_relocalisations": float(i < 4 - t), "false_jumps": float(i >= 20 - t)})
    return pd.DataFrame(rows)


def test_points_of_a_synthetic_trade_off_and_the_choice_on_tune():
    est = kc.CurveEstimator(EstimatorSpec("ratslam2", label="synth"), _Knob(), preset_value=3)
    km = {(f"rooms:tune:{i}", 0): 0.5 for i in range(20)}
    pts = kc.curve_points(_synthetic_runs("tune"), [est], "tune", km)
    assert list(pts.columns) == list(kc.POINT_COLUMNS)
    by = pts.set_index("value")
    for t in (4, 3, 2, 1):
        r = by.loc[t]
        assert (r["visited"], r["recovered"]) == (10, 10 - 2 * t)
        assert r["recovery"] == pytest.approx((10 - 2 * t) / 10)
        assert r["recovery_lo"] <= r["recovery"] <= r["recovery_hi"]
        assert r["clean_runs"] == 20 and r["false_runs"] == 4 - t  # the flags; jumps do not add
        assert r["false_per_100"] == pytest.approx(100 * (4 - t) / 20)
        assert r["flags_per_100"] == pytest.approx(100 * (4 - t) / 20)
        assert r["false_jumps_per_km"] == pytest.approx(t / 10.0)  # t jumps over 20 x 0.5 km
        assert r["median_steps_after_familiar"] == 3 * t
    # the preset (t = 3) makes 1 false relocalisation in 20: the most recovery at no more is t = 3;
    # a budget of 10 per 100 buys t = 2; of 0, only t = 4
    assert kc.choose(pts) == {"synth": 3}
    assert kc.choose(pts, budget_per_100=10.0) == {"synth": 2}
    assert kc.choose(pts, budget_per_100=0.0) == {"synth": 4}
    # of equal recovery, the fewer false relocalisations, even against the preset: a dominated
    # point is not chosen (t = 4 recovers as much as the preset here and flags nothing)
    tied = pts.assign(recovery=np.where(pts["value"] >= 3, 0.4, pts["recovery"]))
    assert kc.choose(tied) == {"synth": 4}
    # ties go to the most reluctant value whatever the listing order
    flat = pts.assign(recovery=1.0, false_per_100=0.0, preset_value=9)
    assert kc.choose(flat.iloc[::-1]) == {"synth": 4}
    table = curve_table_markdown(pts, {"synth": 2})
    assert "| synth | detector.threshold | 2 | 3 | tune | 6 of 10: 60 %" in table


def test_an_estimator_without_flags_counts_its_false_jumps(tmp_path):
    runs = _synthetic_runs("test")
    runs["false_relocalisations"] = np.nan
    est = kc.CurveEstimator(EstimatorSpec("ratslam", label="synth"), _Knob(), preset_value=3)
    pts = kc.curve_points(runs, [est], "test").set_index("value")
    assert pts.loc[1, "false_runs"] == 1 and pts.loc[4, "false_runs"] == 4
    assert np.isnan(pts.loc[1, "flags_per_100"]) and np.isnan(pts.loc[1, "false_jumps_per_km"])
    assert section_markdown(tmp_path) is None  # no curve there


def test_path_length():
    assert kc.path_length_km(np.array([[0, 0, 0], [3, 4, 0], [3, 4, 1.0]])) == pytest.approx(0.005)


def test_the_report_section_reads_the_experiments_files(tmp_path):
    est = kc.CurveEstimator(EstimatorSpec("ratslam2", label="synth"), _Knob(), preset_value=3)
    kc.curve_points(_synthetic_runs("tune"), [est], "tune").to_csv(tmp_path / "curve.csv", index=False)
    pd.DataFrame([{"estimator": "synth", "value": 2}]).to_csv(tmp_path / "chosen.csv", index=False)
    text = section_markdown(tmp_path)
    assert text.startswith("## Kidnap recovery as an operating curve")
    assert "| synth | detector.threshold | 2 | 3 | tune | 6 of 10: 60 %" in text
    assert "kidnap_curve.png" not in text  # no figure there
    blocks = report_blocks(tmp_path, tmp_path / "report")
    assert [kind for kind, _ in blocks] == ["h2", "p", "table"]  # no figure there either
    headers, rows = blocks[2][1]
    assert list(headers) == list(TABLE_HEADERS) and rows[0][:5] == ["synth", "detector.threshold", "2", "3", "tune"]
    assert report_blocks(tmp_path / "nothing", tmp_path / "report") == []


def test_the_swept_values_are_one_list_for_all_or_a_list_per_named_estimator():
    from analysis.experiments.kidnap_curve import _values

    labels = ["ratslam2", "ratslam2:views", "visual-graph"]
    assert _values("4.0, 2.0", labels) == {k: [4.0, 2.0] for k in labels}
    per = _values("ratslam2:4.0,2.0; ratslam2:views:3.0;visual-graph:12,6", labels)
    assert per == {"ratslam2": [4.0, 2.0], "ratslam2:views": [3.0], "visual-graph": [12, 6]}
    assert isinstance(per["visual-graph"][0], int)  # a count stays an integer
    with pytest.raises(ValueError, match="'ratslam'.*not one of the estimators"):
        _values("ratslam:0.3", labels)
    with pytest.raises(ValueError, match="must be numbers"):
        _values("ratslam2:4.0,x", labels)
    with pytest.raises(ValueError, match="lists no value"):
        _values("visual-graph:", labels)
