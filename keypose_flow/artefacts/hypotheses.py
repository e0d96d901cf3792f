"""The ``hypotheses`` artefact: key-posture detections of every frame."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .schema import ArtefactView, array, scalar

__all__ = ["Hypotheses"]


@dataclass(kw_only=True)
class Hypotheses(ArtefactView):
    """N detection hypotheses (docs/ARCHITECTURE.md, "hypotheses").

    Attributes
    ----------
    frame : ndarray of shape (N,), int
    u, v : ndarray of shape (N,), float
        Pixels of the ground point under the root (the template's ground anchor).
    scale, view, key, template : ndarray of shape (N,), int
        Template scale, view index, key posture (index into ``key_names``), template index.
    height_px, view_angle, score, distance : ndarray of shape (N,), float
        Template height (pixels), view angle φ (radians), score b ∝ 1/d, chamfer distance (pixels).
    alpha : ndarray of shape (N, m)
        Motion-model coefficients of each hypothesis' template.
    n_frames : int
        Frames of the video the detector saw (0: unknown).
    key_names : ndarray of shape (K,), str
    key_heading_offset : ndarray of shape (K,), optional
        The key posture's hip-line heading in its motion model's frame, radians.
    """

    artefact = "hypotheses"
    producers = "a detector/* stage (detector/chamfer, detector/walking_chamfer, detector/golf_chamfer)"

    frame: np.ndarray = array(("N",), "int", "frame of each hypothesis")
    u: np.ndarray = array(("N",), "float", "ground anchor column, pixels")
    v: np.ndarray = array(("N",), "float", "ground anchor row, pixels")
    scale: np.ndarray = array(("N",), "int", "template scale index")
    height_px: np.ndarray = array(("N",), "float", "template height, pixels")
    view: np.ndarray = array(("N",), "int", "template view index")
    view_angle: np.ndarray = array(("N",), "float", "view angle φ, radians")
    key: np.ndarray = array(("N",), "int", "key posture, index into key_names")
    score: np.ndarray = array(("N",), "float", "b ∝ 1/d")
    distance: np.ndarray = array(("N",), "float", "oriented chamfer distance, pixels")
    alpha: np.ndarray = array(("N", "m"), "float", "motion-model coefficients")
    template: np.ndarray = array(("N",), "int", "index into the templates artefact")
    n_frames: int = scalar("int", "frames of the video (0: unknown)")
    key_names: np.ndarray = array(("K",), "str", "key posture names")
    key_heading_offset: np.ndarray | None = array(("K",), "float", "hip-line heading of each key posture "
                                                  "in its motion model's frame, radians", optional=True)

    def __len__(self) -> int:
        return int(self.frame.shape[0])

    def _check(self):
        f = self.frame
        if f.size and f.min() < 0:
            return "frame", f"negative frame {int(f.min())}"
        if f.size and self.n_frames > 0 and f.max() >= self.n_frames:
            return "frame", f"frame {int(f.max())} is beyond n_frames = {self.n_frames}"
        if self.key.size and len(self.key_names) and (self.key.min() < 0 or self.key.max() >= len(self.key_names)):
            return "key", f"keys span {int(self.key.min())}..{int(self.key.max())} but there are " \
                          f"{len(self.key_names)} key_names"
        return None

    def key_offsets(self) -> np.ndarray:
        """``key_heading_offset`` with NaN as 0 (zeros when the detector does not give it), (max(K, 1),)."""
        off = self.key_heading_offset
        if off is None or off.size == 0:
            return np.zeros(max(len(self.key_names), 1))
        return np.nan_to_num(off, nan=0.0)
