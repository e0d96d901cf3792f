"""``check/sanity``'s findings on the stored stress-world runs, beside the truth: do they fire where the
poses are off the person, and stay quiet where they are on her?

For every walking scene with a stored run of the code ``--manifest-code`` (``manifest-<code>.json`` in the
scene folder; ``benchmarks/stress.py`` prints the code in its header), the checks of
:func:`keypose_flow.persons.sanity.check_poses` run on that run's artefacts exactly as the ``check/sanity``
stage runs them (refined poses, the person track and its other candidate tracks, the linker's retained
detections, the registration). Beside the findings, the truth:

- ``on_her``: fraction of the valid frames whose projected body box overlaps the true person box with
  IoU ≥ 0.3;
- ``det_off``: retained detections whose ground point is more than 0.75 m from the true root.

Usage::

    python benchmarks/sanity.py --cache /work/CACHE --manifest-code 621936e4f7b7 [--only w26 w43] [--json OUT]

No pipeline runs; a second or two a scene.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

#: findings about the person (the others — stature, support, frontal — are not the subject here)
PERSON_CODES = ("person_hidden", "detections_far_from_person", "detections_on_other_person",
                "pose_on_other_person", "pose_far_from_person", "ground_position_mismatch", "stature_mismatch")


def _artefact(manifest: dict, stage: str):
    from keypose_flow.engine.h5store import read_artefact

    st = manifest.get("stages", {}).get(stage, {})
    arts = st.get("artefacts", {})
    if not arts:
        return None
    return read_artefact(arts[next(iter(arts))])


def measure(folder: Path, code: str) -> dict | None:
    """One scene's findings and truth, or None without a stored run of ``code``."""
    from keypose_flow.camera import apply_homography
    from keypose_flow.export.poses2d import project_markers
    from keypose_flow.export.skeleton import camera_from_ground_homography
    from keypose_flow.persons import box_iou
    from keypose_flow.persons.sanity import SanityConfig, check_poses, pose_boxes, scene_tracks
    from keypose_flow.scenes.bundle import read_groundtruth

    man_path = folder / f"manifest-{code}.json"
    if not man_path.is_file():
        return None
    manifest = json.loads(man_path.read_text())
    scene, poses = _artefact(manifest, "scene"), _artefact(manifest, "refine")
    per, link, reg = _artefact(manifest, "persons"), _artefact(manifest, "link"), _artefact(manifest, "registration")
    if scene is None or poses is None or per is None:
        return None
    truth = read_groundtruth(folder / "truth.h5")
    s = float(scene.get("scale", 1.0))
    T = len(poses["markers"])
    H = np.asarray(reg["H_ground"], float) if reg is not None else np.broadcast_to(scene["H_ground_ref"], (T, 3, 3))
    K = np.asarray(scene["K"], float)
    uv, _ = project_markers(poses["markers"], K, H, 1.0)
    R, t = camera_from_ground_homography(K, H)
    cam = -np.einsum("tji,tj->ti", R, t)[:, :2]
    boxes = np.asarray(per.get("boxes_scene", per["boxes"]), float)
    tracks = scene_tracks(per, scene)
    det_f = det_uv = None
    if link is not None and len(np.asarray(link["frame"])):
        det_f = np.asarray(link["frame"], int)
        det_uv = apply_homography(H[det_f], np.asarray(link["ground_xy"], float)[:, None, :])[:, 0]
    valid0 = np.asarray(poses.get("valid", np.ones(T, bool)), bool)
    _, findings = check_poses(valid0, uv, boxes, root_xy=np.asarray(poses["root_pos"], float)[:, :2], camera_xy=cam,
                              fps=float(scene["fps"]), image_support=poses.get("image_support"), det_frame=det_f,
                              det_uv=det_uv, walking=True, tracks=tracks, target=int(per.get("target", -1)),
                              cfg=SanityConfig())
    tb = np.asarray(truth["person_box"], float) * s
    pb = pose_boxes(uv)
    ok = valid0 & np.isfinite(pb).all(axis=1) & np.isfinite(tb).all(axis=1)
    on_her = float(np.mean(box_iou(pb[ok], tb[ok]) >= 0.3)) if ok.any() else float("nan")
    det_off = 0
    if link is not None and len(np.asarray(link["frame"])):
        e = np.linalg.norm(np.asarray(link["ground_xy"], float) - truth["root_pos"][det_f, :2], axis=1)
        det_off = int(np.sum(e > 0.75))
    return {"name": folder.name.rsplit("-", 1)[0], "on_her": on_her, "det_off": det_off,
            "n_det": 0 if det_f is None else int(len(det_f)), "n_tracks": 0 if tracks is None else int(len(tracks)),
            "findings": {f.code: f.details for f in findings}}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cache", required=True, help="cache root whose stress/scenes holds the scene folders")
    ap.add_argument("--manifest-code", required=True, help="code fingerprint of the stored runs to check")
    ap.add_argument("--only", nargs="*", default=None, help="scene names or prefixes")
    ap.add_argument("--json", default="")
    a = ap.parse_args(argv)
    dirs = sorted(d for d in (Path(a.cache) / "stress" / "scenes").glob("w*") if (d / "truth.h5").is_file())
    if a.only:
        dirs = [d for d in dirs if any(d.name.startswith(o) for o in a.only)]
    rows = []
    print(f"{'scene':34s} {'on_her':>6s} {'det_off':>7s} {'tracks':>6s}  findings")
    for d in dirs:
        r = measure(d, a.manifest_code)
        if r is None:
            continue
        rows.append(r)
        codes = [c for c in r["findings"] if c in PERSON_CODES]
        print(f"{r['name']:34s} {r['on_her']:6.2f} {r['det_off']:4d}/{r['n_det']:<2d} {r['n_tracks']:6d}  "
              f"{', '.join(codes) or '-'}", flush=True)
    if not rows:
        print(f"no stored run of code {a.manifest_code} under {a.cache}/stress/scenes", file=sys.stderr)
        return 2
    for c in PERSON_CODES:
        fired = [r for r in rows if c in r["findings"]]
        bad = [r for r in fired if r["on_her"] < 0.7 or r["det_off"] > 0]
        print(f"{c:28s} fires on {len(fired):2d} of {len(rows)} scenes ({len(bad)} with the poses off her "
              f"(on_her < 0.7) or a retained detection > 0.75 m off): {', '.join(r['name'][:3] for r in fired)}")
    off = [r["name"][:3] for r in rows if r["on_her"] < 0.7]
    print(f"poses off her (on_her < 0.7): {', '.join(off) or 'none'}")
    if a.json:
        Path(a.json).write_text(json.dumps(rows, indent=1, default=float))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
