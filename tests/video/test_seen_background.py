"""keypose_flow.refine.seen: where the synthesised background behind the person was ever seen, so that
image support judges a pose only there (no false ``weak_image_support`` on a good fit when a camera
follows her or she walks along the line of sight)."""
from __future__ import annotations

import numpy as np
import pytest

from keypose_flow.camera import Camera, intrinsics, look_at
from keypose_flow.refine.seen import background_seen, is_static

W, H = 80, 60


def _camera(x: float, y: float = 0.0) -> Camera:
    R, t = look_at(np.array([x, -8.0 + y, 2.0]), np.array([x, y, 1.0]))
    return Camera(intrinsics(80.0, W, H), R, t, W, H)


def _box(T: int, u0: np.ndarray) -> np.ndarray:
    occ = np.zeros((T, H, W), bool)
    for t in range(T):
        occ[t, 20:50, int(u0[t]):int(u0[t]) + 8] = True
    return occ


def test_static_camera_median_over_the_clip():
    T = 40
    cams = [_camera(0.0)] * T
    assert is_static(cams)
    still = background_seen(_box(T, np.full(T, 30)), cams)      # she stands: her background is never seen
    assert not still[5, 30:45, 32].any()
    walk = background_seen(_box(T, np.linspace(0, 70, T)), cams)  # she crosses the image: it is seen
    assert walk[:, 20:50].all()


def test_moving_camera_that_follows_her():
    """A camera following her as she walks away keeps her at one place in the image, and the ground
    behind her stays behind her: not seen. A camera travelling sideways past her (she at one place in
    the image too) uncovers the ground behind her by parallax: seen."""
    T = 60
    away = [_camera(0.0, 0.1 * t) for t in range(T)]
    assert not is_static(away)
    follow = background_seen(_box(T, np.full(T, 36)), away)
    assert not follow[30, 30:45, 39:41].any()
    side = background_seen(_box(T, np.full(T, 36)), [_camera(0.1 * t) for t in range(T)])
    assert side[30, 35:50, 39:41].all()


def test_only_the_requested_frames_and_misuse():
    T = 20
    cams = [_camera(0.1 * t) for t in range(T)]
    out = background_seen(_box(T, np.full(T, 36)), cams, frames=[3, 4])
    assert out.shape == (2, H, W)
    with pytest.raises(ValueError, match="cameras"):
        background_seen(_box(T, np.full(T, 36)), cams[:5])
    with pytest.raises(ValueError, match="occupied"):
        background_seen(np.zeros((T, H)), cams)
