"""Packed (many frames / population) part rendering and the one-gather likelihood."""
import numpy as np
import pytest

from keypose_flow.camera import Camera, intrinsics, look_at
from keypose_flow.refine.cameras import stack_projections
from keypose_flow.refine.likelihood import PixelLikelihood
from keypose_flow.render.parts import (capsule_outlines, project_parts_many, project_parts_population,
                                       render_labels_many, render_labels_packed)


def camera(eye):
    K = intrinsics(300.0, 320, 240)
    R, t = look_at(eye, [0.0, 0.0, 0.9])
    return Camera(K, R, t, 320, 240)


def window(n=6, seed=0, P=9):
    """Random bodies seen by n cameras; some frames cut by the image border, one behind the camera."""
    rng = np.random.default_rng(seed)
    cams = [camera([1.0 + 0.3 * t, -6.0 + 0.4 * t, 1.5]) for t in range(n)]
    seg = rng.normal(size=(n, P, 2, 3)) * 0.3 + [0, 0, 1.0]
    seg[1] += [1.6, 0.0, 0.0]                  # partly out of the image
    seg[2] += [0.0, 0.0, 1.3]                  # cut by the top border
    seg[3, :2] = [[0, -30.0, 1], [0, -30.0, 1.5]]   # two parts behind the camera
    radii = rng.uniform(0.03, 0.09, size=(P, 2))
    KR, Kt, _ = stack_projections(cams)
    focal = np.full(n, 300.0)
    return seg, radii, KR, Kt, focal


def test_convex_packing_is_identical_to_per_frame_buffers():
    seg, radii, KR, Kt, focal = window()
    uv, r, d = project_parts_many(seg, radii, KR, Kt, focal)
    outl = capsule_outlines(uv, r, 5)
    maps = list(render_labels_many(outl, d, (240, 320)))
    packed = render_labels_packed(outl, d, (240, 320))
    assert packed.n_items == len(maps)
    for t, (lab, off) in enumerate(maps):
        lab2, off2 = packed.labels(t)
        np.testing.assert_array_equal(lab2, lab)
        assert off2 == off
    np.testing.assert_array_equal(packed.areas(), [(m > 0).sum() for m, _ in maps])


def test_packing_keeps_the_painters_order():
    # two overlapping parts; the nearer must win whatever its index
    cam = camera([0.0, -6.0, 0.9])
    KR, Kt, _ = stack_projections([cam, cam])
    near = [[-0.3, -1.0, 0.9], [0.3, -1.0, 0.9]]
    far = [[0.0, 1.0, 0.6], [0.0, 1.0, 1.2]]
    seg = np.array([[near, far], [far, near]], float)           # (2 frames, 2 parts, 2, 3)
    radii = np.full((2, 2), 0.1)
    uv, r, d = project_parts_many(seg, radii, KR, Kt, np.array([300.0, 300.0]))
    packed = render_labels_packed(capsule_outlines(uv, r, 5), d, (240, 320))
    for t, near_label in ((0, 1), (1, 2)):
        lab, (u0, v0) = packed.labels(t)
        col = np.round(uv[t, 2 - near_label].mean(axis=0)).astype(int)[0]   # the far part's column
        row = np.round(uv[t, near_label - 1].mean(axis=0)).astype(int)[1]   # the near part's row
        assert lab[row - v0, col - u0] == near_label                       # where they cross
        assert set(np.unique(lab)) == {0, 1, 2}


def test_population_projection_matches_per_member():
    seg, radii, KR, Kt, focal = window()
    pop = np.stack([seg, seg + [0.1, 0.0, 0.0], seg * 1.01])
    uv, r, d = project_parts_population(pop, radii, KR, Kt, focal)
    for i in range(3):
        u1, r1, d1 = project_parts_many(pop[i], radii, KR, Kt, focal)
        np.testing.assert_allclose(uv[i], u1, equal_nan=True)
        np.testing.assert_allclose(r[i], r1)
        np.testing.assert_allclose(d[i], d1)


def test_one_gather_equals_per_frame_gains():
    n = 6
    seg, radii, KR, Kt, focal = window(n)
    rng = np.random.default_rng(1)
    frames = rng.integers(0, 256, size=(n, 240, 320, 3), dtype=np.uint8)
    bg = rng.integers(0, 256, size=(n, 240, 320, 3), dtype=np.uint8)
    hist = rng.random((9, 8, 8, 8))
    hist /= hist.sum(axis=(1, 2, 3), keepdims=True)
    L = PixelLikelihood(frames, hist, "hsv", backgrounds=bg, stride=2)
    S = np.diag([0.5, 0.5, 1.0])
    uv, r, d = project_parts_many(seg, radii, S @ KR, Kt @ S.T, focal / 2)
    outl = capsule_outlines(uv, r, 5)
    ref = np.array([L.gain(t, lab, off) if lab.size else 0.0
                    for t, (lab, off) in enumerate(render_labels_many(outl, d, L.shape))])
    # a population of two copies of the window, frames listed per item
    outl2 = np.concatenate([outl, outl])
    d2 = np.concatenate([d, d])
    if True:
        packed = render_labels_packed(outl2, d2, L.shape)
        g = L.gains(packed, np.tile(np.arange(n), 2))
        np.testing.assert_allclose(g, np.concatenate([ref, ref]), rtol=1e-9, atol=1e-9)
    with pytest.raises(ValueError, match="one entry per item"):
        L.gains(packed, np.arange(n))
    with pytest.raises(ValueError, match="outlines"):
        render_labels_packed(outl[0], d, L.shape)


@pytest.mark.parametrize("ranks", [False, True])
def test_packing_of_visible_bodies_is_identical_to_per_frame_buffers(ranks):
    # every part in front of the camera (the common case, rendered without the non-finite handling),
    # labels and depth ranks; frames cut by the image border included
    seg, radii, KR, Kt, focal = window(n=8, seed=2)
    seg[3] = seg[4] + [0.2, 0.0, 0.0]                      # no part behind the camera
    uv, r, d = project_parts_many(seg, radii, KR, Kt, focal)
    outl = capsule_outlines(uv, r, 5)
    assert np.isfinite(outl).all()
    maps = list(render_labels_many(outl, d, (240, 320)))
    packed = render_labels_packed(outl, d, (240, 320), ranks=ranks, gap=int(ranks))
    for t, (lab, off) in enumerate(maps):
        lab2, off2 = packed.labels(t)
        np.testing.assert_array_equal(lab2, lab)
        assert off2 == off
    np.testing.assert_array_equal(packed.areas(), [(m > 0).sum() for m, _ in maps])
