"""The ``scene`` artefact: frames, camera and the reference ground homography (plus ground truth)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .schema import ArtefactView, array, is_lazy, nested, scalar

__all__ = ["Scene", "GroundTruth"]


@dataclass(kw_only=True)
class GroundTruth(ArtefactView):
    """The optional ``groundtruth`` group of a scene; every field is optional (a bundle's
    ``groundtruth.h5`` may hold a subset), each is checked when present. Per-frame fields share T with
    the scene's frames."""

    artefact = "groundtruth"
    producers = "source/synthetic, or source/video with a bundle's groundtruth.h5"

    markers: np.ndarray | None = array(("T", 15, 3), "float", "HumanEva virtual markers, world metres",
                                       optional=True)
    marker_names: np.ndarray | None = array((15,), "str", "marker names", optional=True)
    root_pos: np.ndarray | None = array(("T", 3), "float", "CMU root position, world metres", optional=True)
    heading: np.ndarray | None = array(("T",), "float", "hip-line heading, radians", optional=True)
    root: np.ndarray | None = array(("T", 6), "float", "root position + rotation vector", optional=True)
    key_frames: np.ndarray | None = array(("Kgt",), "int", "frames of the true key postures", optional=True)
    key_names: np.ndarray | None = array(("Kgt",), "str", "their key posture names", optional=True)
    R: np.ndarray | None = array(("T", 3, 3), "float", "per-frame camera rotation", optional=True)
    t: np.ndarray | None = array(("T", 3), "float", "per-frame camera translation, metres", optional=True)
    K: np.ndarray | None = array(("T", 3, 3), "float", "per-frame intrinsics, pixels", optional=True)
    H_ground: np.ndarray | None = array(("T", 3, 3), "float", "ground -> pixels of frame t", optional=True)
    background: np.ndarray | None = array(("T", "H", "W", 3), "uint8", "frames without the person, BGR",
                                          optional=True)
    person_mask: np.ndarray | None = array(("T", "H", "W"), "bool", "pixels of the person (and club)",
                                           optional=True)
    person_box: np.ndarray | None = array(("T", 4), "float", "u0, v0, u1, v1 of the body, pixels",
                                          optional=True)
    joints: np.ndarray | None = array(("T", None, 3), "float", "bone end positions, world metres",
                                      optional=True)
    activity: str | None = scalar("str", "walking or golf", optional=True)
    trial: str | None = scalar("str", "CMU trial driving the scene", optional=True)


@dataclass(kw_only=True)
class Scene(ArtefactView):
    """A video with its camera: what every stage downstream of a source reads.

    Attributes
    ----------
    frames : ndarray of shape (T, H, W, 3), uint8 BGR
        Or a lazy array of that shape (a long clip: ``frames[t]``, ``frames[a:b]`` read only those
        frames from the cache file; ``keypose_flow.artefacts.iter_frames`` walks them in chunks).
    fps : float
        Frames per second (> 0).
    width, height : int
        Image size, pixels (W and H of ``frames``).
    K : ndarray of shape (3, 3)
        Intrinsics, pixels.
    ref_frame : int
        The frame ``H_ground_ref`` belongs to.
    H_ground_ref : ndarray of shape (3, 3)
        Ground (X, Y, 1) metres -> pixels of ``ref_frame``.
    static_camera : bool
    name : str
    groundtruth : GroundTruth or None
    """

    artefact = "scene"
    producers = "a source/* stage (source/video, source/synthetic)"

    frames: np.ndarray = array(("T", "H", "W", 3), "uint8", "video frames, BGR")
    fps: float = scalar("float", "frames per second")
    width: int = scalar("int", "image width, pixels")
    height: int = scalar("int", "image height, pixels")
    K: np.ndarray = array((3, 3), "float", "camera intrinsics, pixels")
    ref_frame: int = scalar("int", "frame of H_ground_ref")
    H_ground_ref: np.ndarray = array((3, 3), "float", "ground (X, Y, 1) -> pixels of ref_frame")
    static_camera: bool = scalar("bool", "the camera does not move")
    name: str = scalar("str", "scene name")
    groundtruth: GroundTruth | None = nested(GroundTruth, "ground truth (synthetic scenes, bundles with "
                                                          "groundtruth.h5)")

    @property
    def n_frames(self) -> int:
        """T."""
        return int(self.frames.shape[0])

    @classmethod
    def of_frames(cls, frames: np.ndarray, fps: float = 25.0, name: str = "frames") -> "Scene":
        """Bare frames as a scene, for stages that read only the frames (detectors) and for tests.

        The camera is a guess — focal length max(W, H) pixels, principal point at the centre, static —
        and ``H_ground_ref`` the identity: do not link or refine on such a scene.

        Parameters
        ----------
        frames : ndarray of shape (T, H, W, 3), uint8 BGR
        fps : float
        """
        frames = frames if is_lazy(frames) else np.asarray(frames)
        h, w = int(frames.shape[1]), int(frames.shape[2])
        f = float(max(w, h))
        K = np.array([[f, 0.0, (w - 1) / 2], [0.0, f, (h - 1) / 2], [0.0, 0.0, 1.0]])
        return cls(frames=frames, fps=float(fps), width=w, height=h, K=K, ref_frame=0,
                   H_ground_ref=np.eye(3), static_camera=True, name=name)

    def _check(self):
        if not self.fps > 0:
            return "fps", f"must be > 0, got {self.fps}"
        if (self.height, self.width) != tuple(self.frames.shape[1:3]):
            return "width", (f"width x height = {self.width} x {self.height} but the frames are "
                             f"{self.frames.shape[2]} x {self.frames.shape[1]}")
        if not 0 <= self.ref_frame < max(self.n_frames, 1):
            return "ref_frame", f"{self.ref_frame} is outside the {self.n_frames} frames"
        return None
