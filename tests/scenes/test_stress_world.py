"""The stress world: generator options (left/right clothing, body proportions, shading, orbiting
camera)."""
from __future__ import annotations

import numpy as np
import pytest

from keypose_flow.camera import Camera
from keypose_flow.mocap.skeleton import Skeleton
from keypose_flow.render.zbuffer import render_primitives
from keypose_flow.scenes.camera_paths import ORBIT_RATE, camera_track
from keypose_flow.scenes.synth_body import LEFT_PARTS, SYNTH_PARTS, scale_body_motion, synth_body


# ------------------------------------------------------------------------------------------ generator
def test_same_clothing_gives_left_and_right_the_same_texture():
    names = list(SYNTH_PARTS)
    for seed in range(5):
        b = synth_body(np.random.default_rng(seed))
        for left in LEFT_PARTS:
            right = "r" + left[1:]
            assert np.array_equal(b.texture[names.index(left)], b.texture[names.index(right)]), (seed, left)


def test_distinct_clothing_changes_only_the_left_limbs():
    names = list(SYNTH_PARTS)
    same = synth_body(np.random.default_rng(3), long_sleeves=True)
    dist = synth_body(np.random.default_rng(3), long_sleeves=True, lr_clothing="distinct")
    for p, name in enumerate(names):
        changed = not np.array_equal(same.texture[p], dist.texture[p])
        assert changed == (name in LEFT_PARTS), name
    assert np.array_equal(same.radii, dist.radii)
    with pytest.raises(ValueError, match="lr_clothing"):
        synth_body(np.random.default_rng(0), lr_clothing="odd")


def _chain_skeleton() -> Skeleton:
    names = ("root", "lhipjoint", "lfemur", "ltibia", "lowerback", "lhumerus", "lradius")
    parents = np.array([-1, 0, 1, 2, 0, 4, 5])
    off = np.array([[0, 0, 0], [0.1, 0, -0.05], [0, 0, -0.4], [0, 0, -0.4], [0, 0, 0.2], [0.2, 0, 0], [0.25, 0, 0]],
                   float)
    return Skeleton(names, parents, off)


def test_scale_body_motion_scales_each_bone_and_the_root_track():
    sk = _chain_skeleton()
    rng = np.random.default_rng(1)
    T = 6
    J = np.zeros((T, 7, 3))
    J[:, 0] = np.c_[np.linspace(1.0, 3.0, T), np.full(T, 2.0), np.full(T, 0.95)]
    for b in range(1, 7):   # random bone directions, the skeleton's lengths
        d = rng.normal(size=(T, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        J[:, b] = J[:, sk.parents[b]] + d * np.linalg.norm(sk.offsets[b])
    s, legs, arms = 1.1, 0.95, 1.05
    sk2, J2 = scale_body_motion(sk, J, s, legs, arms)
    for b in range(1, 7):
        L0 = np.linalg.norm(J[:, b] - J[:, sk.parents[b]], axis=1)
        L1 = np.linalg.norm(J2[:, b] - J2[:, sk.parents[b]], axis=1)
        f = s * (legs if sk.bone_names[b] in ("lhipjoint", "lfemur", "ltibia") else
                 arms if sk.bone_names[b] in ("lhumerus", "lradius") else 1.0)
        np.testing.assert_allclose(L1, f * L0, rtol=1e-12)
        np.testing.assert_allclose(np.linalg.norm(sk2.offsets[b]), f * np.linalg.norm(sk.offsets[b]))
        # directions kept (rotations unchanged)
        np.testing.assert_allclose((J2[:, b] - J2[:, sk.parents[b]]) / L1[:, None],
                                   (J[:, b] - J[:, sk.parents[b]]) / L0[:, None], atol=1e-12)
    # the root's track starts where it did and scales with stature x legs
    np.testing.assert_allclose(J2[0, 0, :2], J[0, 0, :2])
    np.testing.assert_allclose(np.linalg.norm(J2[-1, 0, :2] - J2[0, 0, :2]),
                               s * legs * np.linalg.norm(J[-1, 0, :2] - J[0, 0, :2]))
    same_sk, same_J = scale_body_motion(sk, J)
    assert same_sk is sk and same_J is J
    with pytest.raises(ValueError, match="stature"):
        scale_body_motion(sk, J, stature=0.0)


def test_shading_parameters_change_the_person_brightness():
    body = synth_body(np.random.default_rng(2), girth=1.0)
    sk_J = np.zeros((31, 3))
    from keypose_flow.mocap.skeleton import CMU_BONES
    idx = {n: i for i, n in enumerate(CMU_BONES)}
    # a crude standing pose: every joint on a vertical line, legs apart
    for n, i in idx.items():
        side = 0.12 if n.startswith("l") else -0.12 if n.startswith("r") else 0.0
        z = 0.1 if any(k in n for k in ("foot", "toes", "tibia")) else 0.5 if "femur" in n else 1.3
        sk_J[i] = (0.0, side, z)
    sk_J[idx["head"]] = (0, 0, 1.7)
    sk_J[idx["upperneck"]] = (0, 0, 1.55)
    cam = Camera(np.array([[300.0, 0, 160], [0, 300, 120], [0, 0, 1]]), *_look(np.array([5.0, 0, 1.0])), 320, 240)
    prims = body.primitives(sk_J, 0.0)
    dark = render_primitives(prims, cam, ambient=0.3, diffuse=0.4)
    bright = render_primitives(prims, cam, ambient=0.6, diffuse=0.9)
    m = dark.label > 0
    assert m.sum() > 200
    assert bright.color[m].mean() > dark.color[m].mean() * 1.3


def _look(eye):
    from keypose_flow.camera import look_at
    return look_at(eye, np.array([0.0, 0.0, 1.0]))


def test_orbit_camera_turns_around_the_walker_at_its_rate():
    from keypose_flow.scenes.signals import smooth
    T, fps = 150, 25.0
    target = np.c_[np.linspace(0, 9, T), np.zeros(T), np.full(T, 0.9)]
    sm = smooth(target[:, :2], fps * 0.8)          # the cameras follow the walker's smoothed track
    for rate in (None, -0.5):
        tr = camera_track(target, "orbit", azimuth=-np.pi / 2, fps=fps, orbit_rate=rate, distance=6.0)
        rel = tr.centers[:, :2] - sm
        ang = np.unwrap(np.arctan2(rel[:, 1], rel[:, 0]))
        want = ORBIT_RATE if rate is None else rate
        np.testing.assert_allclose(np.diff(ang[40:-40]) * fps, want, atol=0.02)
        np.testing.assert_allclose(np.linalg.norm(rel, axis=1), 6.0, atol=1e-9)
        assert abs(ang[0] - (-np.pi / 2)) < 0.02 and not tr.static
    follow = camera_track(target, "follow", azimuth=-np.pi / 2, fps=fps, distance=6.0)
    rel = follow.centers[:, :2] - sm
    assert np.ptp(np.arctan2(rel[40:-40, 1], rel[40:-40, 0])) < 0.02
