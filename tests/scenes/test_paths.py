"""Ground paths, resampling and gait looping."""
import numpy as np
import pytest

from keypose_flow.mocap.rotations import rot_z
from keypose_flow.scenes.paths import (bend_to_path, find_loop, loop_motion, make_path,
                                       resample_motion)


def test_circle_path_has_its_radius_and_closes():
    R = 4.0
    p = make_path("circle", 2 * np.pi * R, radius=R, start=(-R, 0.0), heading=-np.pi / 2)
    xy = p.point(np.linspace(0, p.length - 0.02, 200))
    np.testing.assert_allclose(np.linalg.norm(xy, axis=1), R, atol=1e-3)
    np.testing.assert_allclose(p.point([2 * np.pi * R])[0], [-R, 0.0], atol=2e-3)
    # heading turns by 2 pi
    assert abs(p.heading([p.length])[0] - p.heading([0.0])[0] - 2 * np.pi) < 1e-2


def test_straight_and_s_curve():
    s = make_path("straight", 10.0, heading=np.pi / 2)
    np.testing.assert_allclose(s.point([10.0])[0], [0, 10.0], atol=1e-6)
    c = make_path("s_curve", 24.0, amplitude=1.5, wavelength=12.0)
    xy = c.point(np.linspace(0, 24, 400))
    lateral = xy[:, 1]
    assert 2.0 < lateral.max() - lateral.min() < 4.0       # swings about 2 * amplitude
    assert abs(lateral[-1]) < 0.2                          # back on the line after two wavelengths


def test_unknown_path_is_refused():
    with pytest.raises(ValueError, match="circle"):
        make_path("zigzag", 5.0)


def test_resample_counts_and_endpoints():
    T, B = 121, 4
    rng = np.random.default_rng(0)
    rp = np.cumsum(rng.normal(size=(T, 3)) * 0.01, axis=0)
    rot = np.cumsum(rng.normal(size=(T, B, 3)) * 0.01, axis=0)
    rp2, rot2 = resample_motion(rp, rot, 120.0, 25.0)
    assert len(rp2) == 26
    np.testing.assert_allclose(rp2[0], rp[0])
    np.testing.assert_allclose(rp2[-1], rp[120])
    np.testing.assert_allclose(rot2[5], rot[24], atol=1e-9)


def _synthetic_walk(T=120, fps=25.0, period=28.0, speed=1.2):
    """A 'walk' of 3 joints: root moving along x with a bob; two feet swinging."""
    t = np.arange(T)
    ph = 2 * np.pi * t / period
    root = np.stack([speed * t / fps, 0.02 * np.sin(2 * ph), 0.9 + 0.02 * np.cos(2 * ph)], axis=1)
    lf = root + np.stack([0.3 * np.sin(ph), 0.1 + 0 * ph, -0.8 + 0 * ph], axis=1)
    rf = root + np.stack([-0.3 * np.sin(ph), -0.1 + 0 * ph, -0.8 + 0 * ph], axis=1)
    J = np.stack([root, lf, rf], axis=1)
    return J, np.broadcast_to(np.eye(3), (T, 3, 3)).copy(), np.zeros(T)


def test_loop_finds_whole_cycles_and_continues_smoothly():
    J, Rr, head = _synthetic_walk()
    a, b, cost = find_loop(J, head, 20, 3)
    assert (b - a) % 28 in (0, 1, 27)
    lm = loop_motion(J, Rr, head, 400, (a, b), 3)
    step = np.linalg.norm(np.diff(lm.joints, axis=0), axis=2).max()
    normal = np.linalg.norm(np.diff(J, axis=0), axis=2).max()
    assert step < 1.2 * normal
    # the root keeps moving forward at the trial's speed
    v = np.diff(lm.joints[:, 0, 0]).mean() * 25.0
    assert abs(v - 1.2) < 0.05


def test_bend_follows_the_circle():
    J, Rr, head = _synthetic_walk(T=200)
    R = 5.0
    path = make_path("circle", 40.0, radius=R, start=(-R, 0.0), heading=-np.pi / 2)
    Jb, Rb, s = bend_to_path(J, Rr, path, 28.0)
    r = np.linalg.norm(Jb[:, 0, :2], axis=1)
    assert np.abs(r - R).max() < 0.06          # the sway (2 cm) and smoothing only
    # the body turns with the path: its left foot stays on the inside of the circle
    assert (np.linalg.norm(Jb[:, 1, :2], axis=1) < np.linalg.norm(Jb[:, 2, :2], axis=1)).mean() > 0.9
    np.testing.assert_allclose(np.linalg.det(Rb), 1.0)
