"""RatSLAM 2.0 and the framework it is compared in: the core (:mod:`ratslam2.core`) and the model.

:mod:`ratslam2.core` is the estimator contract and the shared kernels; :mod:`ratslam2.model` is
RatSLAM 2.0, the grid-hippocampal SLAM model. Both depend on numpy and scipy only. The simulator
lives in :mod:`scenarios`, the classic estimators in :mod:`baselines`, and the runner, metrics,
tables and CLI in :mod:`analysis`. This package re-exports what a user writes an estimator with.
"""

from ratslam2.core.contract import check_estimator
from ratslam2.core.interface import (
    Estimate,
    Estimator,
    EstimatorFamily,
    LandmarkObservation,
    NotResetError,
    Odometry,
    Pose2,
    RangeObservation,
    Sensor,
    Step,
)
from ratslam2.core.setup import (
    CameraSetup,
    LandmarkSensorSetup,
    OdometryNoise,
    RangeSensorSetup,
    SensorSetup,
)

__version__ = "0.1.0"

__all__ = [
    "CameraSetup",
    "Estimate",
    "Estimator",
    "EstimatorFamily",
    "LandmarkObservation",
    "LandmarkSensorSetup",
    "NotResetError",
    "Odometry",
    "OdometryNoise",
    "Pose2",
    "RangeObservation",
    "RangeSensorSetup",
    "Sensor",
    "SensorSetup",
    "Step",
    "check_estimator",
]
