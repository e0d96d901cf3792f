"""``export/trajectory``: ground-plane trajectory with headings and instantaneous speed (Fig. 18)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.artefacts.poses import chain_track
from keypose_flow.engine.stage import Stage, param
from keypose_flow.export.trajectory import instantaneous_speed, trajectory_figure

from .files import file_artefact, out_folder, write_file


@dataclass
class Params:
    out_dir: str = param("", "folder the PNG is written to ('': the `folder` input's path when connected, else keep it only in the artefact; '{scene}': the scene's name)")
    filename: str = param("trajectory.png", "file name inside out_dir")
    arrow_every_s: float = param(0.5, "seconds between heading arrows")
    speed_window_s: float = param(0.4, "moving-average window of the speed, seconds")
    draw_groundtruth: bool = param(True, "draw the true path in grey when the scene has it")


class TrajectoryExport(Stage):
    """Plot of the recovered root path on the ground plane and its speed over time."""

    kind, name, version = "export", "trajectory", "1"
    Params = Params
    inputs = {"poses": "recovered poses", "scene": "scene (fps, ground truth)",
              "track": "retained key poses (drawn as crosses)",
              "folder": "export/folder output: where to write when out_dir is ''"}
    optional_inputs = frozenset({"track", "folder"})
    outputs = {"image": "PNG file artefact", "speed": "`speed_mps (T,)` instantaneous speed, `time_s (T,)`"}

    def run(self, inputs, params, ctx):
        poses, scene = inputs["poses"], inputs["scene"]
        fps = float(scene["fps"])
        gt = scene.get("groundtruth") if params.draw_groundtruth else None
        has_gt = isinstance(gt, dict) and "root_pos" in gt
        valid = np.asarray(poses["valid"], bool)
        xy = np.asarray(poses["root_pos"], float)[:, :2].copy()
        xy[~valid] = np.nan
        det = np.asarray(chain_track(poses, inputs["track"])["ground_xy"], float) if "track" in inputs else None
        png = trajectory_figure(xy, np.asarray(poses["heading"], float), fps, valid=valid,
                                gt_xy=np.asarray(gt["root_pos"], float) if has_gt else None,
                                gt_heading=np.asarray(gt["heading"], float) if has_gt else None,
                                detections_xy=det, arrow_every_s=params.arrow_every_s,
                                title=str(scene.get("name", "")))
        path = write_file(out_folder(params.out_dir, inputs), params.filename, png, ctx.log)
        speed = instantaneous_speed(xy, fps, params.speed_window_s)
        return {"image": file_artefact(png, path, "image/png"),
                "speed": {"speed_mps": speed, "time_s": np.arange(len(xy)) / fps,
                          "mean_speed_mps": float(np.nanmean(speed)) if np.isfinite(speed).any() else float("nan")}}
