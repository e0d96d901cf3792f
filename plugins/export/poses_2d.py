"""``export/poses_2d``: ``poses_2d.csv`` — the 15 markers of every frame in the original video's pixels."""
from __future__ import annotations

import io
from dataclasses import dataclass

import numpy as np

from keypose_flow.engine.stage import Stage, param
from keypose_flow.export.poses2d import poses_2d_table, project_markers
from keypose_flow.export.cameras import marker_names

from .files import file_artefact, out_folder, write_file


@dataclass
class Params:
    out_dir: str = param("", "folder the CSV is written to ('': the `folder` input's path when connected, else "
                             "keep it only in the artefact; '{scene}': the scene's name)")
    filename: str = param("poses_2d.csv", "file name inside out_dir")


class Poses2DExport(Stage):
    """Columns ``frame, valid, <joint>_u, <joint>_v`` (same 15 joints and names as poses.csv), pixels of
    the original video (the scene's ``scale`` undone), empty cells where a frame has no valid pose."""

    kind, name, version = "export", "poses_2d", "1"
    Params = Params
    inputs = {"poses": "recovered poses (markers, valid)", "scene": "scene (K, scale, H_ground_ref)",
              "registration": "ground homographies per frame (needed for a moving camera)",
              "folder": "export/folder output: where to write when out_dir is ''"}
    optional_inputs = frozenset({"registration", "folder"})
    outputs = {"csv": "CSV file artefact (`bytes`, `path`, `columns`), `uv (T, 15, 2)` original px"}

    def run(self, inputs, params, ctx):
        poses, scene = inputs["poses"], inputs["scene"]
        T = len(poses["markers"])
        reg = inputs.get("registration")
        if reg is not None:
            H = np.asarray(reg["H_ground"], float)
        elif bool(scene.get("static_camera", False)):
            H = np.broadcast_to(np.asarray(scene["H_ground_ref"], float), (T, 3, 3))
        else:
            raise ValueError("export/poses_2d: a moving camera needs the registration input connected")
        uv, _ = project_markers(poses["markers"], scene["K"], H, float(scene.get("scale", 1.0)))
        valid = np.asarray(poses.get("valid", np.ones(T, bool)), bool) & np.isfinite(uv).all(axis=(1, 2))
        cols, rows = poses_2d_table(uv, valid, marker_names(scene))
        buf = io.StringIO()
        buf.write(",".join(cols) + "\n")
        for r in rows:
            buf.write(f"{int(r[0])},{int(r[1])}," + ",".join("" if not np.isfinite(x) else f"{x:.2f}" for x in r[2:])
                      + "\n")
        data = buf.getvalue().encode()
        path = write_file(out_folder(params.out_dir, inputs), params.filename, data, ctx.log)
        return {"csv": file_artefact(data, path, "text/csv", columns=np.array(cols), uv=uv)}
