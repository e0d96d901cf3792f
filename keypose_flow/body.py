"""The standard body model: tapered cylinders attached to a CMU-topology skeleton.

The paper's body is a set of cylinders on the skeleton. Here every part is a tapered cylinder whose two
end points are fixed linear combinations of joint positions (``joints[:, b]``, the end of CMU bone b),
and whose end radii are **standard** values in metres — the same for every subject, never fitted. The
lengths therefore follow whatever skeleton drives the joints; the girths follow ``scale``.

Parts (``p``; rendered label ``p + 1``, 0 = background, see :mod:`keypose_flow.render.parts`):

=============  ===========================================================  ==============
part           end points (bone ends)                                        radii (m)
=============  ===========================================================  ==============
pelvis         hip centre (mean of l/rhipjoint) → lowerback                  0.130, 0.125
torso          lowerback → 60 % of the way from upperback to thorax          0.125, 0.140
head           70/30 upperneck/lowerneck → 40/60 upperneck/head              0.080, 0.080
l/r_upper_arm  75/25 shoulder (l/rclavicle)/thorax → elbow (l/rhumerus)       0.048, 0.040
l/r_lower_arm  elbow → wrist (l/rradius)                                      0.038, 0.030
l/r_thigh      hip (l/rhipjoint) → knee (l/rfemur)                            0.075, 0.052
l/r_shin       knee → ankle (l/rtibia)                                        0.050, 0.038
l/r_foot       ankle → 30 % beyond the ball (1.3 l/rfoot − 0.3 l/rtibia)      0.040, 0.030
l/r_hand       wrist → end of l/rhand (optional, ``hands=True``)              0.032, 0.028
=============  ===========================================================  ==============

The cylinders' round caps (the renderer draws the convex hull of the two end discs) extend each part
by its radius beyond its end points: the torso cap reaches the neck, the head cap the top of the head.
The upper arms start a quarter of the way from the shoulder joint to the neck base so that they
join the torso even in the T-pose. The toe tips (noisy in CMU) are not used.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .mocap.skeleton import CMU_BONES

__all__ = ["BodyModel", "standard_body", "PART_NAMES", "STANDARD_RADII"]

# part -> (start combination, end combination, (r_start, r_end)); a combination is {bone: weight}
_PARTS: dict[str, tuple[dict[str, float], dict[str, float], tuple[float, float]]] = {
    "pelvis": ({"lhipjoint": 0.5, "rhipjoint": 0.5}, {"lowerback": 1.0}, (0.130, 0.125)),
    "torso": ({"lowerback": 1.0}, {"upperback": 0.4, "thorax": 0.6}, (0.125, 0.140)),
    "head": ({"upperneck": 0.7, "lowerneck": 0.3}, {"upperneck": 0.4, "head": 0.6}, (0.080, 0.080)),
    "l_upper_arm": ({"lclavicle": 0.75, "thorax": 0.25}, {"lhumerus": 1.0}, (0.048, 0.040)),
    "l_lower_arm": ({"lhumerus": 1.0}, {"lradius": 1.0}, (0.038, 0.030)),
    "r_upper_arm": ({"rclavicle": 0.75, "thorax": 0.25}, {"rhumerus": 1.0}, (0.048, 0.040)),
    "r_lower_arm": ({"rhumerus": 1.0}, {"rradius": 1.0}, (0.038, 0.030)),
    "l_thigh": ({"lhipjoint": 1.0}, {"lfemur": 1.0}, (0.075, 0.052)),
    "l_shin": ({"lfemur": 1.0}, {"ltibia": 1.0}, (0.050, 0.038)),
    "r_thigh": ({"rhipjoint": 1.0}, {"rfemur": 1.0}, (0.075, 0.052)),
    "r_shin": ({"rfemur": 1.0}, {"rtibia": 1.0}, (0.050, 0.038)),
    "l_foot": ({"ltibia": 1.0}, {"lfoot": 1.3, "ltibia": -0.3}, (0.040, 0.030)),
    "r_foot": ({"rtibia": 1.0}, {"rfoot": 1.3, "rtibia": -0.3}, (0.040, 0.030)),
}
_HANDS = {
    "l_hand": ({"lradius": 1.0}, {"lhand": 1.0}, (0.032, 0.028)),
    "r_hand": ({"rradius": 1.0}, {"rhand": 1.0}, (0.032, 0.028)),
}

#: part names of ``standard_body()`` (without hands), in label order
PART_NAMES: tuple[str, ...] = tuple(_PARTS)
#: standard radii (P, 2) metres at scale 1, for :data:`PART_NAMES`
STANDARD_RADII = np.array([v[2] for v in _PARTS.values()])


@dataclass(frozen=True, eq=False)
class BodyModel:
    """Tapered cylinders whose end points are linear in the joint positions.

    Attributes
    ----------
    part_names : tuple of str, length P
    radii : ndarray of shape (P, 2)
        Radius at the start and at the end of each part, metres.
    weights : ndarray of shape (P, 2, B)
        ``segments[..., p, e] = weights[p, e] @ joints`` (each row sums to 1).
    bone_names : tuple of str, length B
        The bone order ``weights`` expects (CMU topology).
    """

    part_names: tuple[str, ...]
    radii: np.ndarray
    weights: np.ndarray
    bone_names: tuple[str, ...] = CMU_BONES

    @property
    def n_parts(self) -> int:
        """Number of parts P."""
        return len(self.part_names)

    def segments(self, joints: np.ndarray) -> np.ndarray:
        """End points of every part.

        Parameters
        ----------
        joints : ndarray of shape (T, B, 3) or (B, 3)
            Bone end positions, metres (CMU topology, :attr:`bone_names` order).

        Returns
        -------
        ndarray of shape (T, P, 2, 3) (or (P, 2, 3) for a single pose)
            Start and end point of each part, metres.
        """
        joints = np.asarray(joints, float)
        B = self.weights.shape[-1]
        if joints.shape[-2:] != (B, 3):
            raise ValueError(f"BodyModel.segments: joints must be (..., {B}, 3) in CMU bone order, "
                             f"got {joints.shape}")
        return np.einsum("peb,...bk->...pek", self.weights, joints)

    def label(self, name: str) -> int:
        """Label value of a part in rendered maps (``index + 1``)."""
        return self.part_names.index(name) + 1


def standard_body(scale: float = 1.0, hands: bool = False,
                  bone_names: tuple[str, ...] = CMU_BONES) -> BodyModel:
    """The standard body model.

    Parameters
    ----------
    scale : float
        Multiplies every radius (use the same factor as a skeleton scaled by
        :meth:`keypose_flow.mocap.skeleton.Skeleton.scaled`); the part lengths come from the joints.
    hands : bool
        Add the two hands as parts P-2, P-1.
    bone_names : tuple of str
        Bone order of the joints the model will receive (default: CMU order).

    Returns
    -------
    BodyModel
    """
    if not scale > 0:
        raise ValueError(f"standard_body: scale must be positive, got {scale}")
    parts = dict(_PARTS)
    if hands:
        parts.update(_HANDS)
    idx = {n: i for i, n in enumerate(bone_names)}
    W = np.zeros((len(parts), 2, len(bone_names)))
    for p, (a, b, _) in enumerate(parts.values()):
        for e, comb in enumerate((a, b)):
            for bone, w in comb.items():
                if bone not in idx:
                    raise ValueError(f"standard_body: bone {bone!r} missing from bone_names; the body "
                                     "needs the CMU topology")
                W[p, e, idx[bone]] += w
    radii = np.array([v[2] for v in parts.values()]) * float(scale)
    return BodyModel(tuple(parts), radii, W, tuple(bone_names))
