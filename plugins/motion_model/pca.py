"""``motion_model/pca``: train a PCA motion model of one activity from CMU motion capture.

Reads the ``split`` trials that ``<mocap_dir>/splits.yaml`` lists for ``activity`` and returns
``keypose_flow.motion_model.MotionModel.to_artefact()`` (fields documented in
:mod:`keypose_flow.motion_model`). The relative default ``mocap_dir`` is resolved against the repository
root (the folder holding ``keypose_flow/``), so ``../shared/mocap/cmu`` works from anywhere.

``shipped`` decides when the committed model (``keypose_flow/data/models/<activity>.h5``, rebuilt by
``keypose-flow train-motion``) is used instead of training: ``"auto"`` (default) trains when the mocap
folder exists and otherwise uses the shipped model with a ``shipped_model`` diagnostic — this is what
lets the default pipelines run without the CMU files; ``"never"`` always trains (an absent folder is an
error); ``"always"`` never reads the mocap folder. The shipped model has m = 5 components and N = 100
poses from the ``train`` split; asking it for more components or other samples is an error. The golf
model also spans the stand before the address (``lead`` swing durations) and the follow-through and
relaxed finish after the finish (``follow``), so that every frame of a clip has a pose (docs/mocap.md);
the shipped golf model has the defaults (0.3, 0.6), asking it for others is an error too.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

import keypose_flow
from keypose_flow.engine.stage import Context, Port, Stage, param
from keypose_flow.motion_model import GOLF_FOLLOW, GOLF_LEAD, SHIPPED_DIR, MotionModel, train_motion_model

_REPO = Path(keypose_flow.__file__).resolve().parents[1]


@dataclass
class Params:
    activity: str = param("walking", "activity to model", choices=("walking", "golf"))
    mocap_dir: str = param("../shared/mocap/cmu", "CMU folder with splits.yaml (relative paths "
                           "are taken from the repository root)")
    split: str = param("train", "split of splits.yaml to fit on (never 'test')")
    components: int = param(5, "number of PCA components m")
    samples_per_cycle: int = param(100, "poses N per gait cycle or per golf swing")
    shipped: str = param("auto", "use the committed model: 'auto' when mocap_dir is absent (warns), "
                         "'never', or 'always'", choices=("auto", "never", "always"))
    lead: float = param(GOLF_LEAD, "golf: the stand before the address the model spans, in units of the swing's "
                        "address -> finish duration (0: the swing starts at phase 0)", low=0)
    follow: float = param(GOLF_FOLLOW, "golf: the follow-through and relaxed finish after the finish the model "
                          "spans, in swing durations (0: the swing ends at phase 1)", low=0)


def resolve_mocap_dir(mocap_dir: str) -> Path:
    """Absolute CMU folder: relative paths are taken from the repository root."""
    p = Path(mocap_dir).expanduser()
    return p if p.is_absolute() else (_REPO / p).resolve()


class PCAMotionModel(Stage):
    """PCA motion model (key-posture aligned, slerp-resampled, rotation vectors about the mean)."""

    kind, name, version = "motion_model", "pca", "2"
    Params = Params
    inputs: dict = {}
    outputs = {"motion_model": Port(MotionModel, "MotionModel.to_artefact(): mean motion, eigen-motions, "
                                                 "eigenvalues, train_coeffs, key_names/key_phases, skeleton")}

    @staticmethod
    def _use_shipped(params) -> bool:
        if params.shipped == "always":
            return True
        if params.shipped == "never":
            return False
        return not (resolve_mocap_dir(params.mocap_dir) / "splits.yaml").is_file()

    def source_files(self, params) -> list[str]:
        if self._use_shipped(params):
            return [str(SHIPPED_DIR / f"{params.activity}.h5")]
        from keypose_flow.mocap.dataset import split_files

        root = resolve_mocap_dir(params.mocap_dir)
        files = split_files(root, params.activity, params.split)
        out = [str(root / "splits.yaml")]
        for f in files:
            for p in (f.amc, f.asf):
                if str(p) not in out:
                    out.append(str(p))
        return out

    def _shipped(self, params, ctx: Context):
        from keypose_flow.motion_model import load_shipped

        model = load_shipped(params.activity)
        kp = np.asarray(model.key_phases, float)
        span = (float(kp[0]) / (kp[-1] - kp[0]), float(1 - kp[-1]) / (kp[-1] - kp[0])) if not model.periodic \
            else (params.lead, params.follow)
        if not np.allclose(span, (params.lead, params.follow), atol=1e-6):
            raise ValueError(f"motion_model/pca: the shipped golf model spans lead {span[0]:.3g} and follow "
                             f"{span[1]:.3g} swing durations, asked {params.lead:.3g} and {params.follow:.3g}; "
                             f"point mocap_dir to the CMU data (now {params.mocap_dir!r}) to train that model")
        if (params.split != "train" or params.samples_per_cycle != model.n_samples
                or params.components > model.n_components):
            raise ValueError(
                f"motion_model/pca: the shipped {params.activity} model has split 'train', "
                f"{model.n_samples} samples per cycle and {model.n_components} components; asked "
                f"split {params.split!r}, {params.samples_per_cycle}, {params.components}. Point "
                f"mocap_dir to the CMU data (now {params.mocap_dir!r}) to train that model")
        if params.shipped == "auto":
            ctx.warn("shipped_model", f"no CMU data at {resolve_mocap_dir(params.mocap_dir)}: using the "
                     f"shipped {params.activity} model (set mocap_dir to retrain)")
        return model.truncated(params.components)

    def run(self, inputs, params, ctx: Context):

        if params.split == "test":
            ctx.warn("fit_on_test", "motion_model/pca is fitting on the 'test' split; evaluation "
                     "scenes are driven by those trials, so results will be optimistic")
        if params.components < 1 or params.samples_per_cycle < 8:
            raise ValueError("motion_model/pca: components must be >= 1 and samples_per_cycle >= 8, "
                             f"got {params.components} and {params.samples_per_cycle}")
        if self._use_shipped(params):
            return {"motion_model": self._shipped(params, ctx).to_artefact()}
        model = train_motion_model(resolve_mocap_dir(params.mocap_dir), params.activity, params.split,
                                   params.components, params.samples_per_cycle, lead=params.lead,
                                   follow=params.follow)
        if model.n_components < params.components:
            ctx.warn("few_components", f"{len(model.train_names)} training samples span only "
                     f"{model.n_components} components (asked {params.components})",
                     asked=params.components, kept=model.n_components)
        ctx.log.info("motion_model/pca %s: %d samples, variance explained by %d components %.3f",
                     params.activity, len(model.train_names), model.n_components,
                     float(model.variance_explained[-1]))
        return {"motion_model": model.to_artefact()}
