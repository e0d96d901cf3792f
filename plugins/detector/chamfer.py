"""``detector/chamfer``: oriented chamfer key-pose detection with a template bank.

The bank (``templates/spatiotemporal``) decides the activity: a walking bank detects the left-front
key posture, a golf bank address, top and finish. Output: the hypotheses contract of
docs/ARCHITECTURE.md (plus ``weights``: which contour weights were used). The parameters are
:class:`keypose_flow.detect.detector.DetectorConfig` plus ``weights`` and ``keys``.
"""
from __future__ import annotations

from dataclasses import dataclass

from keypose_flow.artefacts import Hypotheses, Scene
from keypose_flow.detect.detector import DetectorConfig, detect_keys
from keypose_flow.detect.templates import TemplateBank
from keypose_flow.engine.stage import Context, Port, Stage, param

SCENE_PORT = Port(Scene, "frames (T, H, W, 3) uint8 BGR")
HYPOTHESES_PORT = Port(Hypotheses, "frame, u, v (ground anchor, px), scale, height_px, view, view_angle, key, "
                                   "score, distance, alpha, template; n_frames, key_names, key_heading_offset")


@dataclass
class DetectorParams(DetectorConfig):
    """The matching constants (:class:`~keypose_flow.detect.detector.DetectorConfig`) and which part of the
    bank to match."""

    weights: str = param("template", "contour weights: the bank's ('template') or 'uniform'",
                         choices=("template", "uniform"))
    keys: list[str] = param(factory=list, doc="key postures to detect (empty: all of the bank's)")


def detect_scene(scene: Scene, bank: TemplateBank, cfg: DetectorConfig, ctx: Context, keys=(),
                 weights: str = "template") -> dict:
    """:func:`~keypose_flow.detect.detector.detect_keys` on the scene's frames; warns when nothing was found."""
    frames = scene.frames
    hyp = detect_keys(frames, bank, cfg, keys, weights, progress=lambda it: ctx.progress(it, len(frames)))
    if len(hyp["frame"]) == 0:
        ctx.warn("no_detections", "no hypothesis below max_distance; check resize (people should "
                 "be 60–120 px tall) and the Canny thresholds", n_frames=len(frames))
    return hyp


class ChamferDetector(Stage):
    """Key-pose hypotheses of every frame from a precomputed template bank."""

    kind, name, version = "detector", "chamfer", "1"
    Params = DetectorParams
    inputs = {"scene": SCENE_PORT,
              "templates": Port(TemplateBank, "TemplateBank.to_artefact() (templates/spatiotemporal)")}
    outputs = {"hypotheses": HYPOTHESES_PORT}

    def run(self, inputs, params: DetectorParams, ctx: Context):
        bank = self.input_view(inputs, "templates")
        return {"hypotheses": detect_scene(self.input_view(inputs, "scene"), bank, params, ctx,
                                           params.keys, params.weights)}
