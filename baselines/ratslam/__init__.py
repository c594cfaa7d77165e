"""The original RatSLAM (OpenRatSLAM): pose cells, local view cells, experience map."""

from .estimator import RatSLAM, RatSLAMConfig

__all__ = ["RatSLAM", "RatSLAMConfig"]
