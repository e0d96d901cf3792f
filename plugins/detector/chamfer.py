"""``detector/chamfer``: oriented chamfer key-pose detection with a template bank.

The bank (``templates/spatiotemporal``) decides the activity: a walking bank detects the left-front
key posture, a golf bank address, top and finish. Output: the hypotheses contract of
docs/ARCHITECTURE.md (plus ``weights``: which contour weights were used).
"""
from __future__ import annotations

from keypose_flow.detect.templates import TemplateBank
from keypose_flow.engine.stage import Context, Stage
from keypose_flow_plugins.detector._common import DetectorParams, run_detector


class ChamferDetector(Stage):
    """Key-pose hypotheses of every frame from a precomputed template bank."""

    kind, name, version = "detector", "chamfer", "1"
    Params = DetectorParams
    inputs = {"scene": "frames (T, H, W, 3) uint8 BGR",
              "templates": "TemplateBank.to_artefact() (templates/spatiotemporal)"}
    outputs = {"hypotheses": "frame, u, v (ground anchor, px), scale, height_px, view, view_angle, "
                             "key, score, distance, alpha, template; n_frames, key_names"}

    def run(self, inputs, params, ctx: Context):
        bank = TemplateBank.from_artefact(inputs["templates"])
        return {"hypotheses": run_detector(inputs["scene"], bank, params, ctx)}
