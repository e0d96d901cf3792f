"""``keypose-flow synth`` and ``keypose-flow show-scene``.

Also runnable without the engine's CLI::

    python -m keypose_flow.commands.scenes synth walking --trial 07_03 --out scenes/walk --seed 0
    python -m keypose_flow.commands.scenes show-scene scenes/walk --out sheet.png
"""
from __future__ import annotations

import argparse
import logging
import sys
import time
from pathlib import Path

from keypose_flow.lazy import cv2
import numpy as np

__all__ = ["register", "main"]

log = logging.getLogger(__name__)


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(x) for x in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--size must look like 320x240, got {text!r}") from None
    return w, h


def cmd_synth(args: argparse.Namespace) -> int:
    from ..scenes.synth import SynthConfig, synthesize

    w, h = args.size
    cfg = SynthConfig(activity=args.activity, driver=args.driver, trial=args.trial or "",
                      mocap_dir=args.mocap or "", model_sample=args.sample, n_frames=args.frames,
                      fps=args.fps, width=w, height=h, path=args.path, radius=args.radius,
                      amplitude=args.amplitude, wavelength=args.wavelength, camera=args.camera or "",
                      distance=args.distance, cam_height=args.cam_height,
                      azimuth=float("nan") if args.azimuth is None else np.deg2rad(args.azimuth),
                      wobble=-1.0 if args.wobble is None else args.wobble, person_px=args.person_px,
                      n_boxes=args.boxes, n_walls=args.walls, n_distractors=args.distractors,
                      lighting=args.lighting, shadow=args.shadow, noise=args.noise, blur=args.blur,
                      jpeg=args.jpeg, motion_blur=args.motion_blur, club=not args.no_club, seed=args.seed, name=args.name or "")
    t0 = time.perf_counter()
    scene = synthesize(cfg)
    dt = time.perf_counter() - t0
    out = scene.write(args.out, video_format=args.format)
    gt = scene.groundtruth
    hpx = gt["person_box"][:, 3] - gt["person_box"][:, 1]
    sys.stdout.write(f"wrote {out}: {len(scene.frames)} frames {w}x{h} @ {cfg.fps:g} fps, "
                     f"person {int(hpx.min())}-{int(hpx.max())} px tall, "
                     f"{len(gt['key_frames'])} key postures, {dt:.1f} s\n")
    return 0


def cmd_show_scene(args: argparse.Namespace) -> int:
    from ..scenes.bundle import read_bundle, read_camera_yaml
    from ..scenes.sheet import contact_sheet, groundtruth_panel

    scene = read_bundle(args.dir, video=args.video, stop=args.stop)
    spec = read_camera_yaml(args.dir)
    if args.panel is not None:
        sheet = groundtruth_panel(scene, args.panel)
    else:
        frames = None if not args.frames else np.array([int(x) for x in args.frames.split(",")])
        sheet = contact_sheet(scene, n=args.n, columns=args.columns, scale=args.scale, frames=frames,
                              ground_points=spec.ground_points)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    if args.colors:
        from PIL import Image  # matplotlib's dependency; only for palette PNGs (small figures)
        im = Image.fromarray(sheet[..., ::-1].copy()).quantize(colors=args.colors, method=Image.Quantize.MEDIANCUT)
        im.save(str(args.out), optimize=True)
    elif not cv2.imwrite(str(args.out), sheet, [cv2.IMWRITE_PNG_COMPRESSION, 9]):
        sys.stderr.write(f"show-scene: could not write {args.out}\n")
        return 1
    sys.stdout.write(f"wrote {args.out} ({sheet.shape[1]}x{sheet.shape[0]})\n")
    return 0


