"""``export/bvh``: the recovered motion as a BVH file (and its JSON sidecar) that BVH readers load."""
from __future__ import annotations

from dataclasses import dataclass

from keypose_flow.artefacts import Poses, Scene
from keypose_flow.engine.stage import Port, Stage, param
from keypose_flow.motion_model import MotionModel
from keypose_flow.mocap.bvh import poses_to_bvh

from .files import file_artefact, out_folder, write_file


@dataclass
class Params:
    out_dir: str = param("", "folder the .bvh is written to ('' = keep it only in the artefact)")
    filename: str = param("poses.bvh", "file name inside out_dir (the sidecar is <filename>.json)")
    units: str = param("m", "length unit of the file", choices=("m", "cm"))
    frames: str = param("valid", "frames written: the valid span, or all", choices=("valid", "all"))


class BvhExportStage(Stage):
    """Write the poses on the motion model's skeleton as a y-up BVH in world coordinates."""

    kind, name, version = "export", "bvh", "1"
    Params = Params
    inputs = {"poses": Port(Poses, "recovered poses (root_pos, rotations, joints, valid)"),
              "scene": Port(Scene, "scene (fps)"),
              "motion_model": Port(MotionModel, "the motion model (its skeleton is the one the poses are posed on)"),
              "folder": "export/folder output: where to write when out_dir is ''"}
    optional_inputs = frozenset({"folder"})
    outputs = {"bvh": "BVH file artefact (`bytes`, `path`, `first_frame`)", "sidecar": "JSON file artefact"}

    def run(self, inputs, params, ctx):
        poses = self.input_view(inputs, "poses")
        skel = self.input_view(inputs, "motion_model").skeleton
        if poses.body_scale != 1.0:            # the poses are posed on the skeleton at the person's size
            skel = skel.scaled(poses.body_scale)
        enc = poses_to_bvh(poses.to_artefact(), self.input_view(inputs, "scene").fps,
                           skel, units=params.units, frames=params.frames, name=params.filename)
        p1 = write_file(out_folder(params.out_dir, inputs), params.filename, enc.bvh, ctx.log)
        p2 = write_file(out_folder(params.out_dir, inputs), params.filename + ".json", enc.sidecar, ctx.log)
        return {"bvh": file_artefact(enc.bvh, p1, "application/x-bvh", first_frame=enc.first_frame),
                "sidecar": file_artefact(enc.sidecar, p2, "application/json")}
