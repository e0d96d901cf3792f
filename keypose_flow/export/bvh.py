"""BVH bytes of a poses artefact, through :func:`keypose_flow.mocap.bvh_export.export_poses_bvh` (axes,
units and frame span are documented there: y-up file, world coordinates, the valid span by default)."""
from __future__ import annotations

import tempfile
from pathlib import Path

from ..mocap.bvh_export import export_poses_bvh
from ..mocap.skeleton import Skeleton

__all__ = ["poses_to_bvh"]


def poses_to_bvh(poses: dict, fps: float, skeleton: Skeleton | None = None, units: str = "m",
                 frames: str = "valid") -> tuple[bytes, bytes, int]:
    """Encode recovered poses as a BVH file.

    Parameters
    ----------
    poses : dict
        ``root_pos (T, 3)``, ``rotations (T, B, 3)``, ``joints (T, B, 3)``, ``valid (T,)``.
    fps : float
        Frames per second of the video.
    skeleton : Skeleton, optional
        The skeleton the poses were posed on (``MotionModel.skeleton``).
    units : {"m", "cm"}
    frames : {"valid", "all"}

    Returns
    -------
    bvh : bytes
        The file.
    sidecar : bytes
        Its JSON description (axes, units, fps, first frame, Blender import settings).
    first_frame : int
        Video frame of the file's first frame.
    """
    with tempfile.TemporaryDirectory(prefix="kf-bvh-") as tmp:
        res = export_poses_bvh(Path(tmp) / "poses.bvh", poses, fps, skeleton, units=units, frames=frames)
        return res.path.read_bytes(), res.sidecar.read_bytes(), res.first_frame
