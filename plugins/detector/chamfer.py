"""``detector/chamfer``: oriented chamfer key-pose detection with a template bank.

The bank (``templates/spatiotemporal``) decides the activity: a walking bank detects the left-front
key posture, a golf bank address, top and finish. Output: the hypotheses contract of
docs/ARCHITECTURE.md (plus ``weights``: which contour weights were used). The parameters are
:class:`keypose_flow.detect.detector.DetectorConfig` plus ``weights`` and ``keys``.

With the optional ``persons`` input (``persons/hog``), each frame is searched only near the person's
box and with the templates of the scale her box implies (``track_*`` parameters); frames where she is
not found (beyond ``track_hold`` frames) are not searched. A track that found nobody searches everywhere.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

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


PERSONS_DOC = "persons/* output (boxes_scene (T, 4) scene px, NaN where not found): search near the person only"


def person_boxes(persons: dict | None, n_frames: int) -> np.ndarray | None:
    """The scene-pixel boxes of a ``persons`` artefact (None: no input, or nobody found)."""
    if persons is None:
        return None
    boxes = np.asarray(persons.get("boxes_scene", persons["boxes"]), float)
    if boxes.shape != (n_frames, 4):
        raise ValueError(f"detector: the person track has shape {boxes.shape}, the scene {n_frames} frames; "
                         "connect the persons stage of the same scene")
    return boxes if np.isfinite(boxes).all(axis=1).any() else None


def detect_scene(scene: Scene, bank: TemplateBank, cfg: DetectorConfig, ctx: Context, keys=(),
                 weights: str = "template", persons: dict | None = None) -> dict:
    """:func:`~keypose_flow.detect.detector.detect_keys` on the scene's frames (near the person when
    ``persons`` is given); warns when nothing was found."""
    frames = scene.frames
    boxes = person_boxes(persons, len(frames))
    if boxes is not None:
        n = int(np.isfinite(boxes).all(axis=1).sum())
        ctx.log.info("detect: within the person track (%d of %d frames with a box)", n, len(frames))
    hyp = detect_keys(frames, bank, cfg, keys, weights, progress=lambda it: ctx.progress(it, len(frames)),
                      boxes=boxes)
    hyp["within_track"] = boxes is not None
    if len(hyp["frame"]) == 0:
        ctx.warn("no_detections", "no hypothesis below max_distance; check resize (people should "
                 "be 60–120 px tall) and the Canny thresholds", n_frames=len(frames))
    return hyp


class ChamferDetector(Stage):
    """Key-pose hypotheses of every frame from a precomputed template bank."""

    kind, name, version = "detector", "chamfer", "2"
    Params = DetectorParams
    inputs = {"scene": SCENE_PORT,
              "templates": Port(TemplateBank, "TemplateBank.to_artefact() (templates/spatiotemporal)"),
              "persons": PERSONS_DOC}
    optional_inputs = frozenset({"persons"})
    outputs = {"hypotheses": HYPOTHESES_PORT}

    def run(self, inputs, params: DetectorParams, ctx: Context):
        bank = self.input_view(inputs, "templates")
        return {"hypotheses": detect_scene(self.input_view(inputs, "scene"), bank, params, ctx,
                                           params.keys, params.weights, inputs.get("persons"))}
