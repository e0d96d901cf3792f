"""Rendering speed of synthetic scenes on one core.

    python benchmarks/synth.py [--frames 100] [--mocap ../shared/mocap/cmu]

Prints frames/s of the whole synthetic frame (world + person + shadow + lighting + effects) for a
moving camera (world re-rendered every frame) and a static camera (world rendered once), at
320x240 and 640x480, and, in the same run, baselines for the person alone: our z-buffer renderer (rays
only inside each primitive's projected box), the naive z-buffer (every pixel of the image against every
primitive) and the painter's label renderer of ``keypose_flow.render.parts`` (labels only, no shading,
no exact occlusion).
"""
from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

cv2.setNumThreads(1)

from keypose_flow.camera import Camera  # noqa: E402
from keypose_flow.render.parts import render_labels  # noqa: E402
from keypose_flow.render.zbuffer import render_primitives  # noqa: E402
from keypose_flow.scenes.bundle import write_frames  # noqa: E402
from keypose_flow.scenes.synth import SynthConfig, synthesize  # noqa: E402
from keypose_flow.scenes.synth_body import synth_body  # noqa: E402


class _Clock:
    """Progress wrapper that times the frame loop of ``synthesize``."""

    def __call__(self, iterable, total=None, desc=""):
        self.t0, self.c0 = time.perf_counter(), time.process_time()
        for x in iterable:
            yield x
        self.t1, self.c1 = time.perf_counter(), time.process_time()
        self.n = total


def run_scene(cfg: SynthConfig):
    clock = _Clock()
    c0 = time.process_time()
    scene = synthesize(cfg, progress=clock)
    total = time.process_time() - c0
    loop = clock.c1 - clock.c0
    return scene, clock.n / loop, clock.n / (clock.t1 - clock.t0), total - loop


def person_baselines(scene, n: int = 40):
    """Frames/s of the person alone: z-buffer in its box, z-buffer over the whole image, painter's labels."""
    gt = scene.groundtruth
    J = gt["joints"]
    n = min(n, len(J))
    body = synth_body(np.random.default_rng(0))
    W, H = scene.frames.shape[2], scene.frames.shape[1]
    cams = [Camera(gt["K"][i], gt["R"][i], gt["t"][i], W, H) for i in range(n)]
    prims = [body.primitives(J[i], gt["heading"][i]) for i in range(n)]
    out = {}
    t = time.process_time()
    for c, p in zip(cams, prims):
        render_primitives(p, c)
    out["z-buffer, person box (ours)"] = n / (time.process_time() - t)
    seg = [np.stack([p.a, p.b], axis=1) for p in prims]
    rad = np.stack([prims[0].ra, prims[0].rb], axis=1)
    t = time.process_time()
    for c, s in zip(cams, seg):
        render_labels(s, rad, c)
    out["painter's labels (render/parts.py)"] = n / (time.process_time() - t)
    # the naive z-buffer: every pixel against every primitive (no per-primitive boxes)
    from keypose_flow.render.zbuffer import intersect
    t = time.process_time()
    k = max(n // 8, 1)
    for c, p in zip(cams[:k], prims[:k]):
        uu, vv = np.meshgrid(np.arange(W), np.arange(H))
        M = c.R.T @ np.linalg.inv(c.K)
        d = np.stack([uu.ravel(), vv.ravel(), np.ones(uu.size)], axis=1) @ M.T
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        best = np.full(len(d), np.inf)
        for j in range(len(p)):
            tt, _, _ = intersect(c.center, d, np.broadcast_to(p.a[j], d.shape), np.broadcast_to(p.b[j], d.shape),
                                 np.full(len(d), p.ra[j]), np.full(len(d), p.rb[j]), np.full(len(d), p.kind[j]))
            best = np.minimum(best, tt)
    out["naive z-buffer, every pixel x every primitive"] = k / (time.process_time() - t)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--frames", type=int, default=100)
    ap.add_argument("--mocap", default=str(Path(__file__).resolve().parents[1].parent / "shared" / "mocap" / "cmu"))
    args = ap.parse_args()
    print(f"one core (cv2 threads {cv2.getNumThreads()}), {args.frames} frames per scene, load average "
          f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print("frames/s = frames per CPU second of this process (one thread); (wall) = per wall-clock second")
    rows = []
    for label, kw in (("walking, hand-held follow camera, circle", dict(activity="walking", camera="handheld")),
                      ("walking, panning camera, S-curve", dict(activity="walking", camera="pan", path="s_curve",
                                                                distance=9.0)),
                      ("golf, static camera", dict(activity="golf"))):
        for (w, h) in ((320, 240), (640, 480)):
            if (w, h) == (640, 480) and "pan" in label:
                continue
            cfg = SynthConfig(mocap_dir=args.mocap, n_frames=args.frames, width=w, height=h, seed=0,
                              person_px=90 * h / 240, **kw)
            scene, fps, wall, setup = run_scene(cfg)
            rows.append((f"{label}, {w}x{h}", fps, wall, setup))
            if (w, h) == (320, 240) and "hand-held" in label:
                base = scene
    print(f"\n{'whole synthetic frame':<56} {'frames/s':>9} {'(wall)':>8} {'setup s':>8}")
    for name, fps, wall, setup in rows:
        print(f"{name:<56} {fps:9.1f} {wall:8.1f} {setup:8.2f}")
    print(f"\n{'baselines: the person alone, 320x240':<56} {'frames/s':>9}")
    for name, fps in person_baselines(base).items():
        print(f"{name:<56} {fps:9.1f}")
    import tempfile
    with tempfile.TemporaryDirectory() as d:
        t = time.process_time()
        write_frames(d, base.frames)
        print(f"\nwriting frames/ PNGs (320x240): {len(base.frames) / (time.process_time() - t):.1f} frames/s")


if __name__ == "__main__":
    main()
