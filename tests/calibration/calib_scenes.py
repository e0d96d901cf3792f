"""Synthetic scenes with known cameras for the calibration tests (and their truth).

The scenes come from the project's generator (keypose_flow.scenes.synth, ``driver="model"`` so no
../shared data is needed) with clutter and image effects off: the estimator sees only the
ground-truth ``person_box``, which clutter and effects do not change.
"""
from __future__ import annotations

import functools

import cv2
import numpy as np

from keypose_flow.calibration import box_points, horizon_row_of_homography
from keypose_flow.camera import normalize_homography

# (camera, seed, path, camera height m): static, panning, following and hand-held cameras,
# three paths, camera heights 1.5-3 m
SCENES = [
    ("static", 0, "circle", 2.0),
    ("static", 11, "circle", 2.5),
    ("pan", 2, "s_curve", 2.0),
    ("pan", 8, "circle", 3.0),
    ("follow", 3, "circle", 2.0),
    ("follow", 7, "s_curve", 1.5),
    ("handheld", 4, "straight", 2.0),
    ("handheld", 9, "circle", 1.6),
]


@functools.lru_cache(maxsize=None)
def scene(camera: str, seed: int, path: str, cam_height: float, activity: str = "walking",
          n_frames: int = 120) -> dict:
    """Ground truth of one synthetic scene: person_box (T, 4), K, R, t, H_ground per frame, size."""
    from keypose_flow.scenes.synth import SynthConfig, synthesize

    cfg = SynthConfig(activity=activity, driver="model", camera=camera, seed=seed, path=path,
                      cam_height=cam_height, n_frames=n_frames, noise=0.0, blur=0.0, jpeg=0.0,
                      n_boxes=0, n_walls=0, n_distractors=0, lighting=0.0)
    s = synthesize(cfg)
    gt = s.groundtruth
    out = {k: np.asarray(gt[k]) for k in ("person_box", "K", "R", "t", "H_ground")}
    out.update(width=cfg.width, height=cfg.height, static=bool(s.static_camera))
    return out


def truth(sc: dict, ref: int) -> dict:
    """True focal length, horizon row and camera height of frame ``ref``, and the person's stature as
    the boxes measure it (median over frames of the height, in metres, that the box's top edge
    reaches above the box's foot point, with the true cameras)."""
    W = sc["width"]
    K, R, t = sc["K"][ref], sc["R"][ref], sc["t"][ref]
    head, foot = box_points(sc["person_box"].astype(float))
    z = []
    for i in range(len(head)):
        g = np.linalg.solve(sc["H_ground"][i], np.r_[foot[i], 1.0])
        P = sc["K"][i] @ np.c_[sc["R"][i], sc["t"][i]]
        a = P @ np.r_[g[:2] / g[2], 0.0, 1.0]
        b = P[:, 2]
        vh = head[i, 1]
        z.append((vh * a[2] - a[1]) / (b[1] - vh * b[2]))
    return {"f": float(K[0, 0]), "horizon_v": horizon_row_of_homography(sc["H_ground"][ref], W),
            "camera_height": float((-R.T @ t)[2]), "stature": float(np.median(z))}


def pair_homographies(sc: dict, noise_px: float = 0.0, seed: int = 0) -> np.ndarray:
    """``H_pair[t]`` (pixels of t-1 -> t) from the true ground homographies; with ``noise_px``, each
    is refitted after moving the four image corners' images by Gaussian noise of that size (pixels),
    so the chain drifts like a real registration's."""
    Hg = sc["H_ground"]
    W, H = sc["width"], sc["height"]
    rng = np.random.default_rng(seed)
    c = np.array([[0, 0], [W - 1, 0], [W - 1, H - 1], [0, H - 1]], np.float64)
    out = [np.eye(3)]
    for i in range(1, len(Hg)):
        P = normalize_homography(Hg[i] @ np.linalg.inv(Hg[i - 1]))
        if noise_px > 0:
            d = cv2.perspectiveTransform(c[None], P)[0] + rng.normal(0.0, noise_px, (4, 2))
            P = cv2.getPerspectiveTransform(c.astype(np.float32), d.astype(np.float32))
        out.append(P)
    return np.stack(out)
