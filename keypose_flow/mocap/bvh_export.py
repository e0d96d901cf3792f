"""Export a recovered motion (a ``poses`` artefact) as a BVH file that opens upright.

Conventions of the file
-----------------------
- **Axes**: y up. A point ``(x, y, z)`` of our world frame (z up, ground plane z = 0, the ground frame of
  the scene's reference frame) is written as ``(x, z, −y)`` (:data:`WORLD_TO_BVH`); rotations are
  conjugated by the same matrix. The ground plane is the file's y = 0 plane.
- **Units**: metres by default (``units="m"``), or centimetres (``units="cm"``); angles in degrees.
- **Skeleton**: the CMU 31-bone hierarchy of the skeleton the motion was posed on (the motion
  models' standard skeleton by default); its rest pose (all rotations zero) is that skeleton's rest
  pose, i.e. the rest pose of the standard body. Joint ``b`` sits at the start of bone ``b`` and the
  leaf bones end in an ``End Site`` (see :mod:`keypose_flow.mocap.bvh`).
- **Root**: six channels ``Xposition Yposition Zposition Zrotation Yrotation Xrotation``; the position is
  the recovered root (CMU sacroiliac) trajectory in world coordinates, not root-relative. Other joints
  have ``Zrotation Yrotation Xrotation`` (``R = Rz·Ry·Rx``).
- **Frames**: by default the valid span of the poses (first to last frame with ``valid``); the sidecar
  JSON ``<file>.json`` records the first frame, fps, units and axes.

Opening it in Blender: *File > Import > Motion Capture (.bvh)*, keep the importer's defaults
*Forward: −Z Forward*, *Up: Y Up* (Blender then maps the file's ``(x, y, z)`` to its ``(x, −z, y)``,
which composed with :data:`WORLD_TO_BVH` is the identity: Blender's scene axes are our world axes), and
*Scale* 1.0 for a file in metres (0.01 for centimetres); tick *Update Scene FPS* and *Update Scene
Duration* to play it at the video's rate.
"""
from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .amc import Trial
from .bvh import read_bvh, write_bvh
from .kinematics import forward_kinematics
from .skeleton import Y_UP_TO_Z_UP, Skeleton

__all__ = ["WORLD_TO_BVH", "UNITS", "BvhExport", "export_poses_bvh", "read_bvh_world"]

#: our z-up world (x, y, z) -> BVH y-up (x, z, -y)
WORLD_TO_BVH = Y_UP_TO_Z_UP.T.copy()

#: file length units -> units per metre
UNITS = {"m": 1.0, "cm": 100.0}


@dataclass(frozen=True)
class BvhExport:
    """What :func:`export_poses_bvh` wrote.

    Attributes
    ----------
    path : Path
    sidecar : Path or None
        The JSON description next to the file.
    first_frame : int
        Video frame of the file's first frame.
    n_frames : int
    fps : float
    units : str
    fk_error_m : float
        Largest distance between the poses' ``joints`` and forward kinematics of their ``rotations`` on
        the skeleton written (checks that the right skeleton was given), metres.
    """

    path: Path
    sidecar: Path | None
    first_frame: int
    n_frames: int
    fps: float
    units: str
    fk_error_m: float


def _units(units: str) -> float:
    if units not in UNITS:
        raise ValueError(f"BVH export: units must be one of {', '.join(UNITS)}, got {units!r}")
    return UNITS[units]


