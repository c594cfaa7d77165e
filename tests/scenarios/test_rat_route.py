"""RatInABox routes: deterministic per world, inside the walls and clear of pillars, no global
random state leaked, driven like any waypoints route."""

import math

import numpy as np
import pytest

from scenarios.family import load_family
from scenarios.rat_route import rat_waypoints
from scenarios.record import record
from scenarios.route import Waypoints
from scenarios.world import segment_clearance

RATS = """
name = "rats"
description = "a small physics family on rat routes, for tests"
[arena]
width = [7.0, 8.0]
height = [6.0, 7.0]
[pillars]
count = [2, 3]
min_spacing = 2.0
[route]
kind = "ratinabox"
steps = [40, 60]
[robot]
modes = ["physics"]
[sensors.camera]
width = 16
height = 12
"""


@pytest.fixture(scope="module")
def rats(tmp_path_factory):
    path = tmp_path_factory.mktemp("rats") / "rats.toml"
    path.write_text(RATS)
    return load_family(path)


def test_a_rat_route_is_a_function_of_the_world_and_leaves_the_global_state_alone(rats):
    np.random.seed(123)
    before = np.random.get_state()
    a = rats._draw_plain("test", 0)  # uncached: each call runs RatInABox afresh
    b = rats._draw_plain("test", 0)
    after = np.random.get_state()
    assert a == b
    assert before[0] == after[0] and np.array_equal(before[1], after[1]) and before[2:] == after[2:]
    np.random.seed(7)  # another global state changes nothing
    assert rats._draw_plain("test", 0) == a
    assert rats._draw_plain("test", 1).trajectory != a.trajectory
    assert rats.draw("tune", 0).trajectory != a.trajectory


@pytest.mark.parametrize("family", ["rats", "forage"])
def test_rat_routes_stay_inside_the_margin_and_clear_of_the_pillars(rats, family):
    fam = rats if family == "rats" else load_family("forage")
    r = fam.route
    for world in range(3 if family == "rats" else 1):
        spec = fam.draw("test", world)
        (seg,) = spec.trajectory
        assert isinstance(seg, Waypoints) and len(seg.points) > 5
        pts = np.array(seg.points)
        w, h = spec.world.width, spec.world.height
        assert pts[:, 0].min() >= r.margin - 1e-3 and pts[:, 0].max() <= w - r.margin + 1e-3
        assert pts[:, 1].min() >= r.margin - 1e-3 and pts[:, 1].max() <= h - r.margin + 1e-3
        obstacles = np.array([(lm.x, lm.y, lm.radius) for lm in spec.world.landmarks])
        centres = np.linalg.norm(pts[:, None, :] - obstacles[None, :, :2], axis=2)
        assert (centres - obstacles[None, :, 2]).min() >= r.clearance - 1e-3
        start = np.array([spec.robot.start.x, spec.robot.start.y])
        legs = zip(np.vstack([start, pts[:-1]]), pts)
        assert min(segment_clearance(a, b, obstacles) for a, b in legs) >= r.clearance / 2
        steps = sum(math.dist(a, b) for a, b in zip(pts[:-1], pts[1:])) / (r.speed * fam.robot.dt)
        assert 0.5 * r.steps[0] <= steps <= 1.5 * r.steps[1]


def test_rat_waypoints_follow_the_path_spacing_and_reach_its_length():
    rng = np.random.default_rng(5)
    pts = rat_waypoints((1.0, 1.0), (7.0, 5.0), np.array([[4.0, 3.0, 0.15]]), 0.8, (2.0, 2.0),
                        length=30.0, spacing=0.5, scale=10.0, rng=rng)
    steps = np.linalg.norm(np.diff(np.array([(2.0, 2.0)] + pts), axis=0), axis=1)
    assert steps.max() <= 0.5 + 1e-3  # chords of a path sampled every 0.5 m of arc
    assert 25.0 <= steps.sum() <= 30.0 + 1e-3
    again = rat_waypoints((1.0, 1.0), (7.0, 5.0), np.array([[4.0, 3.0, 0.15]]), 0.8, (2.0, 2.0),
                          length=30.0, spacing=0.5, scale=10.0, rng=np.random.default_rng(5))
    assert pts == again


def test_the_robot_drives_a_rat_route_through_its_waypoints(rats):
    spec = rats.draw("test", 0)
    ep = record(spec, 0)
    pts = np.array(spec.trajectory[0].points)
    near = np.linalg.norm(ep.truth[:, None, :2] - pts[None, :, :], axis=2).min(axis=0)
    assert near.max() < 0.5  # every waypoint was passed close by
    assert len(ep) < 3 * max(rats.route.steps)
