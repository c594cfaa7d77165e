"""The scripted controller, without a simulator."""

import math
from types import SimpleNamespace

import numpy as np

from ratslam2.core.interface import Pose2
from scenarios.controller import TOUR_BACKUP_STEPS, TOUR_STUCK_STEPS, Controller
from scenarios.route import RandomTour
from scenarios.spec import RobotSpec, WorldSpec


def _controller(steps):
    world = SimpleNamespace(spec=WorldSpec(width=10.0, height=10.0), obstacles=np.zeros((0, 3)))
    tour = RandomTour(steps=steps, speed=0.5)
    return Controller([tour], RobotSpec(mode="physics"), world, np.random.default_rng(0), exact=False)


def test_a_random_tour_backs_off_a_leg_it_makes_no_progress_on():
    ctl = _controller(200)
    stuck = Pose2(5.0, 5.0, 0.0)  # the robot never moves, whatever it is told
    commands = [ctl.next_command(stuck) for _ in range(200)]
    backing = [k for k, (v, w) in enumerate(commands) if v < 0]
    assert backing, "never gave up the leg"
    first = backing[0]
    assert first == TOUR_STUCK_STEPS + 1  # the leg is drawn on step 0, its distance taken on step 1
    assert backing[:TOUR_BACKUP_STEPS] == list(range(first, first + TOUR_BACKUP_STEPS))
    assert all(w == 0.0 for v, w in commands[first:first + TOUR_BACKUP_STEPS])
    # then it heads for a new waypoint, and gives that up too after as long
    assert commands[first + TOUR_BACKUP_STEPS][0] >= 0
    assert backing[TOUR_BACKUP_STEPS] == first + TOUR_BACKUP_STEPS + TOUR_STUCK_STEPS + 1


def test_a_random_tour_that_moves_never_backs_off():
    ctl = _controller(300)
    pose = Pose2(5.0, 5.0, 0.0)
    for _ in range(300):
        command = ctl.next_command(pose)
        if command is None:
            break
        v, w = command
        assert v >= 0
        # an ideal unicycle follows the command for dt
        th = pose.theta + w * ctl.dt
        pose = Pose2(pose.x + v * ctl.dt * math.cos(th), pose.y + v * ctl.dt * math.sin(th), th)


def test_waypoints_with_via_clearance_go_round_a_pillar_in_the_way():
    import numpy as np

    from scenarios.record import record
    from scenarios.spec_io import parse_spec

    def path(via):
        leg = {"kind": "waypoints", "points": [[6.0, 2.0]], "speed": 0.5}
        if via is not None:
            leg["via_clearance"] = via
        spec = parse_spec({
            "name": "via", "world": {"width": 8.0, "height": 6.0,
                                     "landmarks": [{"id": 0, "x": 4.0, "y": 2.0}]},
            "robot": {"mode": "kinematic", "start": {"x": 1.5, "y": 2.0}},
            "sensors": {"camera": {"enabled": False}},
            "trajectory": [leg]})
        ep = record(spec, 0)
        assert np.hypot(*(ep.truth[-1, :2] - [6.0, 2.0])) < 0.2  # it got there
        return np.hypot(ep.truth[:, 0] - 4.0, ep.truth[:, 1] - 2.0).min()

    assert path(None) < 0.1  # straight through the pillar's axis
    assert path(0.8) > 0.8
