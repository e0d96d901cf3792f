"""BVH (Biovision hierarchy): encoder, reader, and the export of recovered poses, all in memory.

Mapping: every bone b of a :class:`Skeleton` becomes a BVH joint named after it, placed at the bone's
*start*; its rotation channels carry the bone's local rotation ``L_b``. A joint's ``OFFSET`` is
therefore its parent bone's offset (the root's children get ``0 0 0``), and a bone without children
ends in an ``End Site`` at its own offset. The root has six channels
``Xposition Yposition Zposition Zrotation Yrotation Xrotation`` and the other joints three rotations;
a rotation ``R = Rz·Ry·Rx`` (the x rotation applied first), angles in degrees.

Files are written y-up by default (most BVH tools expect it): positions, offsets and rotations are
mapped from our z-up frame with the inverse of :data:`keypose_flow.mocap.skeleton.Y_UP_TO_Z_UP` and
back on reading. Lengths are metres times ``units_per_metre``.

:func:`bvh_text` encodes a motion (:func:`write_bvh` writes it to a file); :func:`parse_bvh` /
:func:`read_bvh` read any BVH hierarchy and channel order into a :class:`BvhMotion`;
:meth:`BvhMotion.to_trial` turns a file of the form written here (all children of a joint at one
offset) back into a :class:`Trial`.

Recovered poses (:func:`poses_to_bvh`)
--------------------------------------
- **Axes**: y up. A point ``(x, y, z)`` of our world frame (z up, ground plane z = 0, the ground frame of
  the scene's reference frame) is written as ``(x, z, −y)`` (:data:`WORLD_TO_BVH`); rotations are
  conjugated by the same matrix. The ground plane is the file's y = 0 plane.
- **Units**: metres by default (``units="m"``), or centimetres (``units="cm"``); angles in degrees.
- **Skeleton**: the CMU 31-bone hierarchy of the skeleton the motion was posed on (the motion
  models' standard skeleton by default); its rest pose (all rotations zero) is that skeleton's rest
  pose, i.e. the rest pose of the standard body.
- **Root**: the position channels carry the recovered root (CMU sacroiliac) trajectory in world
  coordinates, not root-relative.
- **Frames**: by default the valid span of the poses (first to last frame with ``valid``); the sidecar
  JSON records the first frame, fps, units and axes.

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
from .asf import MocapFormatError
from .kinematics import forward_kinematics
from .rotations import euler_to_matrix, matrix_to_euler, matrix_to_rotvec, rotvec_to_matrix
from .skeleton import Y_UP_TO_Z_UP, Skeleton

__all__ = ["bvh_text", "write_bvh", "parse_bvh", "read_bvh", "BvhMotion", "WORLD_TO_BVH", "UNITS", "PosesBvh",
           "poses_to_bvh", "read_bvh_world"]

#: our z-up world (x, y, z) -> BVH y-up (x, z, -y)
WORLD_TO_BVH = Y_UP_TO_Z_UP.T.copy()

#: file length units -> units per metre
UNITS = {"m": 1.0, "cm": 100.0}

_AXES = {"xrotation": "x", "yrotation": "y", "zrotation": "z",
         "xposition": "X", "yposition": "Y", "zposition": "Z"}


def _frame(up: str) -> np.ndarray:
    """Rotation from our z-up world to the file's frame."""
    if up == "y":
        return Y_UP_TO_Z_UP.T
    if up == "z":
        return np.eye(3)
    raise ValueError(f"BVH: up must be 'y' or 'z', got {up!r}")


