r"""Odometry calibration: the Husky's effective track width and the odometry error model.

Both come from driving a calibration course (``scenarios/specs/calibration/husky-course.toml``),
never from the worlds estimators are scored on.

The error model is :class:`~ratslam2.interface.OdometryNoise`: per step, independent Gaussian
errors with :math:`\sigma_{x} = \sigma_{y} = a_{xy} + b_{xy} d` and
:math:`\sigma_\theta = a_\theta + b_\theta |\Delta\theta| + c_\theta d` for the true increment's
distance :math:`d` and turn :math:`\Delta\theta`. :func:`fit_noise` fits it by maximum likelihood to
the per-step errors (measured increment minus true increment, in the robot frame of the pose
before the step) of one recording; :func:`calibrate_odometry` fits each of several seeds and
reports the mean and the spread (sample standard deviation over seeds). In physics mode the errors
are the wheel slip plus the spec's own added noise. The systematic part is reported apart: the
turn-on-the-spot bias (mean heading error per radian turned on the spot, > 0 when the odometry
overstates turns) and the forward bias (mean error per metre driven straight).

A calibration is stored as TOML (:mod:`scenarios.odometry_model`); shipped ones live in
``scenarios/specs/odometry/NAME.toml`` and a spec refers to one with
``[odometry] calibration = "NAME"`` (:func:`load_calibration`), which makes
:func:`scenarios.record.setup_for` hand its noise model to every estimator.
"""

from __future__ import annotations

import dataclasses
from importlib import resources
from pathlib import Path

import numpy as np
from scipy.optimize import minimize

from ratslam2.angles import angle_diff
from ratslam2.interface import OdometryNoise
from ratslam2.se2 import between
from scenarios.episode import Episode
from scenarios.odometry_model import (OdometryCalibration, load_calibration, save_calibration,
                                      shipped_calibrations)
from scenarios.record import record
from scenarios.robot import HUSKY_TRACK
from scenarios.spec import RobotSpec, ScenarioSpec, Waypoints, load_spec

__all__ = ["COURSE", "CALIBRATION_WINDOW", "OdometryCalibration", "course_spec",
           "calibrate_track_width", "step_errors", "fit_noise", "calibrate_odometry",
           "save_calibration", "load_calibration", "shipped_calibrations"]

#: The calibration course spec (``scenarios/specs/calibration/``).
COURSE = "husky-course"
CALIBRATION_WINDOW = 8  # steps summed per track-width sample (a turn's wheel and body motion lag)
_NOISE_FIELDS = tuple(f.name for f in dataclasses.fields(OdometryNoise))


def _dir(name: str) -> Path:
    return Path(str(resources.files("scenarios") / "specs" / name))


def course_spec(mode: str = "physics", physics_hz: int | None = None,
                noise: OdometryNoise | None = None) -> ScenarioSpec:
    """The calibration course, in ``mode``, at ``physics_hz`` and with added ``noise`` if given."""
    spec = load_spec(_dir("calibration") / f"{COURSE}.toml")
    robot = dataclasses.replace(spec.robot, mode=mode,
                                physics_hz=physics_hz or spec.robot.physics_hz)
    odometry = spec.odometry if noise is None else noise
    return dataclasses.replace(spec, robot=robot, odometry=odometry)


def calibrate_track_width(physics_hz: int = RobotSpec.physics_hz, iterations: int = 4) -> float:
    r"""Fit the Husky's effective track width (m) on the calibration course's waypoints.

    Per window ``j`` of :data:`CALIBRATION_WINDOW` steps, with the wheel-angle difference
    :math:`W_j = r \sum (\Delta\phi_r - \Delta\phi_l)` and the true heading change
    :math:`\Theta_j`, the track is the least-squares fit of :math:`\Theta_j = W_j / B`:
    :math:`B = \sum_j W_j \Theta_j / \sum_j \Theta_j^2`. The controller maps turn rates to wheel
    speeds with the track itself, so the fit is a fixed point: start at the geometric
    :data:`~scenarios.robot.HUSKY_TRACK`, drive with the current estimate, refit, ``iterations``
    times. :data:`~scenarios.robot.HUSKY_EFFECTIVE_TRACK` is the result with default arguments.
    """
    spec = course_spec(physics_hz=physics_hz, noise=OdometryNoise())
    spec = dataclasses.replace(spec, trajectory=tuple(s for s in spec.trajectory
                                                      if isinstance(s, Waypoints)))
    track = HUSKY_TRACK
    for _ in range(iterations):
        ep = record(spec, 0, track=track)
        wheel = ep.odometry[:, 2] * track  # recorded headings are r (dphi_r - dphi_l) / track
        theta = np.r_[ep.initial_pose.theta, ep.truth[:, 2]]
        true = np.asarray(angle_diff(theta[1:], theta[:-1]))
        n = len(true) // CALIBRATION_WINDOW * CALIBRATION_WINDOW
        W = wheel[:n].reshape(-1, CALIBRATION_WINDOW).sum(axis=1)
        T = true[:n].reshape(-1, CALIBRATION_WINDOW).sum(axis=1)
        track = float(W @ T / (T @ T))
    return track


