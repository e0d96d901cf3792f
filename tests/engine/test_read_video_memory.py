"""scenes/bundle.read_video gathers the frames into one array allocated for the expected count (one copy
of the clip in memory): the same frames as decoding them one by one, whatever the count hint says."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from keypose_flow.scenes.bundle import BundleError, _Frames, read_video


def _clip(n=9, h=24, w=32):
    rng = np.random.default_rng(1)
    return rng.integers(0, 256, (n, h, w, 3), dtype=np.uint8)


def _decoded(path, start, stop, step):
    cap = cv2.VideoCapture(str(path))
    out, i = [], 0
    while True:
        ok, img = cap.read()
        if not ok or (stop is not None and i >= stop):
            break
        if i >= start and (i - start) % step == 0:
            out.append(img)
        i += 1
    cap.release()
    return np.stack(out)


@pytest.mark.parametrize("sel", [(0, None, 1), (2, None, 3), (1, 6, 2), (0, 100, 1), (8, None, 1)])
def test_folder_and_video_frames_equal_one_by_one_decoding(tmp_path, sel):
    clip = _clip()
    folder = tmp_path / "frames"
    folder.mkdir()
    for i, f in enumerate(clip):
        cv2.imwrite(str(folder / f"{i:04d}.png"), f)
    start, stop, step = sel
    got, fps = read_video(folder, start, stop, step)
    np.testing.assert_array_equal(got, clip[start:stop:step])
    assert fps is None and got.flags.c_contiguous
    video = tmp_path / "v.avi"
    vw = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 25, (clip.shape[2], clip.shape[1]))
    for f in clip:
        vw.write(f)
    vw.release()
    got, fps = read_video(video, start, stop, step)
    np.testing.assert_array_equal(got, _decoded(video, start, stop, step))
    assert fps == pytest.approx(25.0) and got.dtype == np.uint8


@pytest.mark.parametrize("expected", [0, 3, 9, 14])
def test_frames_gather_whatever_the_count_hint(expected):
    clip = _clip()
    g = _Frames(expected)
    for f in clip:
        g.append(f)
    got = g.array()
    np.testing.assert_array_equal(got, clip)
    assert got.shape == clip.shape and got.base is None


def test_a_frame_of_another_size_fails_as_stacking_would(tmp_path):
    g = _Frames(4)
    g.append(np.zeros((4, 5, 3), np.uint8))
    g.append(np.zeros((4, 6, 3), np.uint8))
    with pytest.raises(ValueError):
        g.array()
    folder = tmp_path / "frames"
    folder.mkdir()
    cv2.imwrite(str(folder / "0000.png"), np.zeros((8, 8, 3), np.uint8))
    cv2.imwrite(str(folder / "0001.png"), np.zeros((8, 9, 3), np.uint8))
    with pytest.raises(BundleError, match="differs from the first frame"):
        read_video(folder)


def test_an_absurd_frame_count_falls_back_to_the_list():
    """A container that over-reports its frame count by orders of magnitude (variable frame rate) must not
    fail with MemoryError before the first frame: the frames are gathered in the list instead."""
    from keypose_flow.scenes.bundle import _Frames

    f = _Frames(10 ** 15)
    imgs = [np.full((2, 3, 3), i, np.uint8) for i in range(3)]
    for im in imgs:
        f.append(im)
    out = f.array()
    assert out.shape == (3, 2, 3, 3)
    np.testing.assert_array_equal(out, np.stack(imgs))


class _Spools:
    """``allocate(shape, dtype)`` giving small-chunked ArraySpools (as Context.allocate above
    $KEYPOSE_FLOW_LAZY_MB); remembers what it made."""

    def __init__(self, folder):
        import h5py
        self.path = str(folder / "spools.h5")
        self.file = h5py.File(self.path, "w")
        self.made = []

    def __call__(self, shape, dtype):
        from keypose_flow.engine.arrays import ArraySpool
        sp = ArraySpool(self.path, shape, dtype, chunk_len=2, file=self.file, name=f"s{len(self.made)}")
        self.made.append(sp)
        return sp


@pytest.mark.parametrize("expected", [0, 3, 9, 14])
def test_frames_gathered_into_spools_whatever_the_count_hint(tmp_path, expected):
    """With ``allocate`` the frames go into what it returns; a wrong count is mended by one copy into an
    array of the decoded count."""
    clip = _clip()
    spools = _Spools(tmp_path)
    g = _Frames(expected, spools)
    for f in clip:
        g.append(f)
    got = g.array()
    assert got is spools.made[-1] and got.shape == clip.shape
    np.testing.assert_array_equal(np.asarray(got.finish()), clip)
    assert len(spools.made) == (1 if expected in (0, 9) else 2)


def test_read_video_into_spools_and_rescaled_in_blocks_equal_the_in_memory_path(tmp_path, monkeypatch):
    """read_video(allocate=) and persons.fit.rescale_scene(allocate=) on a spooled clip (read in blocks of 4)
    give the in-memory frames bit for bit."""
    import keypose_flow.persons.fit as fit
    clip = _clip(n=11, h=40, w=56)
    folder = tmp_path / "frames"
    folder.mkdir()
    for i, f in enumerate(clip):
        cv2.imwrite(str(folder / f"{i:04d}.png"), f)
    video = tmp_path / "v.avi"
    vw = cv2.VideoWriter(str(video), cv2.VideoWriter_fourcc(*"MJPG"), 25, (clip.shape[2], clip.shape[1]))
    for f in clip:
        vw.write(f)
    vw.release()
    monkeypatch.setattr(fit, "RESCALE_BLOCK", 4)
    for src, sel in [(folder, (1, None, 2)), (video, (0, None, 1)), (video, (2, 9, 3))]:
        want, _ = read_video(src, *sel)
        (tmp_path / f"s_{src.name}_{sel[0]}").mkdir()
        spools = _Spools(tmp_path / f"s_{src.name}_{sel[0]}")
        got, _ = read_video(src, *sel, allocate=spools)
        assert got is spools.made[0]
        np.testing.assert_array_equal(got[0:len(want)], want)
        for s in (0.5, 1.7):
            scene = {"frames": want, "K": np.eye(3), "H_ground_ref": np.eye(3), "scale": 1.0}
            ref = fit.rescale_scene(scene, s)["frames"]
            h, w = int(round(want.shape[1] * s)), int(round(want.shape[2] * s))
            interp = cv2.INTER_AREA if s < 1 else cv2.INTER_LINEAR
            np.testing.assert_array_equal(ref, np.stack([cv2.resize(f, (w, h), interpolation=interp) for f in want]))
            lazy = fit.rescale_scene({**scene, "frames": got}, s, allocate=spools)["frames"]
            assert lazy is spools.made[-1]
            np.testing.assert_array_equal(np.asarray(lazy.finish()), ref)
