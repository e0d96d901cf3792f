"""Parameters and the run shared by the ``detector/*`` stages."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.detect.detector import DetectorConfig, detect
from keypose_flow.artefacts import Hypotheses, Scene
from keypose_flow.detect.templates import TemplateBank
from keypose_flow.engine.stage import Context, Port, param


@dataclass
class DetectorParams:
    weights: str = param("template", "contour weights: the bank's ('template') or 'uniform'",
                         choices=("template", "uniform"))
    keys: list[str] = param(factory=list, doc="key postures to detect (empty: all of the bank's)")
    resize: float = param(1.0, "scale applied to the frames first (people should be 60–120 px)")
    tau: float = param(12.0, "distance truncation, pixels")
    bin_penalty: float = param(3.0, "cost of a neighbouring orientation bin, pixels")
    canny_low: float = param(20.0, "Canny low threshold (grey levels per pixel, Sobel L1)")
    canny_high: float = param(50.0, "Canny high threshold")
    blur_sigma: float = param(1.0, "Gaussian smoothing before Canny, pixels")
    min_edge_length: int = param(0, "edge fragments shorter than this are dropped, pixels")
    stride: int = param(4, "coarse anchor stride, pixels (1: exhaustive)")
    per_template: int = param(2, "coarse minima refined per template and frame")
    max_candidates: int = param(400, "candidates refined per frame")
    nms_radius: float = param(0.3, "spatial suppression radius, fraction of the template height")
    temporal_window: int = param(3, "temporal suppression half-width, frames")
    top_k: int = param(5, "hypotheses kept per frame")
    per_location: int = param(2, "at most this many of a frame's top_k around one place (0: no cap)")
    max_distance: float = param(8.0, "hypotheses at or above this chamfer distance are dropped, px")
    scale_exponent: float = param(0.5, "rank by d·(h_min/h)^γ: γ, the scale normalisation (0: raw d)")
    scene_background: bool = param(False, "re-weight contour points against this video's own "
                                   "background (bank foreground rates vs. random anchors)")


def detector_config(p) -> DetectorConfig:
    return DetectorConfig(tau=p.tau, bin_penalty=p.bin_penalty, canny_low=p.canny_low,
                          canny_high=p.canny_high, blur_sigma=p.blur_sigma,
                          min_edge_length=p.min_edge_length, stride=p.stride, per_template=p.per_template,
                          max_candidates=p.max_candidates, nms_radius=p.nms_radius,
                          temporal_window=p.temporal_window, top_k=p.top_k,
                          per_location=p.per_location,
                          max_distance=p.max_distance, resize=p.resize,
                          scale_exponent=p.scale_exponent, scene_background=p.scene_background)


def run_detector(scene: Scene, bank: TemplateBank, p, ctx: Context) -> dict:
    """Select keys and weights, detect, and warn when nothing was found."""
    original = np.arange(len(bank))
    key_offsets = key_heading_offsets(bank)
    if p.keys:
        unknown = [k for k in p.keys if k not in bank.key_names]
        if unknown:
            raise ValueError(f"detector: unknown keys {unknown}; the bank has {list(bank.key_names)}")
        ids = [bank.key_names.index(k) for k in p.keys]
        original = np.flatnonzero(np.isin(bank.key, ids))
        bank = bank.subset(original)
    bank = bank.with_weights(getattr(p, "weights", "template") if
                             getattr(p, "weights", "template") == "uniform" else "template")
    frames = scene.frames
    hyp = detect(frames, bank, detector_config(p), progress=lambda it: ctx.progress(it, len(frames)))
    if len(hyp["frame"]) == 0:
        ctx.warn("no_detections", "no hypothesis below max_distance; check resize (people should "
                 "be 60–120 px tall) and the Canny thresholds", n_frames=len(frames))
    hyp["template"] = original[hyp["template"]]  # indices into the templates artefact
    hyp["weights"] = bank.weights
    hyp["key_heading_offset"] = key_offsets
    return hyp


def key_heading_offsets(bank: TemplateBank) -> np.ndarray:
    """Hip-line heading of each key posture in its motion model's frame, (K,) radians.

    A detection's view angle is measured from the posture's hip line (what the silhouette shows and what
    ground truth records); the motion model is placed by its *frame* heading. They differ by the model's
    own hip turn at the key posture (walking left_front about −6°, golf top about −46°, finish +95°):
    ``frame heading = hip-line heading − key_heading_offset[key]``. Circular mean over the bank's
    templates of each key; NaN for a key without templates.
    """
    K = len(bank.key_names)
    key = np.asarray(bank.key)
    ph = np.asarray(bank.posture_heading, float)
    c = np.bincount(key, weights=np.cos(ph), minlength=K)
    s = np.bincount(key, weights=np.sin(ph), minlength=K)
    n = np.bincount(key, minlength=K)
    return np.where(n > 0, np.arctan2(s, c), np.nan)


SCENE_PORT = Port(Scene, "frames (T, H, W, 3) uint8 BGR")
HYPOTHESES_PORT = Port(Hypotheses, "frame, u, v (ground anchor, px), scale, height_px, view, view_angle, key, "
                                   "score, distance, alpha, template; n_frames, key_names, key_heading_offset")
