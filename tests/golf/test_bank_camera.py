"""keypose_flow.detect.bank_camera: the scene's camera decides the template bank."""
import numpy as np
import pytest

from keypose_flow.camera import apply_homography, ground_homography, intrinsics, look_at
from keypose_flow.detect.bank_camera import (bank_geometry, camera_bank_config, camera_from_homography,
                                             ground_mask, person_foot_pixel)
from keypose_flow.detect.templates import BankConfig


def _camera(height=2.0, distance=5.0, f=400.0, W=320, H=240):
    eye = np.array([0.0, -distance, height])
    R, t = look_at(eye, np.array([0.0, 0.0, 0.9]))
    K = intrinsics(f, W, H)
    return K, R, t, ground_homography(K, R, t)


def test_camera_from_homography_recovers_the_pose():
    K, R, t, Hg = _camera()
    R2, t2 = camera_from_homography(K, Hg * 3.7)               # any scale of H
    np.testing.assert_allclose(R2, R, atol=1e-9)
    np.testing.assert_allclose(t2, t, atol=1e-9)
    with pytest.raises(ValueError, match="singular"):
        camera_from_homography(K, np.zeros((3, 3)))


@pytest.mark.parametrize("height,distance", [(0.6, 7.0), (2.0, 5.0), (4.5, 8.0)])
def test_bank_geometry_is_the_camera_seen_from_the_golfer(height, distance):
    K, R, t, Hg = _camera(height, distance)
    foot = apply_homography(Hg, np.array([[[0.0, 0.0]]]))[0, 0]        # the golfer stands at the origin
    g = bank_geometry(K, Hg, 320, 240, foot)
    assert g.distance == pytest.approx(distance, abs=1e-6) and g.camera_height == pytest.approx(height, abs=1e-6)
    assert g.elevation_deg == pytest.approx(np.degrees(np.arctan2(height - 0.875, distance)), abs=1e-6)
    assert g.feet_elevation_deg == pytest.approx(np.degrees(np.arctan2(height, distance)), abs=1e-6)
    # a body of 1.75 m (window height) at that depth spans f * 1.75 / Z pixels; the scales cover 0.88-1.15 of it
    Z = float((R @ np.array([0.0, 0.0, 0.875]) + t)[2])
    assert g.height_px[0] == pytest.approx(400 * 1.75 / Z * 0.88) and g.height_px[1] == pytest.approx(400 * 1.75 / Z * 1.15)
    cfg = camera_bank_config(BankConfig(scale_step=1.05), g)
    assert cfg.elevation_min_deg == pytest.approx(g.elevation_deg - 2) and cfg.camera_distance == pytest.approx(distance)
    sizes = cfg.base_height * cfg.scale_step ** np.arange(cfg.n_scales)
    assert sizes[0] <= g.height_px[0] + 0.5 and sizes[-1] >= g.height_px[1]
    assert sizes[-2] < g.height_px[1]                                   # no scale more than needed


def test_person_foot_pixel_and_ground_mask():
    K, R, t, Hg = _camera(2.0, 5.0)
    below = ground_mask(Hg, 320, 240)
    horizon_v = 120 - 400 * np.tan(np.arctan2(2.0 - 0.9, 5.0))          # the camera looks down at 0.9 m
    assert not below[: int(horizon_v)].any() and below[int(horizon_v) + 12:].all()
    rng = np.random.default_rng(0)
    frames = np.repeat(rng.integers(80, 120, (1, 240, 320, 3)).astype(np.uint8), 30, 0)
    for k in range(30):                                   # a 'person' swaying over v 100..190, u 150..170
        x = 150 + int(10 * np.sin(k / 3))
        frames[k, 100:190, x:x + 20] = 250
    frames[:, 10:40, 10:60] = rng.integers(0, 255, (30, 30, 50, 3))      # flickering sky above the horizon
    u, v = person_foot_pixel(frames, ground=below)
    assert 150 <= u <= 180 and 185 <= v <= 190
    assert person_foot_pixel(frames[:1]) is None


def test_person_foot_pixel_skips_a_wide_band_of_drifting_light():
    """Stress scene g05: the light drifting on the far ground just under the horizon moved as one band
    (301 × 21 px, more pixels than the golfer's 57 × 88) and put the golfer 46 m away; the band is
    not a body (much wider than tall), the golfer is."""
    K, R, t, Hg = _camera(2.0, 5.0)
    below = ground_mask(Hg, 320, 240)
    rng = np.random.default_rng(1)
    frames = np.repeat(rng.integers(80, 120, (1, 240, 320, 3)).astype(np.uint8), 30, 0)
    for k in range(30):
        x = 150 + int(10 * np.sin(k / 3))
        frames[k, 150:200, x:x + 12] = 250                                 # the person: 32 x 50 px swept
        frames[k, 110:135, 0:320] = np.uint8(60 if k % 2 else 160)         # the band: 320 x 25 px flicker
    u, v = person_foot_pixel(frames, ground=below)
    assert 145 <= u <= 175 and 195 <= v <= 200
    # the band alone (nothing upright moves) is still returned, as the last resort
    band = frames.copy()
    band[:, 150:200] = frames[0, 100:101, 0:1]
    u, v = person_foot_pixel(band, ground=below)
    assert 110 <= v <= 135
