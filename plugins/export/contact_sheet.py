"""``export/contact_sheet``: PNG grid of overlay frames (evenly spaced, or the retained key poses).

A scene that ``source/video`` resized to fit the person is drawn on the **original** video's frames
(read again, only the chosen ones; ``K`` mapped back, :mod:`keypose_flow.export.original`), as the
overlay is: the resized frames are the templates' size (the person ~88 px), too small to judge a fit
by eye in a 160 px thumbnail. ``original: false`` draws on the resized frames."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.artefacts.poses import chain_track
from keypose_flow.engine.stage import Stage, param
from keypose_flow.export.contact import contact_sheet, person_crops, pick_frames
from keypose_flow.export.images import encode_png
from keypose_flow.export.original import iter_original_frames, original_K, original_source
from keypose_flow.export.overlay import overlay_frames
from keypose_flow.export.skeleton import project_points
from keypose_flow.export.cameras import frame_cameras, marker_names

from .files import file_artefact, out_folder, write_file


@dataclass
class Params:
    out_dir: str = param("", "folder the PNG is written to ('': the `folder` input's path when connected, else keep it only in the artefact; '{scene}': the scene's name)")
    filename: str = param("contact_sheet.png", "file name inside out_dir")
    n_frames: int = param(12, "thumbnails (evenly spaced over the valid frames) when frames='even'")
    frames: str = param("even", "which frames: evenly spaced, or the linker's retained key poses",
                        choices=("even", "track"))
    cols: int = param(6, "thumbnails per row")
    thumb_width: int = param(160, "thumbnail width, pixels")
    camera: str = param("registration", "cameras used to reproject", choices=("registration", "groundtruth"))
    draw_groundtruth: bool = param(False, "also draw the true skeleton (grey)")
    crop: bool = param(False, "crop every thumbnail around the reprojected person (same size for all)")
    original: bool = param(True, "a resized scene: draw on the original video's frames (when its file is "
                                 "still there), else on the scene's")
    thickness: int = param(2, "line width of the skeleton, pixels of the scene (scaled to the original's)")


class ContactSheetExport(Stage):
    """Thumbnails of the input with the reprojected skeleton, labelled with their frame numbers."""

    kind, name, version = "export", "contact_sheet", "1"
    Params = Params
    inputs = {"scene": "scene", "poses": "recovered poses",
              "registration": "ground homographies (moving camera)", "track": "retained key poses",
              "folder": "export/folder output: where to write when out_dir is ''"}
    optional_inputs = frozenset({"registration", "track", "folder"})
    outputs = {"image": "PNG file artefact (`bytes`, `path`, `frames`)"}

    def run(self, inputs, params, ctx):
        scene, poses = inputs["scene"], inputs["poses"]
        valid = np.asarray(poses["valid"], bool)
        T = len(valid)
        if params.frames == "track":
            if "track" not in inputs:
                raise ValueError("export/contact_sheet: frames='track' needs the track input connected")
            idx = np.unique(np.asarray(chain_track(poses, inputs["track"])["frame"], int))   # the chain refined
            idx = idx[(idx >= 0) & (idx < T)]
            if len(idx) == 0:
                ctx.warn("empty_track", "the track has no key pose; showing evenly spaced frames")
                idx = pick_frames(T, params.n_frames, valid)
        else:
            idx = pick_frames(T, params.n_frames, valid)
        K, R, t = frame_cameras(scene, inputs.get("registration"), params.camera)
        gt = scene.get("groundtruth") if params.draw_groundtruth else None
        gtm = np.asarray(gt["markers"], float)[idx] if isinstance(gt, dict) and "markers" in gt else None
        Ki = K[idx] if np.ndim(K) == 3 else K
        imgs, thick = None, params.thickness
        src = original_source(scene) if params.original else None
        if src is not None:
            path_v, start, step, sc = src
            want = set(int(i) for i in idx)
            got = {}
            for i, img in enumerate(iter_original_frames(path_v, start, step, int(idx.max()) + 1 if len(idx) else 0)):
                if i in want:
                    got[i] = img
            if len(got) == len(want):
                imgs = np.stack([got[int(i)] for i in idx])
                Ki = original_K(Ki, sc)
                thick = max(1, int(round(params.thickness / sc)))
                ctx.log.info("contact sheet: drawn on the original frames of %s", path_v)
            else:
                ctx.log.info("contact sheet: %s gave %d of %d frames; drawn on the scene's frames", path_v,
                             len(got), len(want))
        if imgs is None:
            imgs = np.asarray(scene["frames"][idx])
        ov = overlay_frames(imgs, np.asarray(poses["markers"], float)[idx],
                            Ki, R[idx], t[idx], marker_names(scene), valid=valid[idx], gt_markers=gtm,
                            thickness=thick, label=False)
        if params.crop:
            uv = project_points(Ki, R[idx], t[idx], np.asarray(poses["markers"], float)[idx])[0]
            tw = params.thumb_width
            ov = person_crops(ov, uv, size=(int(round(tw * 4 / 3)), tw))
        sheet = contact_sheet(ov, np.arange(len(idx)), cols=params.cols, thumb_width=params.thumb_width,
                              labels=[f"t={i}" for i in idx])
        png = encode_png(sheet)
        path = write_file(out_folder(params.out_dir, inputs), params.filename, png, ctx.log)
        return {"image": file_artefact(png, path, "image/png", frames=idx)}
