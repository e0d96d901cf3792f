"""Registration at its own working resolution, independent of the scene's resize.

``source/video`` resizes the frames so the person is the templates' size (``scene["scale"]`` = s,
scene pixels ``u' = s (u + ½) − ½`` of the original video). A walker 230 px tall is shrunk by 0.3:
a 480×360 frame becomes 156×117, the walker covers much of what is left of the ground, and the
homography chain (whose constants are pixels: the RANSAC threshold, the horizon margin, the
Lucas-Kanade window) loses the ground (stress scenes w08, w10, w12, w15: 0.4–1.6 m off at the person).

So the chain runs on frames of its own: the original video's, read again from ``video_path``
(``video_start``, ``video_step``; undistorted like the scene when ``video_distortion`` is given), at
the original size or shrunk so the longer side is at most ``max_side_px``. Its homographies are handed
out in the scene's pixels: with A the map working pixels -> scene pixels,

    H_ground_scene = A H_ground_work,    H_pair_scene = A H_pair_work A⁻¹,

so nothing downstream changes. A scene that is not resized (s = 1) and within ``max_side_px`` is
registered on its own frames, as before.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from keypose_flow.camera import normalize_homography

__all__ = ["WorkingFrames", "pixel_map", "working_size", "working_frames", "scene_person_boxes", "register_scene"]

log = logging.getLogger(__name__)


def pixel_map(sx: float, sy: float | None = None) -> np.ndarray:
    """Pixel -> pixel map (3, 3) of a resize by (sx, sy): ``u' = sx (u + ½) − ½`` (docs/scenes.md)."""
    sy = sx if sy is None else sy
    return np.array([[sx, 0.0, 0.5 * sx - 0.5], [0.0, sy, 0.5 * sy - 0.5], [0.0, 0.0, 1.0]])


def working_size(width: int, height: int, max_side_px: float) -> tuple[int, int]:
    """(w, h) of the working frames for an original of ``width`` × ``height`` pixels: the original, or
    shrunk (never enlarged) so the longer side is ``max_side_px`` (0: no limit)."""
    long = max(int(width), int(height))
    if max_side_px <= 0 or long <= max_side_px:
        return int(width), int(height)
    f = float(max_side_px) / long
    return max(1, int(round(width * f))), max(1, int(round(height * f)))


@dataclass
class WorkingFrames:
    """The frames registration runs on, and how their pixels map to the scene's.

    Attributes
    ----------
    frames : ndarray of shape (T, h, w), uint8
        Grey frames.
    to_scene : ndarray of shape (3, 3)
        Working pixels -> scene pixels (``A``).
    source : {"scene", "original"}
        The scene's own frames, or the original video's read again.
    message : str
        Why this source (printed in the stage's log).
    """

    frames: np.ndarray
    to_scene: np.ndarray
    source: str
    message: str

    @property
    def size(self) -> tuple[int, int]:
        """(w, h), pixels."""
        return int(self.frames.shape[2]), int(self.frames.shape[1])


def _grey(img: np.ndarray) -> np.ndarray:
    import cv2

    return cv2.cvtColor(img, cv2.COLOR_BGR2GRAY) if img.ndim == 3 else np.asarray(img, np.uint8)


def _scene_frames(scene: dict[str, Any], max_side_px: float, why: str) -> WorkingFrames:
    import cv2

    frames = np.asarray(scene["frames"])
    H, W = frames.shape[1:3]
    w, h = working_size(W, H, max_side_px)
    if (w, h) == (W, H):
        grey = np.stack([_grey(f) for f in frames])
        return WorkingFrames(grey, np.eye(3), "scene", why)
    grey = np.stack([cv2.resize(_grey(f), (w, h), interpolation=cv2.INTER_AREA) for f in frames])
    return WorkingFrames(grey, np.linalg.inv(pixel_map(w / W, h / H)), "scene",
                         why + f"; shrunk to {w}x{h}")


def working_frames(scene: dict[str, Any], max_side_px: float = 640.0) -> WorkingFrames:
    """The frames to register a scene on (see the module docstring).

    Parameters
    ----------
    scene : dict
        The ``scene`` artefact (``frames``, ``K``; from ``source/video`` also ``scale``,
        ``original_width``, ``original_height``, ``video_path``, ``video_start``, ``video_step`` and,
        for a bundle with lens distortion, ``video_distortion``).
    max_side_px : float
        Longest side of the working frames, pixels (0: the original size, however large).

    Returns
    -------
    WorkingFrames
        The original video's frames when the scene was resized and its video is readable (the same
        number of frames and the recorded size), else the scene's own (with the reason).
    """
    import cv2

    s = float(scene.get("scale", 1.0) or 1.0)
    frames = np.asarray(scene["frames"])
    T, H, W = frames.shape[:3]
    if abs(s - 1.0) < 1e-9:
        return _scene_frames(scene, max_side_px, "scene not resized")
    path = str(scene.get("video_path") or "")
    W0 = int(scene.get("original_width", round((W + 0.5) / s - 0.5)))
    H0 = int(scene.get("original_height", round((H + 0.5) / s - 0.5)))
    if not path or not Path(path).exists():
        return _scene_frames(scene, max_side_px, f"scene resized by {s:.3f} but its video "
                             f"({path or 'not recorded'}) is not on disk: registered on the resized frames")
    from keypose_flow.export.original import iter_original_frames

    w, h = working_size(W0, H0, max_side_px)
    dist = np.asarray(scene.get("video_distortion", []), float).ravel()
    S = pixel_map(s)
    K0 = np.linalg.inv(S) @ np.asarray(scene["K"], float)     # intrinsics of the original pixels
    out = np.zeros((T, h, w), np.uint8)
    n = 0
    for img in iter_original_frames(path, int(scene.get("video_start", 0)), int(scene.get("video_step", 1)), T):
        if img.shape[:2] != (H0, W0):
            return _scene_frames(scene, max_side_px, f"{path} has {img.shape[1]}x{img.shape[0]} frames, the "
                                 f"scene recorded {W0}x{H0}: registered on the resized frames")
        if dist.size:
            img = cv2.undistort(img, K0, dist, None, K0)
        g = _grey(img)
        out[n] = g if (w, h) == (W0, H0) else cv2.resize(g, (w, h), interpolation=cv2.INTER_AREA)
        n += 1
    if n != T:
        return _scene_frames(scene, max_side_px, f"{path} gave {n} of the scene's {T} frames: registered on "
                             "the resized frames")
    A = S @ np.linalg.inv(pixel_map(w / W0, h / H0))          # working -> original -> scene
    return WorkingFrames(out, A, "original", f"original frames {W0}x{H0} of {Path(path).name}"
                         + ("" if (w, h) == (W0, H0) else f", shrunk to {w}x{h}") + f" (scene scale {s:.3f})")