def register(subparsers) -> None:
    """Add ``synth`` and ``show-scene`` to the ``keypose-flow`` parser."""
    p = subparsers.add_parser("synth", help="render a synthetic scene bundle with ground truth",
                              description="Render a synthetic scene bundle (frames/, camera.yaml, "
                              "groundtruth.h5) driven by a CMU trial or the shipped motion model.")
    p.add_argument("activity", choices=("walking", "golf"))
    p.add_argument("--trial", help="CMU trial, e.g. 07_03 (default 07_03 / 64_08: test split)")
    p.add_argument("--out", required=True, help="output bundle folder")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--driver", choices=("trial", "model"), default="trial")
    p.add_argument("--sample", type=int, default=0, help="training sample of the motion model (--driver model)")
    p.add_argument("--mocap", help="CMU folder (default ../shared/mocap/cmu)")
    p.add_argument("--frames", type=int, default=0, help="number of frames (0: 250 walking, whole swing golf)")
    p.add_argument("--fps", type=float, default=25.0)
    p.add_argument("--size", type=_size, default=(320, 240), help="WxH pixels")
    p.add_argument("--path", choices=("straight", "circle", "s_curve"), default="circle")
    p.add_argument("--radius", type=float, default=5.0, help="circle radius, m")
    p.add_argument("--amplitude", type=float, default=1.5, help="S-curve amplitude, m")
    p.add_argument("--wavelength", type=float, default=12.0, help="S-curve wavelength, m")
    p.add_argument("--camera", choices=("static", "pan", "follow", "handheld"),
                   help="default follow (walking), static (golf)")
    p.add_argument("--distance", type=float, default=0.0, help="camera distance, m (0: default)")
    p.add_argument("--cam-height", type=float, default=2.0, help="m")
    p.add_argument("--azimuth", type=float, help="camera direction, degrees (see docs/scenes.md)")
    p.add_argument("--wobble", type=float, help="hand-held wobble 0..1")
    p.add_argument("--person-px", type=float, default=90.0, help="person height in pixels")
    p.add_argument("--boxes", type=int, default=6)
    p.add_argument("--walls", type=int, default=3)
    p.add_argument("--distractors", type=int, default=3)
    p.add_argument("--lighting", type=float, default=0.5, help="lighting drift 0..1")
    p.add_argument("--shadow", type=float, default=0.35, help="shadow strength 0..1")
    p.add_argument("--noise", type=float, default=0.25, help="sensor noise 0..1")
    p.add_argument("--blur", type=float, default=0.3, help="blur 0..1")
    p.add_argument("--jpeg", type=float, default=0.25, help="JPEG compression 0..1")
    p.add_argument("--format", choices=("png", "avi", "mp4"), default="png",
                   help="frames/ PNGs (lossless, deterministic), FFV1 avi or mp4v mp4")
    p.add_argument("--motion-blur", type=float, default=0.5,
                   help="exposure / frame time for the camera-motion streak (0: off)")
    p.add_argument("--no-club", action="store_true", help="golf: no club in the golfer's hands")
    p.add_argument("--name")
    p.set_defaults(func=cmd_synth)

    q = subparsers.add_parser("show-scene", help="contact sheet of a scene bundle with ground-truth markers",
                              description="Write a contact sheet of a scene bundle; ground-truth markers "
                              "are projected with the stored cameras when groundtruth.h5 is present.")
    q.add_argument("dir", help="bundle folder or camera.yaml")
    q.add_argument("--out", required=True, help="PNG to write")
    q.add_argument("--n", type=int, default=8, help="number of frames")
    q.add_argument("--columns", type=int, default=4)
    q.add_argument("--scale", type=float, default=1.0, help="tile scale")
    q.add_argument("--frames", help="comma-separated frame numbers instead of --n")
    q.add_argument("--video", help="override the video path of camera.yaml")
    q.add_argument("--stop", type=int, default=None, help="read only the first STOP frames")
    q.add_argument("--panel", type=int, help="instead of a sheet: frame PANEL's ground truth (frame with "
                   "markers and a 1 m grid via H_ground, background, mask, difference)")
    q.add_argument("--colors", type=int, default=0, help="palette PNG with this many colours (small files)")
    q.set_defaults(func=cmd_show_scene)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m keypose_flow.commands.scenes")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="%(levelname)s %(name)s: %(message)s")
    from ..scenes.bundle import BundleError
    try:
        return args.func(args)
    except (BundleError, FileNotFoundError, ValueError) as e:
        sys.stderr.write(f"error: {e}\n")
        return 2


if __name__ == "__main__":
    sys.exit(main())
