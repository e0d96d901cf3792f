"""The original video's frames for the exports of a resized scene.

``source/video`` resizes the frames so the person fits the templates (``scene["scale"]`` = s, scene
pixels ``u' = s (u + ½) − ½`` of the original) and records where the frames came from
(``video_path``, ``video_start``, ``video_step``). The overlay is drawn on the original frames, read
again one at a time (a 720p clip does not fit in memory twice), with the camera matrix mapped back:
``K_original = S⁻¹ K`` (S: :func:`keypose_flow.persons.fit.scale_matrix`).
"""
from __future__ import annotations

from pathlib import Path
from typing import Iterator

from keypose_flow.lazy import cv2
import numpy as np

__all__ = ["original_source", "original_K", "iter_original_frames"]


def original_source(scene: dict) -> tuple[Path, int, int, float] | None:
    """(video path, first frame, step, scale) of a resized scene whose video is still on disk, else None.

    None when the scene is not resized (scale 1), does not record its video, or the video is gone.
    """
    s = float(scene.get("scale", 1.0))
    path = scene.get("video_path")
    if abs(s - 1.0) < 1e-9 or not path:
        return None
    p = Path(str(path))
    if not p.exists():
        return None
    return p, int(scene.get("video_start", 0)), int(scene.get("video_step", 1)), s


def original_K(K: np.ndarray, s: float) -> np.ndarray:
    """Camera matrix (3, 3) or (T, 3, 3) of the original pixels, from that of a scene resized by s."""
    from ..persons.fit import scale_matrix

    return np.linalg.inv(scale_matrix(s)) @ np.asarray(K, float)


def iter_original_frames(path: str | Path, start: int, step: int, n: int) -> Iterator[np.ndarray]:
    """Frames ``start, start + step, …`` (n of them at most) of a video file or frames folder, BGR uint8,
    one at a time (the same selection as :func:`keypose_flow.scenes.bundle.read_video`)."""
    p = Path(path)
    if p.is_dir():
        from ..scenes.bundle import frame_files

        for f in frame_files(p)[start::step][:n]:
            img = cv2.imread(str(f), cv2.IMREAD_COLOR)
            if img is None:
                return
            yield img
        return
    cap = cv2.VideoCapture(str(p))
    try:
        if not cap.isOpened():
            return
        i = k = 0
        while k < n:
            ok, img = cap.read()
            if not ok:
                return
            if i >= start and (i - start) % step == 0:
                yield img
                k += 1
            i += 1
    finally:
        cap.release()
