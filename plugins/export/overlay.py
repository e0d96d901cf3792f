"""``export/overlay``: MP4 of the reprojected 3-D skeleton drawn on the input frames.

A scene that ``source/video`` resized to fit the person (``scale`` ≠ 1) is drawn on the **original**
video's frames, read again from ``video_path`` one at a time, with the camera matrix mapped back to the
original pixels (:mod:`keypose_flow.export.original`); ``original: false`` draws on the resized frames.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.engine.stage import Stage, is_lazy, param
from keypose_flow.export.images import encode_mp4, encode_mp4_stream
from keypose_flow.export.original import iter_original_frames, original_K, original_source
from keypose_flow.export.overlay import overlay_frames, overlay_iter
from keypose_flow.export.cameras import frame_cameras, marker_names

from .files import file_artefact, out_folder, write_file


@dataclass
class Params:
    out_dir: str = param("", "folder the .mp4 is written to ('': the `folder` input's path when connected, else keep it only in the artefact; '{scene}': the scene's name)")
    filename: str = param("overlay.mp4", "file name inside out_dir")
    camera: str = param("registration", "cameras used to reproject: the method's own or the true ones",
                        choices=("registration", "groundtruth"))
    draw_groundtruth: bool = param(True, "also draw the true skeleton (thin grey) when the scene has it")
    thickness: int = param(2, "line width of the skeleton, pixels (of the scene; the original video's frames "
                              "get it scaled to their size)")
    original: bool = param(True, "a resized scene: draw on the original video's frames (when its file is "
                                 "still there), not the resized ones")


class OverlayExport(Stage):
    """Reproject the recovered markers into every frame and encode an mp4 ('mp4v')."""

    kind, name, version = "export", "overlay", "2"
    Params = Params
    inputs = {"scene": "scene (frames, K, fps)", "poses": "recovered poses",
              "registration": "ground homographies per frame (needed for a moving camera)",
              "folder": "export/folder output: where to write when out_dir is ''"}
    optional_inputs = frozenset({"registration", "folder"})
    outputs = {"video": "`bytes` uint8 (the mp4 file), `path`, `mime`, `n_frames`, `width`, `height`"}

    def run(self, inputs, params, ctx):
        scene, poses = inputs["scene"], inputs["poses"]
        K, R, t = frame_cameras(scene, inputs.get("registration"), params.camera)
        gt = scene.get("groundtruth") if params.draw_groundtruth else None
        gtm = np.asarray(gt["markers"], float) if isinstance(gt, dict) and "markers" in gt else None
        markers = np.asarray(poses["markers"], float)
        src = original_source(scene) if params.original else None
        T = len(scene["frames"])
        if src is not None:
            path_v, start, step, s = src
            thick = max(1, int(round(params.thickness / s)))
            frames = iter_original_frames(path_v, start, step, T)
            data, n, (h, w) = encode_mp4_stream(
                overlay_iter(frames, markers, original_K(K, s), R, t, marker_names(scene), valid=poses.get("valid"),
                             gt_markers=gtm, thickness=thick), float(scene["fps"]))
            ctx.log.info("overlay: drawn on the original frames of %s (%dx%d)", path_v, w, h)
            if n < T:
                ctx.warn("overlay_short", f"the original video {path_v} gave {n} of the scene's {T} frames: the "
                         "overlay ends there (was the file changed since the run?)", n_frames=n, expected=T)
        elif is_lazy(scene["frames"]):   # a long clip: drawn and encoded one frame at a time (speed, #18)
            data, n, (h, w) = encode_mp4_stream(
                overlay_iter(iter(scene["frames"]), markers, K, R, t, marker_names(scene), valid=poses.get("valid"),
                             gt_markers=gtm, thickness=params.thickness), float(scene["fps"]))
        else:
            frames = overlay_frames(scene["frames"], markers, K, R, t, marker_names(scene), valid=poses.get("valid"),
                                    gt_markers=gtm, thickness=params.thickness)
            data = encode_mp4(frames, float(scene["fps"]))
            n, (h, w) = len(frames), frames.shape[1:3]
        path = write_file(out_folder(params.out_dir, inputs), params.filename, data, ctx.log)
        return {"video": file_artefact(data, path, "video/mp4", n_frames=int(n), width=int(w), height=int(h))}
