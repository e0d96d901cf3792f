"""``source/synthetic``: render a synthetic scene with ground truth (the generator of
``keypose-flow synth``), cached like any stage output.

``driver: model`` needs nothing outside the repository (the shipped motion model); ``driver: trial``
reads a CMU trial from the ``mocap`` folder (use the ``test`` split for evaluation).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from keypose_flow.artefacts import Scene
from keypose_flow.engine.stage import Context, Port, Stage, param
from keypose_flow.motion_model import SHIPPED_DIR
from keypose_flow.scenes.synth import (DEFAULT_TRIAL, TRAINING_DISTRACTORS, SynthConfig, synthesize,
                                       trial_paths)

from ._paths import resolve


@dataclass
class Params:
    activity: str = param("walking", "walking or golf", choices=("walking", "golf"))
    driver: str = param("model", "motion from the shipped PCA model (no data needed) or a CMU trial",
                        choices=("model", "trial"))
    trial: str = param("", "CMU trial for driver 'trial' (default 07_03 walking, 64_08 golf: test split)")
    mocap: str = param("../shared/mocap/cmu", "CMU folder (relative: to the current folder, else to the "
                                              "repository root)")
    model_sample: int = param(0, "training sample whose coefficients drive the model")
    n_frames: int = param(0, "frames (0: 250 walking, the whole swing golf)")
    fps: float = param(25.0, "frames per second")
    width: int = param(320, "image width, pixels")
    height: int = param(240, "image height, pixels")
    path: str = param("circle", "ground path of the walk", choices=("straight", "circle", "s_curve"))
    radius: float = param(5.0, "circle radius, m")
    amplitude: float = param(1.5, "S-curve amplitude, m")
    wavelength: float = param(12.0, "S-curve wavelength, m")
    camera: str = param("", "static, pan, follow or handheld (empty: follow walking, static golf)",
                        choices=("", "static", "pan", "follow", "handheld"))
    distance: float = param(0.0, "camera distance, m (0: 7 walking, 5 golf)")
    cam_height: float = param(2.0, "camera height, m")
    azimuth: float = param(float("nan"), "camera direction, rad (nan: walker's right / golfer's front)")
    wobble: float = param(-1.0, "hand-held wobble 0..1 (-1: the camera mode's default)")
    person_px: float = param(90.0, "person height in pixels at the mean distance")
    n_boxes: int = param(6, "boxes and crates")
    n_walls: int = param(3, "wall segments")
    n_distractors: int = param(3, "static people standing in the scene")
    lighting: float = param(0.5, "lighting drift 0..1")
    shadow: float = param(0.35, "shadow strength 0..1")
    noise: float = param(0.25, "sensor noise severity 0..1")
    blur: float = param(0.3, "blur severity 0..1")
    jpeg: float = param(0.25, "JPEG compression severity 0..1")
    motion_blur: float = param(0.5, "exposure as a fraction of the frame time: moving cameras streak the "
                                    "world by their image motion (0: off)")
    club: bool = param(True, "golf: the golfer holds a club (drawn and in the mask, not in person_box)")
    seed: int = param(0, "seed of every random choice (same seed, same frames)")
    name: str = param("", "scene name (default from the settings)")


def _config(params: Params) -> SynthConfig:
    d = asdict(params)
    mocap = d.pop("mocap")
    d["mocap_dir"] = str(resolve(mocap))
    return SynthConfig(**d)


class SyntheticSource(Stage):
    """A synthetic scene: frames, cameras and full ground truth (docs/scenes.md)."""

    kind, name, version = "source", "synthetic", "1"
    Params = Params
    inputs: dict = {}
    outputs = {"scene": Port(Scene, "frames, fps, width, height, K, ref_frame, H_ground_ref, static_camera, "
                                    "name, groundtruth (markers, root, heading, cameras, H_ground, key "
                                    "frames, background, person_mask, ...)")}

    def source_files(self, params: Params) -> list[str]:
        cfg = _config(params).resolved()
        if cfg.driver == "model":
            return [str(Path(SHIPPED_DIR) / f"{cfg.activity}.h5")]
        files = []
        for t in (cfg.trial,) + TRAINING_DISTRACTORS[cfg.activity][: cfg.n_distractors]:
            try:
                amc, asf, _ = trial_paths(cfg.mocap_dir, t)
            except FileNotFoundError:
                if t == cfg.trial:
                    raise
                continue
            files += [str(amc), str(asf)]
        return sorted(set(files))

    def run(self, inputs, params: Params, ctx: Context):
        cfg = _config(params)
        if cfg.driver == "trial":
            trial = cfg.trial or DEFAULT_TRIAL[cfg.activity]
            import yaml
            split = Path(cfg.mocap_dir) / "splits.yaml"
            if split.is_file():
                doc = yaml.safe_load(split.read_text())
                test = doc.get(cfg.activity, {}).get("test", [])
                names = [Path(x["trial"] if isinstance(x, dict) else x).stem for x in test]
                if trial not in names:
                    ctx.warn("not_test_trial", f"trial {trial} is not in the {cfg.activity} test split "
                             f"({', '.join(names)}); do not use this scene for evaluation", trial=trial)
        scene = synthesize(cfg, progress=lambda it, total, desc: ctx.progress(it, total=total, desc=desc))
        art = scene.artefact()
        hpx = art["groundtruth"]["person_box"][:, 3] - art["groundtruth"]["person_box"][:, 1]
        vis = hpx[hpx > 0]
        if len(vis) < len(hpx):
            ctx.warn("person_not_visible", f"the person is out of view in {len(hpx) - len(vis)} frames",
                     frames=np.flatnonzero(hpx == 0).tolist())
        if len(vis) and (vis.min() < 60 or vis.max() > 120):
            ctx.warn("person_size", f"the person is {int(vis.min())}-{int(vis.max())} px tall (wanted "
                     "60-120); change person_px or distance", min_px=int(vis.min()), max_px=int(vis.max()))
        return {"scene": art}
