"""``source/video``: a user's video (with or without ``camera.yaml``), or a written synthetic scene, as the
``scene`` artefact.

- **A bundle** (``bundle``: folder or its camera.yaml): read as documented in docs/scenes.md.
- **A video alone** (``video`` set, ``bundle`` empty): no ground points, no hand calibration. The
  person is tracked (:func:`keypose_flow.persons.track_person`) and the camera estimated from the
  person's boxes (:func:`keypose_flow.calibration.estimate_camera`, an assumed stature
  ``stature_m``); for a moving camera with the background homographies between frames.
- **Fit the person** (``fit_person_px`` > 0, the default, also for a bundle): a person whose median box
  height lies within ``keep_px`` (default 61–72 px: the lower part of the templates' range, where their
  ground anchors are unbiased; 61–113 until 0904c6a) is left as she is; any other
  is resized as far as the range's nearer edge (``keep_px: []``, or ``activity: golf``: always to ``fit_person_px``;
  :func:`keypose_flow.persons.fit.resize_policy`), K and the homographies follow, and the scene records ``scale``
  (scene pixels ``u' = s (u + ½) − ½`` of the original) so every 2-D output can be mapped back. The
  track computed for this is passed on as ``scene["persons"]`` (boxes in original pixels). An explicit
  ``scale`` (≠ 1) replaces the fit; ``fit_person_px: 0`` turns it off.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from keypose_flow.engine.stage import Context, Stage, param
from keypose_flow.scenes.bundle import read_bundle, read_camera_yaml, read_video

from ._paths import resolve

#: ``activity`` values (as source/synthetic's, so ``--swap scene=source/video`` carries the pipeline's on)
ACTIVITIES = ("walking", "golf")
#: activities whose templates span a fixed box-height range, so ``keep_px`` applies. Golf's bank is
#: sized by the scene's camera (bank_camera.py) at whatever size the golfer is; its pixel-unit settings
#: (chamfer, linker, refiner) were measured with the golfer fitted to ~72 px, and keeping a golfer of
#: 61-113 px unresized changed the 12 stress test swings' mean MPJPE 123 -> 162 mm (g01 78 -> 371).
KEEP_RANGE_ACTIVITIES = ("walking",)


@dataclass
class Params:
    bundle: str = param("", "scene bundle folder or its camera.yaml (relative: to the current folder, "
                            "else to the repository root); empty: the video alone, camera estimated")
    video: str = param("", "video file or frames folder; overrides camera.yaml's 'video' when set")
    start: int = param(0, "first frame")
    stop: int = param(-1, "frame after the last one (-1: to the end)")
    step: int = param(1, "keep every step-th frame (fps becomes fps / step)")
    scale: float = param(1.0, "resize factor of the frames (K and homographies follow); any value but 1 "
                              "replaces the automatic fit_person_px resize")
    groundtruth: bool = param(True, "load groundtruth.h5 when the bundle has one")
    fit_person_px: float = param(72.0, "resize the frames so the person's median box height is this many "
                                       "pixels (0: no automatic resize; the templates' silhouettes span "
                                       "60-105 px)", low=0)
    keep_px: list[float] = param(factory=lambda: [61.0, 72.0],
                                 doc="[lo, hi] person box heights, pixels, the templates already cover: a "
                                     "person whose median box lies inside is not resized, one outside only "
                                     "as far as the nearer edge ([]: always to fit_person_px)")
    activity: str = param("walking", "what the person does: walking (keep_px applies: walking's templates "
                                     "span a fixed height range) or golf (the scene's camera sizes golf's "
                                     "templates, keypose_flow/detect/bank_camera.py: keep_px is not applied and "
                                     "the golfer is always fitted to fit_person_px)",
                          choices=ACTIVITIES)
    max_scale: float = param(3.0, "largest automatic enlargement (a person smaller than fit_person_px / "
                                  "max_scale stays small, with a warning)")
    stature_m: float = param(1.70, "the person's assumed height, metres (no camera.yaml: the metric scale)")
    fps: float = param(0.0, "frame rate of a frames folder without camera.yaml (0: from the container)")
    person_frame: int = param(-1, "frame of a box around the person to follow (-1: the most persistent moving "
                                  "track; camera.yaml's person: {frame, box} does the same)")
    person_box: list[float] = param(factory=list, doc="(u0, v0, u1, v1) of that box, original video pixels")
    person_hold: bool = param(False, "the person stays in place (golf): one box for the whole clip")
    person_width_factor: float = param(0.5, "person width / HOG window width (golf: 0.7, arms and club)")
    calibration_chain: str = param("keyframes", "no camera.yaml, moving camera: the background's homographies "
                                                "measured over keyframes, or frame to frame ('pairs')",
                                   choices=("keyframes", "pairs"))
    calibration_silhouettes: bool = param(True, "no camera.yaml, static camera: head and foot from her "
                                                "silhouette at the leg crossings (false: her boxes)")
    calibration_gait: bool = param(False, "no camera.yaml, walking: her steps (0.49 x stature, the cadence from "
                                          "her legs' self-similarity) constrain the metric scale and the focal "
                                          "length the geometry leaves open (off by default: measured on 8 of "
                                          "48 stress scenes only, docs/video.md)")


def keep_range(params: Params) -> tuple[float, float] | None:
    """The (lo, hi) box heights, pixels, a person is kept within unresized, or None (always fitted to
    ``fit_person_px``): ``keep_px`` for an activity in :data:`KEEP_RANGE_ACTIVITIES`, None for golf.

    Raises
    ------
    ValueError
        When ``keep_px`` is neither [] nor [lo, hi].
    """
    if not params.keep_px or params.activity not in KEEP_RANGE_ACTIVITIES:
        return None
    if len(params.keep_px) != 2:
        raise ValueError(f"source/video: keep_px must be [lo, hi] pixels or [], got {params.keep_px}")
    return float(params.keep_px[0]), float(params.keep_px[1])


def _clip_name(video: Path) -> str:
    return video.stem if video.is_file() else video.name


class VideoSource(Stage):
    """Frames, fps, intrinsics and the reference ground homography of a bundle or of a video alone."""

    kind, name, version = "source", "video", "5"
    Params = Params
    inputs: dict = {}
    outputs = {"scene": "frames (T, H, W, 3) uint8 BGR, fps, width, height, K, ref_frame, "
                        "H_ground_ref, static_camera, name, scale (from the original video), "
                        "original_width, original_height, video_path / video_start / video_step (where the frames "
                        "came from: the overlay reads the original ones again); optional groundtruth, "
                        "persons, camera_estimate"}

    def _paths(self, params: Params):
        if not params.bundle and not params.video:
            raise ValueError("source/video: set 'bundle' to a folder with camera.yaml, or 'video' to a clip "
                             "(e.g. --set scene.video=clip.mp4; see docs/video.md)")
        bundle = resolve(params.bundle) if params.bundle else None
        video = resolve(params.video) if params.video else None
        if bundle is None and video is not None and not Path(video).exists():
            raise ValueError(f"source/video: video {params.video!r} not found (looked for {video}); give "
                             "a path relative to the current folder")
        return bundle, video

    def source_files(self, params: Params) -> list[str]:
        bundle, video = self._paths(params)
        if bundle is None:
            return [str(video)]
        spec = read_camera_yaml(bundle)
        files = [str(spec.path)]
        v = video or spec.video
        if v is not None:
            files.append(str(v))
        gt = spec.path.parent / "groundtruth.h5"
        if params.groundtruth and gt.is_file():
            files.append(str(gt))
        return files

    def run(self, inputs, params: Params, ctx: Context):
        from keypose_flow.persons import PersonConfig, track_person
        from keypose_flow.persons.fit import boxes_to_scene, persons_artefact, resize_policy, rescale_scene

        if params.fit_person_px > 0 and params.scale != 1.0:
            ctx.log.info("source/video: scale %.3g given: no automatic fit to the person", params.scale)
            params = replace(params, fit_person_px=0.0)
        bundle, video = self._paths(params)
        stop = None if params.stop < 0 else params.stop
        hint = None
        if params.person_frame >= 0:
            if len(params.person_box) != 4:
                raise ValueError("source/video: person_box must be [u0, v0, u1, v1] (original video pixels) when "
                                 "person_frame is set")
            hint = (int(params.person_frame), np.asarray(params.person_box, float))
        if bundle is not None:
            spec = read_camera_yaml(bundle)
            if spec.focal_guessed:
                ctx.warn("focal_guessed", f"{spec.path} gives neither K nor focal_px; the focal length is "
                         "guessed from the image size (max(width, height) pixels)")
            person = getattr(spec, "person", None)
            if person and hint is None:
                hint = (int(person["frame"]), np.asarray(person["box"], float))
            scene = read_bundle(bundle, video=video, start=params.start, stop=stop, step=params.step,
                                scale=1.0 if params.fit_person_px > 0 else params.scale,
                                groundtruth=params.groundtruth)
            scene["scale"] = float(params.scale if params.fit_person_px <= 0 else 1.0)
            v = video if video is not None else spec.video
            scene["video_path"] = str(v) if v is not None else ""
            if spec.distortion is not None:   # registration reads the original frames again and undoes it too
                scene["video_distortion"] = np.asarray(spec.distortion, float)
            if hint is not None:
                scene["person_hint"] = {"frame": hint[0], "box": hint[1]}
        else:
            # a long clip's frames go into the stage's spool file, not memory (ctx.allocate, #18)
            frames, vfps = read_video(video, params.start, stop, params.step, allocate=ctx.allocate)
            fps = params.fps if params.fps > 0 else vfps
            if not fps:
                raise ValueError(f"source/video: {video} has no frame rate; set fps (e.g. --set scene.fps=25)")
            scene = {"frames": frames, "fps": float(fps) / params.step,
                     "width": int(frames.shape[2]), "height": int(frames.shape[1]),
                     "name": _clip_name(Path(video)), "scale": 1.0, "video_path": str(video)}
        scene["video_start"], scene["video_step"] = int(params.start), int(params.step)
        frames = scene["frames"]
        T, H, W = frames.shape[:3]
        scene["original_width"] = int(round((W + 0.5) / scene["scale"] - 0.5)) if scene["scale"] != 1 else W
        scene["original_height"] = int(round((H + 0.5) / scene["scale"] - 0.5)) if scene["scale"] != 1 else H
        track = None
        if bundle is None or params.fit_person_px > 0:
            cfg = PersonConfig(hold=params.person_hold, width_factor=params.person_width_factor,
                               prefer_moving=not params.person_hold)
            # the join's gap bound is in seconds (persons.tracks.join_continuations)
            track = track_person(frames, cfg, hint=hint, progress=lambda it: ctx.progress(it, desc="persons"),
                                 fps=float(scene["fps"]))
            ctx.log.info("persons: %s", track.message)
            if not track.success:
                ctx.warn("no_person", "no person found in the video (HOG fired on no frame): the scale and "
                         "the camera cannot come from the person", n_frames=T)
        if bundle is None:
            self._estimate_camera(scene, track, params, ctx)
        if params.fit_person_px > 0 and track is not None and track.success:
            keep = keep_range(params)
            s = resize_policy(track.boxes, params.fit_person_px, keep=keep, min_scale=0.1,
                              max_scale=params.max_scale)
            h = np.nanmedian(track.boxes[:, 3] - track.boxes[:, 1])
            small = keep[0] if keep is not None else params.fit_person_px
            if h * s < 0.75 * small:
                ctx.warn("person_small", f"the person is {h:.0f} px tall; enlarged by the most allowed "
                         f"({params.max_scale}x) she is {h * s:.0f} px, under the templates' range",
                         height_px=float(h), scale=float(s))
            if abs(s - 1.0) > 0.02:
                scene = rescale_scene(scene, s, allocate=ctx.allocate)
                ctx.log.info("resized by %.3f: person %.0f px -> %.0f px", s, h, h * s)
            else:
                ctx.log.info("not resized: the person's box (%.0f px) is within the templates' range %s",
                             h, list(keep) if keep is not None else params.fit_person_px)
        if track is not None:
            art = persons_artefact(track, 1.0)      # computed on the original frames
            art["boxes_scene"] = boxes_to_scene(art["boxes"], float(scene["scale"]))
            art["scale"] = float(scene["scale"])
            scene["persons"] = art
        ctx.log.info("%s: %d frames %dx%d @ %.3g fps (scale %.3f)", scene["name"], T,
                     scene["width"], scene["height"], scene["fps"], scene["scale"])
        return {"scene": scene}

    @staticmethod
    def _estimate_camera(scene: dict, track, params: Params, ctx: Context) -> None:
        """K, ref_frame, H_ground_ref and static_camera of a video without camera.yaml (in place)."""
        frames = scene["frames"]
        T, H, W = frames.shape[:3]
        static = bool(track.static) if track is not None else True
        boxes = track.boxes if track is not None else np.full((T, 4), np.nan)
        if params.person_hold and track is not None:
            boxes = track.detections      # the held box is one box repeated: it says nothing about the camera
        from keypose_flow.calibration.auto import person_measurements

        # a moving camera: the background's chain over keyframes; a static one: her silhouette's axis at
        # the leg crossings (Lv, Zhao & Nevatia; a box's bottom is the front foot, its height follows the gait)
        H_pair, axes = person_measurements(frames, boxes, static, hold=params.person_hold,
                                           chain=params.calibration_chain, silhouettes=params.calibration_silhouettes)
        if axes is not None:
            ctx.log.info("calibration: silhouette axes at %d leg crossings", int(np.isfinite(axes).all(axis=1).sum()))
        from keypose_flow.calibration.auto import auto_camera, gait_measure

        gait = None
        if params.calibration_gait and params.activity == "walking":
            gait = gait_measure(frames, boxes, scene.get("fps"), hold=params.person_hold)
            if gait is not None:
                ctx.log.info("calibration: gait: %s", gait.message)
        auto = auto_camera(boxes, W, H, stature_m=params.stature_m, static=static, H_pair=H_pair, axes=axes,
                           focal_guess=float(max(W, H)), gait=gait)
        est = auto.estimate
        if auto.measurements == "boxes" and axes is not None:
            ctx.log.info("calibration: the silhouette axes did not determine the camera; her boxes did (%s)",
                         auto.tier)
        for code, message, details in auto.warnings:
            ctx.warn(code, message, **details)
        if not est.success or not np.isfinite(np.asarray(est.H_ground_ref, float)).all():
            raise ValueError(f"source/video: the camera could not be estimated from the person in "
                             f"{scene['name']}: {est.message}. Write a camera.yaml with focal_px, the "
                             "horizon row and the camera height, or ground points (docs/scenes.md)")
        scene.update({"K": np.asarray(est.K, float), "ref_frame": int(est.ref_frame),
                      "H_ground_ref": np.asarray(est.H_ground_ref, float), "static_camera": static,
                      "camera_estimate": {"f_px": float(est.f_px), "horizon_v": float(est.horizon_v),
                                          "camera_height_m": float(est.camera_height_m),
                                          "stature_m": float(params.stature_m), "message": str(est.message),
                                          # strings (the benchmarks read every other value as a number)
                                          "assumed": ",".join(sorted({str(k) for w in auto.warnings
                                                                      for k in w[2].get("assumed", [])})),
                                          "method": f"{auto.measurements}, {auto.tier}"
                                                    + (", gait" if est.gait.get("focal_from_gait") else "")}})
        ctx.log.info("camera estimated: %s", est.message)