def step_errors(episode: Episode) -> tuple[np.ndarray, np.ndarray]:
    """True robot-frame increments and odometry errors (measured - true, heading wrapped) per
    step, both shape ``(n, 3)``; steps just after a kidnap are left out."""
    poses = np.vstack([episode.initial_pose.as_array(), episode.truth])
    true = between(poses[:-1], poses[1:])
    err = episode.odometry[:, :3] - true
    err[:, 2] = angle_diff(episode.odometry[:, 2], true[:, 2])
    keep = np.ones(len(true), dtype=bool)
    keep[[k.step for k in episode.kidnaps]] = False
    return true[keep], err[keep]


def fit_noise(true: np.ndarray, err: np.ndarray) -> OdometryNoise:
    """Maximum-likelihood :class:`OdometryNoise` for errors ``err`` of increments ``true``."""
    d = np.hypot(true[:, 0], true[:, 1])
    turn = np.abs(true[:, 2])
    e_xy2 = err[:, 0] ** 2 + err[:, 1] ** 2
    e_th2 = err[:, 2] ** 2

    def nll(design: np.ndarray, e2: np.ndarray, dims: int):
        def f(p: np.ndarray) -> float:
            s = design @ p + 1e-9
            return float(np.sum(dims * np.log(s) + e2 / (2 * s ** 2)))
        return f

    xy = np.column_stack([np.ones_like(d), d])
    th = np.column_stack([np.ones_like(d), turn, d])
    fits = []
    for design, e2, dims in ((xy, e_xy2, 2), (th, e_th2, 1)):
        start = np.full(design.shape[1], np.sqrt(np.mean(e2) / dims) / design.shape[1] + 1e-6)
        res = minimize(nll(design, e2, dims), start, method="L-BFGS-B",
                       bounds=[(0.0, None)] * design.shape[1])
        fits.append(res.x)
    (a_xy, b_xy), (a_th, b_th, c_th) = fits
    return OdometryNoise(float(a_xy), float(b_xy), float(a_th), float(b_th), float(c_th))


def calibrate_odometry(spec: ScenarioSpec | None = None, seeds: int = 3) -> OdometryCalibration:
    """Record ``spec`` (default: the calibration course in physics mode) with seeds
    ``0..seeds-1`` and fit the error model to each (see the module docstring)."""
    spec = spec or course_spec()
    if seeds < 2:
        raise ValueError(f"calibrate: seeds must be >= 2 (a spread needs two), got {seeds}")
    fits, turn_bias, fwd_bias, steps = [], [], [], []
    for seed in range(seeds):
        true, err = step_errors(record(spec, seed))
        fits.append([getattr(fit_noise(true, err), f) for f in _NOISE_FIELDS])
        d = np.hypot(true[:, 0], true[:, 1])
        spot = (d < 0.01) & (np.abs(true[:, 2]) > 0.05)
        straight = (d > 0.05) & (np.abs(true[:, 2]) < 0.01)
        turn_bias.append(np.sum(err[spot, 2] * np.sign(true[spot, 2])) / np.sum(np.abs(true[spot, 2])))
        fwd_bias.append(np.sum(err[straight, 0]) / np.sum(d[straight]))
        steps.append(len(true))
    fits = np.asarray(fits)
    return OdometryCalibration(
        noise=OdometryNoise(*map(float, fits.mean(axis=0))),
        spread=OdometryNoise(*map(float, fits.std(axis=0, ddof=1))),
        turn_bias=float(np.nanmean(turn_bias)), forward_bias=float(np.nanmean(fwd_bias)),
        seeds=seeds, steps=int(np.mean(steps)), course=f"{spec.name} ({spec.robot.mode})")
