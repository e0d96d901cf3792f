"""Benchmark of the key-pose detector: speed, and recall on synthetic scenes.

    python benchmarks/detect.py                  # speed (one core): fps at 320x240, scaling, baselines
    python benchmarks/detect.py --recall         # recall / false positives on synthetic test scenes
    python benchmarks/detect.py --real           # the real golf clip (../shared/videos/golfdb_swing.mp4)
    python benchmarks/detect.py --figures        # docs/figures/detect_*.png

Speed: frames per second of the whole detector (edges, distance transforms, matching, suppression)
on 320x240 frames of a synthetic scene, with the full bank (6 views x 7 scales per key posture, and
its training samples), how it scales with the number of templates and the resolution, and in the
same run two exact baselines: the exhaustive stride-1 look-up (every template point at every pixel)
and FFT correlation of the distance images with the template point masks.

Everything runs on one core (OpenCV and BLAS threads set to 1). Times are process CPU seconds (the
machine is shared; wall-clock seconds are printed beside them).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402
from scipy import fft as sfft  # noqa: E402

cv2.setNumThreads(1)

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("KEYPOSE_FLOW_SHARED") or ROOT.parent / "shared")

from keypose_flow.body import standard_body  # noqa: E402
from keypose_flow.detect.chamfer import dense_distance, split_stack  # noqa: E402
from keypose_flow.detect.detector import DetectorConfig, detect, frame_distances  # noqa: E402
from keypose_flow.detect.templates import BankConfig, build_bank  # noqa: E402


def clock():
    return time.process_time(), time.perf_counter()


def since(t0):
    c, w = clock()
    return c - t0[0], w - t0[1]


def load_model(activity: str):
    from keypose_flow.motion_model import load_shipped
    return load_shipped(activity)


def scene(activity: str, n_frames: int, seed: int = 0, width: int = 320, height: int = 240,
          trial: str = "", camera: str = "", person_px: float = 90.0):
    from keypose_flow.scenes.synth import SynthConfig, synthesize
    cfg = SynthConfig(activity=activity, n_frames=n_frames, seed=seed, width=width, height=height,
                      trial=trial, camera=camera, person_px=person_px)
    return synthesize(cfg)


def fft_distance(stack: np.ndarray, points, templates) -> np.ndarray:
    """Exact dense distance maps by FFT correlation (baseline)."""
    C, H, W = stack.shape
    dx0, dx1, dy0, dy1 = points.extent()
    Hf = sfft.next_fast_len(H + dy1 - dy0 + 1)
    Wf = sfft.next_fast_len(W + dx1 - dx0 + 1, real=True)
    tau = float(stack.max())
    padded = np.full((C, Hf, Wf), tau, np.float32)
    padded[:, :H, :W] = stack
    F = sfft.rfft2(padded, axes=(1, 2))
    out = []
    for t in templates:
        lo, hi = points.start[t], points.start[t + 1]
        k = np.zeros((C, Hf, Wf), np.float32)
        # correlation: d(p) = sum_k w_k D[c_k](p + o_k) -> kernel at -o_k (mod size)
        np.add.at(k, (points.channel[lo:hi], (-points.dy[lo:hi]) % Hf, (-points.dx[lo:hi]) % Wf),
                  points.weight[lo:hi])
        d = sfft.irfft2((F * sfft.rfft2(k, axes=(1, 2))).sum(axis=0), s=(Hf, Wf))
        out.append(d[:H, :W])
    return np.stack(out)


def speed(args) -> None:
    body = standard_body()
    model = load_model("walking")
    t0 = clock()
    bank = build_bank(model, body, BankConfig(n_samples=args.samples), 0)
    c, w = since(t0)
    print(f"walking bank: {len(bank)} templates ({len(bank) // max(args.samples, 1)} per sample = "
          f"6 views x 7 scales x {len(bank.key_names)} key), {len(bank.points.dx)} points, built in "
          f"{c:.1f} s CPU ({w:.1f} s wall)")
    sc = scene("walking", args.frames + 2, seed=1)
    frames = sc.frames
    cfg = DetectorConfig()

    def run(b, fr, cfg=cfg):
        t0 = clock()
        detect(fr, b, cfg)
        c, w = since(t0)
        return len(fr) / c, len(fr) / w

    one = bank.subset(np.flatnonzero(bank.sample == bank.sample[0]))
    print(f"\n== frames/s at 320x240, one core (CPU time; wall in brackets; load {os.getloadavg()[0]:.1f}) ==")
    base = DetectorConfig(coarse="per_template")
    grouped = DetectorConfig(coarse="grouped")
    golf_bank = activity_bank("golf", args.samples)
    golf_frames = scene("golf", args.frames + 2, seed=1).frames
    for label, b, fr in (("walking bank, 1 sample (42 templates)", one, frames),
                         (f"walking bank, {args.samples} samples ({len(bank)} templates)", bank, frames),
                         (f"golf bank, {args.samples} samples ({len(golf_bank)} templates)", golf_bank,
                          golf_frames)):
        f_cpu, f_wall = run(b, fr, grouped)
        g_cpu, g_wall = run(b, fr, base)
        print(f"  {label:45s} coarse grouped {f_cpu:6.1f} fps  ({f_wall:.1f}); per template "
              f"(default) {g_cpu:6.1f} fps ({g_wall:.1f})")
    print("\n== scaling with the number of templates (320x240) ==")
    golf = build_bank(load_model("golf"), body, BankConfig(n_samples=args.samples, views="six",
                                                          weights="uniform"), 0)
    big = golf
    for n in (10, 21, 42, 84, 168, 336, len(big)):
        if n > len(big):
            continue
        b = big.subset(np.linspace(0, len(big) - 1, n).round().astype(int))
        f_cpu, f_wall = run(b, frames[:max(8, args.frames // 2)])
        print(f"  {n:4d} templates  {f_cpu:6.1f} fps  ({f_wall:.1f})  "
              f"{1000 / f_cpu:6.1f} ms/frame")
    print("\n== scaling with resolution (42 templates; people scaled with the frame) ==")
    for (W, H) in ((160, 120), (320, 240), (640, 480)):
        fr = np.stack([cv2.resize(f, (W, H), interpolation=cv2.INTER_AREA) for f in
                       frames[:max(6, args.frames // 3)]])
        # keep the people inside the bank's scales: at 640x480 look for 2x larger people
        c = DetectorConfig(resize=320.0 / W) if W > 320 else cfg
        f_cpu, f_wall = run(one, fr, c)
        f_raw, _ = run(one, fr) if W > 320 else (f_cpu, f_wall)
        extra = f"; without resizing {f_raw:.1f} fps" if W > 320 else ""
        print(f"  {W}x{H}  {f_cpu:6.1f} fps  ({f_wall:.1f}){extra}")
    print("\n== baselines on the same frame (42 templates, exact dense maps) ==")
    st = np.concatenate([frame_distances(f, bank.n_bins, cfg) for f in frames[:3]])
    t0 = clock()
    stack_planes = split_stack(st, one.points, cfg.tau, cfg.stride)
    from keypose_flow.detect.chamfer import match_frames
    m = match_frames(stack_planes, one.points, cfg.tau)
    c_ours, _ = since(t0)
    t0 = clock()
    dense = dense_distance(st, one.points, cfg.tau)
    c_dense, _ = since(t0)
    sub = np.arange(0, len(one), 6)
    t0 = clock()
    fd = fft_distance(st, one.points, sub)
    c_fft = since(t0)[0] * len(one) / len(sub)
    err = np.abs(fd - dense[sub]).max()
    best_d = dense.reshape(len(one), -1).min(axis=1)
    best_m = np.full(len(one), np.inf)
    np.minimum.at(best_m, m.template, m.distance)
    found = np.isfinite(best_m)
    print(f"  coarse-to-fine (ours)        {1000 * c_ours:8.1f} ms/frame (matching only)")
    print(f"  exhaustive stride-1 look-up  {1000 * c_dense:8.1f} ms/frame")
    print(f"  FFT correlation              {1000 * c_fft:8.1f} ms/frame (extrapolated from "
          f"{len(sub)} templates; max |FFT - look-up| = {err:.2e} px)")
    print(f"  best distance per template, ours - exhaustive: median "
          f"{np.median(best_m[found] - best_d[found]):.3f} px, max "
          f"{np.max(best_m[found] - best_d[found]):.3f} px "
          f"({found.sum()}/{len(one)} templates had a candidate)")


EIGHT = tuple(np.deg2rad([-135.0, -90.0, -45.0, 0.0, 45.0, 90.0, 135.0, 180.0]).tolist())

#: the synthetic test scenes: held-out CMU trials, moving or static cameras, clutter, distractors
SCENES = {
    "walking": [dict(trial=t, camera=c, seed=i) for i, (t, c) in enumerate(
        [("07_03", "follow"), ("07_03", "pan"), ("07_03", "handheld"),
         ("05_01", "follow"), ("05_01", "pan"), ("05_01", "handheld")])],
    "golf": [dict(trial=t, camera=c, azimuth=az, seed=i) for i, (t, c, az) in enumerate(
        [("64_08", "static", 0.0), ("64_09", "handheld", 0.0), ("64_10", "static", np.pi / 2),
         ("64_08", "handheld", -np.pi / 2), ("64_09", "static", np.pi / 4),
         ("64_10", "handheld", 0.0), ("64_08", "static", -np.pi / 4),
         ("64_09", "handheld", np.pi / 2), ("64_10", "static", -3 * np.pi / 4),
         ("64_08", "handheld", 3 * np.pi / 4), ("64_09", "static", 0.0),
         ("64_10", "handheld", -np.pi / 2)])],
}


def synth_scene(activity: str, spec: dict, n_frames: int):
    """A synthetic test scene (cached under /tmp between runs of this script)."""
    import pickle
    from keypose_flow.scenes.synth import SynthConfig, synthesize
    key = "_".join(f"{k}{v}" for k, v in sorted(spec.items()))
    path = Path(os.environ.get("TMPDIR", "/tmp")) / f"kpf_detect_{activity}_{key}_{n_frames}.pkl"
    if path.is_file():
        with open(path, "rb") as f:
            return pickle.load(f)
    sc = synthesize(SynthConfig(activity=activity, n_frames=n_frames, **spec))
    out = (sc.frames, sc.groundtruth, sc.config.fps)
    with open(path, "wb") as f:
        pickle.dump(out, f)
    return out


def activity_bank(activity: str, samples: int, n_bins: int = 8):
    views = "eight" if activity == "golf" else "six"
    return build_bank(load_model(activity), standard_body(),
                      BankConfig(n_samples=samples, views=views, n_bins=n_bins), 0)


def recall_report(args) -> dict:
    """Recall of the true key postures among the top 5 hypotheses per frame, both weightings."""
    from keypose_flow.detect.scoring import keypose_recall
    results = {}
    for activity in args.activities:
        t0 = clock()
        bank = activity_bank(activity, args.samples, args.bins)
        print(f"\n== {activity}: {len(bank)} templates (built in {since(t0)[0]:.1f} s CPU) ==")
        print(f"  {'scene':28s} {'weights':8s} {'true':>4s} {'top5':>5s} {'top1':>5s} "
              f"{'FP/true':>8s} {'fps':>6s} {'FP/true@1':>9s}")
        for weights in args.weights:
            b = bank.with_weights("uniform" if weights == "uniform" else "template")
            dcfg = DetectorConfig(scene_background=weights == "scene",
                                  per_location=args.per_location, coarse=args.coarse)
            tot = {"n_true": 0, "found5": 0, "found1": 0, "false": 0, "frames": 0, "cpu": 0.0}
            for spec in SCENES[activity][args.first:args.first + args.scenes]:
                frames, gt, fps = synth_scene(activity, spec, 100 if activity == "walking" else 0)
                t0 = clock()
                hyp = detect(frames, b, dcfg)
                c, _ = since(t0)
                r5 = keypose_recall(hyp, gt, fps, top_k=5)
                r1 = keypose_recall(hyp, gt, fps, top_k=1)
                name = f"{spec['trial']} {spec['camera']}" + (
                    f" az{np.rad2deg(spec['azimuth']):.0f}" if "azimuth" in spec else "")
                print(f"  {name:28s} {weights:8s} {r5.n_true:4d} {r5.n_found:5d} {r1.n_found:5d} "
                      f"{r5.fp_per_true:8.1f} {len(frames) / c:6.1f} {r1.fp_per_true:9.1f}")
                tot["n_true"] += r5.n_true
                tot["found5"] += r5.n_found
                tot["found1"] += r1.n_found
                tot["false"] += r5.n_false
                tot["frames"] += len(frames)
                tot["cpu"] += c
            rec = tot["found5"] / max(tot["n_true"], 1)
            print(f"  {'ALL':28s} {weights:8s} {tot['n_true']:4d} {tot['found5']:5d} "
                  f"{tot['found1']:5d} {tot['false'] / max(tot['n_true'], 1):8.1f} "
                  f"{tot['frames'] / tot['cpu']:6.1f}   recall@5 = {100 * rec:.1f} %")
            results[(activity, weights)] = tot
    return results


#: hand-marked frames of ../shared/videos/golfdb_swing.mp4 (29.97 frames/s), see docs/detect.md
GOLF_CLIP_MARKS = {"address_hold": (0, 70), "top": 118, "finish_hold": (194, 244)}
GOLF_CLIP_RESIZE = 0.2


def read_clip(path: Path) -> np.ndarray:
    cap = cv2.VideoCapture(str(path))
    frames = []
    while True:
        ok, f = cap.read()
        if not ok:
            break
        frames.append(f)
    cap.release()
    return np.stack(frames)


def real_report(args) -> dict:
    """Key postures on the real golf clip against the hand-marked frames."""
    from keypose_flow.detect.events import golf_events, score_curves
    clip = SHARED / "videos" / "golfdb_swing.mp4"
    if not clip.is_file():
        print(f"(no {clip}: skipped)")
        return {}
    frames = read_clip(clip)
    model = load_model("golf")
    bank = activity_bank("golf", args.samples)
    t0 = clock()
    hyp = detect(frames, bank, DetectorConfig(resize=GOLF_CLIP_RESIZE, temporal_window=0))
    c, _ = since(t0)
    s = score_curves(hyp)
    best = {k: int(np.argmax(s[i])) for i, k in enumerate(bank.key_names)}
    psi = hyp["view_angle"] - bank.posture_heading[hyp["template"]]
    ev = golf_events(hyp, 29.97, (model.train_durations.min(), model.train_durations.max()),
                     tuple(model.key_phases), orientation=psi)
    print(f"\n== real golf clip: {len(frames)} frames at resize {GOLF_CLIP_RESIZE}, "
          f"{len(bank)} templates, {len(frames) / c:.1f} fps ==")
    print(f"  hand marks: {GOLF_CLIP_MARKS}")
    print(f"  best frame per key posture: {best}")
    print(f"  swing decoder (order, timing, orientation): {ev}")
    return {"best": best, "events": ev, "hyp": hyp, "frames": frames, "bank": bank}


def save_small_png(path: Path, img: np.ndarray, scale: float = 0.7, colours: int = 128) -> None:
    """Write a BGR picture as a small palette PNG (docs/figures stay a few hundred KB)."""
    from PIL import Image
    rgb = cv2.cvtColor(cv2.resize(img, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA),
                       cv2.COLOR_BGR2RGB)
    Image.fromarray(rgb).quantize(colours).save(str(path), optimize=True)


def figures(args) -> None:
    """docs/figures/detect_*.png: hypotheses over frames of a synthetic scene and the real clip."""
    from keypose_flow.detect.drawing import hypotheses_sheet
    out = ROOT / "docs" / "figures"
    out.mkdir(parents=True, exist_ok=True)
    for activity in ("walking", "golf"):
        bank = activity_bank(activity, args.samples)
        frames, gt, fps = synth_scene(activity, SCENES[activity][1 if activity == "walking"
                                                                  else 0],
                                      100 if activity == "walking" else 0)
        hyp = detect(frames, bank, DetectorConfig())
        kf = {int(f): str(n) for f, n in zip(gt["key_frames"], gt["key_names"])}
        ids = sorted(set(range(0, len(frames), max(1, len(frames) // 12))) |
                     {f for f in kf if f < len(frames)})[:18]
        img = hypotheses_sheet(frames, hyp, bank, ids, top=3, columns=6, tile_width=220,
                               truth=kf)
        save_small_png(out / f"detect_{activity}_hypotheses.png", img)
        print("wrote", out / f"detect_{activity}_hypotheses.png")
    r = real_report(args)
    if r:
        ids = [10, 40, 70, 90, 118, 140, 170, 194, 220, 250]
        hyp = r["hyp"]
        # the best hypothesis of each key posture per frame
        img = hypotheses_sheet(r["frames"], hyp, r["bank"], ids, top=3, columns=5,
                               tile_width=180, resize=GOLF_CLIP_RESIZE,
                               truth={70: "address end", 118: "top", 194: "finish start"})
        save_small_png(out / "detect_golf_clip_hypotheses.png", img)
        print("wrote", out / "detect_golf_clip_hypotheses.png")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--recall", action="store_true")
    ap.add_argument("--real", action="store_true")
    ap.add_argument("--figures", action="store_true")
    ap.add_argument("--frames", type=int, default=24, help="frames per speed measurement")
    ap.add_argument("--samples", type=int, default=3, help="training samples per key posture")
    ap.add_argument("--scenes", type=int, default=12, help="synthetic scenes per activity")
    ap.add_argument("--first", type=int, default=0, help="first synthetic scene")
    ap.add_argument("--activities", nargs="+", default=["walking", "golf"])
    ap.add_argument("--per-location", type=int, default=2, dest="per_location")
    ap.add_argument("--bins", type=int, default=8)
    ap.add_argument("--coarse", default="per_template", choices=["per_template", "grouped"],
                    help="coarse pass of the detector for --recall (default: DetectorConfig's)")
    ap.add_argument("--weights", nargs="+", default=["bayesian", "uniform"],
                    choices=["bayesian", "uniform", "scene"])
    args = ap.parse_args(argv)
    if not (args.recall or args.real or args.figures):
        speed(args)
    if args.recall:
        recall_report(args)
    if args.real:
        real_report(args)
    if args.figures:
        figures(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
