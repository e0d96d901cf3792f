"""Image support judged only where the background behind the person was seen (``support_seen``):
``foreground_support(seen=)``, ``image_support`` with ``support_seen=True`` end to end on rendered
masks, and the count of frames it could not judge (``image_support_not_judged``, and ``not_judged`` in a
``weak_image_support`` finding)."""
from __future__ import annotations

import numpy as np
import pytest

from keypose_flow.body import BodyModel
from keypose_flow.camera import Camera, intrinsics, look_at
from keypose_flow.refine import diagnostics as dg
from keypose_flow.refine.labels import person_masks
from keypose_flow.refine.visibility import foreground_support

W, H, T = 96, 72, 40
#: one upright cylinder from the ground to 1.7 m (a person's silhouette, enough for the masks)
BODY = BodyModel(part_names=("body",), radii=np.array([[0.2, 0.2]]),
                 weights=np.array([[[1.0, 0.0], [0.0, 1.0]]]), bone_names=("foot", "head"))


def _camera() -> Camera:
    R, t = look_at(np.array([0.0, -9.0, 1.8]), np.array([0.0, 0.0, 0.9]))
    return Camera(intrinsics(90.0, W, H), R, t, W, H)


def _joints(x: np.ndarray) -> np.ndarray:
    j = np.zeros((len(x), 2, 3))
    j[:, :, 0] = x[:, None]
    j[:, 1, 2] = 1.7
    return j


def _clip(x: np.ndarray, hidden=range(12, 20), seed: int = 0):
    T = len(x)
    """A textured static background and a person (a flat colour) painted where the body is, except in
    ``hidden`` frames (occluded: the pose is still there, the person is not)."""
    rng = np.random.default_rng(seed)
    cams = [_camera()] * T
    joints = _joints(x)
    bg = np.repeat(rng.integers(0, 256, (1, H, W, 3), dtype=np.uint8), T, axis=0)
    frames = bg.copy()
    m = person_masks(joints, np.ones(T, bool), BODY, cams, (H, W), radius_scale=1.0, margin_px=0)
    for t in range(T):
        if t not in hidden:
            frames[t][m[t]] = (20, 200, 240)
    return frames, bg, joints, cams


def test_foreground_support_on_seen_pixels_only():
    frames, bg, joints, cams = _clip(np.linspace(-3, 3, T), hidden=())
    m = person_masks(joints, np.ones(T, bool), BODY, cams, (H, W), radius_scale=1.0, margin_px=0)
    # the right half of her body shows the background (a passer-by's colour there would do the same)
    right = m.copy()
    for t in range(T):
        cols = np.flatnonzero(m[t].any(axis=0))
        right[t, :, :cols[0] + len(cols) // 2] = False
    frames[right] = bg[right]
    every = foreground_support(frames, bg, m, 30.0)
    assert np.allclose(foreground_support(frames, bg, m, 30.0, seen=np.ones_like(m)), every)
    left_seen = m & ~right
    only_left = foreground_support(frames, bg, m, 30.0, seen=left_seen)
    assert np.all(only_left > every + 0.3)            # judged where the background was seen: she is there
    none = foreground_support(frames, bg, m, 30.0, seen=np.zeros_like(m))
    assert np.isnan(none).all()                        # nothing seen: not judged (NaN), never 0
    # under min_seen of the body seen: not judged
    assert np.isnan(foreground_support(frames, bg, m, 30.0, seen=left_seen, min_seen=0.9)).all()
    with pytest.raises(ValueError, match="seen"):
        foreground_support(frames, bg, m, 30.0, seen=left_seen[:, :10])


def test_image_support_judges_a_walk_across_the_image():
    """She crosses the image, so the static background behind her was seen: the occluded frames are
    reported, nothing is 'not judged'."""
    frames, bg, joints, cams = _clip(np.linspace(-3, 3, T))
    s = dg.DiagnosticSettings(support_seen=True)
    support, found = dg.image_support(frames, bg, joints, np.ones(T, bool), BODY, cams, s)
    assert support.shape == (T,)
    assert [f.code for f in found] == ["weak_image_support"]
    assert found[0].details["frames"] == [[12, 19]]
    assert found[0].details["not_judged"] == 0 and found[0].details["posed"] == T
    assert "not judged" not in found[0].message


def test_image_support_says_how_many_frames_it_could_not_judge():
    """She stands still in front of a static camera: the background's median shows her, a good fit
    and a lost one look alike, so no frame is judged — and that is reported, not silently passed."""
    frames, bg, joints, cams = _clip(np.zeros(T))
    # the background a clip's median gives when she stands there: her own ghost
    ghost = np.median(frames, axis=0).astype(np.uint8)
    bg = np.repeat(ghost[None], T, axis=0)
    support, found = dg.image_support(frames, bg, joints, np.ones(T, bool), BODY, cams,
                                      dg.DiagnosticSettings(support_seen=True))
    assert [f.code for f in found] == ["image_support_not_judged"]
    assert found[0].details == {"not_judged": T, "posed": T}
    assert f"{T} of {T}" in found[0].message
    assert np.isfinite(support).all()                  # the poses' support stays the whole body's
    # support_seen false judges every frame on the whole body: no 'not judged' finding
    _, found = dg.image_support(frames, bg, joints, np.ones(T, bool), BODY, cams,
                                dg.DiagnosticSettings(support_seen=False))
    assert "image_support_not_judged" not in [f.code for f in found]


def test_the_count_is_in_the_warning_too():
    """She walks, then stands for the second half of the clip (covered by her in half the frames: her
    background unseen there): the occlusion during the walk is reported with the count of frames not
    judged, and the count is a finding of its own (half the posed frames or more)."""
    n_all = 60
    x = np.r_[np.linspace(-3, 3, 30), np.full(30, 3.0)]
    frames, bg, joints, cams = _clip(x)
    _, found = dg.image_support(frames, bg, joints, np.ones(n_all, bool), BODY, cams,
                                dg.DiagnosticSettings(support_seen=True))
    assert [f.code for f in found] == ["weak_image_support", "image_support_not_judged"]
    assert found[0].details["frames"] == [[12, 19]]
    n = found[0].details["not_judged"]
    assert 30 <= n <= 34 and found[1].details["not_judged"] == n
    assert f"{n} of {n_all} frames with a pose not judged" in found[0].message
