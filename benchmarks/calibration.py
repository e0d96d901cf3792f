"""The automatic camera against the true one, end to end (#16: MPJPE with the estimated camera within
20 % of MPJPE with the true camera; focal within 10 %, horizon within 5 px, camera height within 10 %).

On rendered scenes of the stress world (``benchmarks/stress.py`` renders them into
``CACHE/stress/scenes``; truth known, static and moving cameras) the same pipeline runs twice per scene:

- **true camera**: ``pipelines/walking.yaml --swap scene=source/video --set scene.bundle=BUNDLE`` (the
  bundle's camera.yaml: the true K and ground points) — the stress harness's own run;
- **estimated camera**: the same with ``scene.video=BUNDLE/video.avi`` and no camera.yaml, so
  ``source/video`` estimates focal length, horizon and camera height from the person's boxes (assumed
  stature 1.70 m, ``keypose_flow.calibration.estimate_camera``).

Both runs share the person track and the resize (same frames, same tracker). The estimated camera
defines its own ground frame (origin and heading on the ground are arbitrary), so both runs' poses are
compared with the truth after the best rotation about the vertical and shift on the ground (fitted to
the root trajectory over all frames; **no scale**: a wrong metric scale stays an error). The raw MPJPE
of the true-camera run (no alignment, the stress harness's figure) is printed beside it.

Camera errors: the estimate (``scene["camera_estimate"]``, original pixels) against the truth of its
reference frame (``truth.h5``: K, the ground homography's horizon row at the centre column, the camera
centre's height).

Usage::

    python benchmarks/calibration.py --cache /work/CACHE [--only w06 w30 w04 w07] [--json OUT.json]
    python benchmarks/calibration.py --cache /work/CACHE --camera-only [--chain pairs] [--no-silhouettes]

``--camera-only`` skips the pipeline: the person track (``track_person`` on the original frames, stored in
``CACHE/calibration/tracks/NAME.npz``; delete it after a tracker change) and ``source/video``'s own
camera estimate with its fallbacks, against the truth, per scene and as a distribution (median, 90th
percentile, worst; within the #16 targets). ``--chain pairs`` / ``--no-silhouettes`` give the
measurements of before 2026-12-18c (frame-to-frame homographies; boxes only), ``--gait`` the camera with the
gait prior (``source/video``'s ``calibration_gait``, off by default), for a then -> now.

Run under ``nice``, one process; ~2 pipeline runs a scene (the true-camera one is an engine-cache hit
when the stress harness ran the scene with the same code and cache).
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: two static and two moving test-trial scenes on which the true-camera run is right (chain, track)
DEFAULT_SCENES = ("w06", "w30", "w04", "w07")


def run(bundle: Path, cache: Path, manifest: Path, estimated: bool, gait: bool = False) -> tuple[int, str, float]:
    """One pipeline run until ``refine`` (one core); returns (exit code, output tail, wall s)."""
    scene = ["--set", f"scene.video={json.dumps(str(bundle / 'video.avi'))}"] if estimated else \
        ["--set", f"scene.bundle={json.dumps(str(bundle))}"]
    if estimated and gait:
        scene += ["--set", "scene.calibration_gait=true"]
    args = [sys.executable, "-m", "keypose_flow.cli", "run", str(ROOT / "pipelines" / "walking.yaml"),
            "--swap", "scene=source/video", *scene, "--set", "scene.groundtruth=false", "--until", "refine",
            "--cache", str(cache), "--manifest", str(manifest)]
    env = {**os.environ, "KEYPOSE_FLOW_JOBS": "1", "KEYPOSE_FLOW_FRAME_JOBS": "1"}
    t0 = time.perf_counter()
    p = subprocess.run(args, cwd=ROOT, capture_output=True, text=True, env=env)
    return p.returncode, (p.stdout + p.stderr)[-2000:], time.perf_counter() - t0


def artefact(manifest: Path, stage: str) -> dict | None:
    """The first artefact of ``stage`` in a run manifest (None when it did not run)."""
    from keypose_flow.engine.h5store import read_artefact
    st = json.loads(manifest.read_text()).get("stages", {}).get(stage)
    if not st or st.get("status") == "failed" or not st.get("artefacts"):
        return None
    return read_artefact(next(iter(st["artefacts"].values())))


def ground_align(pred_root: np.ndarray, gt_root: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rotation about the vertical (2, 2) and shift (2,) that best map ``pred_root (T, 2)`` onto
    ``gt_root (T, 2)`` (least squares, no scale; NaN rows ignored)."""
    ok = np.isfinite(pred_root).all(axis=1) & np.isfinite(gt_root).all(axis=1)
    p, g = pred_root[ok], gt_root[ok]
    if len(p) < 2:
        return np.eye(2), np.zeros(2)
    pc, gc = p.mean(axis=0), g.mean(axis=0)
    U, _, Vt = np.linalg.svd((p - pc).T @ (g - gc))
    R = (U @ Vt).T
    if np.linalg.det(R) < 0:
        Vt[-1] *= -1
        R = (U @ Vt).T
    return R, gc - R @ pc


