"""The calibration's own measurements: the keyframe homography chain of a moving camera
(keypose_flow.calibration.chain) and the silhouette axes at leg crossings of a static one
(keypose_flow.calibration.silhouette), and estimate_camera fed with axes."""
from __future__ import annotations

import cv2
import numpy as np
import pytest

from keypose_flow.calibration import estimate_camera
from keypose_flow.calibration.chain import keyframe_chain
from keypose_flow.calibration.estimate import chain_from_pairs
from keypose_flow.calibration.silhouette import silhouette_axes
from keypose_flow.camera import apply_homography

from .calib_scenes import SCENES, scene, truth


def _texture(h: int, w: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    small = rng.integers(0, 255, (h // 4, w // 4, 3), dtype=np.uint8)
    return cv2.GaussianBlur(cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR), (3, 3), 0)


def _panning_clip(T: int = 40, seed: int = 0):
    """A textured plane seen by a camera that shifts and zooms slightly each frame (known homographies,
    frame 0 -> t), with a square that moves against it (an object off the plane: parallax)."""
    big = _texture(480, 640, seed)
    rng = np.random.default_rng(seed + 1)
    C = [np.eye(3)]
    for _ in range(1, T):
        step = np.array([[1.0 + 0.002, 0.001, 1.3 + rng.normal(0, 0.1)],
                         [-0.001, 1.0 + 0.002, 0.4 + rng.normal(0, 0.1)], [0, 0, 1.0]])
        C.append(step @ C[-1])
    base = np.array([[1, 0, -120.0], [0, 1, -100.0], [0, 0, 1]])        # 640x480 texture -> 320x240 view
    frames = []
    for t in range(T):
        f = cv2.warpPerspective(big, C[t] @ base, (320, 240), flags=cv2.INTER_LINEAR,
                                borderMode=cv2.BORDER_REFLECT)
        x = 40 + int(0.6 * t)         # the off-plane object moves at a different speed than the plane
        f[150:190, x:x + 40] = _texture(40, 40, seed + 2)
        frames.append(f)
    return np.stack(frames), np.stack(C)


def _chain_error(H_pair: np.ndarray, C: np.ndarray) -> float:
    ch = chain_from_pairs(H_pair, 0)
    pts = np.array([[u, v] for u in np.linspace(20, 300, 6) for v in np.linspace(20, 220, 5)], float)
    return max(float(np.max(np.linalg.norm(apply_homography(ch[t], pts) - apply_homography(C[t], pts), axis=1)))
               for t in range(len(C)))


def test_keyframe_chain_follows_the_plane_without_drift():
    frames, C = _panning_clip()
    Hk = keyframe_chain(frames, None, hop=15)
    assert Hk.shape == (len(frames), 3, 3) and np.allclose(Hk[0], np.eye(3))
    assert _chain_error(Hk, C) < 0.5          # 40 frames, 1.3 px a frame


def test_keyframe_chain_against_frame_to_frame_pairs():
    """The same clip chained frame to frame (hop 1) drifts more than over keyframes."""
    frames, C = _panning_clip(seed=3)
    e15 = _chain_error(keyframe_chain(frames, None, hop=15), C)
    e1 = _chain_error(keyframe_chain(frames, None, hop=1), C)
    assert e15 < e1


def test_keyframe_chain_misuse():
    with pytest.raises(ValueError, match="frames"):
        keyframe_chain(np.zeros((3, 4)), None)
    with pytest.raises(ValueError, match="boxes"):
        keyframe_chain(np.zeros((3, 20, 20, 3), np.uint8), np.zeros((2, 4)))
    with pytest.raises(ValueError, match="hop"):
        keyframe_chain(np.zeros((3, 20, 20, 3), np.uint8), None, hop=0)


def _walker_clip(T: int = 60, lean: float = 0.08, seed: int = 0):
    """A static camera: textured background, a dark 'person' (torso, head, two legs that swing with a
    period of 20 frames) walking to the right, leaning by ``lean`` (du / dv), with a cast shadow."""
    bg = _texture(240, 320, seed)
    frames, boxes, truth_axes = [], [], []
    for t in range(T):
        f = bg.copy()
        fu, fv = 60.0 + 3.0 * t, 200.0            # ground point between the feet
        hgt = 90.0
        hu, hv = fu + lean * hgt, fv - hgt
        # a cast shadow: darker ground below and to the right of the feet
        sh = f[int(fv):int(fv) + 12, int(fu) - 10:int(fu) + 40].astype(float) * 0.6
        f[int(fv):int(fv) + 12, int(fu) - 10:int(fu) + 40] = sh.astype(np.uint8)
        swing = 18.0 * np.sin(2 * np.pi * t / 20.0)
        hip = (fu + 0.5 * lean * hgt, fv - 0.5 * hgt)
        for s in (+1, -1):
            cv2.line(f, (int(round(hip[0])), int(round(hip[1]))), (int(round(fu + s * swing)), int(fv)),
                     (20, 30, 40), 7)
        cv2.line(f, (int(round(hip[0])), int(round(hip[1]))), (int(round(hu)), int(round(hv + 12))),
                 (30, 20, 60), 16)
        cv2.circle(f, (int(round(hu)), int(round(hv + 6))), 6, (40, 40, 40), -1)
        u0 = min(hu, fu - abs(swing)) - 8
        u1 = max(hu, fu + abs(swing)) + 8
        boxes.append([u0, hv, u1, fv + 4])
        truth_axes.append([hu, hv, fu, fv + 3.5])      # the legs' round ends reach 3.5 px below fv
        frames.append(f)
    return np.stack(frames), np.asarray(boxes, float), np.asarray(truth_axes, float)


def test_silhouette_axes_at_leg_crossings():
    frames, boxes, ax_true = _walker_clip()
    out = silhouette_axes(frames, boxes)
    assert out["ok"].sum() >= 50
    cross = np.nonzero(out["crossing"])[0]
    # the legs cross every 10 frames (sin(2 pi t / 20) = 0 at t = 0, 10, 20, ...)
    phase = np.abs(((cross + 5) % 10) - 5)
    assert len(cross) >= 4 and np.all(phase <= 1), cross
    ax = out["axes"][cross]
    # the foot point is on the ground row (the shadow does not lower it), the head at the top
    assert np.all(np.abs(ax[:, 3] - ax_true[cross, 3]) < 1.5), ax[:, 3] - ax_true[cross, 3]
    assert np.all(np.abs(ax[:, 1] - ax_true[cross, 1]) < 1.5), ax[:, 1] - ax_true[cross, 1]
    # the lean is seen: head right of the foot by ~lean * height
    lean = (ax[:, 0] - ax[:, 2]) / (ax[:, 3] - ax[:, 1])
    assert np.all(np.abs(lean - 0.08) < 0.05), lean
    assert np.isnan(out["axes"][~out["crossing"]]).all()


def test_silhouette_axes_misuse_and_missing_boxes():
    frames, boxes, _ = _walker_clip(T=12)
    boxes[3:6] = np.nan
    out = silhouette_axes(frames, boxes, crossings_only=False)
    assert not out["ok"][3:6].any() and out["ok"][7]
    with pytest.raises(ValueError, match="frames"):
        silhouette_axes(frames[..., 0], boxes)
    with pytest.raises(ValueError, match="boxes"):
        silhouette_axes(frames, boxes[:5])


def _true_axes(sc: dict, every: int = 10) -> np.ndarray:
    """Head and foot points of a vertical segment of the box's stature standing below the box's
    centre column, every ``every`` frames (what a perfect silhouette axis at a leg crossing gives)."""
    tr = truth(sc, 0)
    S = tr["stature"]
    T = len(sc["person_box"])
    out = np.full((T, 4), np.nan)
    b = sc["person_box"].astype(float)
    for i in range(0, T, every):
        foot = np.array([0.5 * (b[i, 0] + b[i, 2]) - 0.5, b[i, 3] - 0.5])
        g = np.linalg.solve(sc["H_ground"][i], np.r_[foot, 1.0])
        X = np.r_[g[:2] / g[2], 0.0]
        P = sc["K"][i] @ np.c_[sc["R"][i], sc["t"][i]]
        h = P @ np.r_[X + [0, 0, S], 1.0]
        out[i] = [h[0] / h[2], h[1] / h[2], foot[0], foot[1]]
    return out


def test_estimate_with_axes_on_a_static_scene():
    """Twelve exact axes determine the horizon and height of a static camera (focal length given)."""
    sc = scene(*SCENES[0])
    tr = truth(sc, 0)
    axes = _true_axes(sc)
    est = estimate_camera(sc["person_box"].astype(float), sc["width"], sc["height"], static=True,
                          partial={"focal_px": tr["f"]}, stature_m=tr["stature"], axes=axes)
    assert est.success, est.message
    assert np.isfinite(axes).all(axis=1).sum() == est.n_valid
    assert abs(est.horizon_v - tr["horizon_v"]) < 2.0
    assert abs(est.camera_height_m / tr["camera_height"] - 1) < 0.03
    with pytest.raises(ValueError, match="axes"):
        estimate_camera(sc["person_box"].astype(float), sc["width"], sc["height"], axes=axes[:5])



def test_keyframe_chain_seeds_ransac_before_every_fit(monkeypatch):
    """RANSAC is seeded per fit (lead's review, 2026-12-18f): OpenCV's RNG is per thread and carries its
    state over from earlier calls, so an unseeded chain depended on what ran before it in the thread."""
    frames, _ = _panning_clip(T=12)
    calls = []
    seed, fit = cv2.setRNGSeed, cv2.findHomography
    import keypose_flow.calibration.chain as chain_mod
    # chain.py's cv2 is keypose_flow.lazy's stand-in, which keeps the functions it has handed out
    monkeypatch.setattr(chain_mod.cv2, "setRNGSeed", lambda s: (calls.append(("seed", int(s))), seed(s))[1])
    monkeypatch.setattr(chain_mod.cv2, "findHomography", lambda *a, **k: (calls.append(("fit",)), fit(*a, **k))[1])
    a = keyframe_chain(frames, seed=5)
    fits = [i for i, c in enumerate(calls) if c[0] == "fit"]
    assert fits and all(i > 0 and calls[i - 1] == ("seed", 5) for i in fits)
    cv2.setRNGSeed(987654)
    assert np.array_equal(keyframe_chain(frames, seed=5), a)
