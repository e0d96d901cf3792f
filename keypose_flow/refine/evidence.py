"""How well a whole pose sequence explains the video: the refiner's image terms, frame by frame.

:func:`image_evidence` renders the body of every valid frame of a pose sequence (depth-ordered, the
refiner's renderer) and scores it with the refiner's image terms: the pixel likelihood of Eq. 9-10
(part colours inside the body, the background model outside; :mod:`.likelihood`) and the edge term
(oriented chamfer of the visible contours — silhouette and internal occluding contours — against the
frame's edges; :mod:`.edges`). Per frame

    e_t = -G_t / N + w_e * c_t            (nats; lower is better)

with ``G_t`` the likelihood gain over the all-background explanation, ``N`` body pixels per frame (the
normaliser of the refiner's objective; pass the same value to compare sequences) and ``c_t`` in [0, 1].
Colour and silhouette alone cannot tell a walk from its mirror (the other leg in front, the same walk
half a cycle shifted) when both legs look alike; the edge term can (docs/refine.md, "Edge term").
The prior terms of the objective (α prior, heading, states, feet) are not image evidence and are left
out: they are the same kind of number for both candidates only within one window's parametrisation.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..params import param
from .edges import EdgeMaps, EdgeSettings
from .likelihood import PixelLikelihood
from .objective import ImageTerms

__all__ = ["EvidenceSettings", "ImageEvidence", "image_evidence"]


@dataclass
class EvidenceSettings(EdgeSettings):
    """Settings of :func:`image_evidence`: the refiner's likelihood settings and the edge term's, with
    the edge term on (the weight measured to tell a walk from its mirror, docs/refine.md)."""

    edge_weight: float = param(2.0, "weight of the edge term: nats per frame whose visible contours all "
                                    "lie edge_truncation or more from an image edge of their orientation "
                                    "(0: colour and silhouette only)", low=0.0, high=100.0)
    stride: int = param(2, "keep one pixel in stride x stride (labels rendered at 1/stride)", low=1, high=16)
    sigma: float = param(12.0, "background Gaussian standard deviation, levels (<= 0: estimated per chunk)")
    outlier: float = param(0.05, "weight of the uniform outlier density in the background model",
                           low=0.0, high=1.0, high_open=True)
    chunk: int = param(64, "frames scored at once (memory: ~0.5 MB per frame at 320x240, stride 2)", low=1)


@dataclass
class ImageEvidence:
    """Image evidence of a pose sequence (:func:`image_evidence`); lower is better.

    Attributes
    ----------
    per_frame : ndarray of shape (T,) float64
        ``likelihood + edge`` per frame, nats; NaN where the frame is not valid.
    likelihood : ndarray of shape (T,)
        ``-G_t / N``, nats (NaN where not valid).
    edge : ndarray of shape (T,)
        ``w_e * c_t``, nats (0 with ``edge_weight = 0``; NaN where not valid).
    edge_cost : ndarray of shape (T,)
        ``c_t`` in [0, 1] (NaN where not valid, and everywhere with ``edge_weight = 0``).
    total : float
        Sum of ``per_frame`` over the valid frames.
    body_pixels : float
        ``N``, full-resolution pixels per frame (the value to pass to score a rival sequence alike).
    n_valid : int
        Frames scored.
    """

    per_frame: np.ndarray
    likelihood: np.ndarray
    edge: np.ndarray
    edge_cost: np.ndarray
    total: float
    body_pixels: float
    n_valid: int

    @property
    def mean(self) -> float:
        """Mean of ``per_frame`` over the valid frames (NaN when none)."""
        return self.total / self.n_valid if self.n_valid else float("nan")


def image_evidence(joints: np.ndarray, frames: np.ndarray, cameras, body, hist: np.ndarray, space: str,
                   background_hist: np.ndarray | None = None, backgrounds: np.ndarray | None = None,
                   valid: np.ndarray | None = None, settings=None, body_scale: float = 1.0,
                   rest_joints: np.ndarray | None = None, body_pixels: float | None = None) -> ImageEvidence:
    """Score a whole pose sequence against the video with the refiner's image terms (lower is better).

    Parameters
    ----------
    joints : ndarray of shape (T, B, 3)
        World joints of every frame, metres (the ``poses`` artefact's ``joints``, already at the
        body's scale).
    frames : ndarray of shape (T, H, W, 3) uint8 BGR
        The video.
    cameras : list of Camera, length T
        Full-resolution cameras (``keypose_flow.refine.cameras.cameras_from_registration``).
    body : BodyModel
        The refiner's body (``keypose_flow.body.standard_body()``), at scale 1: ``body_scale`` scales
        its radii.
    hist : ndarray of shape (P, b, b, b)
        Part colour histograms (the ``appearance`` artefact's ``hist``), in colour space ``space``.
    space : str
        ``appearance["space"]``.
    background_hist : ndarray of shape (b, b, b), optional
        ``appearance["background_hist"]``; needed when ``backgrounds`` is None.
    backgrounds : ndarray of shape (T, H, W, 3) uint8, optional
        The background model's frames (``background["frames"]`` when enabled); None: no background
        model (the outside pixels take ``background_hist``).
    valid : ndarray of shape (T,) bool, optional
        Frames to score (default all).
    settings : EvidenceSettings, optional
        Or any object with its fields (e.g. a refiner's Params, to score with *its* weights; note the
        refiner's ``edge_weight`` defaults to 0). Default ``EvidenceSettings()``.
    body_scale : float
        Radii multiplier (``Poses.body_scale``).
    rest_joints : ndarray of shape (B, 3), optional
        A rest pose of the skeleton (where the parts' seams are, :func:`~.edges.body_seams`); default
        the standard CMU skeleton's.
    body_pixels : float, optional
        ``N``; default the mean body area of these poses over the valid frames (full-resolution pixels).
        Pass ``first.body_pixels`` when scoring a rival sequence, so that both share one scale.

    Returns
    -------
    ImageEvidence
        ``per_frame (T,)``, ``total`` and the terms apart.
    """
    s = EvidenceSettings() if settings is None else settings
    joints = np.asarray(joints, float)
    frames = np.asarray(frames)
    T = len(joints)
    if frames.ndim != 4 or len(frames) != T or len(cameras) != T:
        raise ValueError(f"image_evidence: need joints (T, B, 3), frames (T, H, W, 3) and T cameras; got "
                         f"{joints.shape}, {frames.shape}, {len(cameras)} cameras")
    valid = np.ones(T, bool) if valid is None else np.asarray(valid, bool)
    if valid.shape != (T,):
        raise ValueError(f"image_evidence: valid must be ({T},), got {valid.shape}")
    if backgrounds is not None and np.shape(backgrounds) != frames.shape:
        raise ValueError(f"image_evidence: backgrounds {np.shape(backgrounds)} must match frames {frames.shape}")
    w_e = float(s.edge_weight)
    if w_e > 0 and rest_joints is None:
        from ..mocap.standard import standard_skeleton
        rest_joints = standard_skeleton().rest_joints()
    idx = np.flatnonzero(valid & np.isfinite(joints).all(axis=(1, 2)))
    gain = np.full(T, np.nan)
    cost = np.full(T, np.nan)
    area = np.zeros(T)
    chunk = max(int(getattr(s, "chunk", 64)), 1)
    for c0 in range(0, len(idx), chunk):
        ix = idx[c0:c0 + chunk]
        bg = None if backgrounds is None else np.asarray(backgrounds[ix])
        lik = PixelLikelihood(frames[ix], hist, space, backgrounds=bg, background_hist=background_hist,
                              sigma=s.sigma, outlier=s.outlier, stride=s.stride)
        maps = EdgeMaps(frames[ix], s.stride, s, bg) if w_e > 0 else None
        terms = ImageTerms(body, [cameras[i] for i in ix], lik, maps, rest_joints, s.seam_radius,
                           body_scale=body_scale)
        g, c, area[ix] = terms(joints[ix], np.arange(len(ix)), areas=True)
        gain[ix] = g
        if c is not None:
            cost[ix] = c
    N = float(body_pixels) if body_pixels is not None else float(max(area[idx].mean() if len(idx) else 1.0, 1.0))
    lik_t = -gain / N
    edge_t = np.where(np.isnan(gain), np.nan, 0.0) if w_e == 0 else w_e * cost
    per = lik_t + edge_t
    return ImageEvidence(per_frame=per, likelihood=lik_t, edge=edge_t, edge_cost=cost,
                         total=float(np.nansum(per[idx])) if len(idx) else 0.0, body_pixels=N,
                         n_valid=int(len(idx)))
