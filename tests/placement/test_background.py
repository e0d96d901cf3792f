"""A walker coming towards a static camera stays on the same pixels for seconds: the background model's
median holds her, and the ground contact measured against it is pixels above her feet. The person-free
background rebuilt from frames where she stands elsewhere gives the depth back."""
import numpy as np
import pytest

from keypose_flow.body import standard_body
from keypose_flow.camera import Camera, intrinsics, look_at
from keypose_flow.motion_model import load_shipped
from keypose_flow.placement import PlacementSettings, lowest_point, place_poses
from keypose_flow.placement.background import CleanBackgroundSettings, person_free_background, person_regions
from keypose_flow.refine.background import homography_mosaic
from keypose_flow.refine.labels import person_masks
from keypose_flow.refine.poses import scale_about_ground
from keypose_flow.render.parts import render_silhouette

from .test_contact import crown_body


def toward_scene(s_true=1.05, n=44, w=320, h=240, seed=1):
    """A walker from 11 m to ~8.7 m straight at a static camera 2.6 m high; the background model is the
    median of each frame's neighbours (as the builders'), which holds her legs and head."""
    rng = np.random.default_rng(seed)
    model = load_shipped("walking")
    t = np.arange(n)
    phase = np.mod(0.1 + t / 27.0, 1.0)
    alpha = np.tile(model.train_coeffs[2], (n, 1))
    heading = np.full(n, -np.pi / 2)                             # walking along -y, at the camera
    xy = np.stack([np.full(n, 0.1), 11.0 - 1.3 / 25 * t], -1)
    K = intrinsics(640.0, w, h)
    R, tt = look_at(np.array([0.0, 0.0, 2.6]), np.array([0.0, 9.0, 0.8]))
    cams = [Camera(K, R, tt, w, h)] * n
    J1 = model.joints(phase, alpha, xy, heading)
    J = scale_about_ground(J1, xy, s_true)
    body = crown_body(s_true)
    J = J - lowest_point(body, J)[:, None, None] * np.array([0.0, 0.0, 1.0])   # her feet on the ground
    bg = rng.integers(60, 200, (h, w, 3)).astype(np.uint8)
    bg = np.repeat(np.repeat(bg[::8, ::8], 8, 0), 8, 1)[:h, :w]
    frames = np.repeat(bg[None], n, 0).copy()
    for k in range(n):
        m = render_silhouette(body.segments(J[k]), body.radii, cams[k], shape=(h, w))
        frames[k][m] = (30, 140, 220)
    # a background model that holds her: the builders' per-frame median of neighbours (here within 3
    # frames, every frame: she stays on those pixels, as a front/back walker does on the stress scenes
    # within the builder's ±18 frames)
    medians = homography_mosaic(frames, np.repeat(np.eye(3)[None], n, 0), k=3, step=1, gain=False)
    return model, phase, alpha, xy, heading, cams, frames, medians, bg, J1


@pytest.fixture(scope="module")
def toward():
    return toward_scene()


@pytest.fixture(scope="module")
def toward_standard():
    return toward_scene(s_true=1.0)


def _ground_h(cams):
    return np.stack([c.ground_homography() for c in cams])


def test_the_rebuilt_background_is_the_true_one_where_she_stood_elsewhere(toward):
    model, phase, alpha, xy, heading, cams, frames, medians, bg, J1 = toward
    n, H, W = frames.shape[:3]
    masks = person_masks(J1, np.ones(n, bool), standard_body(1.0), cams, (H, W))
    out, trusted = person_free_background(frames, medians, _ground_h(cams), masks)
    t = n - 10
    x0, y0, x1, y1 = person_regions(masks, CleanBackgroundSettings().clean_pad)[t]
    polluted = np.abs(medians[t].astype(int) - bg).max(axis=2) > 20
    assert polluted[y0:y1, x0:x1].mean() > 0.05          # the median holds her (the premise)
    region = np.zeros((H, W), bool)
    region[y0:y1, x0:x1] = True
    ok = trusted[t] & region
    err = np.abs(out[t].astype(int) - bg).max(axis=2)
    assert ok.sum() > 0.5 * region.sum()
    assert np.median(err[ok]) <= 2 and (err[ok] > 20).mean() < 0.02
    # where no frame shows that ground free of her, the pixels say so: not trusted
    assert (~trusted[t] & region).any() or polluted[~trusted[t]].sum() == 0
    # outside the regions nothing changes
    assert np.array_equal(out[t][~region], medians[t][~region]) and trusted[t][~region].all()