def aligned_mpjpe(poses: dict, truth: dict) -> float:
    """MPJPE (mm) over all frames (frames without a pose take the nearest posed frame's, as the stress
    harness does) after :func:`ground_align` of the root trajectory."""
    from keypose_flow.evaluation import mpjpe
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from stress import _hold_fill

    pred = _hold_fill(np.asarray(poses["markers"], float))
    gt = np.asarray(truth["markers"], float)
    root = _hold_fill(np.asarray(poses["root_pos"], float)[:, None, :])[:, 0]
    R, d = ground_align(root[:, :2], np.asarray(truth["root_pos"], float)[:, :2])
    al = pred.copy()
    al[..., :2] = pred[..., :2] @ R.T + d
    return float(mpjpe(al, gt) * 1000.0)


def camera_errors(est: dict, truth: dict, ref: int, width: int) -> dict:
    """Focal (% of the true), horizon row (px) and camera height (%) errors of ``est`` at frame ``ref``."""
    from keypose_flow.calibration import horizon_row_of_homography
    K, R, t = (np.asarray(truth[k], float)[ref] for k in ("K", "R", "t"))
    f_true = float(K[0, 0])
    hz_true = float(horizon_row_of_homography(np.asarray(truth["H_ground"], float)[ref], width))
    h_true = float((-R.T @ t)[2])
    return {"f_true": f_true, "f_est": est["f_px"], "f_err_pct": 100 * abs(est["f_px"] - f_true) / f_true,
            "horizon_true": hz_true, "horizon_est": est["horizon_v"],
            "horizon_err_px": abs(est["horizon_v"] - hz_true),
            "height_true": h_true, "height_est": est["camera_height_m"],
            "height_err_pct": 100 * abs(est["camera_height_m"] - h_true) / h_true,
            "focal_assumed": "ASSUMED" in str(est.get("message", "")) or "assumed" in str(est.get("message", ""))}


def measure(folder: Path, cache: Path, gait: bool = False) -> dict:
    """Both runs of one scene, scored."""
    from keypose_flow.evaluation import mpjpe
    from keypose_flow.scenes.bundle import read_groundtruth

    truth = read_groundtruth(folder / "truth.h5")
    name = folder.name.rsplit("-", 1)[0]
    out: dict = {"name": name}
    work = cache / "calibration"
    work.mkdir(parents=True, exist_ok=True)
    for tag, est in (("true", False), ("estimated", True)):
        man = work / f"{name}-{tag}{'-gait' if gait and est else ''}.json"
        rc, text, wall = run(folder / "bundle", cache, man, est, gait)
        out[f"{tag}_wall_s"] = round(wall, 1)
        poses = artefact(man, "refine") if rc == 0 and man.is_file() else None
        if poses is None:
            out[f"{tag}_error"] = text.strip().splitlines()[-1][:300] if text.strip() else f"exit {rc}"
            continue
        out[f"{tag}_mpjpe_aligned_mm"] = aligned_mpjpe(poses, truth)
        if not est:
            sys.path.insert(0, str(ROOT / "benchmarks"))
            from stress import _hold_fill
            out["true_mpjpe_raw_mm"] = float(mpjpe(_hold_fill(np.asarray(poses["markers"], float)),
                                                   np.asarray(truth["markers"], float)) * 1000.0)
        else:
            scene = artefact(man, "scene")
            ce = scene.get("camera_estimate") if scene else None
            if ce:
                ce = {k: (float(v) if not isinstance(v, str) else v) for k, v in ce.items()}
                out.update(camera_errors(ce, truth, int(scene["ref_frame"]), int(scene["original_width"])))
    if "true_mpjpe_aligned_mm" in out and "estimated_mpjpe_aligned_mm" in out:
        out["ratio"] = out["estimated_mpjpe_aligned_mm"] / out["true_mpjpe_aligned_mm"]
    return out


