"""One-stage activity detectors: build the bank from the motion model, then detect."""
from __future__ import annotations

import dataclasses

from keypose_flow.body import standard_body
from keypose_flow.detect.templates import build_bank
from keypose_flow.engine.stage import Context, Port, Stage, param
from keypose_flow.motion_model import MotionModel
from keypose_flow_plugins.detector._common import HYPOTHESES_PORT, SCENE_PORT, DetectorParams, run_detector
from keypose_flow_plugins.templates.spatiotemporal import Params as TemplateParams
from keypose_flow_plugins.templates.spatiotemporal import bank_config


def activity_params(activity: str, keys: list[str], views: str = "six") -> type:
    """Params of a one-stage detector: the template and detector parameters, ``keys`` and
    ``weights`` shared (``weights``: 'bayesian' learned, or 'uniform')."""
    fields = []
    seen = set()
    for f in dataclasses.fields(TemplateParams) + dataclasses.fields(DetectorParams):
        if f.name in seen:
            continue
        seen.add(f.name)
        if f.name == "keys":
            fields.append((f.name, list[str], param(factory=lambda: list(keys),
                                                    doc=f"key postures (default {keys})")))
        elif f.name == "views":
            fields.append((f.name, str, param(views, "virtual cameras every 45°: 'six' leaves out "
                                              "front and back, 'eight' keeps them",
                                              choices=("six", "eight"))))
        elif f.name == "weights":
            fields.append((f.name, str, param("bayesian", "contour weights",
                                              choices=("bayesian", "uniform"))))
        else:
            fields.append((f.name, f.type, f))
    return dataclasses.make_dataclass(f"{activity.capitalize()}ChamferParams", fields)


class ActivityChamfer(Stage):
    """Base of ``detector/walking_chamfer`` and ``detector/golf_chamfer``."""

    activity: str = ""
    inputs = {"scene": SCENE_PORT,
              "motion_model": Port(MotionModel, "MotionModel.to_artefact() of the activity")}
    outputs = {"hypotheses": HYPOTHESES_PORT}

    def run(self, inputs, params, ctx: Context):
        model = self.input_view(inputs, "motion_model")
        if model.activity != self.activity:
            raise ValueError(f"{self.plugin_id()}: the motion model is for {model.activity!r}, "
                             f"not {self.activity!r}; connect the {self.activity} model or use "
                             f"detector/{model.activity}_chamfer")
        bank = build_bank(model, standard_body(), bank_config(params, model.activity), ctx.rng)
        p = dataclasses.replace(params, keys=[])
        hyp = run_detector(self.input_view(inputs, "scene"), bank, _as_detector(p), ctx)
        hyp["weights"] = params.weights
        return {"hypotheses": hyp}


def _as_detector(p):
    d = {f.name: getattr(p, f.name) for f in dataclasses.fields(DetectorParams)
         if f.name != "weights"}
    return DetectorParams(weights="template", **d)
