"""Automatic camera calibration from a person seen over time (no ground points).

- :func:`estimate_camera`: boxes of the target person (``keypose_flow.persons``), image size, assumed
  stature, static or moving camera (with the background homographies ``H_pair``), optional known
  values (``partial``) -> :class:`CameraEstimate` (focal length, horizon row, camera height, K, R, t,
  ``H_ground_ref``). Failure is a value: ``success=False`` names what the clip does not determine and
  the ``camera.yaml`` key to give instead. Method and limits: :mod:`.estimate`.
- What boxes can and cannot tell: the horizon and the camera height come from how the person's image
  height changes with her image position; the focal length comes from the homography chain of a
  moving camera (plane-based self-calibration), hardly ever from a static camera's boxes. For that
  case ``assume_focal_px`` is the explicit, recorded fallback (``estimate.assumed``).
- :func:`write_estimate_yaml`: a ``camera.yaml`` that the bundle reader takes as it is.
- :func:`keypose_flow.calibration.check.draw_check_image`: grid, horizon and stature poles over the
  reference frame, to look at.
- A partial ``camera.yaml`` (``focal_px``, ``horizon_v``, ``camera_height_m``, no ground points) is read
  by :func:`keypose_flow.scenes.bundle.read_bundle`: all three fix the ground plane
  (:func:`camera_from_horizon`); with some missing, the rest is estimated from the tracked person.
"""
from .estimate import PARTIAL_KEYS, CameraEstimate, EstimateConfig, box_points, chain_from_pairs, estimate_camera
from .geometry import camera_from_horizon, horizon_row, horizon_row_of_homography, level_camera
from .io import estimate_ground_points, write_estimate_yaml

__all__ = ["estimate_camera", "CameraEstimate", "EstimateConfig", "PARTIAL_KEYS", "box_points",
           "chain_from_pairs", "camera_from_horizon", "horizon_row", "horizon_row_of_homography",
           "level_camera", "write_estimate_yaml", "estimate_ground_points"]