def bvh_text(skeleton: Skeleton, root_pos: np.ndarray, rotations: np.ndarray, fps: float, up: str = "y",
             units_per_metre: float = 1.0) -> str:
    """A motion as the text of a BVH file.

    Parameters
    ----------
    skeleton : Skeleton
    root_pos : ndarray of shape (T, 3)
        Root positions, metres, z up.
    rotations : ndarray of shape (T, B, 3)
        Local rotation vectors, radians (as :func:`keypose_flow.mocap.kinematics.forward_kinematics`).
    fps : float
        Frames per second.
    up : {"y", "z"}
        Up axis of the file.
    units_per_metre : float
        Length unit of the file (1: metres, 100: centimetres).

    Returns
    -------
    str
        The file, lines ended by ``\\n``.
    """
    root_pos = np.asarray(root_pos, float)
    rotations = np.asarray(rotations, float)
    T, B = rotations.shape[:2]
    if B != skeleton.n_bones or root_pos.shape != (T, 3):
        raise ValueError(f"bvh_text: rotations {rotations.shape} / root_pos {root_pos.shape} do not "
                         f"match skeleton {skeleton.name!r} with {skeleton.n_bones} bones")
    if not fps > 0:
        raise ValueError(f"bvh_text: fps must be positive, got {fps}")
    F = _frame(up)
    s = float(units_per_metre)
    kids = [[] for _ in range(B)]
    for b in range(1, B):
        kids[skeleton.parents[b]].append(b)
    lines: list[str] = ["HIERARCHY"]
    order: list[int] = []

    def fmt(v):
        return " ".join(f"{x:.10g}" for x in v)

    def emit(b: int, depth: int):
        ind = "  " * depth
        p = skeleton.parents[b]
        off = np.zeros(3) if p < 0 else F @ skeleton.offsets[p] * s
        lines.append(f"{ind}{'ROOT' if p < 0 else 'JOINT'} {skeleton.bone_names[b]}")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}  OFFSET {fmt(off)}")
        if p < 0:
            lines.append(f"{ind}  CHANNELS 6 Xposition Yposition Zposition Zrotation Yrotation Xrotation")
        else:
            lines.append(f"{ind}  CHANNELS 3 Zrotation Yrotation Xrotation")
        order.append(b)
        for c in kids[b]:
            emit(c, depth + 1)
        if not kids[b]:
            lines.append(f"{ind}  End Site")
            lines.append(f"{ind}  {{")
            lines.append(f"{ind}    OFFSET {fmt(F @ skeleton.offsets[b] * s)}")
            lines.append(f"{ind}  }}")
        lines.append(f"{ind}}}")

    emit(0, 0)
    R = F @ rotvec_to_matrix(rotations[:, order]) @ F.T  # (T, B, 3, 3) in the file's frame
    e = np.degrees(matrix_to_euler(R, "xyz"))[..., ::-1]  # (z, y, x) per joint
    pos = root_pos @ F.T * s
    data = np.concatenate([pos, e.reshape(T, -1)], axis=1)
    lines += ["MOTION", f"Frames: {T}", f"Frame Time: {1.0 / fps:.10g}"]
    lines += [fmt(row) for row in data]
    return "\n".join(lines) + "\n"


def write_bvh(path: str | Path, skeleton: Skeleton, root_pos: np.ndarray, rotations: np.ndarray,
              fps: float, up: str = "y", units_per_metre: float = 1.0) -> None:
    """Write :func:`bvh_text` of a motion to ``path`` (same parameters)."""
    Path(path).write_text(bvh_text(skeleton, root_pos, rotations, fps, up, units_per_metre))


