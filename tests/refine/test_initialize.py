import numpy as np
import pytest

from keypose_flow.refine.initialize import InitSettings, interpolate_track, phase_advances, wrap_angle

NATURAL = InitSettings(root_path="natural", extrapolate_cycles=0.0)


def _path(root_path):
    return InitSettings(root_path=root_path, extrapolate_cycles=0.0)
from keypose_flow.refine.parametrisation import GolfParametrisation, WalkingParametrisation
from keypose_flow.refine.windows import track_windows


def walking_track():
    frames = np.array([5, 33, 61, 145, 173])          # 28 frames per cycle; one gap of 3 cycles
    xy = np.stack([frames * 0.05, np.zeros(5)], -1)
    head = np.array([0.1, 0.0, -0.1, 0.05, 0.0])
    alpha = np.array([[1.0, 0], [3.0, 0], [1.0, 2], [1.0, 2], [1.0, 2]])
    key = np.zeros(5, int)
    return frames, xy, head, alpha, key


def test_phase_advances_concatenate_cycles():
    adv = phase_advances(np.array([0, 28, 56, 140]), np.zeros(4))
    np.testing.assert_allclose(adv, [1, 1, 3])
    adv = phase_advances(np.array([0, 14, 28]), np.array([0.0, 0.5, 0.0]))
    np.testing.assert_allclose(adv, [0.5, 0.5])
    # never more than 1 + max_extra_cycles
    assert phase_advances(np.array([0, 28, 56, 560]), np.zeros(4), 2)[-1] == 3


def test_walking_interpolation():
    frames, xy, head, alpha, key = walking_track()
    init = interpolate_track(frames, xy, head, alpha, key, np.array([0.25]), 200, settings=NATURAL)
    np.testing.assert_allclose(init.phase[frames], 0.25, atol=1e-9)
    np.testing.assert_allclose(init.root_xy[frames], xy, atol=1e-9)
    np.testing.assert_allclose(init.heading[frames], head, atol=1e-9)
    np.testing.assert_allclose(init.alpha[10], [2.0, 0.0])            # average of the pair
    # regular phase: constant increments inside a pair, three cycles over the long gap
    d = np.diff(np.unwrap(2 * np.pi * init.phase[61:146]) / (2 * np.pi))
    np.testing.assert_allclose(d, 3.0 / 84, atol=1e-9)
    assert init.valid.sum() == 173 - 5 + 1 and not init.valid[4] and not init.valid[174]
    assert init.window[6] == 0 and init.window[33] == 1 and init.window[0] == -1


def test_golf_root_fixed_turns_about_z():
    frames = np.array([10, 40, 70])
    xy = np.array([[1.0, 2.0], [1.1, 2.1], [0.9, 1.9]])
    head = np.array([0.2, 0.3, 0.4])
    alpha = np.array([[0.0], [1.0], [2.0]])
    key = np.array([0, 1, 2])
    init = interpolate_track(frames, xy, head, alpha, key, np.array([0.0, 0.5, 1.0]), 90, periodic=False)
    np.testing.assert_allclose(init.root_xy, np.tile([1.0, 2.0], (90, 1)))
    np.testing.assert_allclose(init.phase[[10, 25, 40, 70]], [0, 0.25, 0.5, 1.0])
    np.testing.assert_allclose(init.heading[55], 0.35)
    np.testing.assert_allclose(init.alpha[50], [1.0])                 # one α per swing
    assert track_windows(frames, np.array([0.0, 0.5, 1.0]), periodic=False) == [(10, 70)]


def test_interpolation_misuse():
    with pytest.raises(ValueError, match="no retained detection"):
        interpolate_track(np.zeros(0, int), np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2)),
                          np.zeros(0, int), np.array([0.0]), 10)
    with pytest.raises(ValueError, match="share a frame"):
        interpolate_track(np.array([3, 3]), np.zeros((2, 2)), np.zeros(2), np.zeros((2, 2)),
                          np.zeros(2, int), np.array([0.0]), 10)


