"""Linking on the chamfer detector's output (issue 6): precision and retention of the retained detections.

    python benchmarks/link_detector.py            # default walking scene + 07_03 circle, 05_01 straight x seeds 0-2
    python benchmarks/link_detector.py --quick    # the default walking scene only (no ../shared needed)

Runs the walking pipelines up to ``link`` through the engine (cached in ``--cache``, so a second run only
re-links), then links the same hypotheses with ``linker/viterbi`` variants and ``linker/greedy``:
the defaults, the first version's objective (a reward per retained detection), and Nc 27/28 instead of
the paper's 30. A retained detection is correct within ±2 frames (at 25 frames/s) of a true key posture
(each matched once) and 45° of its hip-line heading; "detected" true key postures are those with a
hypothesis within the same tolerances. Prints one markdown table.
"""
from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import numpy as np

from keypose_flow.engine.runner import run_pipeline
from keypose_flow.linking import ViterbiParams, link_greedy, link_viterbi, wrap_angle
from keypose_flow_plugins.linker._common import key_offsets, prepare

ROOT = Path(__file__).resolve().parents[1]

SCENES = [("default (model, circle)", "walking.yaml", {})] + [
    (f"{trial} {path} s{seed}", "walking_eval.yaml",
     {"scene.trial": trial, "scene.path": path, "scene.seed": seed})
    for trial, path in (("07_03", "circle"), ("05_01", "straight")) for seed in (0, 1, 2)]

VARIANTS = {
    "viterbi (defaults)": {},
    "viterbi, reward per detection (first version)": dict(reward_per="detection", score_reference="median",
                                                          miss_penalty=1.0, score_weight=1.0, edge_frames=0),
    "viterbi, Nc 28": dict(cycle_frames=28.0),
    "viterbi, Nc 27": dict(cycle_frames=27.0),
    "viterbi, Nc 27, first version": dict(cycle_frames=27.0, reward_per="detection", score_reference="median",
                                         miss_penalty=1.0, score_weight=1.0, edge_frames=0),
}


def match(frames, headings, key_frames, key_heading, tol_f, tol_h=np.pi / 4):
    """(correct (K,) bool, matched true keys (M,) bool): each true key posture matched at most once."""
    used = np.zeros(len(key_frames), bool)
    ok = np.zeros(len(frames), bool)
    for i, (f, h) in enumerate(zip(frames, headings)):
        d = np.where(used, 10**9, np.abs(key_frames - f))
        j = int(np.argmin(d)) if len(d) else -1
        if j >= 0 and d[j] <= tol_f and abs(wrap_angle(h - key_heading[j])) <= tol_h:
            used[j] = ok[i] = True
    return ok, used


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cache", default=str(ROOT / "cache"))
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    scenes = SCENES[:1] if args.quick else SCENES
    rows = {v: [] for v in list(VARIANTS) + ["greedy"]}
    for label, pipe, sets in scenes:
        t0 = time.perf_counter()
        res = run_pipeline(str(ROOT / "pipelines" / pipe), sets=sets, cache_dir=args.cache, until="link")
        if not res.ok:
            raise SystemExit(f"{label}: the pipeline failed at {res.failed}: {res.records[res.failed].error}")
        scene, hyp_art, reg = res.artefact("scene"), res.artefact("detect"), res.artefact("registration")
        hyp, xy, hd, fps = prepare({"hypotheses": hyp_art, "registration": reg, "scene": scene}, "benchmark")
        gt = scene["groundtruth"]
        kf = np.asarray(gt["key_frames"], int)
        kh = np.asarray(gt["heading"], float)[kf]
        off = key_offsets(hyp)
        tol = 2.0 * fps / 25.0
        hip = wrap_angle(hd + off[np.asarray(hyp["key"], int)])
        # 'detected': some hypothesis within the tolerances of the key posture
        detected = np.array([np.any((np.abs(np.asarray(hyp["frame"]) - k) <= tol)
                                    & (np.abs(wrap_angle(hip - h)) <= np.pi / 4)) for k, h in zip(kf, kh)])
        T = int(np.asarray(reg["H_ground"]).shape[0])
        for name, kw in VARIANTS.items():
            tr = link_viterbi(hyp, xy, hd, fps, ViterbiParams(n_frames=T, **kw))
            ok, used = match(tr.frame, wrap_angle(tr.heading + off[tr.key]), kf, kh, tol)
            rows[name].append((label, tr.frame, ok.mean() if len(ok) else 0.0,
                               (used & detected).sum() / max(detected.sum(), 1)))
        tr = link_greedy(hyp, xy, hd, fps)
        ok, used = match(tr.frame, wrap_angle(tr.heading + off[tr.key]), kf, kh, tol)
        rows["greedy"].append((label, tr.frame, ok.mean() if len(ok) else 0.0,
                               (used & detected).sum() / max(detected.sum(), 1)))
        print(f"{label}: true key postures {kf.tolist()}, detected {int(detected.sum())}/{len(kf)} "
              f"({time.perf_counter() - t0:.1f} s)", flush=True)
    print("\n| linker | " + " | ".join(r[0] for r in rows["greedy"]) + " | precision | detected retained |")
    print("|---|" + "---|" * (len(scenes) + 2))
    for name, rr in rows.items():
        cells = " | ".join(f"{p:.2f} / {r:.2f}" for _, _, p, r in rr)
        n_ret = sum(len(f) for _, f, _, _ in rr)
        n_ok = sum(p * len(f) for _, f, p, _ in rr)
        print(f"| {name} | {cells} | {n_ok / max(n_ret, 1):.3f} | {np.mean([r for *_, r in rr]):.3f} |")
    print("\ncells: precision / detected true key postures retained; the last two columns pool every "
          "retained detection (precision) and average the retention over scenes")


if __name__ == "__main__":
    main()