@dataclass(frozen=True, eq=False)
class BvhMotion:
    """A BVH file as read.

    Attributes
    ----------
    names : tuple of str, length J
        Joint names (End Sites excluded), in file order.
    parents : ndarray of shape (J,)
    offsets : ndarray of shape (J, 3)
        Joint ``OFFSET`` in the file's units and frame.
    end_sites : dict of int -> ndarray of shape (3,)
        End Site offsets per joint.
    channels : tuple of tuple of str
        Channels per joint (lower case, e.g. ``"zrotation"``).
    frames : ndarray of shape (T, C)
        Raw channel values (degrees, file units).
    frame_time : float
        Seconds per frame.
    path : str
    """

    names: tuple
    parents: np.ndarray
    offsets: np.ndarray
    end_sites: dict
    channels: tuple
    frames: np.ndarray
    frame_time: float
    path: str = ""

    @property
    def fps(self) -> float:
        return 1.0 / self.frame_time

    def local_transforms(self) -> tuple[np.ndarray, np.ndarray]:
        """Per-frame local rotations (T, J, 3, 3) and root translations (T, 3), file frame/units."""
        T = self.frames.shape[0]
        J = len(self.names)
        R = np.broadcast_to(np.eye(3), (T, J, 3, 3)).copy()
        trans = np.zeros((T, 3))
        col = 0
        for j, ch in enumerate(self.channels):
            rot_letters, rot_cols = [], []
            for c in ch:
                a = _AXES[c]
                if a.isupper():
                    if j == 0:
                        trans[:, "XYZ".index(a)] = self.frames[:, col]
                else:
                    rot_letters.append(a)
                    rot_cols.append(col)
                col += 1
            if rot_letters:
                ang = np.radians(self.frames[:, rot_cols])
                # listed c1 c2 c3 -> R = R_c1 R_c2 R_c3 (c3 applied first)
                R[:, j] = euler_to_matrix(ang[:, ::-1], "".join(rot_letters[::-1]))
        return R, trans

    def to_trial(self, up: str = "y", units_per_metre: float = 1.0, name: str = "") -> Trial:
        """Back to our bone representation (files of the form :func:`write_bvh` produces).

        Raises
        ------
        MocapFormatError
            If a joint's children sit at different offsets (not expressible as one bone per joint).
        """
        F = _frame(up)
        J = len(self.names)
        bone_off = np.zeros((J, 3))
        for j in range(J):
            kids = [k for k in range(J) if self.parents[k] == j]
            cand = [self.offsets[k] for k in kids] + ([self.end_sites[j]] if j in self.end_sites else [])
            if not cand:
                continue
            if any(np.abs(c - cand[0]).max() > 1e-9 * max(1.0, np.abs(cand[0]).max()) for c in cand[1:]):
                raise MocapFormatError(f"{self.path}: joint {self.names[j]!r} has children at different "
                                       "offsets; only BVH files with one bone per joint (as write_bvh "
                                       "writes them) convert to a Trial")
            bone_off[j] = cand[0]
        if J > 1 and np.abs(self.offsets[0]).max() > 0:
            raise MocapFormatError(f"{self.path}: the root joint must have OFFSET 0 0 0")
        skel = Skeleton(tuple(self.names), self.parents, bone_off @ F / units_per_metre,
                        name=name or Path(self.path).stem)
        Rl, trans = self.local_transforms()
        rot = matrix_to_rotvec(F.T @ Rl @ F)
        return Trial(skel, self.fps, trans @ F / units_per_metre, rot, name or Path(self.path).stem)


def read_bvh(path: str | Path) -> BvhMotion:
    """Parse a BVH file (any hierarchy and channel order); see :func:`parse_bvh`."""
    path = Path(path)
    try:
        text = path.read_text(errors="replace")
    except OSError as e:
        raise MocapFormatError(f"{path}: cannot read BVH file ({e})") from e
    return parse_bvh(text, path)


def parse_bvh(text: str | bytes, path: str | Path = "<bvh>") -> BvhMotion:
    """Parse the text of a BVH file (any hierarchy and channel order).

    Parameters
    ----------
    text : str or bytes
    path : str or Path
        Where it came from (named in errors and ``BvhMotion.path``).

    Raises
    ------
    MocapFormatError
        Malformed hierarchy, unknown channel names, or a frame with the wrong number of values; the
        message gives ``file:line``.
    """
    if isinstance(text, bytes):
        text = text.decode("utf-8", errors="replace")
    lines = text.splitlines()

    def fail(no, msg):
        raise MocapFormatError(f"{path}:{no}: {msg}")

    names, parents, offsets, end_sites, channels, i = _parse_hierarchy(lines, fail)
    C = sum(len(c) for c in channels)
    T, ft, rows = _parse_motion(lines, i, C, fail)
    return BvhMotion(tuple(names), np.asarray(parents, np.int64), np.asarray(offsets), end_sites,
                     tuple(channels), np.asarray(rows, float).reshape(T, C), ft, str(path))


