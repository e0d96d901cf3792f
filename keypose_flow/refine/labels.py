"""Full-resolution part-label maps and person masks of whole sequences (appearance learning and
background masking; the refiner's inner loop renders regions of interest instead)."""
from __future__ import annotations

from dataclasses import dataclass

from keypose_flow.lazy import cv2
import numpy as np

from ..params import param
from ..render.parts import capsule_outlines, project_parts_many, render_labels_many
from .cameras import stack_projections

__all__ = ["PersonMaskSettings", "MASK_CHUNK", "label_frames", "person_masks"]


@dataclass
class PersonMaskSettings:
    """The person mask the background builders leave out (their stages' parameters)."""

    mask_scale: float = param(1.5, "with poses connected: radii multiplier of the person mask")
    mask_margin: int = param(6, "with poses connected: dilation of the person mask, pixels")


def label_frames(joints: np.ndarray, body, cameras, shape: tuple[int, int],
                 radius_scale: float = 1.0) -> np.ndarray:
    """Part labels (n, H, W) uint8 of poses ``joints (n, B, 3)`` seen by ``cameras`` (length n).

    ``radius_scale`` multiplies the body's radii (< 1 keeps part edges out, > 1 adds a margin).
    """
    seg = body.segments(np.asarray(joints, float))
    KR, Kt, _ = stack_projections(cameras)
    f = np.array([0.5 * (c.K[0, 0] + c.K[1, 1]) for c in cameras])
    uv, r, d = project_parts_many(seg, np.asarray(body.radii) * radius_scale, KR, Kt, f)
    out = np.zeros((len(seg),) + tuple(shape), np.uint8)
    for t, (lab, (u0, v0)) in enumerate(render_labels_many(capsule_outlines(uv, r), d, shape)):
        out[t, v0:v0 + lab.shape[0], u0:u0 + lab.shape[1]] = lab
    return out


#: frames labelled and dilated at a time by :func:`person_masks` (its working buffers: ~0.2 MB per frame
#: at 320x240, so ~13 MB per chunk however long the clip)
MASK_CHUNK = 64


def person_masks(joints: np.ndarray, valid: np.ndarray, body, cameras, shape: tuple[int, int],
                 radius_scale: float = PersonMaskSettings.mask_scale,
                 margin_px: int = PersonMaskSettings.mask_margin, allocate=None) -> np.ndarray:
    """Where the person may be: the body of the poses with enlarged radii, dilated by ``margin_px``.

    Frames with ``valid = False`` (no pose known) are masked nowhere: their samples all count. The
    masks are computed :data:`MASK_CHUNK` frames at a time and written in order into the output.

    Parameters
    ----------
    joints : ndarray of shape (T, B, 3)
        World joints, metres.
    valid : ndarray of shape (T,) bool
    body : BodyModel
    cameras : sequence of Camera, length T
    shape : (H, W)
        Image size, pixels.
    radius_scale : float
        Multiplier of the body's radii.
    margin_px : int
        Dilation, pixels (0: none).
    allocate : callable, optional
        ``allocate(shape, dtype)`` returning the array to fill in order along axis 0, e.g. a stage's
        :meth:`keypose_flow.engine.stage.Context.allocate` (a long clip's masks then go to its scratch
        file, not memory). Default: an ndarray of zeros.

    Returns
    -------
    ndarray of shape (T, H, W) bool, or what ``allocate`` returned, filled
    """
    valid = np.asarray(valid, bool)
    T = len(valid)
    size = (T,) + tuple(int(x) for x in shape)
    out = np.zeros(size, bool) if allocate is None else allocate(size, bool)
    k = np.ones((2 * margin_px + 1, 2 * margin_px + 1), np.uint8) if margin_px > 0 else None
    J = np.asarray(joints)
    for a in range(0, T, MASK_CHUNK):
        b = min(a + MASK_CHUNK, T)
        idx = a + np.flatnonzero(valid[a:b])
        if len(idx) == 0:
            if allocate is not None:
                out[a:b] = np.zeros((b - a,) + size[1:], bool)
            continue
        lab = label_frames(J[idx], body, [cameras[i] for i in idx], shape, radius_scale) > 0
        if k is not None:
            lab = np.stack([cv2.dilate(m.astype(np.uint8), k) > 0 for m in lab])
        if allocate is None:
            out[idx] = lab
        else:
            block = np.zeros((b - a,) + size[1:], bool)
            block[idx - a] = lab
            out[a:b] = block
    return out
