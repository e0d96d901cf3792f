"""Encoding images and videos to bytes (PNG via cv2.imencode, MP4 via cv2.VideoWriter 'mp4v')."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Iterable

from keypose_flow.lazy import cv2
import numpy as np

__all__ = ["encode_png", "decode_png", "encode_mp4", "encode_mp4_stream", "decode_mp4", "bytes_to_array", "array_to_bytes"]


def encode_png(img: np.ndarray) -> bytes:
    """PNG bytes of a uint8 image (H, W, 3) BGR or (H, W) grey."""
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(img))
    if not ok:
        raise ValueError(f"encode_png: OpenCV could not encode an image of shape {img.shape}, dtype {img.dtype}")
    return buf.tobytes()


def decode_png(data: bytes | np.ndarray) -> np.ndarray:
    """Decode PNG bytes (or a uint8 array of them) to (H, W, 3) BGR uint8."""
    buf = np.asarray(data, np.uint8) if isinstance(data, np.ndarray) else np.frombuffer(bytes(data), np.uint8)
    img = cv2.imdecode(buf, cv2.IMREAD_COLOR)
    if img is None:
        raise ValueError("decode_png: the bytes are not a PNG image OpenCV can read")
    return img


def encode_mp4(frames: np.ndarray, fps: float, path: str | os.PathLike | None = None) -> bytes:
    """Encode frames as MPEG-4 part 2 ('mp4v' fourcc) in an .mp4 container.

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3) uint8 BGR
    fps : float
        Frames per second written in the container.
    path : path, optional
        Where to write the file; a temporary file is used (and removed) when omitted.

    Returns
    -------
    bytes
        The file's content.
    """
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8 or len(frames) == 0:
        raise ValueError(f"encode_mp4: frames must be a non-empty (T, H, W, 3) uint8 array, got "
                         f"{frames.shape} {frames.dtype}")
    return encode_mp4_stream(iter(frames), fps, path)[0]


def encode_mp4_stream(frames: Iterable[np.ndarray], fps: float, path: str | os.PathLike | None = None
                      ) -> tuple[bytes, int, tuple[int, int]]:
    """:func:`encode_mp4` of frames yielded one at a time (all of one size, (H, W, 3) uint8 BGR).

    Returns
    -------
    data : bytes
        The file's content.
    n_frames : int
    size : (H, W)

    Raises
    ------
    ValueError
        No frame, or a frame of another size or type than the first.
    """
    tmp = None
    if path is None:
        fd, tmp = tempfile.mkstemp(suffix=".mp4")
        os.close(fd)
        path = tmp
    path = str(path)
    writer = None
    n, size = 0, (0, 0)
    try:
        for f in frames:
            f = np.asarray(f)
            if f.ndim != 3 or f.shape[-1] != 3 or f.dtype != np.uint8:
                raise ValueError(f"encode_mp4: frames must be (H, W, 3) uint8, got {f.shape} {f.dtype}")
            if writer is None:
                size = f.shape[:2]
                writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"mp4v"), float(fps), (size[1], size[0]))
                if not writer.isOpened():
                    raise RuntimeError(f"encode_mp4: OpenCV cannot open a 'mp4v' writer for {path}")
            elif f.shape[:2] != size:
                raise ValueError(f"encode_mp4: frame {n} is {f.shape[:2]}, the first {size}")
            writer.write(np.ascontiguousarray(f))
            n += 1
    finally:
        if writer is not None:
            writer.release()
    if n == 0:
        if tmp is not None:
            os.unlink(tmp)
        raise ValueError("encode_mp4: no frames to encode")
    data = Path(path).read_bytes()
    if tmp is not None:
        os.unlink(tmp)
    return data, n, size


def decode_mp4(data: bytes | np.ndarray | str | os.PathLike) -> np.ndarray:
    """Decode an MP4 (bytes, uint8 array of bytes, or a path) to (T, H, W, 3) uint8 BGR frames."""
    tmp = None
    if isinstance(data, (str, os.PathLike)):
        path = str(data)
    else:
        fd, tmp = tempfile.mkstemp(suffix=".mp4")
        with os.fdopen(fd, "wb") as fh:
            fh.write(np.asarray(data, np.uint8).tobytes() if isinstance(data, np.ndarray) else bytes(data))
        path = tmp
    try:
        cap = cv2.VideoCapture(path)
        out = []
        while True:
            ok, f = cap.read()
            if not ok:
                break
            out.append(f)
        cap.release()
    finally:
        if tmp is not None:
            os.unlink(tmp)
    if not out:
        raise ValueError("decode_mp4: no frame could be decoded")
    return np.stack(out)


def bytes_to_array(data: bytes) -> np.ndarray:
    """File bytes as a uint8 array (how export artefacts keep them in HDF5)."""
    return np.frombuffer(data, np.uint8).copy()


def array_to_bytes(arr: np.ndarray) -> bytes:
    """Inverse of :func:`bytes_to_array`."""
    return np.asarray(arr, np.uint8).tobytes()
