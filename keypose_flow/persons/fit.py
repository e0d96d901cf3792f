"""Between the original video and a resized scene: box conversions, the resize that puts the person in
the templates' height range, and the resize of an in-memory scene.

A resize by s maps pixel centres ``u' = s (u + ½) − ½`` (docs/scenes.md); boxes and points are mapped
with the same rule.
"""
from __future__ import annotations

from typing import Any

from keypose_flow.lazy import cv2
import numpy as np

from ..camera import normalize_homography

__all__ = ["scale_matrix", "boxes_to_scene", "boxes_to_original", "points_to_original", "rescale_scene",
           "persons_artefact", "resize_policy"]


def scale_matrix(s: float) -> np.ndarray:
    """Pixel -> pixel map (3, 3) of a resize by s."""
    return np.array([[s, 0, 0.5 * s - 0.5], [0, s, 0.5 * s - 0.5], [0, 0, 1.0]])


def boxes_to_scene(boxes: np.ndarray, s: float) -> np.ndarray:
    """Boxes (..., 4) in original pixels -> pixels of a scene resized by s (NaN stays NaN)."""
    b = np.asarray(boxes, float)
    return s * (b + 0.5) - 0.5


def boxes_to_original(boxes: np.ndarray, s: float) -> np.ndarray:
    """Boxes (..., 4) in pixels of a scene resized by s -> original pixels."""
    b = np.asarray(boxes, float)
    return (b + 0.5) / s - 0.5


def points_to_original(uv: np.ndarray, s: float) -> np.ndarray:
    """Points (..., 2) in pixels of a scene resized by s -> original pixels."""
    return (np.asarray(uv, float) + 0.5) / s - 0.5


def resize_policy(boxes: np.ndarray, fit_px: float, keep: tuple[float, float] | None = None,
                  to_edge: bool = True, min_scale: float = 0.1, max_scale: float = 3.0) -> float:
    """The resize factor that puts the person in the templates' height range.

    Parameters
    ----------
    boxes : ndarray of shape (T, 4)
        The person's boxes (u0, v0, u1, v1), pixels; NaN rows are ignored.
    fit_px : float
        Box height the person is resized to when she is outside ``keep`` (or always, ``keep`` None);
        ≤ 0: no resize.
    keep : (lo, hi), optional
        Box heights, pixels, the templates already cover: a median box height inside [lo, hi] is not
        moved (factor 1).
    to_edge : bool
        Outside ``keep``: resize only as far as the range's nearer edge (True) or to ``fit_px``.
    min_scale, max_scale : float
        Clip of the factor.

    Returns
    -------
    float
        Factor s (scene pixels ``u' = s (u + ½) − ½``); 1 without finite boxes.
    """
    b = np.asarray(boxes, float)
    if b.ndim != 2 or b.shape[1] != 4:
        raise ValueError(f"resize_policy: boxes must be (T, 4), got {b.shape}")
    h = (b[:, 3] - b[:, 1])[np.isfinite(b).all(axis=1)]
    if len(h) == 0 or fit_px <= 0:
        return 1.0
    med = float(np.median(h))
    if keep is not None:
        lo, hi = float(keep[0]), float(keep[1])
        if not 0 < lo <= hi:
            raise ValueError(f"resize_policy: keep must be (lo, hi) with 0 < lo <= hi, got {keep}")
        if lo <= med <= hi:
            return 1.0
        if to_edge:
            return float(np.clip((lo if med < lo else hi) / med, min_scale, max_scale))
    return float(np.clip(fit_px / med, min_scale, max_scale))


#: frames read and resized at a time by :func:`rescale_scene` (bounded memory on a long clip)
RESCALE_BLOCK = 64


def rescale_scene(scene: dict[str, Any], s: float, allocate=None) -> dict[str, Any]:
    """A scene artefact resized by s: frames, K, H_ground_ref and the ground truth's K, H_ground,
    background, person_mask and person_box follow (the same rules as ``read_bundle(scale=s)``);
    ``scale`` multiplies.

    The frames (T, H, W, 3), an ndarray or lazy (``LazyArray``, ``ArraySpool``), are read and
    resized :data:`RESCALE_BLOCK` at a time into an ndarray or, with ``allocate`` (``allocate(shape,
    dtype)``, e.g. a stage's ``Context.allocate``), into the array it returns, filled in order (a long
    clip's resized frames then go to the stage's spool file)."""
    if s <= 0:
        raise ValueError(f"rescale_scene: scale must be positive, got {s}")
    if s == 1.0:
        return scene
    out = dict(scene)
    frames = scene["frames"]
    if not hasattr(frames, "shape"):
        frames = np.asarray(frames)
    T, H0, W0 = frames.shape[:3]
    w, h = int(round(W0 * s)), int(round(H0 * s))
    interp = cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR
    shape, dt = (T, h, w) + tuple(frames.shape[3:]), np.dtype(frames.dtype)
    dst = np.empty(shape, dt) if allocate is None else allocate(shape, dt)
    for a in range(0, T, RESCALE_BLOCK):
        blk = np.asarray(frames[a:a + RESCALE_BLOCK])
        dst[a:a + len(blk)] = np.stack([cv2.resize(f, (w, h), interpolation=interp) for f in blk])
    out["frames"] = dst
    S = scale_matrix(s)
    out["K"] = S @ np.asarray(scene["K"], float)
    out["H_ground_ref"] = normalize_homography(S @ np.asarray(scene["H_ground_ref"], float))
    out["width"], out["height"] = w, h
    out["scale"] = float(scene.get("scale", 1.0)) * s
    gt = scene.get("groundtruth")
    if isinstance(gt, dict):
        gt = dict(gt)
        if "K" in gt:
            gt["K"] = S @ np.asarray(gt["K"], float)
        if "H_ground" in gt:
            gt["H_ground"] = normalize_homography(S @ np.asarray(gt["H_ground"], float))
        if "background" in gt:
            gt["background"] = np.stack([cv2.resize(f, (w, h), interpolation=interp) for f in gt["background"]])
        if "person_mask" in gt:
            gt["person_mask"] = np.stack([cv2.resize(np.asarray(m, np.uint8), (w, h),
                                                     interpolation=cv2.INTER_NEAREST) > 0
                                          for m in gt["person_mask"]])
        if "person_box" in gt:
            gt["person_box"] = np.asarray(gt["person_box"]) * s
        out["groundtruth"] = gt
    return out


def persons_artefact(track, s: float = 1.0) -> dict[str, Any]:
    """The ``persons`` artefact of a :class:`~keypose_flow.persons.PersonTrack` computed on frames
    resized by s from the original video: ``boxes`` and ``tracks`` in original pixels, ``boxes_scene`` as
    computed."""
    a = track.to_artefact()
    a["boxes_scene"] = a["boxes"]
    a["boxes"] = boxes_to_original(a["boxes"], s)
    a["tracks"] = boxes_to_original(a["tracks"], s)
    a["detections"] = boxes_to_original(a["detections"], s)
    a["scale"] = float(s)
    return a
