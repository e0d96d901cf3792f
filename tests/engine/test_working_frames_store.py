"""Registration's working frames on disk (keypose_flow.registration.resolution.DiskFrames): a long clip's
grey frames are written to a temporary file and read back a frame at a time, with the same homographies."""
from __future__ import annotations

import threading
from pathlib import Path

import cv2
import numpy as np
import pytest

from keypose_flow.registration.resolution import DiskFrames, pixel_map, register_scene, working_frames
from keypose_flow.registration.synthetic import planar_sequence


class FrameByFrame:
    """A clip that can only be read one frame at a time (as a lazily loaded long clip should be)."""

    def __init__(self, frames: np.ndarray):
        self._f = frames
        self.shape = frames.shape
        self.reads = 0

    def __len__(self) -> int:
        return len(self._f)

    def __getitem__(self, t):
        if not isinstance(t, (int, np.integer)):
            raise AssertionError(f"read with {t!r}: the whole clip would be read")
        self.reads += 1
        return self._f[t]

    def __array__(self, *a, **k):
        raise AssertionError("np.asarray of the whole clip")


def test_disk_frames_round_trip_and_reads_from_threads():
    rng = np.random.default_rng(0)
    a = rng.integers(0, 256, (7, 5, 6), dtype=np.uint8)
    d = DiskFrames(a.shape)
    assert len(d) == 7 and d.shape == (7, 5, 6) and d.dtype == np.uint8 and d.ndim == 3
    np.testing.assert_array_equal(d[3], np.zeros((5, 6), np.uint8))          # unwritten: zeros
    for t in range(7):
        d[t] = a[t]
    np.testing.assert_array_equal(np.asarray(d), a)
    np.testing.assert_array_equal(d[-1], a[-1])
    np.testing.assert_array_equal(d[2:5], a[2:5])
    np.testing.assert_array_equal(d[1, 2:4], a[1, 2:4])
    np.testing.assert_array_equal(np.stack(list(d)), a)
    got = [None] * 7
    ths = [threading.Thread(target=lambda t=t: got.__setitem__(t, d[t])) for t in range(7)]
    for th in ths:
        th.start()
    for th in ths:
        th.join()
    np.testing.assert_array_equal(np.stack(got), a)
    with pytest.raises(IndexError):
        d[7]
    with pytest.raises(ValueError, match="shape"):
        d[0] = np.zeros((4, 6), np.uint8)
    d.close()


@pytest.fixture(scope="module")
def seq():
    return planar_sequence(14, "straight", size=(160, 120), focal_px=180.0, rng=3, texture_res=0.03,
                           cam_distance=3.5)


def _scene(seq, frames, folder: Path | None = None, s: float = 1.0) -> dict:
    S = pixel_map(s)
    sc = {"frames": frames, "K": S @ seq.K, "ref_frame": 0, "H_ground_ref": S @ seq.H_ground[0] / seq.H_ground[0, 2, 2],
          "scale": float(s)}
    if folder is not None:
        folder.mkdir(parents=True, exist_ok=True)
        for i, f in enumerate(seq.frames):
            cv2.imwrite(str(folder / f"{i:04d}.png"), f)
        H0, W0 = seq.frames.shape[1:3]
        sc.update(original_width=W0, original_height=H0, video_path=str(folder), video_start=0, video_step=1)
    return sc


def _resized(seq, s):
    H0, W0 = seq.frames.shape[1:3]
    return np.stack([cv2.resize(f, (int(round(W0 * s)), int(round(H0 * s))), interpolation=cv2.INTER_AREA)
                     for f in seq.frames])


@pytest.mark.parametrize("case", ["scene", "scene_shrunk", "original"])
def test_working_frames_on_disk_are_the_frames_in_memory(seq, tmp_path, case):
    if case == "original":
        sc = _scene(seq, _resized(seq, 0.5), tmp_path / "frames", 0.5)
        kw = {}
    else:
        sc = _scene(seq, seq.frames)
        kw = {"max_side_px": 100.0} if case == "scene_shrunk" else {}
    mem = working_frames(sc, memory_mb=0, **kw)
    clip = FrameByFrame(np.asarray(sc["frames"]))
    disk = working_frames(dict(sc, frames=clip), memory_mb=1e-6, **kw)
    assert isinstance(mem.frames, np.ndarray) and isinstance(disk.frames, DiskFrames)
    assert disk.source == mem.source == ("original" if case == "original" else "scene")
    assert disk.size == mem.size and disk.message == mem.message
    np.testing.assert_array_equal(disk.to_scene, mem.to_scene)
    np.testing.assert_array_equal(np.asarray(disk.frames), mem.frames)
    assert clip.reads == (0 if case == "original" else len(clip))


def test_registration_on_disk_frames_gives_the_same_homographies(seq):
    sc = _scene(seq, seq.frames)
    ref, wf_ref = register_scene(sc, seq.boxes, memory_mb=0)
    got, wf = register_scene(dict(sc, frames=FrameByFrame(seq.frames)), seq.boxes, memory_mb=1e-6)
    assert isinstance(wf.frames, DiskFrames) and isinstance(wf_ref.frames, np.ndarray)
    assert wf.size == wf_ref.size == (160, 120)
    for k in ("H_ground", "H_pair", "inliers", "valid"):
        np.testing.assert_array_equal(getattr(got, k), getattr(ref, k))
    assert got.message == ref.message