def test_depth_of_a_walker_coming_towards_the_camera(toward):
    """Today's measurement against the median background puts her tens of centimetres too far; against
    the person-free background it is within a few centimetres."""
    model, phase, alpha, xy, heading, cams, frames, medians, bg, J1 = toward
    n, H, W = frames.shape[:3]
    e = np.array([0.0, 1.0])
    near = xy - 0.25 * e                                   # the detections put her 25 cm too near
    J_near = model.joints(phase, alpha, near, heading)
    valid = np.ones(n, bool)
    masks = person_masks(J_near, valid, standard_body(1.0), cams, (H, W))
    clean, trusted = person_free_background(frames, medians, _ground_h(cams), masks)
    res = place_poses(J_near, near, valid, cams, frames, clean, standard_body, True, trusted=trusted)
    old = place_poses(J_near, near, valid, cams, frames, medians, standard_body, True)
    placed = np.isfinite(res.sigma)
    assert res.success and placed.sum() >= n // 3
    err = np.abs((res.root_xy - xy) @ e)[placed]
    assert np.median(err) < 0.06, np.median(err)
    old_err = np.abs((old.root_xy - xy) @ e)
    assert np.median(old_err) > 2 * np.median(err)          # the median background's contact: far off
    assert res.details["scale_source"] in ("top", "outline", "prior")


