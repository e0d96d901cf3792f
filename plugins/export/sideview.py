"""``export/sideview``: side view of the recovered 3-D skeleton (an mp4 and a PNG film strip)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.engine.stage import Stage, param
from keypose_flow.export.contact import pick_frames
from keypose_flow.export.images import encode_mp4, encode_png
from keypose_flow.export.sideview import filmstrip, sideview_frames
from keypose_flow.export.cameras import marker_names

from .files import file_artefact, out_folder, write_file


@dataclass
class Params:
    out_dir: str = param("", "folder the files are written to ('': the `folder` input's path when connected, else keep them only in the artefact; '{scene}': the scene's name)")
    basename: str = param("sideview", "file stem: <basename>.mp4 and <basename>.png")
    size: int = param(240, "height and width of each side-view image, pixels")
    strip_frames: int = param(8, "poses in the PNG film strip (evenly spaced over the valid frames)")
    follow: bool = param(True, "centre each frame on the root (True) or keep the ground fixed (False)")
    draw_groundtruth: bool = param(True, "draw the true skeleton in grey when the scene has it")


class SideViewExport(Stage):
    """Orthographic side view of the skeleton, looking across the direction of travel."""

    kind, name, version = "export", "sideview", "1"
    Params = Params
    inputs = {"poses": "recovered poses", "scene": "scene (fps; ground truth drawn when present)",
              "folder": "export/folder output: where to write when out_dir is ''"}
    optional_inputs = frozenset({"folder"})
    outputs = {"video": "mp4 file artefact (`bytes`, `path`)", "strip": "PNG film strip file artefact"}

    def run(self, inputs, params, ctx):
        poses, scene = inputs["poses"], inputs["scene"]
        gt = scene.get("groundtruth") if params.draw_groundtruth else None
        gtm = np.asarray(gt["markers"], float) if isinstance(gt, dict) and "markers" in gt else None
        valid = np.asarray(poses["valid"], bool)
        imgs = sideview_frames(np.asarray(poses["markers"], float), marker_names(scene),
                               np.asarray(poses["root_pos"], float)[:, :2], valid=valid,
                               heading=np.asarray(poses["heading"], float), gt_markers=gtm,
                               size=(params.size, params.size), follow=params.follow)
        mp4 = encode_mp4(imgs, float(scene["fps"]))
        idx = pick_frames(len(imgs), params.strip_frames, valid)
        png = encode_png(filmstrip(imgs, idx))
        p1 = write_file(out_folder(params.out_dir, inputs), params.basename + ".mp4", mp4, ctx.log)
        p2 = write_file(out_folder(params.out_dir, inputs), params.basename + ".png", png, ctx.log)
        return {"video": file_artefact(mp4, p1, "video/mp4", n_frames=len(imgs)),
                "strip": file_artefact(png, p2, "image/png", frames=idx)}
