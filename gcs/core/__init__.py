"""What every stage shares: the trajectory type, geodesy and atomic file writes. No I/O loops."""

from gcs.core.trajectory import GeodeticOrigin, Trajectory, common_origin

__all__ = ["GeodeticOrigin", "Trajectory", "common_origin"]
