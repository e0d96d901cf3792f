"""``templates/spatiotemporal``: render the spatio-temporal template bank of a motion model.

Each template is three silhouettes (the key posture and the frames just before and after it at
``fps``) as oriented contour points, for every key posture, training sample (α from the model's
``train_coeffs``), view and scale; contour weights learned (``bayesian``) or ``uniform``. The parameters
are :class:`keypose_flow.detect.templates.BankConfig` and a ``seed``. The output is
``keypose_flow.detect.templates.TemplateBank.to_artefact()`` (fields in that module's docstring).

The camera decides the bank (``geometry: camera``, the default, when the ``scene`` input is connected):
the virtual cameras' elevation and distance and the template scales come from the scene's intrinsics and
ground homography (``camera.yaml`` or the automatic estimate) and from where the person stands in the
frames (:mod:`keypose_flow.detect.bank_camera`), replacing ``elevation_min_deg``, ``elevation_max_deg``,
``camera_distance``, ``base_height`` and ``n_scales``; ``image_scale`` must then be the detect stage's
``resize``. Without the scene input (or ``geometry: params``) the parameters are used as given.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.artefacts import Scene
from keypose_flow.body import standard_body
from keypose_flow.detect.bank_camera import bank_geometry, camera_bank_config, ground_mask, person_foot_pixel
from keypose_flow.detect.templates import BankConfig, TemplateBank, build_bank
from keypose_flow.engine.stage import Context, Port, Stage, param
from keypose_flow.motion_model import MotionModel


@dataclass
class Params(BankConfig):
    """The bank's sampling (:class:`~keypose_flow.detect.templates.BankConfig`), the stage's seed and how the
    scene's camera decides it."""

    seed: int = param(0, "seed of the sample choice, the variations and the clutter")
    geometry: str = param("camera", "with the scene input connected: elevations, perspective distance and "
                                    "scales from the scene's camera ('camera'), or the parameters as given "
                                    "('params')", choices=("camera", "params"))
    image_scale: float = param(1.0, "geometry 'camera': the detect stage's resize (the templates are sized in "
                                    "the detector's pixels)", low=0, low_open=True)
    elevation_spread_deg: float = param(2.0, "geometry 'camera': the elevations span the camera's ∓ this, "
                                             "degrees", low=0)
    stature_min: float = param(0.88, "geometry 'camera': smallest person the scales cover, in standard bodies",
                               low=0, low_open=True)
    stature_max: float = param(1.15, "geometry 'camera': largest person the scales cover, in standard bodies",
                               low=0, low_open=True)


class SpatioTemporalTemplates(Stage):
    """The template bank of a motion model (walking or golf)."""

    kind, name, version = "templates", "spatiotemporal", "2"
    Params = Params
    inputs = {"motion_model": Port(MotionModel, "MotionModel.to_artefact() (key postures, train_coeffs)"),
              "scene": Port(Scene, "K, H_ground_ref, frames, static_camera: the camera decides elevations, "
                                   "distance and scales (geometry 'camera')")}
    optional_inputs = frozenset({"scene"})
    outputs = {"templates": Port(TemplateBank, "TemplateBank.to_artefact(): contour points, weights, pose, "
                                               "view, scale, α, anchor of every template")}

    def run(self, inputs, params, ctx: Context):
        model = self.input_view(inputs, "motion_model")
        cfg = params
        if inputs.get("scene") is not None and params.geometry == "camera":
            cfg = self._from_camera(self.input_view(inputs, "scene"), params, ctx)
        bank = build_bank(model, standard_body(), cfg, ctx.rng)
        ctx.log.info("templates: %d templates, %d contour points", len(bank),
                     len(bank.points.dx))
        return {"templates": bank.to_artefact()}

    def _from_camera(self, scene: Scene, params: Params, ctx: Context):
        if params.stature_max < params.stature_min:
            raise ValueError(f"{self.plugin_id()}: stature_max {params.stature_max} < stature_min "
                             f"{params.stature_min}")
        foot = None
        if scene.static_camera:
            try:
                below = ground_mask(scene.H_ground_ref, scene.width, scene.height)
            except np.linalg.LinAlgError:
                below = None
            foot = person_foot_pixel(scene.frames, ground=below)
        try:
            geo = bank_geometry(scene.K, scene.H_ground_ref, scene.width, scene.height, foot,
                                params.nominal_height, (params.stature_min, params.stature_max),
                                params.image_scale)
        except ValueError as e:
            raise ValueError(f"{self.plugin_id()}: {e}") from None
        if foot is None:
            ctx.warn("person_not_located", "the person's place in the image was not found from the frames "
                     "(moving camera or nothing moves): the templates assume the image's lower centre",
                     foot_uv=list(geo.foot_uv))
        cfg = camera_bank_config(params, geo, params.elevation_spread_deg)
        ctx.log.info("templates from the camera: feet at %s (%s), ground %s, camera %.2f m high %.2f m away: "
                     "elevation %.1f° (feet %.1f°), windows %.0f-%.0f px -> %d scales from %d px",
                     [round(x) for x in geo.foot_uv], geo.foot_source, [round(x, 2) for x in geo.ground_xy],
                     geo.camera_height, geo.distance, geo.elevation_deg, geo.feet_elevation_deg,
                     geo.height_px[0], geo.height_px[1], cfg.n_scales, cfg.base_height)
        return cfg
