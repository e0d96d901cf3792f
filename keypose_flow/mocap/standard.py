"""The standard skeleton that motion models are posed on.

Definition: the CMU 31-bone topology whose rest offsets are the mean of the ASF offsets of the four
*training* subjects (07, 16, 35 walking; 64 golf), made left/right symmetric (a left bone's offset is
the mean of itself and its mirrored right bone, x -> -x, and the right bone is its mirror image). Its
stature is :data:`STANDARD_HEIGHT` ≈ 1.57 m — the size of the CMU subjects the models learn from and are
evaluated against (1.51–1.61 m in CMU units), so that marker errors measure pose, not size. Scale it
with :meth:`Skeleton.scaled` (and :func:`keypose_flow.body.standard_body` with the same factor) for a
taller or smaller person.

The table :data:`STANDARD_OFFSETS` is what :func:`derive_standard_offsets` computes from the ASF files,
rounded to 0.1 mm; ``tests/mocap`` checks the two agree, so the skeleton is available without the CMU
files.
"""
from __future__ import annotations

from pathlib import Path
from typing import Iterable

import numpy as np

from .asf import read_asf
from .skeleton import CMU_BONES, Skeleton

__all__ = ["standard_skeleton", "derive_standard_offsets", "STANDARD_OFFSETS", "STANDARD_HEIGHT",
           "TRAINING_SKELETONS", "mirror_index"]

#: ASF files (relative to the CMU folder) whose mean defines the standard skeleton
TRAINING_SKELETONS = ("walking/07.asf", "walking/16.asf", "walking/35.asf", "golf/64.asf")


def mirror_index(bone_names: tuple[str, ...] = CMU_BONES) -> np.ndarray:
    """Index of each bone's left/right counterpart (itself for the spine, neck and head)."""
    idx = {n: i for i, n in enumerate(bone_names)}
    out = np.arange(len(bone_names))
    for i, n in enumerate(bone_names):
        if n[0] in "lr" and n != "root" and n != "lowerback" and n != "lowerneck":
            other = ("r" if n[0] == "l" else "l") + n[1:]
            if other in idx:
                out[i] = idx[other]
    return out


def derive_standard_offsets(cmu_dir: str | Path, skeletons: Iterable[str] = TRAINING_SKELETONS
                            ) -> np.ndarray:
    """Mean, left/right-symmetric rest offsets (B, 3), metres, from the training subjects' ASF files."""
    cmu_dir = Path(cmu_dir)
    offs = []
    for rel in skeletons:
        s = read_asf(cmu_dir / rel)
        if s.bone_names != CMU_BONES:
            raise ValueError(f"derive_standard_offsets: {cmu_dir / rel} is not in the CMU topology")
        offs.append(s.offsets)
    mean = np.mean(offs, axis=0)
    mir = mirror_index()
    flip = np.array([-1.0, 1.0, 1.0])
    sym = 0.5 * (mean + mean[mir] * flip)
    return sym


#: rest offsets (B, 3) of the standard skeleton, metres, z up (= derive_standard_offsets, 0.1 mm)
STANDARD_OFFSETS = np.array([
    [0.0000, 0.0000, 0.0000],
    [0.0893, -0.0403, -0.1018],
    [0.1405, 0.0000, -0.3860],
    [0.1482, 0.0000, -0.4072],
    [0.0113, -0.1194, -0.0310],
    [0.0000, -0.0621, 0.0000],
    [-0.0893, -0.0403, -0.1018],
    [-0.1405, 0.0000, -0.3860],
    [-0.1482, 0.0000, -0.4072],
    [-0.0113, -0.1194, -0.0310],
    [0.0000, -0.0621, 0.0000],
    [0.0000, 0.0085, 0.1180],
    [0.0000, 0.0036, 0.1177],
    [0.0000, -0.0004, 0.1187],
    [0.0000, -0.0147, 0.0921],
    [0.0000, 0.0152, 0.0938],
    [0.0000, 0.0069, 0.0956],
    [0.1836, 0.0214, 0.0578],
    [0.2900, 0.0000, 0.0000],
    [0.1987, 0.0000, 0.0000],
    [0.0993, 0.0000, 0.0000],
    [0.0373, 0.0000, 0.0000],
    [0.0301, 0.0000, 0.0000],
    [0.0306, -0.0306, 0.0000],
    [-0.1836, 0.0214, 0.0578],
    [-0.2900, 0.0000, 0.0000],
    [-0.1987, 0.0000, 0.0000],
    [-0.0993, 0.0000, 0.0000],
    [-0.0373, 0.0000, 0.0000],
    [-0.0301, 0.0000, 0.0000],
    [-0.0306, -0.0306, 0.0000],
])

#: parents of the CMU topology
_CMU_PARENTS = np.array([-1, 0, 1, 2, 3, 4, 0, 6, 7, 8, 9, 0, 11, 12, 13, 14, 15, 13, 17, 18, 19, 20,
                         21, 20, 13, 24, 25, 26, 27, 28, 27])


def standard_skeleton(scale: float = 1.0) -> Skeleton:
    """The standard skeleton (CMU topology, mean training proportions), optionally scaled.

    Parameters
    ----------
    scale : float
        Multiplies every offset (1.0: stature :data:`STANDARD_HEIGHT`).

    Returns
    -------
    Skeleton
        Named ``"standard"``; local rotations of any CMU trial can drive it.
    """
    return Skeleton(CMU_BONES, _CMU_PARENTS, STANDARD_OFFSETS * float(scale), name="standard")


STANDARD_HEIGHT = float(standard_skeleton().height())
