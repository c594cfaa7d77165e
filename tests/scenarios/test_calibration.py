"""Odometry calibration: the fit recovers an injected error model; files round trip; specs
that name a calibration hand its model to estimators."""

import dataclasses

import numpy as np
import pytest

from ratslam2.core.setup import OdometryNoise
from scenarios.calibration import calibrate_odometry, course_spec, fit_noise
from scenarios.odometry_model import load_calibration, save_calibration
from scenarios.record import setup_for
from scenarios.spec_io import parse_spec

INJECTED = OdometryNoise(translation_floor=0.002, translation_fraction=0.03, rotation_floor=0.004,
                         rotation_fraction=0.05, rotation_per_metre=0.03)


@pytest.fixture(scope="module")
def kinematic_calibration():
    return calibrate_odometry(course_spec(mode="kinematic", noise=INJECTED), seeds=4)


@pytest.mark.parametrize("window", [1, 16])
def test_calibration_recovers_an_injected_model_within_its_spread(kinematic_calibration, window):
    cal = (kinematic_calibration if window == 16 else
           calibrate_odometry(course_spec(mode="kinematic", noise=INJECTED), seeds=4, window=window))
    for f in dataclasses.fields(OdometryNoise):
        true, got, sd = (getattr(x, f.name) for x in (INJECTED, cal.noise, cal.spread))
        # the mean of 4 seeds: its standard error is sd / 2; allow 3 of them
        assert abs(got - true) <= 3 * sd / 2 + 1e-4, (f.name, got, true, sd)
        if window == 1:  # single steps pin every term down
            assert sd < 0.3 * true, (f.name, sd)
    # kinematic odometry has no systematic error
    assert abs(cal.turn_bias) < 0.01 and abs(cal.forward_bias) < 0.01


def test_fit_tells_apart_floor_and_fraction():
    rng = np.random.default_rng(0)
    true = np.column_stack([rng.uniform(0, 0.2, 5000), np.zeros(5000), rng.uniform(-0.3, 0.3, 5000)])
    model = OdometryNoise(0.0, 0.05, 0.01, 0.0, 0.0)
    err = rng.normal(size=true.shape) * np.array([model.sigmas(*t) for t in true])
    fit = fit_noise(true, err)
    assert fit.translation_fraction == pytest.approx(0.05, rel=0.1)
    assert fit.rotation_floor == pytest.approx(0.01, rel=0.1)
    assert fit.translation_floor < 0.002 and fit.rotation_fraction < 0.005


def test_a_spec_naming_a_calibration_tells_estimators_its_model(kinematic_calibration, tmp_path):
    path = tmp_path / "cal.toml"
    save_calibration(kinematic_calibration, path)
    back = load_calibration(path)
    assert back == kinematic_calibration
    data = {"name": "t", "robot": {"mode": "kinematic", "start": {"x": 1.0, "y": 1.0}},
            "odometry": {"translation_fraction": 0.01, "calibration": str(path)},
            "trajectory": [{"kind": "forward", "steps": 4, "distance": 1.0}]}
    spec = parse_spec(data)
    assert setup_for(spec).odometry_noise == back.noise
    old_hash = spec.hash
    refit = dataclasses.replace(back, noise=dataclasses.replace(back.noise, rotation_floor=0.5))
    save_calibration(refit, path)  # refitting the calibration changes the spec's hash (cache key)
    assert parse_spec(data).hash != old_hash
    data["odometry"].pop("calibration")
    assert setup_for(parse_spec(data)).odometry_noise == OdometryNoise(translation_fraction=0.01)
    data["odometry"]["calibration"] = "no-such-robot"
    with pytest.raises(ValueError, match="odometry.calibration"):
        parse_spec(data)


def test_shipped_husky_calibration_loads():
    cal = load_calibration("husky-physics")
    assert cal.noise.rotation_fraction > 0 and cal.seeds >= 2
