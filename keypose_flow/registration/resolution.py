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

Memory: the working frames are filled one frame at a time from the scene's frames (read one at a time,
so a lazily loaded long clip is never read whole) or from the video; above ``memory_mb`` (256 MB, e.g.
3,500 frames at 320×240) they are kept in an unlinked temporary file (:class:`DiskFrames`) and read
back a frame at a time by the chain, so a 15,000-frame clip (1.15 GB of grey frames at 320×240) never
sits in memory. The frames and hence the homographies are the same either way.
"""
from __future__ import annotations

import logging
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from keypose_flow.camera import normalize_homography

__all__ = ["WorkingFrames", "DiskFrames", "pixel_map", "working_size", "working_frames", "scene_person_boxes",
           "register_scene", "MEMORY_MB"]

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


#: working frames above this many megabytes are kept on disk (:class:`DiskFrames`)
MEMORY_MB = 256.0


class DiskFrames:
    """A (T, h, w) uint8 stack of grey frames in an unlinked temporary file, written and read a frame at a
    time (``os.pwrite`` / ``os.pread``: safe from several threads, no shared file position; the pages sit
    in the OS's cache, not in the process).

    Supports what the homography chain uses of an array: ``shape``, ``dtype``, ``ndim``, ``len``,
    ``a[t]`` (a new ndarray), ``a[t] = img``, ``a[i:j]`` and ``np.asarray(a)`` (reads everything).

    Parameters
    ----------
    shape : (T, h, w)
    folder : str, optional
        Where the temporary file is made (default: the system's temporary folder).
    """

    dtype = np.dtype(np.uint8)
    ndim = 3

    def __init__(self, shape: tuple[int, int, int], folder: str | None = None):
        T, h, w = (int(x) for x in shape)
        if min(T, h, w) < 0:
            raise ValueError(f"DiskFrames: shape must be (T, h, w) >= 0, got {shape}")
        self.shape = (T, h, w)
        self._n = h * w
        self._file = tempfile.TemporaryFile(dir=folder)       # unlinked: gone when closed or collected
        self._file.truncate(T * self._n)                    # unwritten frames read as zeros
        self._fd = self._file.fileno()

    def __len__(self) -> int:
        return self.shape[0]

    def __repr__(self) -> str:
        return f"DiskFrames(shape={self.shape})"

    def _index(self, t) -> int:
        T = self.shape[0]
        t = int(t)
        if not -T <= t < T:
            raise IndexError(f"DiskFrames: frame {t} out of range for {T} frames")
        return t % T if T else t

    def __setitem__(self, t, img) -> None:
        img = np.ascontiguousarray(img, np.uint8)
        if img.shape != self.shape[1:]:
            raise ValueError(f"DiskFrames: frame of shape {img.shape}, the store holds {self.shape[1:]}")
        if os.pwrite(self._fd, img.data, self._index(t) * self._n) != self._n:
            raise OSError("DiskFrames: short write to the temporary file (disk full?)")

    def _read(self, t: int) -> np.ndarray:
        buf = os.pread(self._fd, self._n, t * self._n)
        if len(buf) != self._n:
            raise OSError(f"DiskFrames: short read of frame {t} from the temporary file")
        return np.frombuffer(buf, np.uint8).reshape(self.shape[1:]).copy()

    def __getitem__(self, idx):
        if isinstance(idx, slice):
            ts = range(*idx.indices(self.shape[0]))
            return np.stack([self._read(t) for t in ts]) if len(ts) else np.zeros((0,) + self.shape[1:], np.uint8)
        if isinstance(idx, tuple):
            return self[idx[0]][idx[1:]] if len(idx) > 1 else self[idx[0]]
        return self._read(self._index(idx))

    def __iter__(self):
        return (self._read(t) for t in range(self.shape[0]))

    def __array__(self, dtype=None, copy=None) -> np.ndarray:
        a = self[:]
        return a if dtype is None else a.astype(dtype)

    def close(self) -> None:
        """Remove the temporary file now (otherwise when the store is collected)."""
        self._file.close()


def _shape(frames) -> tuple[int, int, int]:
    """(T, H, W) of a frame stack without reading it (an ndarray, a lazily loaded clip, or a list)."""
    if hasattr(frames, "shape"):
        shape = tuple(frames.shape)
    else:
        shape = (len(frames),) + np.shape(frames[0]) if len(frames) else (0, 0, 0)
    return int(shape[0]), int(shape[1]), int(shape[2])


def _store(T: int, h: int, w: int, memory_mb: float):
    """Where the working frames go: an ndarray, or a :class:`DiskFrames` above ``memory_mb``."""
    if memory_mb > 0 and T * h * w > memory_mb * 2 ** 20:
        return DiskFrames((T, h, w))
    return np.zeros((T, h, w), np.uint8)


@dataclass
class WorkingFrames:
    """The frames registration runs on, and how their pixels map to the scene's.

    Attributes
    ----------
    frames : ndarray or DiskFrames of shape (T, h, w), uint8
        Grey frames (on disk above :data:`MEMORY_MB`).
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


def _scene_frames(scene: dict[str, Any], max_side_px: float, why: str, memory_mb: float = MEMORY_MB
                  ) -> WorkingFrames:
    import cv2

    frames = scene["frames"]                         # an ndarray or a lazily loaded clip: read frame by frame
    T, H, W = _shape(frames)
    w, h = working_size(W, H, max_side_px)
    grey = _store(T, h, w, memory_mb)
    for t in range(T):
        g = _grey(np.asarray(frames[t]))
        grey[t] = g if (w, h) == (W, H) else cv2.resize(g, (w, h), interpolation=cv2.INTER_AREA)
    if (w, h) == (W, H):
        return WorkingFrames(grey, np.eye(3), "scene", why)
    return WorkingFrames(grey, np.linalg.inv(pixel_map(w / W, h / H)), "scene",
                         why + f"; shrunk to {w}x{h}")


def working_frames(scene: dict[str, Any], max_side_px: float = 640.0, memory_mb: float = MEMORY_MB
                   ) -> WorkingFrames:
    """The frames to register a scene on (see the module docstring).

    Parameters
    ----------
    scene : dict
        The ``scene`` artefact (``frames``, ``K``; from ``source/video`` also ``scale``,
        ``original_width``, ``original_height``, ``video_path``, ``video_start``, ``video_step`` and,
        for a bundle with lens distortion, ``video_distortion``).
    max_side_px : float
        Longest side of the working frames, pixels (0: the original size, however large).
    memory_mb : float
        Working frames larger than this (megabytes) are kept on disk (:class:`DiskFrames`; 0: always in
        memory). The frames are the same either way.

    Returns
    -------
    WorkingFrames
        The original video's frames when the scene was resized and its video is readable (the same
        number of frames and the recorded size), else the scene's own (with the reason).
    """
    import cv2

    s = float(scene.get("scale", 1.0) or 1.0)
    T, H, W = _shape(scene["frames"])                         # no read of the frames themselves
    if abs(s - 1.0) < 1e-9:
        return _scene_frames(scene, max_side_px, "scene not resized", memory_mb)
    path = str(scene.get("video_path") or "")
    W0 = int(scene.get("original_width", round((W + 0.5) / s - 0.5)))
    H0 = int(scene.get("original_height", round((H + 0.5) / s - 0.5)))
    if not path or not Path(path).exists():
        return _scene_frames(scene, max_side_px, f"scene resized by {s:.3f} but its video "
                             f"({path or 'not recorded'}) is not on disk: registered on the resized frames",
                             memory_mb)
    from keypose_flow.export.original import iter_original_frames

    w, h = working_size(W0, H0, max_side_px)
    dist = np.asarray(scene.get("video_distortion", []), float).ravel()
    S = pixel_map(s)
    K0 = np.linalg.inv(S) @ np.asarray(scene["K"], float)     # intrinsics of the original pixels
    out = _store(T, h, w, memory_mb)
    n = 0
    for img in iter_original_frames(path, int(scene.get("video_start", 0)), int(scene.get("video_step", 1)), T):
        if img.shape[:2] != (H0, W0):
            return _scene_frames(scene, max_side_px, f"{path} has {img.shape[1]}x{img.shape[0]} frames, the "
                                 f"scene recorded {W0}x{H0}: registered on the resized frames", memory_mb)
        if dist.size:
            img = cv2.undistort(img, K0, dist, None, K0)
        g = _grey(img)
        out[n] = g if (w, h) == (W0, H0) else cv2.resize(g, (w, h), interpolation=cv2.INTER_AREA)
        n += 1
    if n != T:
        return _scene_frames(scene, max_side_px, f"{path} gave {n} of the scene's {T} frames: registered on "
                             "the resized frames", memory_mb)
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
                   resolution: str = "original", memory_mb: float = MEMORY_MB):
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
    memory_mb : float
        Working frames above this size (megabytes) stay on disk (see :func:`working_frames`).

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
    wf = (working_frames(scene, max_side_px, memory_mb) if resolution == "original"
          else _scene_frames(scene, 0, "asked", memory_mb))
    A = wf.to_scene
    Ainv = np.linalg.inv(A)
    K = Ainv @ np.asarray(scene["K"], float)
    H_ref = normalize_homography(Ainv @ np.asarray(scene["H_ground_ref"], float))
    try:
        res = register_sequence(wf.frames, K, H_ref, int(scene["ref_frame"]), boxes=_boxes_to(boxes, Ainv),
                                params=params)
    finally:
        if isinstance(wf.frames, DiskFrames):
            wf.frames.close()                       # the temporary file goes now, not at collection
    if not np.allclose(A, np.eye(3)):
        res.H_ground = normalize_homography(A @ res.H_ground)
        res.H_pair = normalize_homography(A @ res.H_pair @ Ainv)
    res.message = f"{res.message}; on {wf.size[0]}x{wf.size[1]} ({wf.source})"
    return res, wf
