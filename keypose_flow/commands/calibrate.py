"""``keypose-flow calibrate CLIP``: estimate the camera from the person in a clip and write a
``camera.yaml`` plus a check image.

The person is tracked (:func:`keypose_flow.persons.track_person`: HOG pedestrian detector, background
subtraction for a static camera), the camera is estimated from her boxes
(:func:`keypose_flow.calibration.estimate_camera`; moving camera: with the background homographies
between frames), and ``DIR/camera.yaml`` (K and ground points of the reference frame, readable by the
bundle reader as it is) and ``DIR/check.png`` (a metric grid on the ground, the horizon, poles of the
person's stature at her feet, over the reference frame) are written. Look at the check image.

Also runnable without the engine's CLI::

    python -m keypose_flow.commands.calibrate ../shared/videos/walking_park.mp4 --out calib/walk
"""
from __future__ import annotations

import argparse
import logging
import os
import sys
from pathlib import Path

from keypose_flow.lazy import cv2
import numpy as np

__all__ = ["register", "main", "calibrate_clip"]

log = logging.getLogger(__name__)


def calibrate_clip(clip: str | Path, *, stature_m: float = 1.70, partial: dict | None = None,
                   static: str = "auto", hold: bool = False, width_factor: float = 0.5,
                   stop: int | None = None, assume_focal: bool = True, out: str | Path | None = None,
                   warnings: list | None = None) -> tuple:
    """Track the person, estimate the camera and (with ``out``) write ``camera.yaml`` and ``check.png``.

    Parameters
    ----------
    clip : path
        A video file, a frames folder, or a bundle folder / camera.yaml (its video, and its
        ``focal_px`` / ``horizon_v`` / ``camera_height_m`` / ``stature_m`` / ``person`` as given).
    stature_m : float
        The person's height, metres.
    partial : dict, optional
        Known ``focal_px`` / ``horizon_v`` / ``camera_height_m`` (over those of a camera.yaml).
    static : {"auto", "yes", "no"}
        Whether the camera is static (auto: from the background's image motion).
    hold : bool
        The person stays in place (golf).
    width_factor : float
        Person width / HOG window width (0.5 walking, 0.7 golf).
    stop : int, optional
        Use only the first ``stop`` frames.
    assume_focal : bool
        When the clip does not determine the camera, fall back as ``keypose-flow video`` does
        (:func:`keypose_flow.calibration.auto.auto_camera`: a loose fit, her boxes, the focal length
        ``max(width, height)`` pixels, a camera at eye height — each said so); False: fail instead.
    out : path, optional
        Folder for ``camera.yaml`` and ``check.png``.
    warnings : list, optional
        Receives ``(code, message)`` of each fallback taken (``camera_uncertain``, ``camera_assumed``).

    Returns
    -------
    estimate : CameraEstimate
    track : keypose_flow.persons.PersonTrack
    written : list of Path
    """
    from ..calibration import estimate_camera, write_estimate_yaml
    from ..calibration.check import draw_check_image
    from ..calibration.auto import auto_camera, person_measurements
    from ..persons import PersonConfig, track_person
    from ..scenes.bundle import guess_focal, read_camera_yaml, read_video

    clip = Path(clip)
    given: dict = {}
    hint = None
    fps = None
    video = clip
    if clip.is_dir() and (clip / "camera.yaml").is_file() or clip.suffix in (".yaml", ".yml"):
        spec = read_camera_yaml(clip)
        if spec.video is None:
            raise ValueError(f"{spec.path}: names no video and none lies beside it")
        video, fps = spec.video, spec.fps
        given = spec.partial_camera() if not spec.has_ground else {}
        if spec.stature_m is not None and stature_m == 1.70:
            stature_m = spec.stature_m
        if spec.person is not None:
            hint = (int(spec.person["frame"]), np.asarray(spec.person["box"], float))
        if spec.static_camera is not None and static == "auto":
            static = "yes" if spec.static_camera else "no"
    given.update({k: float(v) for k, v in (partial or {}).items() if v is not None})
    frames, vfps = read_video(video, 0, stop, 1)
    fps = fps or vfps
    T, H, W = frames.shape[:3]
    cfg = PersonConfig(static=static, hold=hold, width_factor=width_factor, prefer_moving=not hold)
    track = track_person(frames, cfg, hint=hint, fps=float(fps) if fps else None)
    log.info("persons: %s", track.message)
    is_static = bool(track.static)
    H_pair, axes = person_measurements(frames, track.boxes, is_static, hold=hold)
    if assume_focal:
        # the same fallbacks as keypose-flow video (source/video): loose fit, boxes, a camera at eye height
        auto = auto_camera(track.boxes, W, H, stature_m=stature_m, static=is_static, H_pair=H_pair, axes=axes,
                           focal_guess=guess_focal(W, H), partial=given)
        est = auto.estimate
        for code, message, _ in auto.warnings:
            log.info("%s: %s", code, message)
            if warnings is not None:
                warnings.append((code, message))
    else:
        est = estimate_camera(track.boxes, W, H, stature_m=stature_m, static=is_static, H_pair=H_pair,
                              partial=given, axes=axes)
    written: list[Path] = []
    if out is not None and est.success:
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        vid = Path(video).resolve()
        try:
            rel = os.path.relpath(vid, out.resolve())
        except ValueError:         # another drive (Windows)
            rel = str(vid)
        written.append(write_estimate_yaml(out / "camera.yaml", est, name=Path(video).stem, video=rel,
                                           fps=fps))
        check = draw_check_image(frames[est.ref_frame], est, track.boxes)
        p = out / "check.png"
        if not cv2.imwrite(str(p), check):
            raise OSError(f"calibrate: could not write {p}")
        written.append(p)
    return est, track, written


