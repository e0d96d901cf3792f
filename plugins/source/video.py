"""``source/video``: load a scene bundle (a user's video with its camera.yaml, or a written synthetic
scene) as the ``scene`` artefact."""
from __future__ import annotations

from dataclasses import dataclass

from keypose_flow.engine.stage import Context, Stage, param
from keypose_flow.scenes.bundle import read_bundle, read_camera_yaml

from ._paths import resolve


@dataclass
class Params:
    bundle: str = param("", "scene bundle folder or its camera.yaml (relative: to the current folder, "
                            "else to the repository root)")
    video: str = param("", "video file or frames folder; overrides camera.yaml's 'video' when set")
    start: int = param(0, "first frame")
    stop: int = param(-1, "frame after the last one (-1: to the end)")
    step: int = param(1, "keep every step-th frame (fps becomes fps / step)")
    scale: float = param(1.0, "resize factor of the frames (K and homographies follow)")
    groundtruth: bool = param(True, "load groundtruth.h5 when the bundle has one")


class VideoSource(Stage):
    """Frames, fps, intrinsics and the reference ground homography of a bundle (plus ground truth)."""

    kind, name, version = "source", "video", "1"
    Params = Params
    inputs: dict = {}
    outputs = {"scene": "frames (T, H, W, 3) uint8 BGR, fps, width, height, K, ref_frame, "
                        "H_ground_ref, static_camera, name, optional groundtruth"}

    def _paths(self, params: Params):
        if not params.bundle:
            raise ValueError("source/video: set the 'bundle' parameter to a folder with camera.yaml "
                             "(see docs/scenes.md for how to write one)")
        bundle = resolve(params.bundle)
        video = resolve(params.video) if params.video else None
        return bundle, video

    def source_files(self, params: Params) -> list[str]:
        bundle, video = self._paths(params)
        spec = read_camera_yaml(bundle)
        files = [str(spec.path)]
        v = video or spec.video
        if v is not None:
            files.append(str(v))
        gt = spec.path.parent / "groundtruth.h5"
        if params.groundtruth and gt.is_file():
            files.append(str(gt))
        return files

    def run(self, inputs, params: Params, ctx: Context):
        bundle, video = self._paths(params)
        spec = read_camera_yaml(bundle)
        if spec.focal_guessed:
            ctx.warn("focal_guessed", f"{spec.path} gives neither K nor focal_px; the focal length is "
                     "guessed from the image size (max(width, height) pixels)")
        scene = read_bundle(bundle, video=video, start=params.start,
                            stop=None if params.stop < 0 else params.stop, step=params.step,
                            scale=params.scale, groundtruth=params.groundtruth)
        ctx.log.info("%s: %d frames %dx%d @ %.3g fps", scene["name"], len(scene["frames"]),
                     scene["width"], scene["height"], scene["fps"])
        return {"scene": scene}
