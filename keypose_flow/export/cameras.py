"""Which cameras and marker names an export draws with: the method's own cameras (from the
registration's ground homographies) or the scene's true ones, and the 15 marker names."""
from __future__ import annotations

import numpy as np

from keypose_flow.export.skeleton import camera_from_ground_homography

__all__ = ["marker_names", "frame_cameras"]


def marker_names(scene: dict | None) -> list[str]:
    """Names of the 15 markers: the scene's ground truth, else ``keypose_flow.mocap.MARKER_NAMES``."""
    gt = (scene or {}).get("groundtruth")
    if isinstance(gt, dict) and "marker_names" in gt:
        return [str(n) for n in np.asarray(gt["marker_names"]).astype(str)]
    try:
        from keypose_flow.mocap import MARKER_NAMES
    except ImportError as exc:  # pragma: no cover - mocap always ships with the package
        raise RuntimeError("export: no marker names (the scene has no ground truth and "
                           "keypose_flow.mocap.MARKER_NAMES is unavailable)") from exc
    return list(MARKER_NAMES)


def frame_cameras(scene: dict, registration: dict | None, source: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per-frame (K, R (T,3,3), t (T,3)) for reprojection.

    ``source="registration"``: the method's own cameras, recovered from the ground homographies of the
    registration stage (or the scene's reference homography for a static camera when no registration is
    connected). ``source="groundtruth"``: the scene's true cameras.
    """
    T = len(scene["frames"])
    K = np.asarray(scene["K"], float)
    if source == "groundtruth":
        gt = scene.get("groundtruth")
        if not isinstance(gt, dict) or "R" not in gt:
            raise ValueError("export: camera='groundtruth' needs a scene with groundtruth R, t; "
                             "use camera='registration'")
        Kt = np.asarray(gt.get("K", K), float)
        return Kt, np.asarray(gt["R"], float), np.asarray(gt["t"], float)
    if registration is not None:
        H = np.asarray(registration["H_ground"], float)
    elif bool(scene.get("static_camera", False)):
        H = np.broadcast_to(np.asarray(scene["H_ground_ref"], float), (T, 3, 3)).copy()
    else:
        raise ValueError("export: a moving camera needs the registration input (ground homographies) "
                         "connected, or camera='groundtruth' on a synthetic scene")
    R, t = camera_from_ground_homography(K, H)
    return K, R, t
