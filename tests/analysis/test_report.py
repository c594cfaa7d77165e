"""The report: a self-contained HTML page and a Markdown page with everything to rerun a row."""

from __future__ import annotations

import base64
import re

import numpy as np

from analysis.cli import main
from analysis.run.belief_recording import BeliefRecorder
from ratslam2.core.interface import Estimate, Pose2
from ratslam2.core.readouts import GridBelief2D


def _rows():
    return [
        {
            "estimator": est,
            "scenario": scn,
            "seed": seed,
            "ate_m": base + 0.01 * seed,
            "heading_rmse_deg": 2.0,
            "final_error_m": 1.0,
            "kidnaps": 1,
            "kidnaps_recovered": int(est == "ekf:map"),
            "steps_to_recover": 3.0 if est == "ekf:map" else np.nan,
        }
        for scn in ("open", "kidnap")
        for est, base in (("ekf:map", 0.2), ("odometry", 1.0))
        for seed in (0, 1)
    ]


def test_report_pages_hold_tables_figures_and_provenance(results_factory, tmp_path):
    root = results_factory(_rows())
    belief_run = root / "runs" / "odometry__open__s0"
    recorder = BeliefRecorder(10, (0.0, 0.0, 6.0, 4.0))
    blob = GridBelief2D(np.linspace(0, 6, 7), np.linspace(0, 4, 5), np.full((4, 6), 1 / 24))
    holder = type("Holder", (), {"belief": lambda self: blob})()
    for i in range(10):
        recorder.add(i, holder, Estimate(Pose2(1.0, 1.0, 0.0)))
    (belief_run / "belief.npz").write_bytes(recorder.to_bytes({"estimator": "odometry"}))
    out = tmp_path / "rep"
    assert main(["report", str(root), "--out", str(out), "--title", "Test"]) == 0
    html = (out / "report.html").read_text()
    md = (out / "report.md").read_text()
    # self-contained: every image inline, nothing fetched
    images = re.findall(r'<img [^>]*src="([^"]+)"', html)
    assert images and all(src.startswith("data:image/png;base64,") for src in images)
    assert base64.b64decode(images[0].split(",", 1)[1])[:8] == b"\x89PNG\r\n\x1a\n"
    assert "http://" not in html and "https://" not in html
    # 1 ATE figure + an error figure per scenario + 1 belief figure
    assert len(images) == 1 + 2 + 1
    for figure in re.findall(r"\]\((figures/[^)]+)\)", md):
        assert (out / figure).is_file()
    # tables, configurations, seeds, spec hashes, commit, versions
    for text in (html, md):
        assert "ATE (m)" in text and "ekf:map" in text and "hash-kidnap" in text
        assert (
            "abc1234" in text
            and "numpy" in text
            and "RunSpec(parse_estimator(" in text
            and "run_one(spec" in text
        )
        assert "odometry__open__s1" in text
    assert re.search(r"\| ekf:map \| 2 \| \*\*0\.2\d+ ± 0\.0\d+\*\* \|", md)
    assert (out / "table.tex").read_text().count(r"\toprule") == 1
    toml = (out / "estimators" / "ekf-map.toml").read_text()
    assert 'estimator = "ekf"' in toml and 'preset = "map"' in toml and "gain = 1.0" in toml


def test_report_of_missing_folder_is_a_usage_error(tmp_path, capsys):
    assert main(["report", str(tmp_path / "nope")]) == 2
    assert "runs.csv" in capsys.readouterr().err


def test_a_failed_report_leaves_the_previous_one_whole(results_factory, tmp_path, monkeypatch):
    from analysis.report import document as report

    root = results_factory(_rows())
    out = tmp_path / "rep"
    assert main(["report", str(root), "--out", str(out)]) == 0
    before = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}

    def fail(*args, **kwargs):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(report, "render_html", fail)
    assert main(["report", str(root), "--out", str(out)]) == 2
    after = {p.relative_to(out): p.read_bytes() for p in out.rglob("*") if p.is_file()}
    assert after == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep", root.name]


def test_report_out_that_is_a_file_is_one_line_exit_2(results_factory, tmp_path, capsys):
    root = results_factory(_rows())
    target = tmp_path / "a-file"
    target.write_text("x")
    assert main(["report", str(root), "--out", str(target)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is not a folder" in err
    assert target.read_text() == "x"


def test_markdown_escapes_labels_as_the_html_does(results_factory, tmp_path):
    rows = _rows()
    for r in rows:
        r["scenario"] = "<img src=x onerror=alert(1)>" if r["scenario"] == "open" else r["scenario"]
    root = results_factory(rows)
    out = tmp_path / "rep"
    assert main(["report", str(root), "--out", str(out)]) == 0
    md = (out / "report.md").read_text()
    assert "<img" not in md and "&lt;img src=x onerror=alert(1)&gt;" in md
