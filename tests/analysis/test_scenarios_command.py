"""``ratslam2 scenarios list|record|show`` and the arena plots."""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from analysis.cli import main  # noqa: E402
from analysis.report.plots.arena import plot_arena, plot_episode, plot_trajectory  # noqa: E402
from scenarios.record import episode_for, setup_for  # noqa: E402
from scenarios.spec import DEFAULT_SCENARIOS  # noqa: E402
from scenarios.spec_io import load_spec  # noqa: E402


def test_list_names_every_default_scenario(capsys):
    assert main(["scenarios", "list"]) == 0
    out = capsys.readouterr().out
    for name in DEFAULT_SCENARIOS:
        assert name in out


def test_record_then_record_again_loads_from_the_cache(tmp_path, capsys):
    assert main(["scenarios", "record", "seed-kidnap", "--seed", "2", "--cache", str(tmp_path)]) == 0
    assert "recorded" in capsys.readouterr().out
    assert main(["scenarios", "record", "seed-kidnap", "--seed", "2", "--cache", str(tmp_path)]) == 0
    assert "loaded from cache" in capsys.readouterr().out
    assert len(list(tmp_path.glob("*.npz"))) == 1


def test_show_writes_a_png(tmp_path):
    out = tmp_path / "k.png"
    assert main(["scenarios", "show", "seed-kidnap", "--out", str(out), "--cache", str(tmp_path)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_unknown_scenario_is_a_one_line_error_with_exit_code_2(tmp_path, capsys):
    assert main(["scenarios", "record", "nowhere", "--cache", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "seed-kidnap" in err
    assert not list(tmp_path.iterdir())


def test_arena_plots_draw_on_the_given_axes(tmp_path):
    ep = episode_for("seed-kidnap", 0, tmp_path)
    fig, (a, b) = plt.subplots(1, 2)
    assert plot_episode(a, ep) is a
    # The truth line is cut at the kidnap: one NaN separates the two pieces.
    line = [ln for ln in a.get_lines() if ln.get_label() == "true path"][0]
    assert np.isnan(line.get_xydata()[:, 0]).sum() == 1
    spec = load_spec("seed-kidnap")
    assert plot_arena(b, setup_for(spec)) is b
    assert plot_trajectory(b, ep.truth, label="estimate", color="r") is b
    assert len(a.patches) >= len(spec.world.landmarks) + 4
    plt.close(fig)


def test_record_several_records_each_once(tmp_path, capsys):
    args = ["scenarios", "record", "seed-kidnap", "--seed", "0", "1", "--workers", "1",
            "--cache", str(tmp_path)]
    assert main(args) == 0
    assert "2 episode(s)" in capsys.readouterr().out
    assert len(list(tmp_path.glob("seed-kidnap-*.npz"))) == 2
