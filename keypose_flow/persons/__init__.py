"""Person tracks: who the target person is and where, in every frame, before any key-pose matching.

- :mod:`.hog`: the Dalal–Triggs HOG pedestrian detector (OpenCV's default people SVM) in numpy, because
  OpenCV >= 5 no longer ships ``cv2.HOGDescriptor`` in opencv-python-headless.
- :mod:`.tracks`: detections linked into tracks, the target chosen (most persistent, or a hint box),
  refined around the track, static-camera background subtraction (``cv2.createBackgroundSubtractorMOG2``),
  boxes ``(T, 4)`` (u0, v0, u1, v1) with NaN where the person is not found.
"""
from .hog import detect_people
from .tracks import (PersonConfig, PersonTrack, box_iou, camera_motion, hidden_runs, others_near,
                     pair_homographies, resize_for_person, track_person)

__all__ = ["detect_people", "PersonConfig", "PersonTrack", "box_iou", "camera_motion", "hidden_runs", "others_near", "pair_homographies",
           "resize_for_person", "track_person"]
