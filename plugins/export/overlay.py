"""``export/overlay``: MP4 of the reprojected 3-D skeleton drawn on the input frames."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.engine.stage import Stage, param
from keypose_flow.export.images import encode_mp4
from keypose_flow.export.overlay import overlay_frames
from keypose_flow.export.cameras import frame_cameras, marker_names

from .files import file_artefact, out_folder, write_file


@dataclass
class Params:
    out_dir: str = param("", "folder the .mp4 is written to ('': the `folder` input's path when connected, else keep it only in the artefact; '{scene}': the scene's name)")
    filename: str = param("overlay.mp4", "file name inside out_dir")
    camera: str = param("registration", "cameras used to reproject: the method's own or the true ones",
                        choices=("registration", "groundtruth"))
    draw_groundtruth: bool = param(True, "also draw the true skeleton (thin grey) when the scene has it")
    thickness: int = param(2, "line width of the skeleton, pixels")


class OverlayExport(Stage):
    """Reproject the recovered markers into every frame and encode an mp4 ('mp4v')."""

    kind, name, version = "export", "overlay", "1"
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
        frames = overlay_frames(scene["frames"], np.asarray(poses["markers"], float), K, R, t,
                                marker_names(scene), valid=poses.get("valid"), gt_markers=gtm,
                                thickness=params.thickness)
        data = encode_mp4(frames, float(scene["fps"]))
        path = write_file(out_folder(params.out_dir, inputs), params.filename, data, ctx.log)
        return {"video": file_artefact(data, path, "video/mp4", n_frames=len(frames),
                                       width=int(frames.shape[2]), height=int(frames.shape[1]))}