def test_walking_parametrisation_roundtrip_and_facing():
    n = 29
    t = np.arange(n)
    xy = np.stack([0.05 * t, 0.0 * t], -1)               # straight along +x
    head = np.full(n, 0.0)
    phase = np.mod(0.9 + t / 28.0, 1.0)
    par = WalkingParametrisation(phase, np.ones((n, 2)), xy, head)
    mo = par.decode(par.x0)
    np.testing.assert_allclose(mo.root_xy, xy, atol=1e-9)
    np.testing.assert_allclose(np.unwrap(2 * np.pi * mo.phase), np.unwrap(2 * np.pi * phase), atol=1e-9)
    np.testing.assert_allclose(mo.facing_error, 0.0, atol=1e-9)
    x = par.x0.copy()
    x[3 + 2] = x[6 + 2] = 0.3                            # face 0.3 rad off the path
    np.testing.assert_allclose(par.decode(x).facing_error, 0.3, atol=1e-9)
    assert par.size == len(par.x0) == 9 and len(par.names()) == 9
    g = GolfParametrisation(phase, np.ones((n, 2)), xy, head)
    x = g.x0.copy()
    x[g.m] = 0.2
    x[g.m + 1:] = [0.05, -0.02]
    mo = g.decode(x)
    np.testing.assert_allclose(mo.heading, 0.2)
    np.testing.assert_allclose(mo.root_xy, xy + [0.05, -0.02])
    np.testing.assert_allclose(mo.phase, phase)
    assert g.size == 5 and GolfParametrisation(phase, np.ones((n, 2)), xy, head, shift=False).size == 3
    sig = g.state_sigma()
    assert np.isinf(sig[:2]).all() and np.isfinite(sig[2:]).all()
    assert wrap_angle(np.array([3 * np.pi]))[0] == pytest.approx(np.pi)


def test_phase_advances_cycles_hint():
    from keypose_flow.refine.initialize import phase_advances, stride_cycles
    f = np.array([0, 60, 120, 150])
    ph = np.zeros(4)
    np.testing.assert_allclose(phase_advances(f, ph), [1, 1, 1])   # the 60-frame median taken for one cycle
    hint = stride_cycles(f, np.stack([f * 0.05, 0 * f], 1), np.full(3, 1.5))
    np.testing.assert_allclose(hint, [2, 2, 1])
    np.testing.assert_allclose(phase_advances(f, ph, cycles_hint=hint), [2, 2, 1])
    np.testing.assert_allclose(phase_advances(f, ph, cycles_hint=np.full(3, np.nan)), [1, 1, 1])
    assert np.isnan(stride_cycles(f, np.zeros((4, 2)), np.full(3, 0.05))).all()   # standing: no hint
    with pytest.raises(ValueError, match="cycles_hint"):
        phase_advances(f, ph, cycles_hint=np.ones(2))


def test_hermite_root_path_follows_a_circle_between_sparse_detections():
    """Detections every 90° of a 5 m circle: the path with heading tangents stays near the circle,
    the natural spline of the positions cuts inside."""
    ang = np.deg2rad([0, 90, 180, 270])
    frames = np.array([0, 50, 100, 150])
    xy = 5 * np.stack([np.cos(ang), np.sin(ang)], 1)
    heading = ang + np.pi / 2
    common = (xy, heading, np.zeros((4, 2)), np.zeros(4, int), np.zeros(1), 151)
    err = {}
    for path in ("natural", "hermite"):
        init = interpolate_track(frames, *common, settings=_path(path))
        r = np.linalg.norm(init.root_xy[:151], axis=1)
        err[path] = np.abs(r - 5).max()
    assert err["hermite"] < 0.5 * err["natural"] and err["hermite"] < 0.4, err
    # chord tangents (Catmull-Rom) are exact between interior detections, one-sided (poor) at the ends
    mid = lambda p: np.abs(np.linalg.norm(interpolate_track(frames, *common, settings=_path(p)).root_xy[50:101],  # noqa: E731
                                          axis=1) - 5).max()
    assert mid("chord") < 0.6 * mid("natural")
    with pytest.raises(ValueError, match="root_path"):
        interpolate_track(frames, *common, settings=_path("bezier"))
