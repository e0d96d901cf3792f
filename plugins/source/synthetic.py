"""``source/synthetic``: render a synthetic scene with ground truth (the generator of
``keypose-flow synth``), cached like any stage output.

The parameters are :class:`keypose_flow.scenes.synth.SynthConfig` itself (one declaration, one default
each). ``driver: model`` needs nothing outside the repository (the shipped motion model); ``driver:
trial`` (the default, as it always was for ``keypose-flow synth`` and ``SynthConfig``; every shipped
pipeline sets the driver) reads a CMU trial from ``mocap_dir`` (use the ``test`` split for evaluation).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from keypose_flow.artefacts import Scene
from keypose_flow.engine.stage import Context, Port, Stage
from keypose_flow.motion_model import SHIPPED_DIR
from keypose_flow.scenes.synth import TRAINING_DISTRACTORS, SynthConfig, synthesize, trial_paths


class SyntheticSource(Stage):
    """A synthetic scene: frames, cameras and full ground truth (docs/scenes.md)."""

    kind, name, version = "source", "synthetic", "1"
    Params = SynthConfig
    inputs: dict = {}
    outputs = {"scene": Port(Scene, "frames, fps, width, height, K, ref_frame, H_ground_ref, static_camera, "
                                    "name, groundtruth (markers, root, heading, cameras, H_ground, key "
                                    "frames, background, person_mask, ...)")}

    def source_files(self, params: SynthConfig) -> list[str]:
        cfg = params.resolved()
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

    def run(self, inputs, params: SynthConfig, ctx: Context):
        cfg = params.resolved()
        if cfg.driver == "trial":
            trial = cfg.trial
            import yaml
            split = Path(cfg.mocap_dir) / "splits.yaml"
            if split.is_file():
                doc = yaml.safe_load(split.read_text())
                test = doc.get(cfg.activity, {}).get("test", [])
                names = [Path(x["trial"] if isinstance(x, dict) else x).stem for x in test]
                if trial not in names:
                    ctx.warn("not_test_trial", f"trial {trial} is not in the {cfg.activity} test split "
                             f"({', '.join(names)}); do not use this scene for evaluation", trial=trial)
        scene = synthesize(params, progress=lambda it, total, desc: ctx.progress(it, total=total, desc=desc),
                           allocate=ctx.allocate)  # a long clip is written in chunks, never held whole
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
