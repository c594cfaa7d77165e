"""The drawing-time drivability check and the recorder's way round a pillar; oversized families
fail when loaded."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from scenarios.drivable import grid_via, leg_clearances, route_problems
from scenarios.family import list_families, load_family
from scenarios.route import KidnapEvent, Waypoints
from scenarios.spec_io import load_spec
from scenarios.world import segment_clearance

FAMILIES = Path(__file__).resolve().parents[2] / "scenarios" / "specs" / "families"


def _obstacles(spec):
    return np.array([(lm.x, lm.y, lm.radius) for lm in spec.world.landmarks])


def test_leg_clearances_match_the_single_leg_kernel():
    rng = np.random.default_rng(0)
    obstacles = np.column_stack([rng.uniform(0, 10, (5, 2)), np.full(5, 0.15)])
    a, b = rng.uniform(0, 10, (7, 2)), rng.uniform(0, 10, (4, 2))
    table = leg_clearances(a, b, obstacles)
    for i in range(7):
        for j in range(4):
            assert table[i, j] == pytest.approx(segment_clearance(a[i], b[j], obstacles))


@pytest.mark.parametrize("name", list_families())
@pytest.mark.parametrize("split", ["tune", "test"])
def test_a_handful_of_worlds_of_every_family_pass_the_check(name, split):
    fam = load_family(name)
    for world in range(3):
        assert route_problems(fam.draw(split, world), fam.route.clearance) == []


def test_a_leg_through_a_pillar_is_a_problem():
    spec = load_spec("kidnap:test:0")
    pillar = spec.world.landmarks[0]
    through = Waypoints(points=((pillar.x - 1.5, pillar.y), (pillar.x + 1.5, pillar.y)))
    bad = replace(spec, trajectory=(through,), events=())
    problems = route_problems(bad, 0.8)
    assert problems and "passes -0.150 m from a pillar" in problems[-1]


def test_a_visited_landing_boxed_in_by_pillars_is_a_problem():
    """Eight pillars 0.7 m round the route's first point: from there no leg keeps 0.8 m and no
    way out keeps 0.4 m, so a visited kidnap there would strand the robot."""
    spec = load_spec("kidnap:test:0")
    c = np.array([spec.world.width / 2, spec.world.height / 2])
    ring = [replace(spec.world.landmarks[0], id=i, x=round(float(c[0] + 0.7 * np.cos(a)), 3),
                    y=round(float(c[1] + 0.7 * np.sin(a)), 3))
            for i, a in enumerate(np.linspace(0, 2 * np.pi, 8, endpoint=False))]
    world = replace(spec.world, landmarks=tuple(ring))
    start = replace(spec.robot.start, x=float(c[0]), y=float(c[1]))
    first = Waypoints(points=((float(c[0]) + 0.01, float(c[1])),))
    second = Waypoints(points=((1.5, 1.5),))
    boxed = replace(spec, world=world, robot=replace(spec.robot, start=start),
                    trajectory=(first, second),
                    events=(KidnapEvent(after_segment=0, to="visited", visited_step=1),))
    assert any("nor any via point" in p for p in route_problems(boxed, 0.8))


def test_the_grid_finds_the_way_round_where_the_recording_of_kidnap_test_1006_stuck():
    """The physics robot landed at (4.689, 6.058), 0.64 m from a pillar, its waypoint right
    behind it; 30 random via points all missed, and it pushed against the pillar for 5,000
    steps. The grid's way round keeps 0.8 m on its second leg and 0.4 m on its first."""
    spec = load_spec("kidnap:test:1006")
    obstacles = _obstacles(spec)
    here, goal = np.array([4.689, 6.058]), np.array([6.844, 5.759])
    assert segment_clearance(here, goal, obstacles) < 0.0  # the straight leg hits the pillar
    via = grid_via(here, goal, obstacles, 0.8, spec.world.width, spec.world.height)
    assert via is not None
    assert segment_clearance(via, goal, obstacles) > 0.8
    assert segment_clearance(here, via, obstacles) > 0.4


def _oversized(tmp_path, old, new):
    text = (FAMILIES / "rooms.toml").read_text()
    assert old in text
    path = tmp_path / "big.toml"
    path.write_text(text.replace(old, new))
    return path


@pytest.mark.parametrize("old, new, field", [
    ("steps = [450, 800]", "steps = [100000000, 100000000]", "route.steps"),
    ("steps = [450, 800]", "steps = [50000, 50000]", "route.steps"),
    ("count = [4, 8]", "count = [50000, 50000]", "pillars.count"),
    ("width = [10.0, 16.0]", "width = [10.0, 1e300]", "arena.width"),
    ("panels = [4, 6]", "panels = [4, 60000000]", "walls.panels"),
])
def test_an_oversized_family_fails_in_under_a_second(tmp_path, old, new, field):
    path = _oversized(tmp_path, old, new)
    t0 = time.perf_counter()
    with pytest.raises(ValueError, match=field.split(".")[-1]):
        load_family(path).draw("test", 0)
    assert time.perf_counter() - t0 < 1.0
