"""``templates/spatiotemporal``: render the spatio-temporal template bank of a motion model.

Each template is three silhouettes (the key posture and the frames just before and after it at
``fps``) as oriented contour points, for every key posture, training sample (α from the model's
``train_coeffs``), view and scale; contour weights learned (``bayesian``) or ``uniform``. The parameters
are :class:`keypose_flow.detect.templates.BankConfig` and a ``seed``. The output is
``keypose_flow.detect.templates.TemplateBank.to_artefact()`` (fields in that module's docstring).
"""
from __future__ import annotations

from dataclasses import dataclass

from keypose_flow.body import standard_body
from keypose_flow.detect.templates import BankConfig, TemplateBank, build_bank
from keypose_flow.engine.stage import Context, Port, Stage, param
from keypose_flow.motion_model import MotionModel


@dataclass
class Params(BankConfig):
    """The bank's sampling (:class:`~keypose_flow.detect.templates.BankConfig`) and the stage's seed."""

    seed: int = param(0, "seed of the sample choice, the variations and the clutter")


class SpatioTemporalTemplates(Stage):
    """The template bank of a motion model (walking or golf)."""

    kind, name, version = "templates", "spatiotemporal", "1"
    Params = Params
    inputs = {"motion_model": Port(MotionModel, "MotionModel.to_artefact() (key postures, train_coeffs)")}
    outputs = {"templates": Port(TemplateBank, "TemplateBank.to_artefact(): contour points, weights, pose, "
                                               "view, scale, α, anchor of every template")}

    def run(self, inputs, params, ctx: Context):
        model = self.input_view(inputs, "motion_model")
        bank = build_bank(model, standard_body(), params, ctx.rng)
        ctx.log.info("templates: %d templates, %d contour points", len(bank),
                     len(bank.points.dx))
        return {"templates": bank.to_artefact()}
