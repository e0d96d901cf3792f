"""The articulated skeleton shared by the ASF/AMC and BVH readers, kinematics and the motion model.

A :class:`Skeleton` is a tree of bones in the world frame of this project (metres, z up). Bone ``b``
starts at the end of its parent and ends at ``joints[b]``; ``offsets[b]`` is that start -> end vector in
the rest pose. The root (index 0) has a zero offset: its "end" is the root position (CMU: sacroiliac).

The local rotation of a bone is a world-frame rotation ``L_b`` (stored as a rotation vector) about the
bone's start, so that with ``W_root = L_root`` and ``W_b = W_parent(b) @ L_b`` the rotated skeleton is
``joints[b] = joints[parent(b)] + W_b @ offsets[b]`` (see :func:`keypose_flow.mocap.kinematics.forward_kinematics`).

For AMC decoding each bone also keeps its ASF degrees of freedom and ``axis_frame`` ``F_b = A @ C_b``,
the ASF ``axis`` rotation ``C_b = Rz·Ry·Rx`` (x applied first, for the usual ``XYZ`` order) mapped into
our frame by the fixed y-up -> z-up rotation ``A`` (:data:`Y_UP_TO_Z_UP`); then
``L_b = F_b @ M_b(dof angles) @ F_bᵀ``.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Skeleton", "CMU_BONES", "Y_UP_TO_Z_UP", "CMU_LENGTH_TO_M"]

#: The 31 bones of the CMU topology, in ASF id order (index 0 is the root).
CMU_BONES: tuple[str, ...] = (
    "root", "lhipjoint", "lfemur", "ltibia", "lfoot", "ltoes",
    "rhipjoint", "rfemur", "rtibia", "rfoot", "rtoes",
    "lowerback", "upperback", "thorax", "lowerneck", "upperneck", "head",
    "lclavicle", "lhumerus", "lradius", "lwrist", "lhand", "lfingers", "lthumb",
    "rclavicle", "rhumerus", "rradius", "rwrist", "rhand", "rfingers", "rthumb")

#: CMU (x, y, z) with y up -> ours (x, -z, y) with z up. A CMU subject in the rest pose faces CMU +z,
#: i.e. our -y; its left is +x in both.
Y_UP_TO_Z_UP = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

#: ASF/AMC "length 0.45" units -> metres: value / 0.45 * 0.0254.
CMU_LENGTH_TO_M = 0.0254 / 0.45


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A bone tree in world metres, z up.

    Attributes
    ----------
    bone_names : tuple of str, length B
        Index 0 is ``"root"``.
    parents : ndarray of shape (B,), int
        Parent index of each bone, -1 for the root; parents come before their children.
    offsets : ndarray of shape (B, 3)
        Rest-pose vector from a bone's start (its parent's end) to its end, metres, z up.
    axis_frame : ndarray of shape (B, 3, 3)
        ``A @ C_b``: the ASF axis frame of each bone in our world frame (identity if unknown).
    dofs : tuple of tuple of str, length B
        ASF degrees of freedom per bone, e.g. ``("rx", "ry", "rz")``; the root's are
        ``("tx", "ty", "tz", "rx", "ry", "rz")`` in the file's order.
    limits : ndarray of shape (B, 3, 2)
        ASF rotation limits in degrees per dof (NaN where absent), for reference.
    name : str
        Subject or skeleton name.
    """

    bone_names: tuple[str, ...]
    parents: np.ndarray
    offsets: np.ndarray
    axis_frame: np.ndarray | None = None
    dofs: tuple[tuple[str, ...], ...] | None = None
    limits: np.ndarray | None = None
    name: str = ""
    _index: dict = field(default=None, repr=False, compare=False)

    def __post_init__(self):
        B = len(self.bone_names)
        parents = np.asarray(self.parents, dtype=np.int64)
        offsets = np.asarray(self.offsets, dtype=float)
        if parents.shape != (B,) or offsets.shape != (B, 3):
            raise ValueError(f"Skeleton {self.name!r}: parents {parents.shape} and offsets "
                             f"{offsets.shape} must be ({B},) and ({B}, 3) for {B} bones")
        if B == 0 or parents[0] != -1 or np.any(parents[1:] >= np.arange(1, B)) or np.any(parents[1:] < 0):
            raise ValueError(f"Skeleton {self.name!r}: bone 0 must be the root (parent -1) and every "
                             "other bone's parent must come before it")
        axis = (np.broadcast_to(np.eye(3), (B, 3, 3)).copy() if self.axis_frame is None
                else np.asarray(self.axis_frame, float))
        dofs = self.dofs if self.dofs is not None else (("tx", "ty", "tz", "rx", "ry", "rz"),) + \
            (("rx", "ry", "rz"),) * (B - 1)
        limits = (np.full((B, 3, 2), np.nan) if self.limits is None else np.asarray(self.limits, float))
        object.__setattr__(self, "bone_names", tuple(self.bone_names))
        object.__setattr__(self, "parents", parents)
        object.__setattr__(self, "offsets", offsets)
        object.__setattr__(self, "axis_frame", axis)
        object.__setattr__(self, "dofs", tuple(tuple(d) for d in dofs))
        object.__setattr__(self, "limits", limits)
        object.__setattr__(self, "_index", {n: i for i, n in enumerate(self.bone_names)})

    @property
    def n_bones(self) -> int:
        """Number of bones B."""
        return len(self.bone_names)

    def index(self, name: str) -> int:
        """Index of a bone by name (raises ``KeyError`` naming the known bones)."""
        try:
            return self._index[name]
        except KeyError:
            raise KeyError(f"Skeleton {self.name!r} has no bone {name!r}; bones: "
                           f"{', '.join(self.bone_names)}") from None

    def rest_joints(self) -> np.ndarray:
        """Rest-pose joint positions (B, 3), metres, root at the origin."""
        out = np.zeros((self.n_bones, 3))
        for b in range(1, self.n_bones):
            out[b] = out[self.parents[b]] + self.offsets[b]
        return out

    def height(self) -> float:
        """Stature in the rest pose (metres): top of the head bone minus the lowest foot/toe point."""
        j = self.rest_joints()
        return float(j[:, 2].max() - j[:, 2].min())

    def scaled(self, factor: float) -> "Skeleton":
        """A copy with every offset multiplied by ``factor``."""
        return Skeleton(self.bone_names, self.parents, self.offsets * float(factor), self.axis_frame,
                        self.dofs, self.limits, self.name)

    def to_artefact(self) -> dict:
        """A plain dict of arrays and strings (HDF5-friendly)."""
        return {"bone_names": np.array(self.bone_names, dtype=str), "parents": self.parents.copy(),
                "offsets": self.offsets.copy(), "axis_frame": self.axis_frame.copy(),
                "dofs": np.array([" ".join(d) for d in self.dofs], dtype=str),
                "limits": self.limits.copy(), "name": self.name}

    @classmethod
    def from_artefact(cls, d: dict) -> "Skeleton":
        """Inverse of :meth:`to_artefact`."""
        names = tuple(str(n) for n in np.asarray(d["bone_names"]).tolist())
        dofs = tuple(tuple(str(s).split()) for s in np.asarray(d["dofs"]).tolist()) if "dofs" in d else None
        return cls(names, np.asarray(d["parents"]), np.asarray(d["offsets"], float),
                   np.asarray(d["axis_frame"], float) if "axis_frame" in d else None, dofs,
                   np.asarray(d["limits"], float) if "limits" in d else None, str(d.get("name", "")))
