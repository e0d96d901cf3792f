"""What the automatic calibration measures in a clip besides the person's boxes.

:func:`person_measurements` is the one place the callers (``source/video``, ``keypose-flow calibrate``,
a camera.yaml without ground points) get them from, so all three estimate the same camera:

- a moving camera: the background's homography chain over keyframes
  (:func:`keypose_flow.calibration.chain.keyframe_chain`; ``chain="pairs"``: frame-to-frame homographies,
  :func:`keypose_flow.persons.pair_homographies`, the method before 2026-12-18c);
- a static camera with a walking person: her silhouette's principal axis at the leg crossings
  (:func:`keypose_flow.calibration.silhouette.silhouette_axes`; ``silhouettes=False``: boxes only).
  Not for a person who stays in place (``hold``: a golfer has no gait, and her boxes are one box).
"""
from __future__ import annotations

import numpy as np

__all__ = ["person_measurements", "CHAINS"]

CHAINS = ("keyframes", "pairs")


def person_measurements(frames: np.ndarray, boxes: np.ndarray, static: bool, *, hold: bool = False,
                        chain: str = "keyframes", silhouettes: bool = True
                        ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """``H_pair`` and ``axes`` for :func:`keypose_flow.calibration.estimate_camera`.

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3)
        uint8 BGR frames.
    boxes : ndarray of shape (T, 4)
        The person's boxes, pixels of ``frames``; NaN rows where she is not found.
    static : bool
        The camera is fixed.
    hold : bool
        The person stays in place (golf): no silhouette axes.
    chain : {"keyframes", "pairs"}
    silhouettes : bool

    Returns
    -------
    H_pair : ndarray of shape (T, 3, 3) or None
        Pixels of frame t-1 -> frame t (None for a static camera).
    axes : ndarray of shape (T, 4) or None
        ``(head_u, head_v, foot_u, foot_v)`` at leg crossings, NaN elsewhere (None: not measured).
    """
    if chain not in CHAINS:
        raise ValueError(f"person_measurements: chain must be one of {CHAINS}, got {chain!r}")
    H_pair = axes = None
    if not static:
        if chain == "keyframes":
            from .chain import keyframe_chain
            H_pair = keyframe_chain(frames, boxes)
        else:
            from ..persons import pair_homographies
            H_pair = pair_homographies(frames, boxes)
    elif silhouettes and not hold and np.isfinite(np.asarray(boxes, float)).all(axis=1).any():
        from .silhouette import silhouette_axes
        axes = silhouette_axes(frames, boxes)["axes"]
    return H_pair, axes
