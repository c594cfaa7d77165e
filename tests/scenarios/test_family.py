"""Scenario families: deterministic draws, disjoint splits, exact TOML round trips, bad input."""

import math

import numpy as np
import pytest

from scenarios.family import list_families, load_family, parse_world_ref, world_ref
from scenarios.record import record
from scenarios.route import Forward, Turn, Waypoints, route_step_bounds
from scenarios.spec import ScenarioSpec, spec_to_dict
from scenarios.spec_io import load_spec, spec_to_toml

SMALL = """
name = "small"
description = "a small kinematic family for tests"
[arena]
width = [6.0, 7.0]
height = [6.0, 7.0]
[pillars]
count = [2, 3]
min_spacing = 2.0
[route]
steps = [60, 90]
min_leg = 1.5
[kidnap]
kinds = ["visited", "unvisited", "double"]
[robot]
modes = ["kinematic"]
[sensors.camera]
width = 16
height = 12
[odometry]
translation_fraction = 0.02
"""


def _world(spec: ScenarioSpec) -> dict:
    d = spec_to_dict(spec)
    d.pop("name"), d.pop("description")
    return d


@pytest.fixture
def small(tmp_path):
    path = tmp_path / "small.toml"
    path.write_text(SMALL)
    return load_family(path)


def test_the_four_shipped_families_load():
    assert {"rooms", "kidnap", "aliased", "long"} <= set(list_families())
    for name in list_families():
        assert load_family(name).name == name


@pytest.mark.parametrize("name", ["rooms", "kidnap", "aliased", "long"])
def test_tune_and_test_worlds_never_coincide(name):
    fam = load_family(name)
    tune = [_world(fam.draw("tune", w)) for w in range(15)]
    test = [_world(fam.draw("test", w)) for w in range(15)]
    for t in tune:
        assert t not in test
    # and the worlds of one split differ from each other
    assert len({str(t) for t in tune}) == len(tune)


def test_a_draw_is_deterministic_and_named_by_its_reference():
    fam = load_family("rooms")
    a, b = fam.draw("test", 7), load_family("rooms").draw("test", 7)
    assert a == b and a.hash == b.hash
    assert a.name == "rooms-test-7"
    assert load_spec("rooms:test:7") == a
    assert world_ref("rooms", "test", 7) == "rooms:test:7"
    ref = parse_world_ref("rooms:test:7")
    assert (ref.family, ref.split, ref.world) == ("rooms", "test", 7)
    assert parse_world_ref("square-loop") is None and parse_world_ref("rooms:train:1") is None


def test_kidnap_family_draws_every_kind_with_valid_visited_steps():
    fam = load_family("kidnap")
    counts = set()
    for w in range(30):
        spec = fam.draw("tune", w)
        counts.add(tuple(sorted(e.to for e in spec.events)))
        start = (spec.robot.start.x, spec.robot.start.y)
        for e in spec.events:
            assert e.after_segment is not None
            if e.to == "visited":
                lo, _ = route_step_bounds(spec.trajectory[:e.after_segment + 1], start, spec.robot.dt)
                assert 0 <= e.visited_step < lo
    assert {("visited",), ("pose",), ("pose", "visited")} <= counts
    assert ("start",) in counts  # the report's kidnap, a quarter of the worlds


def test_the_report_kidnap_is_a_short_leg_a_turn_and_back_to_the_start(small, tmp_path):
    path = tmp_path / "report.toml"
    path.write_text(SMALL.replace('kinds = ["visited", "unvisited", "double"]',
                                  'kinds = ["visited", "unvisited", "double"]\nreport = 1.0'))
    fam = load_family(path)
    for w in range(5):
        spec = fam.draw("tune", w)
        leg, turn, tour = spec.trajectory
        assert isinstance(leg, Forward) and 2.0 <= leg.distance <= 3.0 + 0.15
        assert isinstance(turn, Turn) and abs(turn.angle_deg) == 90.0
        assert isinstance(tour, Waypoints)
        (event,) = spec.events
        assert event.to == "start" and event.after_segment == 1
    spec = fam.draw("tune", 0)
    episode = record(spec, seed=0)
    (kidnap,) = episode.kidnaps
    assert kidnap.step == spec.trajectory[0].steps + spec.trajectory[1].steps
    truth = np.asarray(episode.truth)
    # carried back to where it started, facing the way it first drove
    assert np.hypot(*(truth[kidnap.step, :2] - truth[0, :2])) < 0.3
    assert abs(math.remainder(truth[kidnap.step, 2] - truth[0, 2], 2 * math.pi)) < math.radians(10)


def test_the_report_share_leaves_the_other_worlds_as_drawn_without_it(small, tmp_path):
    path = tmp_path / "half.toml"
    path.write_text(SMALL.replace('kinds = ["visited", "unvisited", "double"]',
                                  'kinds = ["visited", "unvisited", "double"]\nreport = 0.5'))
    half = load_family(path)
    report = 0
    for w in range(20):
        spec = half.draw("test", w)
        if [e.to for e in spec.events] == ["start"]:
            report += 1
        else:
            assert _world(spec) == _world(small.draw("test", w))
    assert 4 <= report <= 16


