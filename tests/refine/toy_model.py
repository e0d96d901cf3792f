"""A toy walking 'motion model' with the MotionModel interface the refiner uses (``joints``,
``eigenvalues``, ``periodic``, ``key_phases``), so the objective can be tested without fitted models:
a stick figure on the CMU bone topology whose legs and arms swing with the phase."""
from __future__ import annotations

import numpy as np

from keypose_flow.mocap.skeleton import CMU_BONES


class ToyWalker:
    periodic = True
    n_components = 3
    eigenvalues = np.array([1.0, 0.5, 0.25])
    key_phases = np.array([0.0, 0.5])
    key_names = ("left_strike", "right_strike")

    def joints(self, mu, alpha, root_xy, heading):
        mu = np.asarray(mu, float)
        n = len(mu)
        alpha = np.broadcast_to(np.asarray(alpha, float), (n, 3))
        w = 2 * np.pi * mu
        s = (0.35 + 0.08 * alpha[:, 0]) * np.sin(w)          # leg swing
        a = (0.30 + 0.10 * alpha[:, 1]) * np.sin(w)          # arm swing (opposite)
        lean = 0.05 * alpha[:, 2]
        J = np.zeros((n, len(CMU_BONES), 3))                 # body frame: x forward, y left, z up
        idx = {b: i for i, b in enumerate(CMU_BONES)}

        def put(name, p):
            J[:, idx[name]] = p

        def limb(start, length, ang):
            return start + length * np.stack([np.sin(ang), np.zeros(n), -np.cos(ang)], -1)

        base = np.zeros((n, 3))
        put("root", base + [0, 0, 0.98])
        for side, sg in (("l", 1.0), ("r", -1.0)):
            sw = sg * s
            hip = base + [0, 0.1 * sg, 0.93]
            knee_bend = 0.35 * np.maximum(0.0, np.sin(w * sg + 1.0))
            knee = limb(hip, 0.44, sw)
            ankle = limb(knee, 0.42, sw - knee_bend)
            put(f"{side}hipjoint", hip)
            put(f"{side}femur", knee)
            put(f"{side}tibia", ankle)
            put(f"{side}foot", ankle + [0.13, 0, -0.05])
            put(f"{side}toes", ankle + [0.18, 0, -0.05])
            sh = base + [0, 0.19 * sg, 1.45]
            sh[:, 0] += lean
            el = limb(sh, 0.29, -sg * a)
            wr = limb(el, 0.26, -sg * a + 0.2)
            put(f"{side}clavicle", sh)
            put(f"{side}humerus", el)
            put(f"{side}radius", wr)
            for b in ("wrist", "hand", "fingers", "thumb"):
                put(f"{side}{b}", limb(wr, 0.06, -sg * a + 0.2))
        for b, z in (("lowerback", 1.12), ("upperback", 1.28), ("thorax", 1.40), ("lowerneck", 1.50),
                     ("upperneck", 1.56), ("head", 1.74)):
            put(b, np.stack([lean * (z - 0.98) / 0.5, np.zeros(n), np.full(n, z)], -1))
        c, sn = np.cos(heading), np.sin(heading)
        R = np.stack([np.stack([c, -sn, 0 * c], -1), np.stack([sn, c, 0 * c], -1),
                      np.stack([0 * c, 0 * c, 1 + 0 * c], -1)], -2)   # (n, 3, 3)
        out = np.einsum("nij,nbj->nbi", R, J)
        out[..., :2] += np.asarray(root_xy, float)[:, None, :]
        return out