class _Ctx:
    """The slice of the engine's stage context ``VideoSource._estimate_camera`` uses (records warnings)."""

    def __init__(self):
        import logging
        self.log = logging.getLogger("calibration-benchmark")
        self.warnings: list[str] = []

    def warn(self, code: str, message: str, **_):
        self.warnings.append(code)


def camera_only(folder: Path, cache: Path, chain: str, silhouettes: bool, gait: bool = False) -> dict:
    """The automatic camera of one rendered scene (no pipeline), scored against the truth."""
    from keypose_flow.persons import PersonConfig, track_person
    from keypose_flow.scenes.bundle import read_groundtruth, read_video
    sys.path.insert(0, str(ROOT))
    from plugins.source.video import Params, VideoSource

    name = folder.name.rsplit("-", 1)[0]
    frames, fps = read_video(folder / "bundle" / "video.avi", 0, None, 1)
    truth = read_groundtruth(folder / "truth.h5")
    store = cache / "calibration" / "tracks"
    store.mkdir(parents=True, exist_ok=True)
    key = store / f"{name}.npz"
    if key.is_file():
        z = np.load(key)
        boxes, static = z["boxes"], bool(z["static"])
    else:
        tr = track_person(frames, PersonConfig())
        boxes, static = tr.boxes, bool(tr.static)
        np.savez(key, boxes=boxes, static=static)

    class _Track:
        pass
    trk = _Track()
    trk.boxes, trk.static, trk.success = boxes, static, bool(np.isfinite(boxes).all(axis=1).any())
    scene = {"frames": frames, "name": name, "fps": float(fps)}
    ctx = _Ctx()
    out = {"name": name, "static": static}
    try:
        VideoSource._estimate_camera(scene, trk, Params(video="x", calibration_chain=chain,
                                                        calibration_silhouettes=silhouettes,
                                                        calibration_gait=gait), ctx)
    except ValueError as exc:
        out["error"] = str(exc)[:300]
        return out
    ce = dict(scene["camera_estimate"])
    out.update(camera_errors(ce, truth, int(scene["ref_frame"]), frames.shape[2]))
    out["warnings"] = ctx.warnings
    out["message"] = ce.get("message", "")
    return out