def _boxes_to(boxes: list | None, M: np.ndarray) -> list | None:
    """Boxes (n, 4) per frame mapped by the axis-aligned pixel map M (3, 3)."""
    if boxes is None:
        return None
    out = []
    for b in boxes:
        b = np.asarray(b, float).reshape(-1, 4)
        out.append(np.stack([M[0, 0] * b[:, 0] + M[0, 2], M[1, 1] * b[:, 1] + M[1, 2],
                             M[0, 0] * b[:, 2] + M[0, 2], M[1, 1] * b[:, 3] + M[1, 2]], axis=1))
    return out


def scene_person_boxes(scene: dict[str, Any], hypotheses: dict | None = None, per_frame: int = 1,
                       track: bool = True) -> list | None:
    """Person boxes per frame in the scene's pixels, to keep the walker out of the keyframes.

    The strongest ``per_frame`` detector hypotheses of each frame
    (:func:`~keypose_flow.registration.features.boxes_from_hypotheses`) and, with ``track``, the person
    track's box that ``source/video`` left in ``scene["persons"]`` (``boxes``, original pixels; NaN where
    there is none). None when there is neither.

    Returns
    -------
    list of length T of ndarray (n, 4), or None
        ``(u0, v0, u1, v1)``, scene pixels.
    """
    from keypose_flow.registration.features import boxes_from_hypotheses

    T = len(scene["frames"])
    out = None if hypotheses is None else boxes_from_hypotheses(hypotheses, T, per_frame)
    per = scene.get("persons") if track else None
    if isinstance(per, dict) and per.get("boxes") is not None:
        b = np.asarray(per["boxes"], float).reshape(-1, 4)
        if len(b) == T:
            s = float(scene.get("scale", 1.0) or 1.0)
            b = s * (b + 0.5) - 0.5                               # original -> scene pixels
            out = out if out is not None else [np.zeros((0, 4)) for _ in range(T)]
            out = [np.concatenate([o, b[t:t + 1]]) if np.isfinite(b[t]).all() else o for t, o in enumerate(out)]
    return out


def register_scene(scene: dict[str, Any], boxes: list | None = None, params=None, max_side_px: float = 640.0,
                   resolution: str = "original"):
    """Register a scene's ground plane on its working frames; homographies in the scene's pixels.

    Parameters
    ----------
    scene : dict
        The ``scene`` artefact (see :func:`working_frames`).
    boxes : list of length T of ndarray (n, 4), optional
        Person boxes per frame in the scene's pixels (masked out of the keyframes).
    params : ChainParams, optional
    max_side_px : float
        Longest side of the working frames (see :func:`working_frames`).
    resolution : {"original", "scene"}
        ``"scene"`` registers on the scene's own frames whatever their size (the behaviour before the
        person-fit resize; for comparisons).

    Returns
    -------
    result : RegistrationResult
        ``H_ground`` (T, 3, 3) ground -> scene pixels, ``H_pair`` (T, 3, 3) scene pixels of t−1 -> t.
    frames : WorkingFrames
        What it ran on.
    """
    from keypose_flow.registration.chain import register_sequence

    if resolution not in ("original", "scene"):
        raise ValueError(f"register_scene: resolution must be 'original' or 'scene', got {resolution!r}")
    wf = working_frames(scene, max_side_px) if resolution == "original" else _scene_frames(scene, 0, "asked")
    A = wf.to_scene
    Ainv = np.linalg.inv(A)
    K = Ainv @ np.asarray(scene["K"], float)
    H_ref = normalize_homography(Ainv @ np.asarray(scene["H_ground_ref"], float))
    res = register_sequence(wf.frames, K, H_ref, int(scene["ref_frame"]), boxes=_boxes_to(boxes, Ainv),
                            params=params)
    if not np.allclose(A, np.eye(3)):
        res.H_ground = normalize_homography(A @ res.H_ground)
        res.H_pair = normalize_homography(A @ res.H_pair @ Ainv)
    res.message = f"{res.message}; on {wf.size[0]}x{wf.size[1]} ({wf.source})"
    return res, wf
