import numpy as np
import pytest

from keypose_flow.camera import Camera, intrinsics, look_at
from keypose_flow.refine.cameras import camera_from_ground_homography, stack_projections
from keypose_flow.render.parts import (capsule_outlines, project_parts_many, render_labels,
                                       render_labels_many, render_labels_roi)


def camera():
    K = intrinsics(300.0, 320, 240)
    R, t = look_at([1.0, -6.0, 1.5], [0.0, 0.0, 0.9])
    return Camera(K, R, t, 320, 240)


def test_camera_from_ground_homography_roundtrip():
    cam = camera()
    H = cam.ground_homography() * -3.7          # any scale and sign
    rec = camera_from_ground_homography(cam.K, H, 320, 240)
    np.testing.assert_allclose(rec.R, cam.R, atol=1e-9)
    np.testing.assert_allclose(rec.t, cam.t, atol=1e-9)


def test_capsule_outline_covers_both_discs():
    uv = np.array([[[10.0, 10.0], [30.0, 14.0]], [[50.0, 50.0], [50.5, 50.0]]])
    r = np.array([[5.0, 3.0], [2.0, 6.0]])          # second: one disc contains the other
    poly = capsule_outlines(uv, r, n_arc=8)
    assert poly.shape == (2, 16, 2)
    for p in range(2):
        # every vertex lies on one of the two circles
        d0 = np.abs(np.linalg.norm(poly[p] - uv[p, 0], axis=1) - r[p, 0])
        d1 = np.abs(np.linalg.norm(poly[p] - uv[p, 1], axis=1) - r[p, 1])
        assert np.all(np.minimum(d0, d1) < 1e-9)
    # the tangent points of a capsule are at the extreme extents of the discs
    assert poly[0, :, 1].min() == pytest.approx(min(10 - 5, 14 - 3), abs=0.5)


def test_batched_rendering_matches_reference_renderer():
    cam = camera()
    rng = np.random.default_rng(0)
    seg = rng.normal(size=(8, 2, 3)) * 0.3 + [0, 0, 1.0]
    radii = np.tile([0.07, 0.05], (8, 1))
    ref = render_labels(seg, radii, cam)
    KR, Kt, _ = stack_projections([cam, cam])
    uv, r, d = project_parts_many(np.stack([seg, seg]), radii, KR, Kt, np.array([300.0, 300.0]))
    outl = capsule_outlines(uv, r, n_arc=8)
    maps = list(render_labels_many(outl, d, (240, 320)))
    lab, (u0, v0) = maps[0]
    full = np.zeros_like(ref)
    full[v0:v0 + lab.shape[0], u0:u0 + lab.shape[1]] = lab
    inter = ((full > 0) & (ref > 0)).sum()
    union = ((full > 0) | (ref > 0)).sum()
    assert inter / union > 0.95
    assert (full == ref)[ref > 0].mean() > 0.9            # the same part wins where they overlap
    lab2, off2 = render_labels_roi(outl[1], d[1], (240, 320))
    np.testing.assert_array_equal(lab2, maps[1][0])
    assert off2 == maps[1][1]


def test_nothing_visible_gives_empty_map():
    cam = camera()
    seg = np.array([[[0, -20.0, 1], [0, -20.0, 1.5]]])     # behind the camera
    KR, Kt, _ = stack_projections([cam])
    uv, r, d = project_parts_many(seg[None], np.array([[0.1, 0.1]]), KR, Kt, np.array([300.0]))
    lab, off = next(render_labels_many(capsule_outlines(uv, r), d, (240, 320)))
    assert lab.size == 0
