"""``motion_model/pca``: train a PCA motion model of one activity from CMU motion capture.

Reads the ``split`` trials that ``<mocap_dir>/splits.yaml`` lists for ``activity`` and returns
``keypose_flow.motion_model.MotionModel.to_artefact()`` (fields documented in
:mod:`keypose_flow.motion_model`). The relative default ``mocap_dir`` is resolved against the repository
root (the folder holding ``keypose_flow/``), so ``../shared/mocap/cmu`` works from anywhere.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import keypose_flow
from keypose_flow.engine.stage import Context, Stage, param

_REPO = Path(keypose_flow.__file__).resolve().parents[1]


@dataclass
class Params:
    activity: str = param("walking", "activity to model", choices=("walking", "golf"))
    mocap_dir: str = param("../shared/mocap/cmu", "CMU folder with splits.yaml (relative paths "
                           "are taken from the repository root)")
    split: str = param("train", "split of splits.yaml to fit on (never 'test')")
    components: int = param(5, "number of PCA components m")
    samples_per_cycle: int = param(100, "poses N per gait cycle or per golf swing")


def resolve_mocap_dir(mocap_dir: str) -> Path:
    """Absolute CMU folder: relative paths are taken from the repository root."""
    p = Path(mocap_dir).expanduser()
    return p if p.is_absolute() else (_REPO / p).resolve()


class PCAMotionModel(Stage):
    """PCA motion model (key-posture aligned, slerp-resampled, rotation vectors about the mean)."""

    kind, name, version = "motion_model", "pca", "1"
    Params = Params
    inputs: dict = {}
    outputs = {"motion_model": "MotionModel.to_artefact(): mean motion, eigen-motions, eigenvalues, "
                               "train_coeffs, key_names/key_phases, skeleton"}

    def source_files(self, params) -> list[str]:
        from keypose_flow.mocap.dataset import split_files

        root = resolve_mocap_dir(params.mocap_dir)
        files = split_files(root, params.activity, params.split)
        out = [str(root / "splits.yaml")]
        for f in files:
            for p in (f.amc, f.asf):
                if str(p) not in out:
                    out.append(str(p))
        return out

    def run(self, inputs, params, ctx: Context):
        from keypose_flow.motion_model import train_motion_model

        if params.split == "test":
            ctx.warn("fit_on_test", "motion_model/pca is fitting on the 'test' split; evaluation "
                     "scenes are driven by those trials, so results will be optimistic")
        if params.components < 1 or params.samples_per_cycle < 8:
            raise ValueError("motion_model/pca: components must be >= 1 and samples_per_cycle >= 8, "
                             f"got {params.components} and {params.samples_per_cycle}")
        model = train_motion_model(resolve_mocap_dir(params.mocap_dir), params.activity, params.split,
                                   params.components, params.samples_per_cycle)
        if model.n_components < params.components:
            ctx.warn("few_components", f"{len(model.train_names)} training samples span only "
                     f"{model.n_components} components (asked {params.components})",
                     asked=params.components, kept=model.n_components)
        ctx.log.info("motion_model/pca %s: %d samples, variance explained by %d components %.3f",
                     params.activity, len(model.train_names), model.n_components,
                     float(model.variance_explained[-1]))
        return {"motion_model": model.to_artefact()}
