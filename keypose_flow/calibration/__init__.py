"""Automatic camera calibration from a person seen over time (no ground points).

:func:`estimate_camera` (boxes of the target person -> :class:`CameraEstimate`) and the camera geometry
it uses (:mod:`.geometry`). See :mod:`.estimate` for the method.
"""
from .estimate import PARTIAL_KEYS, CameraEstimate, EstimateConfig, box_points, chain_from_pairs, estimate_camera
from .geometry import camera_from_horizon, horizon_row, horizon_row_of_homography, level_camera
from .io import estimate_ground_points, write_estimate_yaml

__all__ = ["estimate_camera", "CameraEstimate", "EstimateConfig", "PARTIAL_KEYS", "box_points",
           "chain_from_pairs", "camera_from_horizon", "horizon_row", "horizon_row_of_homography",
           "level_camera", "write_estimate_yaml", "estimate_ground_points"]
