r"""Odometry calibration: the Husky's effective track width and the odometry error model.

Both come from driving a calibration course (``scenarios/specs/calibration/husky-course.toml``),
never from the worlds estimators are scored on.

The error model is :class:`~ratslam2.core.setup.OdometryNoise`: per step, independent Gaussian
errors with :math:`\sigma_{x} = \sigma_{y} = a_{xy} + b_{xy} d` and
:math:`\sigma_\theta = a_\theta + b_\theta |\Delta\theta| + c_\theta d` for the true increment's
distance :math:`d` and turn :math:`\Delta\theta`. :func:`fit_noise` fits it by maximum likelihood to
the errors of the odometry composed over windows of :data:`CALIBRATION_WINDOW` steps (against the
true relative pose, in the frame of the window's first pose) of one recording: on the Husky the
body lags the wheels in a turn and catches up later, so single-step errors overstate the drift
the model must describe; :func:`calibrate_odometry` fits each of several seeds and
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

from ratslam2.core.angles import angle_diff
from ratslam2.core.se2 import between, compose, jacobian_compose_increment, jacobian_compose_pose
from ratslam2.core.setup import OdometryNoise
from scenarios.episode import Episode
from scenarios.odometry_model import (
    OdometryCalibration,
    load_calibration,
    save_calibration,
    shipped_calibrations,
)
from scenarios.record import record
from scenarios.robot import HUSKY_TRACK
from scenarios.route import Waypoints
from scenarios.spec import RobotSpec, ScenarioSpec
from scenarios.spec_io import load_spec

__all__ = ["COURSE", "TRACK_WINDOW", "CALIBRATION_WINDOW", "OdometryCalibration", "course_spec",
           "calibrate_track_width", "step_errors", "window_errors", "fit_noise", "calibrate_odometry",
           "save_calibration", "load_calibration", "shipped_calibrations"]

#: The calibration course spec (``scenarios/specs/calibration/``).
COURSE = "husky-course"
TRACK_WINDOW = 8  # steps per track-width sample (a turn's wheel and body motion lag apart)
#: Steps per window of the error-model fit (4 s at 0.25 s a step). On the Husky the body lags the
#: wheels in a spot turn and catches up after: windows of 16 and 32 steps give about the same
#: per-radian heading term, windows of 8 steps or single steps a two to three times larger one
#: (the lag counted as error).
CALIBRATION_WINDOW = 16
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

    Per window ``j`` of :data:`TRACK_WINDOW` steps, with the wheel-angle difference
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
        n = len(true) // TRACK_WINDOW * TRACK_WINDOW
        W = wheel[:n].reshape(-1, TRACK_WINDOW).sum(axis=1)
        T = true[:n].reshape(-1, TRACK_WINDOW).sum(axis=1)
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


def window_errors(episode: Episode, window: int) -> tuple[np.ndarray, np.ndarray]:
    """The true increments of each step, shape ``(w, window, 3)``, and the error of the composed
    odometry over each window of ``window`` steps against the true relative pose (in the frame of
    the window's first pose, heading wrapped), shape ``(w, 3)``. Episodes with kidnaps are refused.
    """
    if episode.kidnaps:
        raise ValueError("calibrate: the calibration course must not kidnap the robot")
    poses = np.vstack([episode.initial_pose.as_array(), episode.truth])
    true = between(poses[:-1], poses[1:])
    n = len(true) // window * window
    odo = episode.odometry[:n, :3].reshape(-1, window, 3)
    composed = odo[:, 0]
    for k in range(1, window):
        composed = compose(composed, odo[:, k])
    rel = between(poses[0:n:window], poses[window:n + 1:window])
    err = composed - rel
    err[:, 2] = angle_diff(composed[:, 2], rel[:, 2])
    return true[:n].reshape(-1, window, 3), err


def _window_jacobians(true: np.ndarray) -> np.ndarray:
    """``A[w, i] = d(u_1 + ... + u_k) / d u_i`` (SE(2) composition of a window's increments, in
    the window's first frame) at the true increments ``true`` of shape ``(w, k, 3)``."""
    w, k, _ = true.shape
    q = np.zeros((w, k + 1, 3))
    for i in range(k):
        q[:, i + 1] = compose(q[:, i], true[:, i])
    rest = between(q[:, 1:], q[:, -1:])  # from after step i to the window's end
    return jacobian_compose_pose(q[:, 1:], rest) @ jacobian_compose_increment(q[:, :-1])


def fit_noise(true: np.ndarray, err: np.ndarray) -> OdometryNoise:
    r"""Maximum-likelihood :class:`OdometryNoise` from windowed errors.

    ``true`` has shape ``(w, k, 3)`` (the true increments of the ``k`` steps of each window; a
    ``(n, 3)`` array means windows of one step) and ``err`` shape ``(w, 3)`` (each window's
    error). To first order a window's error is :math:`\sum_i A_i \epsilon_i` for independent step
    errors :math:`\epsilon_i \sim N(0, \mathrm{diag}(\sigma_{xy,i}^2, \sigma_{xy,i}^2,
    \sigma_{	heta,i}^2))` with :math:`A_i` the Jacobian of the window's composition (so a heading
    error's lever arm on position is accounted for), and the five parameters are fitted jointly.
    """
    true = np.asarray(true, dtype=float)
    if true.ndim == 2:
        true = true[:, None, :]
    err = np.asarray(err, dtype=float)
    d = np.hypot(true[..., 0], true[..., 1])
    x_xy = np.stack([np.ones_like(d), d], -1)  # sigma_xy = x_xy @ (a_xy, b_xy)
    x_th = np.stack([np.ones_like(d), np.abs(true[..., 2]), d], -1)  # sigma_th = x_th @ (a, b, c)
    A = _window_jacobians(true)
    b_xy = np.einsum("wiak,wibk->wiab", A[..., :2], A[..., :2])  # columns 1, 2: x and y errors
    b_th = A[..., :, 2, None] * A[..., None, :, 2]

    def nll(p: np.ndarray) -> float:
        s_xy = x_xy @ p[:2]
        s_th = x_th @ p[2:]
        cov = (np.einsum("wi,wiab->wab", s_xy ** 2, b_xy)
               + np.einsum("wi,wiab->wab", s_th ** 2, b_th) + 1e-14 * np.eye(3))
        sign, logdet = np.linalg.slogdet(cov)
        maha = np.einsum("wa,wa->w", err, np.linalg.solve(cov, err[..., None])[..., 0])
        return float(0.5 * np.sum(logdet + maha))

    k = true.shape[1]
    rms = np.sqrt(np.mean(err ** 2, axis=0) / k)  # a starting point: per-step scale of the errors
    start = np.array([rms[:2].mean() / 2, rms[:2].mean() / 2 / max(d.mean(), 1e-3),
                      rms[2] / 3, rms[2] / 3 / max(np.abs(true[..., 2]).mean(), 1e-3),
                      rms[2] / 3 / max(d.mean(), 1e-3)])
    scale = np.maximum(start, 1e-6)
    res = minimize(lambda q: nll(q * scale), np.ones(5), method="L-BFGS-B",
                   bounds=[(0.0, None)] * 5, options={"ftol": 1e-13, "gtol": 1e-9, "maxiter": 2000})
    return OdometryNoise(*(float(v) for v in res.x * scale))


def calibrate_odometry(spec: ScenarioSpec | None = None, seeds: int = 3,
                       window: int = CALIBRATION_WINDOW) -> OdometryCalibration:
    """Record ``spec`` (default: the calibration course in physics mode) with seeds
    ``0..seeds-1`` and fit the error model to each on windows of ``window`` steps (see the
    module docstring)."""
    spec = spec or course_spec()
    if seeds < 2:
        raise ValueError(f"calibrate: seeds must be >= 2 (a spread needs two), got {seeds}")
    fits, turn_bias, fwd_bias, steps = [], [], [], []
    for seed in range(seeds):
        episode = record(spec, seed)
        fits.append([getattr(fit_noise(*window_errors(episode, window)), f) for f in _NOISE_FIELDS])
        true, err = step_errors(episode)
        # Systematic errors, on steps chosen by what the odometry says (not by the truth).
        odo = episode.odometry[:, :3]
        d_odo = np.hypot(odo[:, 0], odo[:, 1])
        spot = (d_odo < 0.02) & (np.abs(odo[:, 2]) > 0.05)
        straight = (d_odo > 0.05) & (np.abs(odo[:, 2]) < 0.01)
        turn_bias.append(np.sum(err[spot, 2] * np.sign(odo[spot, 2])) / np.sum(np.abs(true[spot, 2])))
        fwd_bias.append(np.sum(err[straight, 0]) / np.sum(np.hypot(true[straight, 0], true[straight, 1])))
        steps.append(len(true))
    fits = np.asarray(fits)
    return OdometryCalibration(
        noise=OdometryNoise(*map(float, fits.mean(axis=0))),
        spread=OdometryNoise(*map(float, fits.std(axis=0, ddof=1))),
        turn_bias=float(np.nanmean(turn_bias)), forward_bias=float(np.nanmean(fwd_bias)),
        seeds=seeds, steps=int(np.mean(steps)), course=f"{spec.name} ({spec.robot.mode})")
