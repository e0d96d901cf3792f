"""``detector/chamfer``: oriented chamfer key-pose detection with a template bank.

The bank (``templates/spatiotemporal``) decides the activity: a walking bank detects the left-front
key posture, a golf bank address, top and finish. Output: the hypotheses contract of
docs/ARCHITECTURE.md (plus ``weights``: which contour weights were used).
"""
from __future__ import annotations

from keypose_flow.detect.templates import TemplateBank
from keypose_flow.engine.stage import Context, Port, Stage
from keypose_flow_plugins.detector._common import (HYPOTHESES_PORT, SCENE_PORT, DetectorParams,
                                                   run_detector)


class ChamferDetector(Stage):
    """Key-pose hypotheses of every frame from a precomputed template bank."""

    kind, name, version = "detector", "chamfer", "1"
    Params = DetectorParams
    inputs = {"scene": SCENE_PORT,
              "templates": Port(TemplateBank, "TemplateBank.to_artefact() (templates/spatiotemporal)")}
    outputs = {"hypotheses": HYPOTHESES_PORT}

    def run(self, inputs, params, ctx: Context):
        bank = self.input_view(inputs, "templates")
        return {"hypotheses": run_detector(self.input_view(inputs, "scene"), bank, params, ctx)}
