"""``export/bvh``: the recovered motion as a BVH file (and its JSON sidecar) that BVH readers load."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from keypose_flow.artefacts import Poses, Scene
from keypose_flow.engine.stage import Port, Stage, param
from keypose_flow.motion_model import MotionModel
from keypose_flow.mocap.bvh import poses_to_bvh

from keypose_flow.export.tables import runner_up_filename

from .files import file_artefact, out_folder, write_file


def remove_stale(out_dir: str, filename: str, log) -> None:
    """Remove ``out_dir/filename`` left by an earlier run (a runner-up file of a run that was ambiguous,
    when this one is not), so that the folder never shows a runner-up the run did not produce."""
    if not out_dir:
        return
    p = Path(out_dir).expanduser() / filename
    if p.is_file():
        p.unlink()
        log.info("removed %s (an earlier run's runner-up: this run's chain choice is not ambiguous)", p)


@dataclass
class Params:
    out_dir: str = param("", "folder the .bvh is written to ('' = keep it only in the artefact)")
    filename: str = param("poses.bvh", "file name inside out_dir (the sidecar is <filename>.json)")
    units: str = param("m", "length unit of the file", choices=("m", "cm"))
    frames: str = param("valid", "frames written: the valid span, or all", choices=("valid", "all"))


class BvhExportStage(Stage):
    """Write the poses on the motion model's skeleton as a y-up BVH in world coordinates; when the refiner
    found the chain choice ambiguous (``left_right_ambiguous``), the runner-up chain's poses too
    (``poses_runner_up.bvh`` beside ``poses.bvh``)."""

    kind, name, version = "export", "bvh", "2"
    Params = Params
    inputs = {"poses": Port(Poses, "recovered poses (root_pos, rotations, joints, valid)"),
              "scene": Port(Scene, "scene (fps)"),
              "motion_model": Port(MotionModel, "the motion model (its skeleton is the one the poses are posed on)"),
              "folder": "export/folder output: where to write when out_dir is ''"}
    optional_inputs = frozenset({"folder"})
    outputs = {"bvh": "BVH file artefact (`bytes`, `path`, `first_frame`)", "sidecar": "JSON file artefact",
               "runner_up": "BVH file artefact of the runner-up chain (the poses' runner_up, written only when "
                            "the refiner warned left_right_ambiguous; otherwise empty bytes, path '')"}

    def run(self, inputs, params, ctx):
        poses = self.input_view(inputs, "poses")
        skel = self.input_view(inputs, "motion_model").skeleton
        if poses.body_scale != 1.0:            # the poses are posed on the skeleton at the person's size
            skel = skel.scaled(poses.body_scale)
        fps = self.input_view(inputs, "scene").fps
        enc = poses_to_bvh(poses.to_artefact(), fps, skel, units=params.units, frames=params.frames,
                           name=params.filename)
        folder = out_folder(params.out_dir, inputs)
        p1 = write_file(folder, params.filename, enc.bvh, ctx.log)
        p2 = write_file(folder, params.filename + ".json", enc.sidecar, ctx.log)
        out = {"bvh": file_artefact(enc.bvh, p1, "application/x-bvh", first_frame=enc.first_frame),
               "sidecar": file_artefact(enc.sidecar, p2, "application/json")}
        name = runner_up_filename(params.filename)
        ru = poses.runner_up                   # a declared field of the Poses view (ChainPoses)
        if ru is None:
            remove_stale(folder, name, ctx.log)
            out["runner_up"] = file_artefact(b"", "", "application/x-bvh", first_frame=-1)
            return out
        skel_ru = self.input_view(inputs, "motion_model").skeleton
        if ru.body_scale != 1.0:
            skel_ru = skel_ru.scaled(ru.body_scale)
        enc_ru = poses_to_bvh(ru.to_artefact(), fps, skel_ru, units=params.units, frames=params.frames, name=name)
        p3 = write_file(folder, name, enc_ru.bvh, ctx.log)
        out["runner_up"] = file_artefact(enc_ru.bvh, p3, "application/x-bvh", first_frame=enc_ru.first_frame)
        return out
