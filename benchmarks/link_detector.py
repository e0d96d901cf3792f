"""Linking on the chamfer detector's output (issue 6): precision and retention of the retained detections.

    python benchmarks/link_detector.py            # default walking scene + 07_03 circle, 05_01 straight x seeds 0-2
    python benchmarks/link_detector.py --quick    # the default walking scene only (no ../shared needed)
    python benchmarks/link_detector.py --train    # also three training-trial scenes (a check on scenes
                                                  # no linker setting was chosen on)

Runs the walking pipelines up to ``link`` through the engine (cached in ``--cache``, so a second run only
re-links), then links the same hypotheses with ``linker/viterbi`` variants and ``linker/greedy``:
the defaults, the first version's objective (a reward per retained detection), and Nc 27/28 instead of
the paper's 30. A retained detection is correct within ±2 frames (at 25 frames/s) of a true key posture
(each matched once) and 45° of its hip-line heading; "detected" true key postures are those with a
hypothesis within the same tolerances. Prints one markdown table.
"""
from __future__ import annotations

import argparse
import dataclasses
import logging
import time
from pathlib import Path

import numpy as np

from keypose_flow.engine.runner import run_pipeline
from keypose_flow.linking import ViterbiParams, link_greedy, link_viterbi, wrap_angle
from keypose_flow.linking.synthetic import score_track
from keypose_flow_plugins.linker.ports import key_offsets, prepare

ROOT = Path(__file__).resolve().parents[1]

SCENES = [("default (model, circle)", "walking.yaml", {})] + [
    (f"{trial} {path} s{seed}", "walking_eval.yaml",
     {"scene.trial": trial, "scene.path": path, "scene.seed": seed})
    for trial, path in (("07_03", "circle"), ("05_01", "straight")) for seed in (0, 1, 2)]
# training trials (--train): scenes no linker setting was chosen on
TRAIN_SCENES = [(f"{trial} {path} s0 (train)", "walking_eval.yaml",
                 {"scene.trial": trial, "scene.path": path, "scene.seed": 0})
                for trial, path in (("16_15", "circle"), ("35_01", "straight"), ("07_01", "straight"))]

VARIANTS = {
    "viterbi (defaults)": {},
    "viterbi, reward per detection (first version)": dict(reward_per="detection", score_reference="median",
                                                          miss_penalty=1.0, score_weight=1.0, edge_frames=0),
    "viterbi, no timing refinement": dict(timing_window=0.0),
    "viterbi, no second pass": dict(cycle_from_path=False),
    "viterbi, Nc 28": dict(cycle_frames=28.0),
    "viterbi, Nc 27": dict(cycle_frames=27.0),
    "viterbi, Nc 27, first version": dict(cycle_frames=27.0, reward_per="detection", score_reference="median",
                                         miss_penalty=1.0, score_weight=1.0, edge_frames=0),
}


def scores(tr, off, key_frames, key_heading, detected, tol):
    """(precision, detected key postures retained) of a track, headings compared on the hip line."""
    hip = dataclasses.replace(tr, heading=wrap_angle(tr.heading + off[tr.key]))
    r = score_track(hip, key_frames, key_heading, detected, tol_frames=int(round(tol)))
    return r["precision"], r["recall_detected"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cache", default=str(ROOT / "cache"))
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--train", action="store_true", help="also the training-trial scenes 16_15 circle, "
                                                         "35_01 and 07_01 straight (seed 0)")
    args = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    scenes = (SCENES[:1] if args.quick else SCENES) + (TRAIN_SCENES if args.train else [])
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
            tr = link_viterbi(hyp, xy, hd, fps, ViterbiParams(**kw), n_frames=T)
            rows[name].append((label, tr.frame, *scores(tr, off, kf, kh, detected, tol)))
        tr = link_greedy(hyp, xy, hd, fps)
        rows["greedy"].append((label, tr.frame, *scores(tr, off, kf, kh, detected, tol)))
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
