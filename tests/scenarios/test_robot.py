"""The scripted controller, without a simulator."""

import math
from types import SimpleNamespace

import numpy as np

from ratslam2.interface import Pose2
from scenarios.robot import TOUR_BACKUP_STEPS, TOUR_STUCK_STEPS, Controller
from scenarios.spec import RandomTour, RobotSpec, WorldSpec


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
