"""The classic estimators RatSLAM 2.0 is compared against, each behind ratslam2.core.interface."""
