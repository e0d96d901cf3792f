"""Ground-plane registration: per-frame ground -> image homographies (static or chained).

See :mod:`keypose_flow.registration.chain` for the algorithm, :mod:`keypose_flow.registration.resolution`
for the frames it runs on (the original video's when ``source/video`` resized the scene) and docs/link.md
for the detector study.
"""
from keypose_flow.registration.chain import ChainParams, RegistrationResult, register_sequence, static_registration
from keypose_flow.registration.features import FeatureExtractor, FeatureSet, boxes_from_hypotheses, person_boxes_mask
from keypose_flow.registration.resolution import WorkingFrames, register_scene, scene_person_boxes, working_frames
from keypose_flow.registration.geometry import (below_horizon_px, camera_center_from_ground_homography,
                                                camera_from_ground_homography, ground_to_image_error,
                                                horizon_line, interpolate_homographies)

__all__ = ["ChainParams", "RegistrationResult", "register_sequence", "static_registration",
           "WorkingFrames", "register_scene", "scene_person_boxes", "working_frames",
           "FeatureExtractor", "FeatureSet", "boxes_from_hypotheses", "person_boxes_mask",
           "below_horizon_px", "camera_center_from_ground_homography", "camera_from_ground_homography",
           "ground_to_image_error", "horizon_line", "interpolate_homographies"]
