"""Render a toy walker into a textured video with known cameras (for objective tests)."""
from __future__ import annotations

import numpy as np

from keypose_flow.body import standard_body
from keypose_flow.camera import Camera, intrinsics, look_at
from keypose_flow.refine.cameras import stack_projections
from keypose_flow.render.parts import capsule_outlines, project_parts_many, render_labels_many
from tests.refine.toy_model import ToyWalker
from tests.refine.toy_video import texture

PART_COLOURS = np.array([[40, 40, 160], [200, 60, 40], [90, 170, 220], [30, 160, 60], [60, 200, 90],
                         [30, 160, 60], [60, 200, 90], [120, 40, 120], [160, 80, 160], [120, 40, 120],
                         [160, 80, 160], [20, 20, 20], [20, 20, 20]], np.uint8)


def labels_full(joints, cams, shape):
    body = standard_body()
    KR, Kt, _ = stack_projections(cams)
    f = np.array([c.K[0, 0] for c in cams])
    uv, r, d = project_parts_many(body.segments(joints), body.radii, KR, Kt, f)
    out = np.zeros((len(joints),) + shape, np.uint8)
    for t, (lab, (u0, v0)) in enumerate(render_labels_many(capsule_outlines(uv, r), d, shape)):
        out[t, v0:v0 + lab.shape[0], u0:u0 + lab.shape[1]] = lab
    return out


def toy_scene(n=30, w=320, h=240, seed=0, speed=1.3, fps=25.0):
    """Frames, backgrounds, cameras, truth (phase, alpha, root_xy, heading), labels."""
    rng = np.random.default_rng(seed)
    model = ToyWalker()
    t = np.arange(n)
    phase = np.mod(0.1 + t / 28.0, 1.0)
    heading = np.full(n, 0.3) + 0.004 * t
    root_xy = np.stack([np.cos(heading), np.sin(heading)], -1) * (speed / fps * t)[:, None]
    alpha = np.tile([0.5, -0.5, 0.3], (n, 1))
    K = intrinsics(330.0, w, h)
    cams = []
    for i in range(n):
        target = np.array([root_xy[i, 0], root_xy[i, 1], 0.9])
        eye = target + np.array([1.0, -6.0, 1.2])
        R, tt = look_at(eye, target)
        cams.append(Camera(K, R, tt, w, h))
    joints = model.joints(phase, alpha, root_xy, heading)
    tex = texture(rng, 800)
    bgs = np.stack([np.roll(tex, -4 * i, axis=1)[100:100 + h, 100:100 + w] for i in range(n)])
    labels = labels_full(joints, cams, (h, w))
    frames = bgs.copy()
    body = labels > 0
    frames[body] = PART_COLOURS[labels[body] - 1]
    noise = rng.normal(0, 4, frames.shape)
    frames = np.clip(frames + noise, 0, 255).astype(np.uint8)
    truth = dict(phase=phase, alpha=alpha, root_xy=root_xy, heading=heading, joints=joints)
    return model, frames, bgs, cams, truth, labels
