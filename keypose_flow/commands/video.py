"""``keypose-flow video CLIP --activity walking|golf``: a user's own clip in, 3-D motion out.

No camera.yaml, no ground truth, no hand tuning: this runs ``pipelines/walking_video.yaml`` (or
``golf_video.yaml``) with ``scene.video=CLIP``. The person is tracked, the frames are resized to the
templates' range, the camera is estimated from the person (``keypose_flow.calibration``), and every
export goes to ``out/<clip name>/`` (``--out DIR``). After a successful run the folder also holds a
``camera.yaml`` with the camera that was used (original video pixels; edit it and rerun with
``--camera``), so the folder is a scene bundle of the clip.

Equivalent to::

    keypose-flow run pipelines/walking_video.yaml --set scene.video=CLIP --set out.path=out/CLIP
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

__all__ = ["register", "main", "pipeline_path", "run_args", "write_bundle_camera"]

ACTIVITIES = ("walking", "golf")


def pipeline_path(activity: str) -> Path:
    """``pipelines/<activity>_video.yaml`` of this checkout."""
    root = Path(__file__).resolve().parents[2]
    p = root / "pipelines" / f"{activity}_video.yaml"
    if not p.is_file():
        raise FileNotFoundError(f"video: {p} not found; run from a checkout of keypose-flow installed with "
                                "`pip install -e .` (the pipelines live in the repository, not in the wheel)")
    return p


def run_args(args: argparse.Namespace) -> list[str]:
    """The ``keypose-flow run`` arguments this command stands for."""
    clip = Path(args.clip).expanduser().resolve()
    out = Path(args.out).expanduser() if args.out else Path("out") / (clip.stem if clip.suffix else clip.name)
    q = json.dumps    # a JSON string is a YAML string: paths with ':' or '#' stay paths
    argv = ["run", str(pipeline_path(args.activity)), "--set", f"scene.video={q(str(clip))}",
            "--set", f"out.path={q(str(out))}", "--set", f"scene.stature_m={args.stature}"]
    if args.camera:
        cam = Path(args.camera).expanduser().resolve()
        argv += ["--set", f"scene.bundle={q(str(cam))}"]
    if args.views:
        argv += ["--set", f"templates.views={args.views}"]
    for s in args.set or []:
        argv += ["--set", s]
    if args.cache:
        argv += ["--cache", args.cache]
    if args.jobs is not None:      # None: run's own default (the cores); 1 means one stage at a time
        argv += ["--jobs", str(args.jobs)]
    return argv


def write_bundle_camera(scene: dict, clip: Path, folder: Path) -> Path:
    """Write ``folder/camera.yaml`` describing the camera a run used, in the original video's pixels.

    Four ground points are taken around where the person stands in the reference frame (image rows
    between her feet and the bottom of the image, columns at 30 % and 70 % of the width), so the file
    is an ordinary bundle camera.yaml (docs/scenes.md) that a person can correct.
    """
    from ..camera import apply_homography
    from ..persons.fit import scale_matrix
    from ..scenes.bundle import write_camera_yaml

    s = float(scene.get("scale", 1.0))
    Si = np.linalg.inv(scale_matrix(s))
    K = Si @ np.asarray(scene["K"], float)
    Hg = Si @ np.asarray(scene["H_ground_ref"], float)
    W, H = int(scene.get("original_width", scene["width"])), int(scene.get("original_height", scene["height"]))
    ref = int(scene["ref_frame"])
    feet = 0.75 * H
    per = scene.get("persons")
    if isinstance(per, dict) and "boxes" in per:
        b = np.asarray(per["boxes"], float)
        ok = np.isfinite(b).all(axis=1)
        if ok.any():
            k = np.flatnonzero(ok)[np.argmin(np.abs(np.flatnonzero(ok) - ref))]
            feet = float(np.clip(b[k, 3], 0.5 * H, 0.95 * H))
    rows = [feet, min(H - 1.0, feet + 0.25 * (H - feet) + 2)]
    img = np.array([[0.3 * W, rows[0]], [0.7 * W, rows[0]], [0.7 * W, rows[1]], [0.3 * W, rows[1]]])
    ground = apply_homography(np.linalg.inv(Hg), img[None])[0]
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "camera.yaml"
    try:
        video = str(clip.resolve().relative_to(folder.resolve(), walk_up=True))  # type: ignore[call-arg]
    except (TypeError, ValueError):
        video = str(clip.resolve())
    write_camera_yaml(path, fps=float(scene["fps"]), width=W, height=H, K=K, name=str(scene.get("name", clip.stem)),
                      video=video, static_camera=bool(scene.get("static_camera", True)), ref_frame=ref,
                      image_points=img, ground_points=ground)
    est = scene.get("camera_estimate")
    if isinstance(est, dict):
        assumed = [k for k in str(est.get("assumed", "")).split(",") if k]
        names = {"focal_px": "focal length", "horizon_v": "horizon", "camera_height_m": "camera height"}
        guess = (f"# GUESSED, not measured: {', '.join(names.get(k, k) for k in assumed)} (see the run's "
                 "camera_assumed warning).\n") if assumed else ""
        note = (f"# camera estimated by keypose-flow from the person (assumed stature {est.get('stature_m', 1.7):.2f} m):\n"
                f"# focal {est.get('f_px', float('nan')):.0f} px, horizon row {est.get('horizon_v', float('nan')):.0f}, "
                f"camera height {est.get('camera_height_m', float('nan')):.2f} m (pixels of the original video).\n"
                + guess +
                "# The ground points are four image points with where this camera puts them on the ground;\n"
                "# replace them with measured ones, or K with the real focal length, and rerun with --camera.\n")
        path.write_text(note + path.read_text())
    return path


def cmd_video(args: argparse.Namespace) -> int:
    from .. import cli

    clip = Path(args.clip).expanduser()
    if not clip.exists():
        sys.stderr.write(f"error: video: {args.clip} not found; give the path of a video file or a folder of "
                         "frames\n")
        return 2
    if args.stature <= 0.5 or args.stature > 2.5:
        sys.stderr.write(f"error: video: --stature {args.stature} m is not a person's height (0.5-2.5 m)\n")
        return 2
    try:
        argv = run_args(args)
    except FileNotFoundError as e:
        sys.stderr.write(f"error: {e}\n")
        return 2
    sys.stdout.write("keypose-flow " + " ".join(argv) + "\n")
    sys.stdout.flush()
    code = cli.main(["-v"] * int(getattr(args, "verbose", 0) or 0) + argv)
    if code != 0 or args.camera:
        return code
    # the run succeeded: write the camera it used next to the exports (the folder becomes a bundle)
    from ..engine.runner import run_pipeline

    sets = [argv[i + 1] for i in range(len(argv)) if argv[i] == "--set"]
    res = run_pipeline(argv[1], sets=sets, cache_dir=args.cache, until="out")
    if res.ok:
        out = Path(res.artefact("out")["path"])
        cam = write_bundle_camera(res.artefact("scene"), clip, out)
        sys.stdout.write(f"camera used: {cam} (edit it and rerun with --camera {cam})\n")
        files = sorted(p.name for p in out.iterdir() if p.is_file())
        sys.stdout.write(f"files in {out}: {', '.join(files)}\n")
    return code


def register(subparsers) -> None:
    """Add ``video`` to the ``keypose-flow`` parser."""
    p = subparsers.add_parser("video", help="a video of one person walking or swinging a golf club -> 3-D motion "
                              "(no camera.yaml needed)",
                              description="Track the person, estimate the camera from her, recover her 3-D "
                              "motion and write overlay.mp4, contact_sheet.png, trajectory.png, sideview, "
                              "poses.csv/json, poses_2d.csv and poses.bvh to out/<clip name>/.")
    p.add_argument("clip", help="video file (mp4, avi, mov...) or folder of frames")
    p.add_argument("--activity", choices=ACTIVITIES, default="walking", help="what the person does (default walking)")
    p.add_argument("--out", metavar="DIR", help="output folder (default out/<clip name>)")
    p.add_argument("--camera", metavar="CAMERA_YAML", help="a camera.yaml to use instead of the estimate "
                   "(docs/scenes.md; may name the video itself)")
    p.add_argument("--stature", type=float, default=1.70, metavar="M",
                   help="the person's height, metres (sets the metric scale; default 1.70)")
    p.add_argument("--views", choices=("six", "eight"), help="template views (default eight: front and back too)")
    p.add_argument("--set", action="append", metavar="STAGE.PARAM=VALUE", help="any other pipeline parameter")
    p.add_argument("--cache", metavar="DIR", help="cache root")
    p.add_argument("--jobs", "-j", type=int, default=None,
                   help="independent stages run in parallel (threads); default: the cores ($KEYPOSE_FLOW_JOBS "
                   "overrides), 1: one after another")
    p.set_defaults(func=cmd_video)


def main(argv: list[str] | None = None) -> int:
    """``python -m keypose_flow.commands.video CLIP ...``."""
    ap = argparse.ArgumentParser(prog="keypose-flow")
    ap.add_argument("-v", "--verbose", action="count", default=0)
    sub = ap.add_subparsers()
    register(sub)
    args = ap.parse_args(["video"] + list(sys.argv[1:] if argv is None else argv))
    return int(args.func(args))


if __name__ == "__main__":
    sys.exit(main())