def export_poses_bvh(path: str | Path, poses: dict, fps: float, skeleton: Skeleton | None = None, *,
                     units: str = "m", frames: str = "valid", sidecar: bool = True,
                     tolerance: float = 1e-3) -> BvhExport:
    """Write a ``poses`` artefact as a y-up BVH file in world coordinates.

    Parameters
    ----------
    path : str or Path
        Output ``.bvh`` file.
    poses : dict
        A ``poses`` artefact: ``root_pos (T, 3)`` world metres, ``rotations (T, B, 3)`` local rotation
        vectors (radians, root's in world axes), ``joints (T, B, 3)``, optional ``valid (T,)`` bool.
    fps : float
        Frames per second of the video the poses belong to.
    skeleton : Skeleton, optional
        The skeleton the poses were posed on (the motion model's; default: the standard skeleton).
    units : {"m", "cm"}
        Length unit of the file.
    frames : {"valid", "all"}
        ``"valid"``: from the first to the last valid frame; ``"all"``: every frame.
    sidecar : bool
        Also write ``<path>.json`` with axes, units, fps and the first frame.
    tolerance : float
        Largest accepted distance (metres) between ``poses["joints"]`` and forward kinematics of
        ``poses["rotations"]`` on ``skeleton``.

    Returns
    -------
    BvhExport

    Raises
    ------
    ValueError
        Missing fields, shapes that do not match the skeleton, no valid frame, or joints that the
        skeleton does not reproduce (poses posed on another skeleton).
    """
    from .standard import standard_skeleton

    s = _units(units)
    skeleton = skeleton or standard_skeleton()
    for k in ("root_pos", "rotations"):
        if k not in poses:
            raise ValueError(f"export_poses_bvh: the poses artefact has no {k!r} (fields: "
                             f"{', '.join(sorted(poses))}); pass the output of an initializer/refiner")
    root = np.asarray(poses["root_pos"], float)
    rot = np.asarray(poses["rotations"], float)
    T = rot.shape[0]
    if rot.shape[1:] != (skeleton.n_bones, 3) or root.shape != (T, 3):
        raise ValueError(f"export_poses_bvh: rotations {rot.shape} / root_pos {root.shape} do not fit "
                         f"skeleton {skeleton.name!r} ({skeleton.n_bones} bones)")
    if frames == "valid":
        valid = np.asarray(poses.get("valid", np.ones(T, bool)), bool)
        idx = np.flatnonzero(valid)
        if idx.size == 0:
            raise ValueError("export_poses_bvh: no valid frame in the poses (frames='all' writes them "
                             "anyway)")
        a, b = int(idx[0]), int(idx[-1]) + 1
    elif frames == "all":
        a, b = 0, T
    else:
        raise ValueError(f"export_poses_bvh: frames must be 'valid' or 'all', got {frames!r}")
    J, _ = forward_kinematics(skeleton, root[a:b], rot[a:b])
    err = float(np.abs(J - np.asarray(poses["joints"], float)[a:b]).max()) if "joints" in poses else 0.0
    if err > tolerance:
        raise ValueError(f"export_poses_bvh: forward kinematics on skeleton {skeleton.name!r} is {err * 1000:.1f} "
                         "mm off the poses' joints; pass the skeleton the poses were posed on (the motion "
                         "model's, MotionModel.skeleton)")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_bvh(path, skeleton, root[a:b], rot[a:b], fps, up="y", units_per_metre=s)
    side = None
    if sidecar:
        side = path.with_name(path.name + ".json")
        side.write_text(json.dumps({
            "file": path.name, "format": "BVH", "up": "+y", "axes": "BVH (x, y, z) = world (x, z, -y); world: "
            "z up, ground plane z = 0 of the scene's reference frame", "units": units,
            "units_per_metre": s, "angles": "degrees, R = Rz Ry Rx", "fps": float(fps),
            "first_frame": a, "n_frames": b - a, "skeleton": skeleton.name, "root": "world trajectory of "
            "the CMU root (sacroiliac)",
            "blender": "File > Import > Motion Capture (.bvh); Forward -Z, Up Y (the defaults); Scale "
                       f"{1.0 / s:g}; Blender's axes are then the world axes"}, indent=1) + "\n")
    return BvhExport(path, side, a, b - a, float(fps), units, err)


def read_bvh_world(path: str | Path, units: str = "m") -> Trial:
    """Read a BVH written by :func:`export_poses_bvh` back into our z-up world (metres).

    Returns
    -------
    Trial
        ``skeleton``, ``fps``, ``root_pos (T, 3)`` world metres, ``rotations (T, B, 3)``; pass them to
        :func:`keypose_flow.mocap.forward_kinematics`.
    """
    return read_bvh(path).to_trial(up="y", units_per_metre=_units(units))
