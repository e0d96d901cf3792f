"""The person track of ``source/video`` against the truth of the stress world's rendered scenes.

For each scene bundle (``benchmarks/stress.py`` renders them into ``CACHE/stress/scenes``) the person
tracker runs as ``source/video`` runs it on a bundle (:func:`keypose_flow.persons.track_person`, walking
settings) and its boxes are compared with the true person box (``truth.h5``'s ``person_box``, the
silhouette's bounding box):

- ``right``: fraction of the frames with a visible true box where the track's box overlaps it with
  IoU ≥ 0.3 (on the right person);
- ``cover``: fraction of all frames with a box;
- ``h_ratio``: median track box height / true box height where right;
- ``target_ok``: the chosen track is the walker (its whole-frame detections are mostly on her);
- ``best_cand``: the best candidate's ``right`` fraction (is the walker among the candidates at all);
- ``scale``: the resize source/video applies (:func:`keypose_flow.persons.fit.resize_policy`).

Usage (a scene at a time, one core)::

    python benchmarks/persons.py --cache /work/CACHE [--only w05 w33] [--json OUT.json]
        [--then link_stabilised=false]

``--then KEY=VALUE ...`` also runs the tracker with those :class:`~keypose_flow.persons.PersonConfig`
settings on every scene (the "then" column beside today's defaults, in the same run).

Nothing is cached; ~5–10 CPU s a scene.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


def scene_dirs(cache: Path, only: list[str] | None) -> list[Path]:
    """Rendered scene folders (``truth.h5`` and ``bundle/``) under ``cache/stress/scenes``, by name."""
    dirs = sorted(d for d in (cache / "stress" / "scenes").glob("*") if (d / "truth.h5").is_file()
                  and (d / "bundle").is_dir())
    if only:
        dirs = [d for d in dirs if any(d.name.startswith(o) for o in only)]
    return dirs


def evaluate_track(boxes: np.ndarray, truth_boxes: np.ndarray) -> dict:
    """Right-person fraction, coverage and height ratio of ``boxes (T, 4)`` against ``truth_boxes (T, 4)``
    (both pixels of the same frames; NaN: no box)."""
    from keypose_flow.persons import box_iou

    b = np.asarray(boxes, float)
    g = np.asarray(truth_boxes, float)
    vis = np.isfinite(g).all(axis=1) & ((g[:, 3] - g[:, 1]) > 2)
    have = np.isfinite(b).all(axis=1)
    iou = box_iou(np.where(have[:, None], b, 0.0), np.where(vis[:, None], g, 0.0))
    right = vis & have & (iou >= 0.3)
    hr = ((b[:, 3] - b[:, 1]) / np.maximum(g[:, 3] - g[:, 1], 1.0))[right]
    return {"right": float(right.sum() / max(vis.sum(), 1)), "cover": float(have.mean()),
            "h_ratio": float(np.median(hr)) if len(hr) else float("nan"),
            "truth_h": float(np.median((g[:, 3] - g[:, 1])[vis])) if vis.any() else float("nan")}


def parse_settings(items: list[str]) -> dict:
    """``KEY=VALUE`` strings -> PersonConfig keyword arguments (VALUE read as YAML: true, 0.3, [1, 2])."""
    import yaml

    from keypose_flow.persons import PersonConfig

    known = set(PersonConfig.__dataclass_fields__)
    out = {}
    for it in items:
        if "=" not in it:
            raise SystemExit(f"persons: --then takes KEY=VALUE, got {it!r}")
        k, v = it.split("=", 1)
        if k not in known:
            raise SystemExit(f"persons: --then {k}: not a PersonConfig setting ({', '.join(sorted(known))})")
        out[k] = yaml.safe_load(v)
    return out


def measure(folder: Path, fit_px: float, max_scale: float, keep: tuple[float, float] | None = (61.0, 113.0),
            settings: dict | None = None, scene: dict | None = None) -> dict:
    """One scene: the tracker as ``source/video`` runs it on the bundle, scored against the truth
    (``settings``: PersonConfig keyword arguments over the walking ones)."""
    from keypose_flow.persons import PersonConfig, track_person
    from keypose_flow.persons.fit import resize_policy
    from keypose_flow.scenes.bundle import read_bundle, read_groundtruth

    scene = scene if scene is not None else read_bundle(folder / "bundle", groundtruth=False)
    truth = read_groundtruth(folder / "truth.h5")
    t0 = time.process_time()
    kw = dict(hold=False, width_factor=0.5, prefer_moving=True)
    kw.update(settings or {})
    tr = track_person(scene["frames"], PersonConfig(**kw))
    cpu = time.process_time() - t0
    import hashlib

    out = {"name": folder.name.rsplit("-", 1)[0], "cpu_s": round(cpu, 1), "static": bool(tr.static),
           "boxes_digest": hashlib.sha1(np.ascontiguousarray(np.nan_to_num(tr.boxes, nan=-1.0)).tobytes()
                                        ).hexdigest()[:12],
           "n_tracks": int(len(tr.tracks)), "target": int(tr.target), "message": tr.message}
    out.update(evaluate_track(tr.boxes, truth["person_box"]))
    cand = [evaluate_track(tr.tracks[i], truth["person_box"]) for i in range(len(tr.tracks))]
    # a candidate's raw whole-frame detections: "right" over the frames it was seen in
    seen = [np.isfinite(tr.tracks[i]).all(axis=1) for i in range(len(tr.tracks))]
    on = [c["right"] * max(np.isfinite(truth["person_box"]).all(axis=1).sum(), 1) / max(s.sum(), 1)
          for c, s in zip(cand, seen)]
    out["best_cand"] = int(np.argmax(on)) if on else -1
    out["best_cand_on"] = float(max(on)) if on else 0.0
    out["target_on"] = float(on[tr.target]) if tr.target >= 0 and on else 0.0
    out["target_ok"] = bool(out["target_on"] >= 0.5)
    if tr.success:
        out["scale"] = float(resize_policy(tr.boxes, fit_px, keep=keep, max_scale=max_scale))
    else:
        out["scale"] = 1.0
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cache", required=True, help="cache root whose stress/scenes holds the rendered scenes")
    ap.add_argument("--only", nargs="*", default=None, help="scene names or prefixes (w05 w33 ...)")
    ap.add_argument("--fit-person-px", type=float, default=72.0)
    ap.add_argument("--max-scale", type=float, default=3.0)
    ap.add_argument("--keep-px", type=float, nargs="*", default=[61.0, 113.0],
                    help="source/video's keep_px (box heights not resized; none: always fit)")
    ap.add_argument("--json", default="")
    ap.add_argument("--then", nargs="*", default=None, metavar="KEY=VALUE",
                    help="also run with these PersonConfig settings (then -> now per scene)")
    a = ap.parse_args(argv)
    then = parse_settings(a.then) if a.then else None
    rows = []
    dirs = scene_dirs(Path(a.cache), a.only)
    if not dirs:
        print(f"no rendered scenes under {a.cache}/stress/scenes", file=sys.stderr)
        return 2
    print(f"{'scene':34s} {'right':>5s} {'cover':>5s} {'h/gt':>5s} {'gt_h':>5s} {'tgt':>3s} {'on':>4s} "
          f"{'best':>4s} {'scale':>5s} {'cpu':>5s}")
    from keypose_flow.scenes.bundle import read_bundle

    keep = tuple(a.keep_px) if a.keep_px else None
    for d in dirs:
        scene = read_bundle(d / "bundle", groundtruth=False)
        r = measure(d, a.fit_person_px, a.max_scale, keep, scene=scene)
        if then is not None:
            r["then"] = measure(d, a.fit_person_px, a.max_scale, keep, settings=then, scene=scene)
        rows.append(r)
        line = (f"{r['name']:34s} {r['right']:5.2f} {r['cover']:5.2f} {r['h_ratio']:5.2f} {r['truth_h']:5.0f} "
                f"{r['target']:3d} {r['target_on']:4.2f} {r['best_cand_on']:4.2f} {r['scale']:5.2f} "
                f"{r['cpu_s']:5.1f}")
        if then is not None:
            t = r["then"]
            line += (f"   then: right {t['right']:4.2f} cover {t['cover']:4.2f} on {t['target_on']:4.2f}"
                     f" {'same boxes' if t['boxes_digest'] == r['boxes_digest'] else 'BOXES DIFFER'}")
        print(line, flush=True)
    right = np.array([r["right"] for r in rows])
    print(f"{len(rows)} scenes: right median {np.median(right):.2f}, mean {right.mean():.2f}, "
          f"worst {right.min():.2f}; wrong target {sum(not r['target_ok'] for r in rows)}")
    if then is not None:
        rt = np.array([r["then"]["right"] for r in rows])
        print(f"then ({' '.join(a.then)}): right median {np.median(rt):.2f}, mean {rt.mean():.2f}, "
              f"worst {rt.min():.2f}; wrong target {sum(not r['then']['target_ok'] for r in rows)}; "
              f"better / worse by > 0.05: {int(np.sum(right > rt + 0.05))} / {int(np.sum(right < rt - 0.05))}")
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
