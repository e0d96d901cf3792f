"""The body of synthetic people: rounded cones and a spheroid head on a CMU-topology skeleton, with
textured, shaded clothing — deliberately *not* the refiner's standard body (``keypose_flow.body``).

Differences from the standard body ("no inverse crime"): more parts (a lateral hip girdle, a shoulder
girdle, a neck, hands), a spheroid head, other radii, a per-person girth factor and per-person clothes
(shirt, trousers, shoes, skin and hair colours, stripes / checks / noise patterns).

=============  ============================================  ================  ==========
part           end points (bone ends)                         radii (m)         clothing
=============  ============================================  ================  ==========
hips           lhipjoint -> rhipjoint (across)                0.100, 0.100      trousers
abdomen        hip centre -> lowerback                        0.118, 0.122      shirt
chest          lowerback -> thorax                            0.128, 0.118      shirt
shoulders      lclavicle -> rclavicle (across)                0.062, 0.062      shirt
neck           thorax -> upperneck                            0.050, 0.048      skin
head           2.3 upperneck - 1.3 head -> head (spheroid)   0.088             skin/hair
l/r_upper_arm  l/rclavicle -> l/rhumerus                      0.054, 0.044      shirt
l/r_lower_arm  l/rhumerus -> l/rradius                        0.042, 0.030      sleeve/skin
l/r_hand       l/rradius -> l/rhand                           0.031, 0.026      skin
l/r_thigh      l/rhipjoint -> l/rfemur                        0.086, 0.058      trousers
l/r_shin       l/rfemur -> l/rtibia                           0.056, 0.041      trousers
l/r_foot       l/rtibia -> 1.2 l/rfoot - 0.2 l/rtibia         0.045, 0.034      shoes
=============  ============================================  ================  ==========

Left and right wear the same garments (``lr_clothing="same"``, the default): one texture per garment
for both sides, so colour alone cannot tell the legs or the arms apart. ``lr_clothing="distinct"``
dresses the left limbs (upper and lower arm, thigh, shin, foot) in garments of their own colours, an
ablation of how much a colour cue would help.

Body proportions other than the subject's (:func:`scale_body_motion`): the stature, the legs and the
arms are scaled by factors of their own, applied to the bone vectors of a placed motion (exact for
forward kinematics: the rotations are unchanged); the root's track scales with stature × legs so that
the feet do not slide.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..mocap.skeleton import CMU_BONES, Skeleton
from ..render.zbuffer import ROUND_CONE, SPHEROID, Primitives
from . import textures

__all__ = ["SynthBody", "synth_body", "SYNTH_PARTS", "LR_CLOTHING", "LEFT_PARTS", "LEG_BONES", "ARM_BONES",
           "scale_body_motion"]

# name -> (start combination, end combination, (ra, rb), kind, garment)
SYNTH_PARTS: dict[str, tuple[dict, dict, tuple[float, float], int, str]] = {
    "hips": ({"lhipjoint": 1.0}, {"rhipjoint": 1.0}, (0.100, 0.100), ROUND_CONE, "trousers"),
    "abdomen": ({"lhipjoint": 0.5, "rhipjoint": 0.5}, {"lowerback": 1.0}, (0.118, 0.122), ROUND_CONE, "shirt"),
    "chest": ({"lowerback": 1.0}, {"thorax": 1.0}, (0.128, 0.118), ROUND_CONE, "shirt"),
    "shoulders": ({"lclavicle": 1.0}, {"rclavicle": 1.0}, (0.062, 0.062), ROUND_CONE, "shirt"),
    "neck": ({"thorax": 1.0}, {"upperneck": 1.0}, (0.050, 0.048), ROUND_CONE, "skin"),
    "head": ({"upperneck": 2.3, "head": -1.3}, {"head": 1.0}, (0.088, 0.088), SPHEROID, "head"),
    "l_upper_arm": ({"lclavicle": 1.0}, {"lhumerus": 1.0}, (0.054, 0.044), ROUND_CONE, "shirt"),
    "l_lower_arm": ({"lhumerus": 1.0}, {"lradius": 1.0}, (0.042, 0.030), ROUND_CONE, "sleeve"),
    "l_hand": ({"lradius": 1.0}, {"lhand": 1.0}, (0.031, 0.026), ROUND_CONE, "skin"),
    "r_upper_arm": ({"rclavicle": 1.0}, {"rhumerus": 1.0}, (0.054, 0.044), ROUND_CONE, "shirt"),
    "r_lower_arm": ({"rhumerus": 1.0}, {"rradius": 1.0}, (0.042, 0.030), ROUND_CONE, "sleeve"),
    "r_hand": ({"rradius": 1.0}, {"rhand": 1.0}, (0.031, 0.026), ROUND_CONE, "skin"),
    "l_thigh": ({"lhipjoint": 1.0}, {"lfemur": 1.0}, (0.086, 0.058), ROUND_CONE, "trousers"),
    "l_shin": ({"lfemur": 1.0}, {"ltibia": 1.0}, (0.056, 0.041), ROUND_CONE, "trousers"),
    "l_foot": ({"ltibia": 1.0}, {"lfoot": 1.2, "ltibia": -0.2}, (0.045, 0.034), ROUND_CONE, "shoes"),
    "r_thigh": ({"rhipjoint": 1.0}, {"rfemur": 1.0}, (0.086, 0.058), ROUND_CONE, "trousers"),
    "r_shin": ({"rfemur": 1.0}, {"rtibia": 1.0}, (0.056, 0.041), ROUND_CONE, "trousers"),
    "r_foot": ({"rtibia": 1.0}, {"rfoot": 1.2, "rtibia": -0.2}, (0.045, 0.034), ROUND_CONE, "shoes"),
}

#: left/right clothing options of :func:`synth_body`
LR_CLOTHING = ("same", "distinct")
#: parts dressed in their own garments when ``lr_clothing="distinct"``
LEFT_PARTS = ("l_upper_arm", "l_lower_arm", "l_thigh", "l_shin", "l_foot")
#: bones scaled by ``legs`` / ``arms`` in :func:`scale_body_motion` (CMU names)
LEG_BONES = ("lhipjoint", "lfemur", "ltibia", "lfoot", "ltoes", "rhipjoint", "rfemur", "rtibia", "rfoot",
             "rtoes")
ARM_BONES = ("lhumerus", "lradius", "lwrist", "lhand", "lfingers", "lthumb", "rhumerus", "rradius",
             "rwrist", "rhand", "rfingers", "rthumb")

_TEX = (32, 48)   # texture rows (along the limb), columns (around it)
_SKIN = np.array([[90, 130, 190], [70, 110, 170], [60, 90, 140], [40, 60, 100], [110, 150, 210]], float)
_HAIR = np.array([[20, 25, 30], [30, 50, 80], [40, 70, 120], [120, 160, 190], [60, 60, 60]], float)


@dataclass
class SynthBody:
    """A dressed synthetic person.

    Attributes
    ----------
    part_names : tuple of str, length P
    weights : ndarray of shape (P, 2, B)
        End points are ``weights @ joints``.
    radii : ndarray of shape (P, 2)
        Metres (already multiplied by the person's girth factor).
    kind : ndarray of shape (P,), int
    texture : ndarray of shape (P, th, tw, 3), uint8 BGR
    label_offset : int
        Labels written into label maps are ``label_offset + p + 1``.
    """

    part_names: tuple[str, ...]
    weights: np.ndarray
    radii: np.ndarray
    kind: np.ndarray
    texture: np.ndarray
    label_offset: int = 0

    @property
    def n_parts(self) -> int:
        return len(self.part_names)

    def segments(self, joints: np.ndarray) -> np.ndarray:
        """End points (..., P, 2, 3) from joints (..., B, 3), metres."""
        return np.einsum("peb,...bk->...pek", self.weights, np.asarray(joints, float))

    def foot_clearance(self, joints: np.ndarray) -> np.ndarray:
        """Lowest surface height over all parts per frame (T,), metres (z of the lowest point)."""
        seg = self.segments(joints)
        low = seg[..., 2] - self.radii
        return low.reshape(low.shape[0], -1).min(axis=1)

    def primitives(self, joints: np.ndarray, heading: float) -> Primitives:
        """Primitives of one pose.

        Parameters
        ----------
        joints : ndarray of shape (B, 3)
        heading : float
            Body heading (radians); the textures' angle 0 faces forward.
        """
        seg = self.segments(joints)
        a, b = seg[:, 0], seg[:, 1]
        axis = b - a
        axis = axis / np.maximum(np.linalg.norm(axis, axis=1, keepdims=True), 1e-9)
        fwd = np.array([np.cos(heading), np.sin(heading), 0.0])
        ref = np.where((np.abs(axis @ fwd) > 0.9)[:, None], np.array([0.0, 0.0, 1.0]), fwd)
        # guard the round-cone condition |ra - rb| < length
        L = np.linalg.norm(b - a, axis=1)
        ra = self.radii[:, 0]
        rb = np.where(np.abs(ra - self.radii[:, 1]) < 0.9 * L, self.radii[:, 1], ra)
        b = np.where((L < 1e-4)[:, None], a + 1e-4 * np.array([0, 0, 1.0]), b)
        P = self.n_parts
        return Primitives(a, b, ra, rb, self.kind.copy(),
                          self.label_offset + np.arange(1, P + 1), self.texture, ref)


def _garment(rng: np.random.Generator) -> tuple[np.ndarray, str]:
    hue = rng.uniform(0, 180)
    sat = rng.uniform(60, 230)
    val = rng.uniform(60, 230)
    import cv2
    bgr = cv2.cvtColor(np.uint8([[[hue, sat, val]]]), cv2.COLOR_HSV2BGR)[0, 0].astype(float)
    pattern = ["plain", "stripes", "checks", "noise"][int(rng.integers(0, 4))]
    return bgr, pattern


def synth_body(rng: np.random.Generator, girth: float | None = None, long_sleeves: bool | None = None,
               bone_names: tuple[str, ...] = CMU_BONES, label_offset: int = 0,
               lr_clothing: str = "same") -> SynthBody:
    """A synthetic person with random clothes and girth.

    Parameters
    ----------
    rng : numpy.random.Generator
    girth : float, optional
        Radius factor (default: uniform in [0.92, 1.12]).
    long_sleeves : bool, optional
        Default: random.
    bone_names : tuple of str
        Bone order of the joints (CMU topology).
    label_offset : int
        Added to labels (distinguish people in one render).
    lr_clothing : {"same", "distinct"}
        ``"same"``: one texture per garment on both sides; ``"distinct"``: the parts of
        :data:`LEFT_PARTS` wear garments of their own colours (drawn after every other choice, so the
        rest of the person is the one ``"same"`` gives).
    """
    if lr_clothing not in LR_CLOTHING:
        raise ValueError(f"synth_body: lr_clothing must be one of {LR_CLOTHING}, got {lr_clothing!r}")
    if girth is None:
        girth = float(rng.uniform(0.92, 1.12))
    if long_sleeves is None:
        long_sleeves = bool(rng.uniform() < 0.5)
    idx = {n: i for i, n in enumerate(bone_names)}
    P = len(SYNTH_PARTS)
    W = np.zeros((P, 2, len(bone_names)))
    radii = np.zeros((P, 2))
    kind = np.zeros(P, int)
    th, tw = _TEX
    shirt = _garment(rng)
    trousers = _garment(rng)
    trousers = (trousers[0] * 0.6, trousers[1] if trousers[1] != "stripes" else "plain")
    shoes = (np.array(rng.uniform(10, 90, 3)), "plain")
    skin = _SKIN[int(rng.integers(0, len(_SKIN)))]
    hair = _HAIR[int(rng.integers(0, len(_HAIR)))]
    tex_cache: dict[str, np.ndarray] = {}

    def tex(g: str) -> np.ndarray:
        if g in tex_cache:
            return tex_cache[g]
        if g == "shirt" or (g == "sleeve" and long_sleeves):
            t = textures.clothing(th, tw, shirt[0], shirt[1], rng)
        elif g == "trousers":
            t = textures.clothing(th, tw, trousers[0], trousers[1], rng)
        elif g == "shoes":
            t = textures.clothing(th, tw, shoes[0], "plain", rng)
        elif g == "head":
            t = textures.clothing(th, tw, skin, "plain", rng)
            rows = np.arange(th)[:, None] / th
            ang = (np.arange(tw)[None, :] / tw) * 2 * np.pi   # 0 = facing forward
            back = np.cos(ang) < -0.1
            hairmask = (rows > 0.72) | (back & (rows > 0.35))
            t[hairmask] = np.clip(hair * rng.uniform(0.8, 1.2), 0, 255).astype(np.uint8)
            # eyes and mouth: small dark marks on the front
            front = np.abs(np.sin(ang / 2 - np.pi / 2)) > 0.97
            t[(np.abs(rows - 0.58) < 0.03) & front & (np.abs(np.sin(ang)) > 0.12)] = (40, 40, 40)
        else:  # skin, or short sleeves
            t = textures.clothing(th, tw, skin, "plain", rng)
        tex_cache[g] = t
        return t

    texs = []
    for p, (name, (s, e, r, k, garment)) in enumerate(SYNTH_PARTS.items()):
        for end, comb in enumerate((s, e)):
            for bone, w in comb.items():
                W[p, end, idx[bone]] += w
        radii[p] = np.asarray(r) * girth
        kind[p] = k
        texs.append(tex(garment))
    if lr_clothing == "distinct":
        # the left limbs' own garments: other hues than the right ones' (drawn last)
        own = {"shirt": _garment(rng), "trousers": _garment(rng), "shoes": np.array(rng.uniform(10, 90, 3))}
        left_cache: dict[str, np.ndarray] = {}
        for p, name in enumerate(SYNTH_PARTS):
            g = SYNTH_PARTS[name][4]
            if name not in LEFT_PARTS or g in ("skin",) or (g == "sleeve" and not long_sleeves):
                continue
            key = "shirt" if g == "sleeve" else g
            if key not in left_cache:
                if key == "shoes":
                    left_cache[key] = textures.clothing(th, tw, own["shoes"], "plain", rng)
                else:
                    bgr, pat = own[key]
                    left_cache[key] = textures.clothing(th, tw, bgr * (0.6 if key == "trousers" else 1.0),
                                                        pat, rng)
            texs[p] = left_cache[key]
    return SynthBody(tuple(SYNTH_PARTS), W, radii, kind, np.stack(texs), label_offset)


def scale_body_motion(skeleton: Skeleton, joints: np.ndarray, stature: float = 1.0, legs: float = 1.0,
                      arms: float = 1.0) -> tuple[Skeleton, np.ndarray]:
    """Other body proportions for a placed motion: every bone vector scaled, the rotations kept.

    A bone's vector ``joints[b] - joints[parent[b]]`` is ``R_parent @ offset_b`` in forward kinematics,
    so scaling it by ``f_b`` is exactly the motion of a skeleton whose offsets are scaled by ``f_b``.
    ``f_b`` is ``stature`` times ``legs`` for :data:`LEG_BONES`, times ``arms`` for :data:`ARM_BONES`.
    The root's position is scaled by ``stature * legs`` (stride and hip height follow the legs), about
    the root's first ground point, so a walk keeps its start and its path's shape.

    Parameters
    ----------
    skeleton : Skeleton
        CMU topology; parents come before their children.
    joints : ndarray of shape (T, B, 3)
        Bone end positions, world metres.
    stature, legs, arms : float
        Positive factors (1: unchanged).

    Returns
    -------
    skeleton : Skeleton
        The same tree with scaled offsets (name suffixed ``"_scaled"``).
    joints : ndarray of shape (T, B, 3)
        The scaled motion (a copy; the input when every factor is 1).
    """
    for nm, v in (("stature", stature), ("legs", legs), ("arms", arms)):
        if not (np.isfinite(v) and v > 0):
            raise ValueError(f"scale_body_motion: {nm} must be a positive factor, got {v}")
    if stature == 1.0 and legs == 1.0 and arms == 1.0:
        return skeleton, joints
    J = np.asarray(joints, float)
    f = np.full(len(skeleton.bone_names), float(stature))
    for names, g in ((LEG_BONES, legs), (ARM_BONES, arms)):
        for n in names:
            if n in skeleton.bone_names:
                f[skeleton.index(n)] *= g
    out = np.empty_like(J)
    origin = np.array([J[0, 0, 0], J[0, 0, 1], 0.0])
    out[:, 0] = origin + (J[:, 0] - origin) * (stature * legs)
    par = np.asarray(skeleton.parents, int)
    for b in range(1, len(par)):
        out[:, b] = out[:, par[b]] + f[b] * (J[:, b] - J[:, par[b]])
    sk = Skeleton(skeleton.bone_names, skeleton.parents, skeleton.offsets * f[:, None], skeleton.axis_frame,
                  skeleton.dofs, skeleton.limits, skeleton.name + "_scaled")
    return sk, out
