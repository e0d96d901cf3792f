"""BVH (Biovision hierarchy) writer and reader for CMU-topology motions.

Mapping: every bone b of a :class:`Skeleton` becomes a BVH joint named after it, placed at the bone's
*start*; its rotation channels carry the bone's local rotation ``L_b``. A joint's ``OFFSET`` is
therefore its parent bone's offset (the root's children get ``0 0 0``), and a bone without children
ends in an ``End Site`` at its own offset. The root has six channels
``Xposition Yposition Zposition Zrotation Yrotation Xrotation`` and the other joints three rotations;
a rotation ``R = Rz·Ry·Rx`` (the x rotation applied first), angles in degrees.

Files are written y-up by default (most BVH tools expect it): positions, offsets and rotations are
mapped from our z-up frame with the inverse of :data:`keypose_flow.mocap.skeleton.Y_UP_TO_Z_UP` and
back on reading. Lengths are metres times ``units_per_metre``.

:func:`read_bvh` reads any BVH hierarchy and channel order into a :class:`BvhMotion`;
:meth:`BvhMotion.to_trial` turns a file of the form written here (all children of a joint at one
offset) back into a :class:`Trial`.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .amc import Trial
from .asf import MocapFormatError
from .rotations import euler_to_matrix, matrix_to_euler, matrix_to_rotvec, rotvec_to_matrix
from .skeleton import Y_UP_TO_Z_UP, Skeleton

__all__ = ["write_bvh", "read_bvh", "BvhMotion"]

_AXES = {"xrotation": "x", "yrotation": "y", "zrotation": "z",
         "xposition": "X", "yposition": "Y", "zposition": "Z"}


def _frame(up: str) -> np.ndarray:
    """Rotation from our z-up world to the file's frame."""
    if up == "y":
        return Y_UP_TO_Z_UP.T
    if up == "z":
        return np.eye(3)
    raise ValueError(f"BVH: up must be 'y' or 'z', got {up!r}")


def write_bvh(path: str | Path, skeleton: Skeleton, root_pos: np.ndarray, rotations: np.ndarray,
              fps: float, up: str = "y", units_per_metre: float = 1.0) -> None:
    """Write a motion as BVH.

    Parameters
    ----------
    path : str or Path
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
    """
    root_pos = np.asarray(root_pos, float)
    rotations = np.asarray(rotations, float)
    T, B = rotations.shape[:2]
    if B != skeleton.n_bones or root_pos.shape != (T, 3):
        raise ValueError(f"write_bvh: rotations {rotations.shape} / root_pos {root_pos.shape} do not "
                         f"match skeleton {skeleton.name!r} with {skeleton.n_bones} bones")
    if not fps > 0:
        raise ValueError(f"write_bvh: fps must be positive, got {fps}")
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
    Path(path).write_text("\n".join(lines) + "\n")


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
    """Parse a BVH file (any hierarchy and channel order).

    Raises
    ------
    MocapFormatError
        Malformed hierarchy, unknown channel names, or a frame with the wrong number of values; the
        message gives ``file:line``.
    """
    path = Path(path)
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError as e:
        raise MocapFormatError(f"{path}: cannot read BVH file ({e})") from e
    names, parents, offsets, channels = [], [], [], []
    end_sites: dict[int, np.ndarray] = {}
    stack: list[int] = []
    in_end = False
    i = 0
    n = len(lines)

    def fail(no, msg):
        raise MocapFormatError(f"{path}:{no}: {msg}")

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
    C = sum(len(c) for c in channels)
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
    return BvhMotion(tuple(names), np.asarray(parents, np.int64), np.asarray(offsets), end_sites,
                     tuple(channels), np.asarray(rows, float).reshape(T, C), ft, str(path))