def camera_only_main(dirs: list[Path], cache: Path, chain: str, silhouettes: bool, json_out: str,
                     gait: bool = False) -> int:
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())} on {os.cpu_count()} cores; "
          f"chain {chain}, silhouettes {silhouettes}, gait {gait}")
    print("| scene | camera | focal est / true px (err %) | horizon est / true px (err) | "
          "camera height est / true m (err %) | warnings |")
    print("|---|---|---|---|---|---|")
    rows = []
    for d in dirs:
        r = camera_only(d, cache, chain, silhouettes, gait)
        rows.append(r)
        if "error" in r:
            print(f"| {r['name']} | {'static' if r['static'] else 'moving'} | — | — | — | {r['error'][:120]} |",
                  flush=True)
            continue
        print(f"| {r['name']} | {'static' if r['static'] else 'moving'} | {r['f_est']:.0f} / {r['f_true']:.0f} "
              f"({100 * (r['f_est'] - r['f_true']) / r['f_true']:+.1f} %) | {r['horizon_est']:.1f} / "
              f"{r['horizon_true']:.1f} ({r['horizon_est'] - r['horizon_true']:+.1f}) | {r['height_est']:.2f} / "
              f"{r['height_true']:.2f} ({100 * (r['height_est'] - r['height_true']) / r['height_true']:+.1f} %) | "
              f"{', '.join(r['warnings']) or '—'} |", flush=True)
    ok = [r for r in rows if "error" not in r]
    for label, sel in (("static", [r for r in ok if r["static"]]), ("moving", [r for r in ok if not r["static"]]),
                       ("all", ok)):
        if not sel:
            continue
        parts = []
        for k, tol, unit in (("f_err_pct", 10, "%"), ("horizon_err_px", 5, "px"), ("height_err_pct", 10, "%")):
            v = np.array([r[k] for r in sel])
            parts.append(f"{k} median {np.median(v):.1f} / p90 {np.percentile(v, 90):.1f} / worst {v.max():.1f} {unit} "
                         f"(within {tol}: {int((v <= tol).sum())}/{len(v)})")
        print(f"{label} ({len(sel)} scenes, {sum(1 for r in rows if 'error' in r and r['static'] == (label == 'static'))} "
              f"failed): " + "; ".join(parts))
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    if json_out:
        Path(json_out).write_text(json.dumps(rows, indent=1, default=float))
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cache", required=True, help="cache root whose stress/scenes holds the rendered scenes")
    ap.add_argument("--only", nargs="*", default=list(DEFAULT_SCENES), help="scene names or prefixes")
    ap.add_argument("--json", default="")
    ap.add_argument("--camera-only", action="store_true", help="no pipeline: the camera estimate alone")
    ap.add_argument("--chain", default="keyframes", choices=("keyframes", "pairs"),
                    help="--camera-only: the moving camera's homographies (pairs: before 2026-12-18c)")
    ap.add_argument("--no-silhouettes", action="store_true", help="--camera-only: static cameras from boxes only")
    ap.add_argument("--gait", action="store_true",
                    help="the estimated camera with the gait prior (source/video's calibration_gait, off by default)")
    a = ap.parse_args(argv)
    cache = Path(a.cache)
    dirs = sorted(d for d in (cache / "stress" / "scenes").glob("*") if (d / "truth.h5").is_file()
                  and any(d.name.startswith(o) for o in a.only))
    if not dirs:
        print(f"no rendered scenes {a.only} under {cache}/stress/scenes", file=sys.stderr)
        return 2
    if a.camera_only:
        return camera_only_main(dirs, cache, a.chain, not a.no_silhouettes, a.json, a.gait)
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
    rows = []
    print("| scene | MPJPE true camera (raw / ground-aligned) mm | estimated camera (ground-aligned) mm | ratio | "
          "focal est / true px (err %) | horizon est / true px (err) | camera height est / true m (err %) |")
    print("|---|---|---|---|---|---|---|")
    for d in dirs:
        r = measure(d, cache, a.gait)
        rows.append(r)
        g = r.get

        def f(k, fmt):
            return format(g(k), fmt) if isinstance(g(k), (int, float)) else "—"
        focal = f"{f('f_est', '.0f')} / {f('f_true', '.0f')} ({f('f_err_pct', '.1f')} %)" + \
            (" assumed" if g("focal_assumed") else "")
        print(f"| {r['name']} | {f('true_mpjpe_raw_mm', '.0f')} / {f('true_mpjpe_aligned_mm', '.0f')} | "
              f"{f('estimated_mpjpe_aligned_mm', '.0f')} | {f('ratio', '.2f')} | {focal} | "
              f"{f('horizon_est', '.1f')} / {f('horizon_true', '.1f')} ({f('horizon_err_px', '.1f')}) | "
              f"{f('height_est', '.2f')} / {f('height_true', '.2f')} ({f('height_err_pct', '.1f')} %) |",
              flush=True)
        for k in ("true_error", "estimated_error"):
            if k in r:
                print(f"  {r['name']} {k}: {r[k]}")
    ratios = [r["ratio"] for r in rows if "ratio" in r]
    if ratios:
        print(f"ratio estimated / true: median {np.median(ratios):.2f}, worst {max(ratios):.2f} "
              f"(target <= 1.20); within: {sum(x <= 1.2 for x in ratios)}/{len(ratios)}")
    print(f"load average {' '.join(f'{x:.1f}' for x in os.getloadavg())}")
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
