"""The CLI's one place for failures: expected ones are one line and exit 2, bugs one line and
exit 1, ``--debug`` shows the traceback."""

from __future__ import annotations

import pytest
from synthetic_episode import make_episode

from analysis import cli


@pytest.fixture
def episode(tmp_path):
    return str(make_episode(n=10, kidnap_step=None, seed=0).save(tmp_path / "e.npz"))


def _compare(episode, estimator, out):
    return ["compare", "--scenarios", episode, "--estimators", estimator, "--out", str(out),
            "--workers", "1", "--no-progress"]


@pytest.mark.parametrize(
    "source, expected",
    [
        ("def broken(:\n", "SyntaxError"),
        ("raise RuntimeError('no licence server')\n", "no licence server"),
        ("import module_that_is_not_there\n", "module_that_is_not_there"),
    ],
)
def test_an_estimator_module_that_does_not_import_is_one_line_exit_2(
    tmp_path, monkeypatch, capsys, episode, source, expected
):
    (tmp_path / "badmod.py").write_text(source)
    monkeypatch.syspath_prepend(str(tmp_path))
    out = tmp_path / "out"
    assert cli.main(_compare(episode, "badmod:Estimator", out)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("ratslam2: error:") and expected in err
    assert not (out / "runs.csv").exists()


def test_a_bug_is_one_line_exit_1_and_debug_shows_the_traceback(monkeypatch, capsys):
    def boom(args):
        raise KeyError("internal")

    parser = cli.build_parser()
    args = parser.parse_args(["estimators", "list"])
    monkeypatch.setattr(cli, "build_parser", lambda: _Fixed(parser, args, boom))
    assert cli.main(["estimators", "list"]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "internal error" in err and "--debug" in err
    args.debug = True
    assert cli.main(["--debug", "estimators", "list"]) == 1
    assert "Traceback" in capsys.readouterr().err


class _Fixed:
    def __init__(self, parser, args, func):
        self.parser, self.args = parser, args
        self.args.func = func

    def parse_args(self, argv):
        return self.args


def test_a_scaffold_too_big_for_memory_is_refused_before_allocating(capsys):
    from analysis.commands.scaffold_info import check_scaffold_size

    assert cli.main(["scaffold", "info", "--modules", "1000x1000x1000"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err and "GiB" in err
    # 3x3x3,4x4x4 with N_h = 100: 1728 patterns x (100 + 2 * 91) cells x 8 bytes
    check_scaffold_size(((3, 3, 3), (4, 4, 4)), 100, limit=1728 * 282 * 8)
    with pytest.raises(ValueError, match="1728 patterns x 282 cells"):
        check_scaffold_size(((3, 3, 3), (4, 4, 4)), 100, limit=1728 * 282 * 8 - 1)


@pytest.mark.parametrize("estimator, label", [("synthetic_episode:ExitingEstimator", "exiting"),
                                              ("synthetic_episode:ExplodingEstimator", "exploding")])
def test_a_failing_estimator_is_one_line_naming_estimator_scenario_seed_and_step(
    tmp_path, capsys, episode, estimator, label
):
    out = tmp_path / "out"
    assert cli.main(_compare(episode, estimator, out)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"estimator '{label}'" in err and "seed 0" in err and "step " in err
    assert "scenario 'synthetic'" in err
    assert not (out / "runs.csv").exists() or "exit" not in (out / "runs.csv").read_text()


def test_a_results_folder_that_cannot_be_written_fails_before_any_run(tmp_path, capsys, episode):
    import os

    if os.geteuid() == 0:
        # root ignores permission bits: make the folder's place a file instead
        out = tmp_path / "blocked" / "out"
        (tmp_path / "blocked").write_text("a file where a folder should be")
    else:
        (tmp_path / "ro").mkdir(mode=0o555)
        out = tmp_path / "ro" / "out"
    assert cli.main(_compare(episode, "odometry", out)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "cannot be written" in err
    assert not out.exists()