def test_without_person_free_tops_the_scale_is_the_outlines_or_the_priors(toward_standard):
    """No trusted pixel around the head: the scale comes from the tops measured as before ("outline"),
    or with no top at all from the prior, while the bottoms still give the depth."""
    model, phase, alpha, xy, heading, cams, frames, medians, bg, J1 = toward_standard
    n, H, W = frames.shape[:3]
    valid = np.ones(n, bool)
    trusted = np.ones((n, H, W), bool)
    trusted[:, :H // 2] = False                            # the upper half never person-free
    res = place_poses(J1, xy, valid, cams, frames, np.repeat(bg[None], n, 0), standard_body, True,
                      trusted=trusted)
    assert res.success and res.details["scale_source"] == "outline"
    assert res.body_scale == pytest.approx(1.0, abs=0.03)
    assert np.median(np.abs(res.shift[np.isfinite(res.sigma)])) < 0.05
    # no top can be found at all (the head outside the frames' person): the prior's scale
    frames2 = frames.copy()
    frames2[:, :H // 2] = bg[:H // 2]
    res2 = place_poses(J1, xy, valid, cams, frames2, np.repeat(bg[None], n, 0), standard_body, True,
                       trusted=trusted)
    assert res2.success and res2.details["scale_source"] == "prior" and res2.body_scale == 1.0
    assert np.median(np.abs(res2.shift[np.isfinite(res2.sigma)])) < 0.05
    with pytest.raises(ValueError, match="masks"):
        person_free_background(frames, medians, _ground_h(cams), np.zeros((n, 4, 4), bool))


def test_settings_are_placement_settings():
    s = PlacementSettings()
    assert s.clean_background and s.clean_samples >= s.clean_min_samples


def _reference_free_background(frames, backgrounds, H_ground, masks, settings=CleanBackgroundSettings()):
    """The rebuild as 21ae2d4/88b8206 wrote it: every candidate warped, then each pixel's first
    clean_samples free samples gathered (the chunked, early-stopping rebuild must equal it)."""
    import cv2
    from keypose_flow.refine.background import masked_median
    T, H, W = frames.shape[:3]
    out = np.array(backgrounds, np.uint8, copy=True)
    trusted = np.ones((T, H, W), bool)
    Hg = np.asarray(H_ground, float)
    Hinv = np.linalg.inv(Hg)
    boxes = person_regions(masks, settings.clean_pad)
    stride = max(1, int(np.ceil(T / settings.clean_candidates)))
    pool = np.arange(0, T, stride)
    m8 = masks.view(np.uint8)
    for t in np.flatnonzero(boxes[:, 0] >= 0):
        x0, y0, x1, y1 = boxes[t]
        w, h = x1 - x0, y1 - y0
        cand = pool[pool != t]
        cand = cand[np.argsort(np.abs(cand - t), kind="stable")]
        S = np.array([[1.0, 0, -x0], [0, 1.0, -y0], [0, 0, 1]])
        stack = np.stack([cv2.warpPerspective(frames[j], S @ Hg[t] @ Hinv[j], (w, h), flags=cv2.INTER_LINEAR,
                                              borderMode=cv2.BORDER_CONSTANT) for j in cand])
        free = np.stack([cv2.warpPerspective(m8[j], S @ Hg[t] @ Hinv[j], (w, h), flags=cv2.INTER_NEAREST,
                                             borderMode=cv2.BORDER_CONSTANT, borderValue=1) == 0 for j in cand])
        rank = np.cumsum(free, axis=0)
        k = settings.clean_samples
        first = np.stack([(rank < r).sum(axis=0) for r in range(1, k + 1)])
        have = first < len(cand)
        short = np.take_along_axis(stack, np.minimum(first, len(cand) - 1)[..., None], axis=0)
        med, count = masked_median(short, have)
        good = count >= settings.clean_min_samples
        trusted[t, y0:y1, x0:x1] = good
        if not good.any():
            continue
        own = ~masks[t, y0:y1, x0:x1]
        both = good & own
        region = out[t, y0:y1, x0:x1].astype(np.float32)
        new = np.where(good[..., None], med, region)
        if both.sum() >= 20:
            f = frames[t, y0:y1, x0:x1].astype(np.float32)
            gain = np.median((f[both] + 1.0) / (new[both] + 1.0), axis=0)
            new = np.where(good[..., None], new * np.clip(gain, 0.8, 1.25), new)
        rebuilt = np.clip(np.rint(new), 0, 255)
        keep = np.abs(rebuilt - region).max(axis=2) <= settings.clean_keep
        out[t, y0:y1, x0:x1] = np.where(keep[..., None], region, rebuilt).astype(np.uint8)
    return out, trusted


@pytest.mark.parametrize("pan", [0.0, 0.004])
def test_the_early_stopping_rebuild_equals_warping_every_candidate(toward, pan):
    """Warping candidates only until every pixel has its samples changes nothing (static camera, and one
    panning: the ground homographies differ per frame, so the border is not free)."""
    model, phase, alpha, xy, heading, cams, frames, medians, bg, J1 = toward
    n, H, W = frames.shape[:3]
    Hg = _ground_h(cams)
    if pan:
        shift = np.stack([np.array([[1.0, 0, 60 * pan * k], [0, 1.0, 0], [0, 0, 1]]) for k in range(n)])
        Hg = shift @ Hg
    masks = person_masks(J1, np.ones(n, bool), standard_body(1.0), cams, (H, W))
    settings = CleanBackgroundSettings(clean_candidates=24)
    out, trusted = person_free_background(frames, medians, Hg, masks, settings=settings)
    ref_out, ref_trusted = _reference_free_background(frames, medians, Hg, masks, settings)
    assert np.array_equal(trusted, ref_trusted)
    assert np.array_equal(out, ref_out)
