"""RatSLAM 2.0: the shared estimator interface and the grid-hippocampal SLAM model.

This package depends on numpy and scipy only. The simulator lives in :mod:`scenarios`, the
classic estimators in :mod:`baselines`, and the runner, metrics, tables and CLI in :mod:`analysis`.
"""

from ratslam2.core.interface import (
    Estimate,
    Estimator,
    LandmarkObservation,
    Odometry,
    Pose2,
    Sensor,
    Step,
)
from ratslam2.core.setup import CameraSetup, LandmarkSensorSetup, OdometryNoise, SensorSetup

__version__ = "0.1.0"

__all__ = [
    "CameraSetup",
    "Estimate",
    "Estimator",
    "LandmarkObservation",
    "LandmarkSensorSetup",
    "Odometry",
    "OdometryNoise",
    "Pose2",
    "Sensor",
    "SensorSetup",
    "Step",
]
