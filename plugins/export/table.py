"""``export/table``: per-frame poses as CSV and JSON."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.engine.stage import Stage, param
from keypose_flow.export.tables import pose_table, to_csv, to_json
from keypose_flow.export.cameras import marker_names

from .files import file_artefact, out_folder, write_file


@dataclass
class Params:
    out_dir: str = param("", "folder the files are written to ('': the `folder` input's path when connected, else keep them only in the artefact; '{scene}': the scene's name)")
    basename: str = param("poses", "file stem: <basename>.csv and <basename>.json")


class TableExport(Stage):
    """One row per frame: time, validity, phase, root, heading, α and the 15 markers (metres, radians)."""

    kind, name, version = "export", "table", "1"
    Params = Params
    inputs = {"poses": "recovered poses", "scene": "scene (fps, marker names)",
              "folder": "export/folder output: where to write when out_dir is ''"}
    optional_inputs = frozenset({"folder"})
    outputs = {"csv": "CSV file artefact (`bytes`, `path`, `columns`)", "json": "JSON file artefact"}

    def run(self, inputs, params, ctx):
        poses, scene = inputs["poses"], inputs["scene"]
        names = marker_names(scene)
        fps = float(scene["fps"])
        cols, rows = pose_table(poses, names, fps)
        csv = to_csv(cols, rows).encode()
        js = to_json(cols, rows, {"fps": fps, "scene": str(scene.get("name", "")),
                                  "units": "metres, seconds, radians"}).encode()
        p1 = write_file(out_folder(params.out_dir, inputs), params.basename + ".csv", csv, ctx.log)
        p2 = write_file(out_folder(params.out_dir, inputs), params.basename + ".json", js, ctx.log)
        return {"csv": file_artefact(csv, p1, "text/csv", columns=np.array(cols)),
                "json": file_artefact(js, p2, "application/json")}
