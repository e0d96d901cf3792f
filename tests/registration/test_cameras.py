"""The refiner's per-frame cameras from ground homographies (keypose_flow.refine.cameras)."""
import numpy as np
import pytest

from keypose_flow.camera import Camera, intrinsics, look_at
from keypose_flow.refine.cameras import camera_from_ground_homography, cameras_from_registration


def _camera(eye, target):
    K = intrinsics(300.0, 320, 240)
    R, t = look_at(eye, target)
    return Camera(K, R, t, 320, 240)


@pytest.mark.parametrize("scale", [1.0, -2.5, 1e-3])
def test_ground_origin_behind_the_camera_keeps_the_camera_above_the_ground(scale):
    """A camera that followed the walker away from the ground origin: the origin is behind it (its depth is
    negative), which the former rule (origin in front) read as a camera mirrored below the ground, every
    body point behind it (stress scene w35: no image term in the refiner)."""
    cam = _camera([12.0, -5.0, 2.3], [18.0, -4.0, 0.9])     # looks away from the world origin
    assert (cam.R @ np.zeros(3) + cam.t)[2] < 0               # the origin is behind the camera
    rec = camera_from_ground_homography(cam.K, cam.ground_homography() * scale, 320, 240)
    np.testing.assert_allclose(rec.R, cam.R, atol=1e-9)
    np.testing.assert_allclose(rec.t, cam.t, atol=1e-9)
    walker = np.array([[18.0, -4.0, 0.9]])
    uv, z = rec.project(walker)
    assert z[0] > 0
    np.testing.assert_allclose(uv, cam.project(walker)[0], atol=1e-6)


def test_cameras_from_registration_per_frame_with_the_origin_in_front_and_behind():
    cams = [_camera([1.0, -6.0, 1.5], [0.0, 0.0, 0.9]), _camera([12.0, -5.0, 2.3], [18.0, -4.0, 0.9])]
    H = np.stack([c.ground_homography() for c in cams])
    rec = cameras_from_registration(cams[0].K, H, 320, 240)
    for c, r in zip(cams, rec):
        np.testing.assert_allclose(r.R, c.R, atol=1e-9)
        np.testing.assert_allclose(r.t, c.t, atol=1e-9)
        assert (-r.R.T @ r.t)[2] > 0
