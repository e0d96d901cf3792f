"""``export/table``: per-frame poses as CSV and JSON."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.engine.stage import Stage, param
from keypose_flow.export.tables import pose_table, runner_up_filename, to_csv, to_json
from keypose_flow.export.cameras import marker_names

from .bvh import remove_stale
from .files import file_artefact, out_folder, write_file


@dataclass
class Params:
    out_dir: str = param("", "folder the files are written to ('': the `folder` input's path when connected, else keep them only in the artefact; '{scene}': the scene's name)")
    basename: str = param("poses", "file stem: <basename>.csv and <basename>.json")


class TableExport(Stage):
    """One row per frame: time, validity, phase, root, heading, α and the 15 markers (metres, radians); when
    the refiner found the chain choice ambiguous (``left_right_ambiguous``), the runner-up chain's rows
    too (``poses_runner_up.csv`` beside ``poses.csv``)."""

    kind, name, version = "export", "table", "2"
    Params = Params
    inputs = {"poses": "recovered poses", "scene": "scene (fps, marker names)",
              "folder": "export/folder output: where to write when out_dir is ''"}
    optional_inputs = frozenset({"folder"})
    outputs = {"csv": "CSV file artefact (`bytes`, `path`, `columns`)", "json": "JSON file artefact",
               "runner_up": "CSV file artefact of the runner-up chain (the poses' runner_up, written only when "
                            "the refiner warned left_right_ambiguous; otherwise empty bytes, path '')"}

    def run(self, inputs, params, ctx):
        poses, scene = inputs["poses"], inputs["scene"]
        names = marker_names(scene)
        fps = float(scene["fps"])
        cols, rows = pose_table(poses, names, fps)
        csv = to_csv(cols, rows).encode()
        js = to_json(cols, rows, {"fps": fps, "scene": str(scene.get("name", "")),
                                  "units": "metres, seconds, radians"}).encode()
        folder = out_folder(params.out_dir, inputs)
        p1 = write_file(folder, params.basename + ".csv", csv, ctx.log)
        p2 = write_file(folder, params.basename + ".json", js, ctx.log)
        out = {"csv": file_artefact(csv, p1, "text/csv", columns=np.array(cols)),
               "json": file_artefact(js, p2, "application/json")}
        name = runner_up_filename(params.basename) + ".csv"
        runner = poses.get("runner_up")
        if runner is None:
            remove_stale(folder, name, ctx.log)
            out["runner_up"] = file_artefact(b"", "", "text/csv", columns=np.array(cols))
            return out
        cols_ru, rows_ru = pose_table(runner, names, fps)
        csv_ru = to_csv(cols_ru, rows_ru).encode()
        p3 = write_file(folder, name, csv_ru, ctx.log)
        out["runner_up"] = file_artefact(csv_ru, p3, "text/csv", columns=np.array(cols_ru))
        return out
