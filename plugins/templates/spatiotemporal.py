"""``templates/spatiotemporal``: render the spatio-temporal template bank of a motion model.

Each template is three silhouettes (the key posture and the frames just before and after it at
``fps``) as oriented contour points, for every key posture, training sample (α from the model's
``train_coeffs``), view and scale; contour weights learned (``bayesian``) or ``uniform``. The output is
``keypose_flow.detect.templates.TemplateBank.to_artefact()`` (fields in that module's docstring).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.body import standard_body
from keypose_flow.detect.templates import BankConfig, TemplateBank, build_bank
from keypose_flow.engine.stage import Context, Port, Stage, param
from keypose_flow.motion_model import MotionModel

VIEW_SETS = {
    "six": (-135.0, -90.0, -45.0, 45.0, 90.0, 135.0),
    "eight": (-135.0, -90.0, -45.0, 0.0, 45.0, 90.0, 135.0, 180.0),
}


@dataclass
class Params:
    views: str = param("six", "virtual cameras every 45°: 'six' leaves out front and back, "
                       "'eight' keeps them", choices=tuple(VIEW_SETS))
    n_scales: int = param(7, "scales from base_height up, each scale_step larger")
    scale_step: float = param(1.1, "ratio of consecutive template heights (1.1: 64, 70, 77 … 113 px)")
    base_height: int = param(64, "height of the smallest template window, pixels (width 52/64 of it)")
    n_samples: int = param(3, "training samples (α of train_coeffs) per key posture")
    elevation_min_deg: float = param(0.0, "lowest virtual camera elevation, degrees")
    elevation_max_deg: float = param(15.0, "highest virtual camera elevation, degrees")
    camera_distance: float = param(8.0, "metres from the virtual cameras to the person (perspective)")
    fps: float = param(25.0, "frame rate of the neighbouring silhouettes, frames/s")
    duration: float = param(0.0, "seconds per unit of phase (0: the model's, or the activity "
                            "default: walking 1.1 s, golf 2.5 s)")
    n_bins: int = param(8, "edge-orientation bins over [0, π)")
    points_per_silhouette: int = param(40, "contour points kept per silhouette")
    keys: list[str] = param(factory=list, doc="key postures to render (empty: all of the model's)")
    weights: str = param("bayesian", "contour weights", choices=("bayesian", "uniform"))
    n_variations: int = param(6, "foreground variations per template for the learned weights")
    seed: int = param(0, "seed of the sample choice, the variations and the clutter")


def bank_config(params, activity: str, keys=None) -> BankConfig:
    """BankConfig from the stage parameters (shared with the detector/* one-stage plugins)."""
    return BankConfig(
        view_angles=tuple(np.deg2rad(VIEW_SETS[params.views]).tolist()),
        n_scales=params.n_scales, n_samples=params.n_samples,
        base_size=(int(round(params.base_height * 52 / 64)), int(params.base_height)),
        scale_step=float(params.scale_step),
        elevation_range=(float(np.deg2rad(params.elevation_min_deg)),
                         float(np.deg2rad(params.elevation_max_deg))),
        camera_distance=float(params.camera_distance),
        fps=params.fps, duration=params.duration or None, n_bins=params.n_bins,
        points_per_silhouette=params.points_per_silhouette,
        keys=tuple(keys if keys is not None else params.keys) or None,
        weights=params.weights, n_variations=params.n_variations)


class SpatioTemporalTemplates(Stage):
    """The template bank of a motion model (walking or golf)."""

    kind, name, version = "templates", "spatiotemporal", "1"
    Params = Params
    inputs = {"motion_model": Port(MotionModel, "MotionModel.to_artefact() (key postures, train_coeffs)")}
    outputs = {"templates": Port(TemplateBank, "TemplateBank.to_artefact(): contour points, weights, pose, "
                                               "view, scale, α, anchor of every template")}

    def run(self, inputs, params, ctx: Context):
        model = self.input_view(inputs, "motion_model")
        bank = build_bank(model, standard_body(), bank_config(params, model.activity), ctx.rng)
        ctx.log.info("templates: %d templates, %d contour points", len(bank),
                     len(bank.points.dx))
        return {"templates": bank.to_artefact()}
