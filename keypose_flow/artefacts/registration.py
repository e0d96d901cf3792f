"""The ``registration`` artefact: the ground -> image homography of every frame."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .schema import ArtefactView, array, scalar

__all__ = ["Registration"]


@dataclass(kw_only=True)
class Registration(ArtefactView):
    """Per-frame ground homographies (docs/ARCHITECTURE.md, "registration").

    Attributes
    ----------
    H_ground : ndarray of shape (T, 3, 3)
        Ground (X, Y, 1) metres -> pixels of frame t.
    H_pair : ndarray of shape (T, 3, 3)
        Pixels of frame t−1 -> frame t (identity at t = 0).
    inliers : ndarray of shape (T,), int
    valid : ndarray of shape (T,), bool
    static : bool
    pair_inliers, pair_valid, keyframes, success, message : optional
        Diagnostics of ``registration/homography_chain`` (and ``registration/static``).
    """

    artefact = "registration"
    producers = "a registration/* stage (registration/static, registration/homography_chain)"

    H_ground: np.ndarray = array(("T", 3, 3), "float", "ground -> pixels of frame t")
    H_pair: np.ndarray = array(("T", 3, 3), "float", "pixels of frame t-1 -> frame t")
    inliers: np.ndarray = array(("T",), "int", "ground inliers per frame")
    valid: np.ndarray = array(("T",), "bool", "the frame's homography was measured (not bridged)")
    static: bool = scalar("bool", "one homography for every frame")
    pair_inliers: np.ndarray | None = array(("T",), "int", "inliers of H_pair", optional=True)
    pair_valid: np.ndarray | None = array(("T",), "bool", "H_pair was measured", optional=True)
    keyframes: np.ndarray | None = array((None,), "int", "keyframes of the chain", optional=True)
    success: bool | None = scalar("bool", "every frame registered", optional=True)
    message: str | None = scalar("str", "what happened", optional=True)

    @property
    def n_frames(self) -> int:
        """T."""
        return int(self.H_ground.shape[0])

    @classmethod
    def from_ground_homographies(cls, H_ground: np.ndarray, static: bool = False) -> "Registration":
        """Known homographies (ground truth, a calibrated rig): every frame valid, ``H_pair`` from them.

        ``H_pair[t] = H_ground[t] H_ground[t−1]⁻¹`` (the ground plane's image motion; identity at t = 0).
        """
        H = np.asarray(H_ground, float)
        T = int(H.shape[0])
        pair = np.repeat(np.eye(3)[None], T, 0)
        if T > 1:
            pair[1:] = H[1:] @ np.linalg.inv(H[:-1])
            pair[1:] /= pair[1:, 2:3, 2:3]
        return cls(H_ground=H, H_pair=pair, inliers=np.zeros(T, np.int64), valid=np.ones(T, bool),
                   static=bool(static))

    @classmethod
    def static_camera(cls, n_frames: int, H_ground_ref: np.ndarray) -> "Registration":
        """One homography for all ``n_frames`` frames (``H_pair`` the identity): a static camera."""
        T = int(n_frames)
        H = np.asarray(H_ground_ref, float)
        return cls(H_ground=np.repeat(H[None], T, 0), H_pair=np.repeat(np.eye(3)[None], T, 0),
                   inliers=np.zeros(T, np.int64), valid=np.ones(T, bool), static=True)