def _parse_hierarchy(lines: list[str], fail):
    """The HIERARCHY section: joint names, parents, offsets, End Sites and channels, and the index of the
    line after ``MOTION``."""
    names, parents, offsets, channels = [], [], [], []
    end_sites: dict[int, np.ndarray] = {}
    stack: list[int] = []
    in_end = False
    i = 0
    n = len(lines)
    while i < n and lines[i].strip().upper() != "HIERARCHY":
        i += 1
    if i == n:
        fail(1, "no HIERARCHY section")
    i += 1
    pending = None
    while i < n:
        tok = lines[i].split()
        no = i + 1
        i += 1
        if not tok:
            continue
        key = tok[0].upper()
        if key in ("ROOT", "JOINT"):
            if len(tok) < 2:
                fail(no, f"{key} without a name")
            pending = ("joint", tok[1])
        elif key == "END":
            pending = ("end", None)
        elif key == "{":
            if pending is None:
                fail(no, "'{' without ROOT/JOINT/End Site")
            if pending[0] == "joint":
                names.append(pending[1])
                parents.append(stack[-1] if stack else -1)
                offsets.append(np.zeros(3))
                channels.append(())
                stack.append(len(names) - 1)
            else:
                in_end = True
            pending = None
        elif key == "}":
            if in_end:
                in_end = False
            elif stack:
                stack.pop()
            else:
                fail(no, "unbalanced '}'")
        elif key == "OFFSET":
            try:
                v = np.array([float(x) for x in tok[1:4]])
            except ValueError:
                fail(no, f"bad OFFSET {' '.join(tok[1:])!r}")
            if in_end:
                end_sites[stack[-1]] = v
            elif stack:
                offsets[stack[-1]] = v
        elif key == "CHANNELS":
            ch = tuple(c.lower() for c in tok[2:])
            if len(ch) != int(tok[1]) or any(c not in _AXES for c in ch):
                fail(no, f"bad CHANNELS line {lines[no - 1].strip()!r}")
            channels[stack[-1]] = ch
        elif key == "MOTION":
            break
        else:
            fail(no, f"unexpected {tok[0]!r} in HIERARCHY")
    if stack:
        fail(i, "HIERARCHY ends inside a joint (missing '}')")
    return names, parents, offsets, end_sites, channels, i


def _parse_motion(lines: list[str], i: int, C: int, fail):
    """The MOTION section from line ``i``: frame count, frame time and the rows of ``C`` values."""
    n = len(lines)
    T, ft = None, None
    while i < n and (T is None or ft is None):
        t = lines[i].strip()
        i += 1
        if t.lower().startswith("frames:"):
            T = int(t.split(":")[1])
        elif t.lower().startswith("frame time:"):
            ft = float(t.split(":")[1])
    if T is None or ft is None:
        fail(i, "MOTION without 'Frames:' and 'Frame Time:'")
    rows = []
    for k in range(i, n):
        t = lines[k].split()
        if not t:
            continue
        if len(t) != C:
            fail(k + 1, f"frame {len(rows)} has {len(t)} values, the hierarchy declares {C} channels")
        rows.append([float(x) for x in t])
    if len(rows) != T:
        fail(n, f"'Frames: {T}' but {len(rows)} frames follow (truncated file?)")
    return T, ft, rows


# --- recovered poses ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class PosesBvh:
    """A ``poses`` artefact encoded by :func:`poses_to_bvh`.

    Attributes
    ----------
    bvh : bytes
        The BVH file.
    sidecar : bytes
        Its JSON description (axes, units, fps, first frame, Blender import settings).
    first_frame : int
        Video frame of the file's first frame.
    n_frames : int
    fps : float
    units : str
    fk_error_m : float
        Largest distance between the poses' ``joints`` and forward kinematics of their ``rotations`` on
        the skeleton written (checks that the right skeleton was given), metres.
    """

    bvh: bytes
    sidecar: bytes
    first_frame: int
    n_frames: int
    fps: float
    units: str
    fk_error_m: float