def cmd_calibrate(args: argparse.Namespace) -> int:
    partial = {"focal_px": args.focal, "horizon_v": args.horizon, "camera_height_m": args.camera_height}
    static = "auto" if args.camera == "auto" else ("yes" if args.camera == "static" else "no")
    out = Path(args.out) if args.out else Path("calib") / Path(args.clip).stem
    notes: list = []
    est, track, written = calibrate_clip(args.clip, stature_m=args.stature, partial=partial, static=static,
                                         hold=args.hold, width_factor=args.width_factor, stop=args.stop,
                                         assume_focal=not args.strict, out=out, warnings=notes)
    sys.stdout.write(f"person: {track.message}\n")
    sys.stdout.write(f"camera: {'static' if est.static else 'moving'}; {est.message}\n")
    for code, message in notes:
        sys.stdout.write(f"warning {code}: {message}\n")
    if not est.success:
        sys.stderr.write("calibrate: the camera could not be estimated from this clip; give the missing values "
                         "(--focal, --horizon, --camera-height, or in camera.yaml) or ground points\n")
        return 1
    for p in written:
        sys.stdout.write(f"wrote {p}\n")
    return 0


def register(subparsers) -> None:
    """Add ``calibrate`` to the ``keypose-flow`` parser."""
    p = subparsers.add_parser("calibrate", help="estimate the camera from the person in a clip (camera.yaml + "
                              "check image)",
                              description="Track the person, estimate focal length, horizon and camera height "
                              "from her boxes (an assumed stature gives the scale), write camera.yaml and a "
                              "check image with a metric grid on the ground.")
    p.add_argument("clip", help="video file, frames folder, or a bundle folder / camera.yaml")
    p.add_argument("--stature", type=float, default=1.70, help="the person's height, metres (default 1.70)")
    p.add_argument("--out", help="output folder (default calib/<clip name>)")
    p.add_argument("--focal", type=float, help="known focal length, pixels")
    p.add_argument("--horizon", type=float, help="known horizon row at the centre column, pixels")
    p.add_argument("--camera-height", type=float, help="known camera height, metres")
    p.add_argument("--camera", choices=("auto", "static", "moving"), default="auto",
                   help="static or moving camera (auto: from the background's motion)")
    p.add_argument("--hold", action="store_true", help="the person stays in place (golf)")
    p.add_argument("--width-factor", type=float, default=0.5,
                   help="person width / HOG window width (0.5 walking, 0.7 golf)")
    p.add_argument("--stop", type=int, help="use only the first STOP frames")
    p.add_argument("--strict", action="store_true",
                   help="fail when the clip does not determine the camera instead of falling back (a loose fit, "
                   "the focal length max(width, height), a camera at eye height)")
    p.set_defaults(func=cmd_calibrate)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m keypose_flow.commands.calibrate")
    sub = parser.add_subparsers(dest="command")
    register(sub)
    args = parser.parse_args(["calibrate"] + list(sys.argv[1:] if argv is None else argv))
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    from ..scenes.bundle import BundleError
    try:
        return args.func(args)
    except (BundleError, FileNotFoundError, ValueError) as e:
        sys.stderr.write(f"error: {e}\n")
        return 2


if __name__ == "__main__":
    sys.exit(main())