def test_aliased_worlds_mirror_walls_and_pillar_pairs():
    spec = load_family("aliased").draw("test", 3)
    w = spec.world
    assert w.wall_colors[0] == w.wall_colors[2] and w.wall_colors[1] == w.wall_colors[3]
    lms = w.landmarks
    for a, b in zip(lms[0::2], lms[1::2]):
        assert a.color == b.color
        assert math.isclose(a.x + b.x, w.width, abs_tol=2e-3)
        assert math.isclose(a.y + b.y, w.height, abs_tol=2e-3)


def test_pillars_keep_their_spacing_and_routes_their_clearance():
    fam = load_family("rooms")
    for wi in range(10):
        spec = fam.draw("test", wi)
        xy = np.array([(lm.x, lm.y) for lm in spec.world.landmarks])
        d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(len(xy)) * 99
        assert d.min() >= fam.pillars.min_spacing - 1e-9
        assert all(isinstance(s, Waypoints) for s in spec.trajectory)


def test_long_family_tours_2000_steps_or_more():
    spec = load_family("long").draw("test", 0)
    assert spec.fixed_steps >= 2000 and spec.world.clutter.count >= 2


def test_a_drawn_world_written_to_toml_replays_the_identical_episode(small, tmp_path):
    spec = next(s for s in (small.draw("test", w) for w in range(20))
                if any(e.to == "visited" for e in s.events))
    path = tmp_path / "world.toml"
    path.write_text(spec_to_toml(spec, header="a drawn world"))
    back = load_spec(path)
    assert back == spec and back.hash == spec.hash
    a, b = record(spec, 3), record(back, 3)
    assert len(a) > 40 and a.kidnaps
    for name in ("times", "odometry", "truth", "landmarks", "images"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    assert a.kidnaps == b.kidnaps


def test_draw_cli_writes_a_spec_that_loads(tmp_path, capsys):
    from analysis.cli import main

    out = tmp_path / "r.toml"
    assert main(["scenarios", "draw", "rooms", "--split", "test", "--world", "7", "--out", str(out)]) == 0
    assert load_spec(out) == load_spec("rooms:test:7")
    assert main(["scenarios", "list"]) == 0
    assert "aliased" in capsys.readouterr().out


@pytest.mark.parametrize("edit, named", [
    ('[pillars]\ncount = [12, 14]\nmin_spacing = 2.0', "pillars.count"),  # cannot fit
    ('[arena]\nwidth = [9.0, 7.0]', "arena.width"),  # min > max
    ('[kidnap]\nkinds = ["sideways"]', "kidnap.kinds[0]"),  # unknown kind
    ('[route]\nkind = "spiral"', "route.kind"),
    ('[pillars]\ncolour = 3', "pillars.colour"),  # unknown key
    ('[clutter]\ncount = [1, 2]', "clutter.count"),  # clutter on a waypoint route
])
def test_bad_families_are_one_line_errors_naming_the_field(tmp_path, capsys, edit, named):
    from analysis.cli import main

    # drop the table the edit replaces, then append the edit
    table = edit.split("\n")[0]
    lines, skip = [], False
    for line in SMALL.splitlines():
        if line.startswith("["):
            skip = line == table
        if not skip:
            lines.append(line)
    path = tmp_path / "bad.toml"
    path.write_text("\n".join(lines) + "\n" + edit + "\n")
    with pytest.raises(ValueError, match=named.replace("[", r"\[").replace("]", r"\]")):
        load_family(path)
    assert main(["scenarios", "draw", str(path), "--split", "tune", "--world", "0",
                 "--out", str(tmp_path / "x.toml")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and named in err


def test_visited_step_beyond_the_route_is_caught_at_load_time():
    base = dict(name="t", robot={"mode": "kinematic", "start": {"x": 1.0, "y": 1.0}},
                trajectory=[{"kind": "forward", "steps": 10, "distance": 1.0},
                            {"kind": "forward", "steps": 5, "distance": 0.5}],
                events=[{"kind": "kidnap", "after_segment": 0, "to": "visited", "visited_step": 10}])
    from scenarios.spec_io import parse_spec

    with pytest.raises(ValueError, match=r"events\[0\]\.visited_step.*exactly 10 steps"):
        parse_spec(base)
    base["events"][0]["visited_step"] = 9
    assert parse_spec(base).events[0].visited_step == 9
    # a waypoint route: the most steps it can take bounds visited_step
    base["trajectory"][0] = {"kind": "waypoints", "points": [[3.0, 1.0]], "max_steps": 50}
    base["events"][0]["visited_step"] = 50
    with pytest.raises(ValueError, match=r"events\[0\]\.visited_step.*at most 50 steps"):
        parse_spec(base)


def test_bad_split_or_world_is_an_error():
    fam = load_family("rooms")
    with pytest.raises(ValueError, match="split"):
        fam.draw("train", 0)
    with pytest.raises(ValueError, match="world"):
        fam.draw("test", -1)
    with pytest.raises(ValueError, match="unknown family"):
        load_spec("nowhere:test:1")
