"""One-stage activity detectors: build the bank from the motion model, then detect.

Their parameters are the template bank's (:class:`~keypose_flow.detect.templates.BankConfig`, with
``views: activity`` giving six views for walking and eight for golf, and ``keys`` empty: the model's
key postures) and the matching constants (:class:`~keypose_flow.detect.detector.DetectorConfig`); the
two share ``tau``, the distance truncation, and ``seed`` seeds the bank's random choices too.
"""
from __future__ import annotations

from dataclasses import dataclass

from keypose_flow.body import standard_body
from keypose_flow.detect.detector import DetectorConfig
from keypose_flow.detect.templates import BankConfig, build_bank
from keypose_flow.engine.stage import Context, Port, Stage
from keypose_flow.motion_model import MotionModel
from keypose_flow_plugins.detector.chamfer import HYPOTHESES_PORT, PERSONS_DOC, SCENE_PORT, detect_scene


@dataclass
class ActivityChamferParams(BankConfig, DetectorConfig):
    """The template bank's sampling and the matching constants."""


class ActivityChamfer(Stage):
    """Base of ``detector/walking_chamfer`` and ``detector/golf_chamfer``."""

    activity: str = ""
    Params = ActivityChamferParams
    inputs = {"scene": SCENE_PORT,
              "motion_model": Port(MotionModel, "MotionModel.to_artefact() of the activity"),
              "persons": PERSONS_DOC}
    optional_inputs = frozenset({"persons"})
    outputs = {"hypotheses": HYPOTHESES_PORT}

    def run(self, inputs, params: ActivityChamferParams, ctx: Context):
        model = self.input_view(inputs, "motion_model")
        if model.activity != self.activity:
            raise ValueError(f"{self.plugin_id()}: the motion model is for {model.activity!r}, "
                             f"not {self.activity!r}; connect the {self.activity} model or use "
                             f"detector/{model.activity}_chamfer")
        bank = build_bank(model, standard_body(), params, ctx.rng)
        hyp = detect_scene(self.input_view(inputs, "scene"), bank, params, ctx, persons=inputs.get("persons"))
        hyp["weights"] = params.weights
        return {"hypotheses": hyp}
