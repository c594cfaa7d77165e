"""``ratslam2 compare`` end to end on tiny recorded episodes, and its handling of bad input."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from synthetic_episode import make_episode

from analysis.cli import main
from analysis.run.results import load_runs


@pytest.fixture
def episodes(tmp_path):
    loop = make_episode(n=40, kidnap_step=25, seed=0)
    line = make_episode(n=30, kidnap_step=None, seed=1, noise=0.0, name="clean")
    return str(loop.save(tmp_path / "loop.npz")), str(line.save(tmp_path / "clean.npz"))


def test_compare_prints_one_table_per_scenario_and_writes_results(tmp_path, episodes, capsys):
    loop, clean = episodes
    out = tmp_path / "out"
    code = main(["compare", "--scenarios", loop, clean, "--estimators", "odometry", "odometry:no-covariance",
                 "--seeds", "2", "--out", str(out), "--workers", "1", "--no-progress"])
    assert code == 0
    first, text = capsys.readouterr().out.split("\n", 1)
    assert first == "reusing 0 of 8 runs (finished before with the same configuration and code)"
    runs = load_runs(out)
    assert len(runs) == 2 * 2 * 2
    # Both blocks, both estimators, each with its seed count and the kidnap column.
    assert text.index(loop) < text.index(clean)
    loop_block, clean_block = text.split("\n\n")[:2]
    for block in (loop_block, clean_block):
        assert "odometry:no-covariance" in block and "ATE (m)" in block and "Time (ms/step)" in block
    # Dead reckoning cannot recover from the kidnapping: 0 of 2 seeds, nothing to average.
    loop_lines = [line for line in loop_block.splitlines() if line.strip().startswith("odometry ")]
    assert "0/2" in loop_lines[0]
    # The table's ATE is the mean ± std over seeds of runs.csv.
    sel = runs[(runs.scenario == loop) & (runs.estimator == "odometry")]
    assert f"{sel.ate_m.mean():.3f}"[:4] in loop_lines[0]
    assert f"± {sel.ate_m.std(ddof=1):.3f}"[:5] in loop_lines[0]
    # Noise-free odometry on a kidnap-free episode: dead reckoning is exact.
    clean_runs = runs[runs.scenario == clean]
    np.testing.assert_allclose(clean_runs.ate_m, 0.0, atol=1e-9)
    assert (clean_runs.kidnaps == 0).all()
    # A re-run resumes: the same table.
    assert main(["compare", "--scenarios", loop, clean, "--estimators", "odometry", "odometry:no-covariance",
                 "--seeds", "2", "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    first, again = capsys.readouterr().out.split("\n", 1)
    assert first.startswith("reusing 8 of 8 runs") and again == text


def _assert_failed_cleanly(capsys, code, out, pattern):
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert err.startswith("ratslam2: error:")
    assert pattern in err
    assert not out.exists()


def test_default_estimators_run_only_where_the_scenario_has_their_sensors(tmp_path, episodes, capsys):
    loop, _ = episodes  # odometry only: no camera, no landmarks, no ranges
    out = tmp_path / "defaults"
    assert main(["compare", "--scenarios", loop, "--seeds", "1", "--out", str(out), "--workers", "1",
                 "--no-progress"]) == 0
    printed = capsys.readouterr().out
    assert set(load_runs(out).estimator) == {"odometry"}
    assert f"left out on {loop} (without the sensors they use): ekf, ekf:map," in printed
    assert printed.count("left out on") == 1 and "ratslam2" in printed.split("\n")[0]


def test_unknown_scenario_exits_2_in_one_line(tmp_path, capsys):
    out = tmp_path / "out"
    code = main(["compare", "--scenarios", "no-such-scenario", "--out", str(out), "--no-progress"])
    _assert_failed_cleanly(capsys, code, out, "no-such-scenario")


def test_malformed_spec_file_exits_2_in_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\n[world\nsize = 3\n")
    out = tmp_path / "out"
    code = main(["compare", "--scenarios", str(bad), "--out", str(out), "--no-progress"])
    _assert_failed_cleanly(capsys, code, out, "bad.toml")


def test_estimator_that_does_not_import_exits_2_in_one_line(tmp_path, episodes, capsys):
    out = tmp_path / "out"
    code = main(["compare", "--scenarios", episodes[0], "--estimators", "nosuchpkg.mod:Thing",
                 "--out", str(out), "--no-progress"])
    _assert_failed_cleanly(capsys, code, out, "nosuchpkg")


def test_unknown_preset_exits_2(tmp_path, episodes, capsys):
    out = tmp_path / "out"
    code = main(["compare", "--scenarios", episodes[0], "--estimators", "odometry:fancy",
                 "--out", str(out), "--no-progress"])
    _assert_failed_cleanly(capsys, code, out, "fancy")


def test_nan_odometry_exits_2_and_leaves_no_results(tmp_path, capsys):
    ep = make_episode()
    ep.odometry[3, 2] = np.nan
    path = str(ep.save(tmp_path / "nan.npz"))
    out = tmp_path / "out"
    code = main(["compare", "--scenarios", path, "--seeds", "2", "--out", str(out), "--workers", "2",
                 "--no-progress"])
    _assert_failed_cleanly(capsys, code, out, "Odometry.dtheta")


def test_bad_seed_count_exits_2(tmp_path, episodes, capsys):
    out = tmp_path / "out"
    code = main(["compare", "--scenarios", episodes[0], "--seeds", "0", "--out", str(out)])
    _assert_failed_cleanly(capsys, code, out, "--seeds")


def test_dead_reckoning_never_recovers_on_seed_kidnap(tmp_path, capsys):
    pytest.importorskip("scenarios.record")
    out = tmp_path / "out"
    code = main(["compare", "--scenarios", "seed-kidnap", "--estimators", "odometry", "--seeds", "1",
                 "--out", str(out), "--cache", str(tmp_path / "cache"), "--workers", "1", "--no-progress"])
    assert code == 0
    (row,) = load_runs(out).to_dict("records")
    assert row["kidnaps"] == 1 and row["kidnaps_recovered"] == 0
    assert np.isnan(row["steps_to_recover"])
    from analysis.run.results import load_run

    (event,) = load_run(out, row["run_id"])["kidnap_events"]
    # Before the kidnap dead reckoning is close to the truth; after it, it is off by the jump.
    assert event["recovered"] is False and event["error_after_m"] > 0.5 > event["error_before_m"]
    assert "0/1" in capsys.readouterr().out


# ------------------------------------------------------------------ scenario families (a fake module)


@pytest.fixture
def fake_families(monkeypatch):
    """A stand-in ``scenarios.family`` with families 'rooms' and 'kidnap' of synthetic episodes.

    World ``i`` of a family replays a synthetic loop of its own (seeded by family, world and
    seed); the 'kidnap' family's worlds have a kidnap at step 25.
    """
    import sys
    import types
    from dataclasses import dataclass

    from analysis.commands import compare
    from analysis.run import runner

    @dataclass(frozen=True)
    class WorldRef:
        family: str
        split: str
        world: int

    def parse_world_ref(text):
        parts = str(text).split(":")
        if len(parts) != 3 or parts[0] not in ("rooms", "kidnap") or not parts[2].isdigit():
            return None
        return WorldRef(parts[0], parts[1], int(parts[2]))

    def load_family(name):
        if name not in ("rooms", "kidnap"):
            raise ValueError(f"no scenario family {name!r}; known: kidnap, rooms")
        return types.SimpleNamespace(name=name)

    fake = types.ModuleType("scenarios.family")
    fake.parse_world_ref = parse_world_ref
    fake.load_family = load_family
    fake.list_families = lambda: ["kidnap", "rooms"]
    fake.world_ref = lambda family, split, world: f"{family}:{split}:{world}"
    monkeypatch.setitem(sys.modules, "scenarios.family", fake)

    real_load, real_check = runner.load_episode, compare.check_scenario

    def load_episode(scenario, seed, cache_dir=None):
        ref = parse_world_ref(scenario)
        if ref is None:
            return real_load(scenario, seed, cache_dir)
        code = 1000 * (ref.family == "kidnap") + 10 * ref.world + seed
        return make_episode(n=40, kidnap_step=25 if ref.family == "kidnap" else None, seed=code,
                            name=scenario.replace(":", "-"))

    monkeypatch.setattr(runner, "load_episode", load_episode)
    monkeypatch.setattr(compare, "check_scenario",
                        lambda s: None if parse_world_ref(s) else real_check(s))
    real_setup = compare.scenario_setup
    monkeypatch.setattr(compare, "scenario_setup",
                        lambda s: load_episode(s, 0).setup if parse_world_ref(s) else real_setup(s))
    return fake


def test_compare_expands_families_into_worlds_and_prints_family_tables(tmp_path, episodes, fake_families,
                                                                       capsys):
    from analysis.commands.compare import expand_families

    assert expand_families(["rooms", "kidnap", "rooms"], "test", 2) == [
        "rooms:test:0", "rooms:test:1", "kidnap:test:0", "kidnap:test:1"]
    out = tmp_path / "out"
    args = ["compare", "--scenarios", episodes[0], "--family", "rooms", "kidnap", "--split", "test",
            "--worlds", "6", "--estimators", "odometry", "odometry:no-covariance", "--seeds", "2",
            "--out", str(out), "--workers", "1", "--no-progress"]  # 6 worlds: one pair decidable
    assert main(args) == 0
    text = capsys.readouterr().out
    runs = load_runs(out)
    assert len(runs) == (1 + 2 * 6) * 2 * 2
    on_worlds = runs[runs.family != ""]
    assert set(on_worlds.scenario) == {f"{f}:test:{i}" for f in ("rooms", "kidnap") for i in range(6)}
    assert set(on_worlds.split) == {"test"} and set(on_worlds.world) == set(range(6))
    fixed = runs[runs.family == ""]
    assert set(fixed.scenario) == {episodes[0]} and fixed.world.isna().all()
    # Dead reckoning follows its odometry: no false jump; it reports no relocalisation flag.
    assert (runs.false_jumps == 0).all() and runs.false_relocalisations.isna().all()
    # The fixed scenario keeps its table; each family has its block and its paired comparison.
    assert text.index(episodes[0]) < text.index("kidnap (test)") < text.index("rooms (test)")
    assert "paired comparisons on ATE" in text and "False jumps" in text
    rooms_block = text[text.index("rooms (test)"):]
    rooms_lines = [line for line in rooms_block.split("paired")[0].splitlines() if "odometry" in line]
    # no kidnaps in rooms: a dash, not "0/n, rate [interval]"
    assert rooms_lines and not any(re.search(r"\b0/\d+,", line) for line in rooms_lines)
    assert "cannot give a verdict" not in text
    kidnap_block = text[text.index("kidnap (test)"):text.index("rooms (test)")]
    assert "0/12" in kidnap_block  # dead reckoning recovers none of 6 worlds x 2 seeds
    # recovery is compared beside ATE where the family has kidnaps, and only there
    assert "paired comparisons on ATE and recovery rate within odometry" in kidnap_block
    assert "Recovery rate" in kidnap_block and "ecovery rate" not in rooms_block
    # The two odometry presets give identical poses: no difference is called.
    assert "no clear difference" in text and " beats " not in text
    for name in ("families.md", "families.tex", "families.csv", "families-paired.md",
                 "families-paired.tex", "families-paired.csv"):
        assert (out / name).is_file()
    # Families only: no fixed scenario is run.
    capsys.readouterr()
    assert main(["compare", "--family", "rooms", "--worlds", "1", "--estimators", "odometry",
                 "--seeds", "1", "--out", str(tmp_path / "only"), "--workers", "1", "--no-progress"]) == 0
    assert set(load_runs(tmp_path / "only").scenario) == {"rooms:test:0"}


@pytest.mark.parametrize(
    "extra, pattern",
    [
        (["--family", "rooms", "--worlds", "0"], "--worlds"),
        (["--family", "rooms", "--split", "train"], "--split"),
        (["--family", "attic"], "attic"),
    ],
)
def test_bad_family_arguments_exit_2_in_one_line(tmp_path, fake_families, capsys, extra, pattern):
    out = tmp_path / "out"
    code = main(["compare", *extra, "--out", str(out), "--no-progress"])
    _assert_failed_cleanly(capsys, code, out, pattern)


def test_family_without_the_families_module_exits_2_in_one_line(tmp_path, monkeypatch, capsys):
    import sys

    monkeypatch.setitem(sys.modules, "scenarios.family", None)  # import fails
    out = tmp_path / "out"
    code = main(["compare", "--family", "rooms", "--out", str(out), "--no-progress"])
    _assert_failed_cleanly(capsys, code, out, "--family")



class _Sensing:
    """Dead reckoning that declares other sensors: a stand-in member of another sensing group."""

    config_class = None
    presets: dict = {}

    def reset(self, initial_pose, seed, setup):
        self.pose = initial_pose

    def step(self, step):
        from ratslam2.core.interface import Estimate, Odometry

        self.pose = self.pose.compose(Odometry(step.odometry.dx, step.odometry.dy,
                                               step.odometry.dtheta))
        return Estimate(self.pose)


class Seer(_Sensing):
    from ratslam2.core.interface import Sensor

    name = "seer"
    uses = frozenset({Sensor.ODOMETRY, Sensor.LANDMARKS})


class Looker(_Sensing):
    from ratslam2.core.interface import Sensor

    name = "looker"
    uses = frozenset({Sensor.ODOMETRY, Sensor.CAMERA})


def test_compare_prints_a_block_per_sensing_group_with_the_floor_row(tmp_path, episodes, capsys,
                                                                     monkeypatch):
    from analysis.commands import compare

    # Seer and Looker declare sensors the synthetic log lacks (compare refuses that: see
    # test_bad_input); the grouping is what is tested here, so the sensor check is lifted.
    monkeypatch.setattr(compare, "check_sensors", lambda estimators, scenarios: None)
    loop, _ = episodes
    out = tmp_path / "out"
    code = main(["compare", "--scenarios", loop, "--estimators", f"{__name__}:Seer",
                 f"{__name__}:Looker", "odometry", "--seeds", "1", "--out", str(out),
                 "--workers", "1", "--no-progress"])
    assert code == 0
    text = capsys.readouterr().out
    assert list(load_runs(out).sensors) == ["landmarks+odometry", "camera+odometry", "odometry"]
    # the groups in their fixed order, not the order given
    odo, camera, ids = text.split("== sensing group: ")[1:4]
    assert odo.startswith("odometry ==")
    assert camera.startswith("odometry + camera; floor row: odometry (dead reckoning) ==")
    assert ids.startswith("odometry + landmarks (ids); floor row: odometry (dead reckoning) ==")
    rows = [line.split()[0] for line in ids.splitlines()[3:] if line.strip()]
    assert rows[:2] == ["seer", "odometry"] and "odometry (floor)" in ids
    assert "looker" not in ids and "seer" not in camera  # no row outside its group


def test_a_family_given_by_an_absolute_path_is_expanded_and_loads(tmp_path):
    from analysis.commands.compare import check_scenario, expand_families
    from scenarios.spec_io import load_spec

    src = Path(__file__).resolve().parents[2] / "scenarios" / "specs" / "families" / "rooms.toml"
    fam = tmp_path / "fams" / "myrooms.toml"
    fam.parent.mkdir()
    fam.write_text(src.read_text().replace('name = "rooms"', 'name = "myrooms"'))
    refs = expand_families([str(fam)], "test", 2)
    assert refs == [f"{fam}:test:0", f"{fam}:test:1"]
    for ref in refs:
        check_scenario(ref)
    assert load_spec(refs[0]).name == "myrooms-test-0"


def test_compare_expands_families_over_appearances_and_cameras():
    from analysis.commands.compare import expand_families
    from analysis.run.results import world_fields

    refs = expand_families(["rooms"], "test", 2, ["plain", "textured"], ["forward", "panoramic"])
    assert refs == ["rooms:test:0", "rooms:test:1", "rooms+panoramic:test:0", "rooms+panoramic:test:1",
                    "rooms+textured:test:0", "rooms+textured:test:1",
                    "rooms+textured+panoramic:test:0", "rooms+textured+panoramic:test:1"]
    assert expand_families(["rooms"], "tune", 1, ["textured"]) == ["rooms+textured:tune:0"]
    assert world_fields("rooms+textured+panoramic:test:4") == {
        "family": "rooms+textured+panoramic", "split": "test", "world": 4}
    assert world_fields("rooms:test:4")["family"] == "rooms"
    with pytest.raises(ValueError, match="--appearance must be one or more of plain, textured"):
        expand_families(["rooms"], "test", 1, ["glossy"])
