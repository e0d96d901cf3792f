"""End to end: a 300-frame 720p clip through ``keypose-flow video`` against the default run
(``pipelines/walking.yaml``: 200 frames at 320x240), both cold (fresh caches), in this one process run,
one after the other.

The 720p clip is ../shared/videos/walking_park.mp4 (722x406, 299 frames) resized to 1280x720 with its
last frame repeated once (300 frames), written as lossless-enough MJPG into a temporary folder; without
../shared a synthetic 1280x720 walking scene is written instead. Wall seconds and CPU seconds of the
process tree are printed for both; the target is 720p <= 2x the default run.

    python benchmarks/video_clip.py [--keep DIR]
"""
from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
SHARED = Path(os.environ.get("KEYPOSE_FLOW_SHARED") or ROOT.parent / "shared")


def make_clip(folder: Path) -> Path:
    out = folder / "clip720.avi"
    src = SHARED / "videos" / "walking_park.mp4"
    vw = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"MJPG"), 29.97, (1280, 720))
    if src.is_file():
        cap = cv2.VideoCapture(str(src))
        frames = []
        while True:
            ok, f = cap.read()
            if not ok:
                break
            frames.append(f)
        frames.append(frames[-1])
        for f in frames[:300]:
            vw.write(cv2.resize(f, (1280, 720), interpolation=cv2.INTER_CUBIC))
    else:
        from keypose_flow.scenes.synth import SynthConfig, synthesize
        sc = synthesize(SynthConfig(activity="walking", driver="model", n_frames=300, width=1280, height=720,
                                    person_px=260, seed=0))
        for f in sc.frames:
            vw.write(f)
    vw.release()
    return out


def timed(cmd: list[str], cwd: Path) -> tuple[float, float, int]:
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    wall = time.perf_counter() - t0
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
    if p.returncode != 0:
        sys.stdout.write(p.stdout[-3000:])
    return wall, cpu, p.returncode


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--keep", metavar="DIR", help="work folder to keep (default: a temporary one)")
    a = ap.parse_args()
    work = Path(a.keep) if a.keep else Path(tempfile.mkdtemp(prefix="kf_bench_video_"))
    work.mkdir(parents=True, exist_ok=True)
    clip = make_clip(work)
    exe = ["keypose-flow"]
    base = timed(exe + ["run", str(ROOT / "pipelines/walking.yaml"), "--cache", str(work / "cache_default"),
                        "--set", f"out.path={work / 'out_default'}"], work)
    vid = timed(exe + ["video", str(clip), "--cache", str(work / "cache_720p"), "--out", str(work / "out_720p")],
                work)
    load = os.getloadavg()
    print(f"load average {load[0]:.1f} {load[1]:.1f} {load[2]:.1f} on {os.cpu_count()} cores")
    print("| run | frames | wall s | CPU s | exit |")
    print("|---|---|---|---|---|")
    print(f"| default walking.yaml, 320x240 | 200 | {base[0]:.1f} | {base[1]:.1f} | {base[2]} |")
    print(f"| keypose-flow video, 1280x720 | 300 | {vid[0]:.1f} | {vid[1]:.1f} | {vid[2]} |")
    print(f"ratio 720p / default: wall {vid[0] / base[0]:.2f}x, CPU {vid[1] / base[1]:.2f}x (target <= 2x)")
    return 0 if base[2] == 0 and vid[2] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