def _units(units: str) -> float:
    if units not in UNITS:
        raise ValueError(f"BVH export: units must be one of {', '.join(UNITS)}, got {units!r}")
    return UNITS[units]


def _frame_span(poses: dict, T: int, frames: str) -> tuple[int, int]:
    if frames == "all":
        return 0, T
    if frames != "valid":
        raise ValueError(f"poses_to_bvh: frames must be 'valid' or 'all', got {frames!r}")
    idx = np.flatnonzero(np.asarray(poses.get("valid", np.ones(T, bool)), bool))
    if idx.size == 0:
        raise ValueError("poses_to_bvh: no valid frame in the poses (frames='all' writes them anyway)")
    return int(idx[0]), int(idx[-1]) + 1


def poses_to_bvh(poses: dict, fps: float, skeleton: Skeleton | None = None, *, units: str = "m",
                 frames: str = "valid", tolerance: float = 1e-3, name: str = "poses.bvh") -> PosesBvh:
    """Encode a ``poses`` artefact as a y-up BVH file in world coordinates (module doc), in memory.

    Parameters
    ----------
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
    tolerance : float
        Largest accepted distance (metres) between ``poses["joints"]`` and forward kinematics of
        ``poses["rotations"]`` on ``skeleton``.
    name : str
        The file's name, recorded in the sidecar.

    Returns
    -------
    PosesBvh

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
            raise ValueError(f"poses_to_bvh: the poses artefact has no {k!r} (fields: "
                             f"{', '.join(sorted(poses))}); pass the output of an initializer/refiner")
    root = np.asarray(poses["root_pos"], float)
    rot = np.asarray(poses["rotations"], float)
    T = rot.shape[0]
    if rot.shape[1:] != (skeleton.n_bones, 3) or root.shape != (T, 3):
        raise ValueError(f"poses_to_bvh: rotations {rot.shape} / root_pos {root.shape} do not fit "
                         f"skeleton {skeleton.name!r} ({skeleton.n_bones} bones)")
    a, b = _frame_span(poses, T, frames)
    J, _ = forward_kinematics(skeleton, root[a:b], rot[a:b])
    err = float(np.abs(J - np.asarray(poses["joints"], float)[a:b]).max()) if "joints" in poses else 0.0
    if err > tolerance:
        raise ValueError(f"poses_to_bvh: forward kinematics on skeleton {skeleton.name!r} is {err * 1000:.1f} "
                         "mm off the poses' joints; pass the skeleton the poses were posed on (the motion "
                         "model's, MotionModel.skeleton)")
    text = bvh_text(skeleton, root[a:b], rot[a:b], fps, up="y", units_per_metre=s)
    side = json.dumps({
        "file": name, "format": "BVH", "up": "+y", "axes": "BVH (x, y, z) = world (x, z, -y); world: "
        "z up, ground plane z = 0 of the scene's reference frame", "units": units,
        "units_per_metre": s, "angles": "degrees, R = Rz Ry Rx", "fps": float(fps),
        "first_frame": a, "n_frames": b - a, "skeleton": skeleton.name, "root": "world trajectory of "
        "the CMU root (sacroiliac)",
        "blender": "File > Import > Motion Capture (.bvh); Forward -Z, Up Y (the defaults); Scale "
                   f"{1.0 / s:g}; Blender's axes are then the world axes"}, indent=1) + "\n"
    return PosesBvh(text.encode("utf-8"), side.encode("utf-8"), a, b - a, float(fps), units, err)


def read_bvh_world(source: str | Path | bytes, units: str = "m") -> Trial:
    """Read a BVH of :func:`poses_to_bvh` (a path, or the bytes) back into our z-up world (metres).

    Returns
    -------
    Trial
        ``skeleton``, ``fps``, ``root_pos (T, 3)`` world metres, ``rotations (T, B, 3)``; pass them to
        :func:`keypose_flow.mocap.forward_kinematics`.
    """
    motion = parse_bvh(source) if isinstance(source, bytes) else read_bvh(source)
    return motion.to_trial(up="y", units_per_metre=_units(units))
