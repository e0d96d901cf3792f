"""The refinement objective of one window (Eq. 7, 9-10 and 16).

    L(x) = w_p * 0.5 * sum_i (α_i - α_i^0)^2 / σ_i            (Eq. 7: prior, α in units of sqrt(σ))
           - (1 / N) * sum_t G_t(pose_t(x))                   (Eq. 9-10: pixel log-likelihood gain)
           + λ * sum_t φ_t(x)^2                               (Eq. 16: facing vs moving, walking)
           + w_s * 0.5 * n * sum_j ((g_j - g_j^0) / s_j)^2     (root states near the detections)
           + F(joints(x))                                     (feet on the ground, optional)

``F`` is a foot term of :mod:`keypose_flow.feet` (``FootContactTerm`` for walking: planted points at
their clearance above z = 0 and not sliding, labels from the initialisation; ``PlantedFeetTerm`` for
golf: the foot points the motion model's own swing keeps planted do not drift, see
:func:`keypose_flow.feet.golf_foot_term`), a Gaussian negative log-likelihood in nats like the other terms.

``G_t`` is the log-likelihood of frame t's pixels given the rendered body minus that of the
all-background explanation (a constant), see :mod:`.likelihood`. ``N`` is the mean number of body
pixels per frame at the initialisation: neighbouring pixels are far from independent, and dividing
by ``N`` makes the likelihood a per-frame quantity (a perfect fit gains a few nats per frame) whose
balance with the prior and with λ does not depend on how large the person appears.

The last term is our addition: the root states ``g`` (walking end positions and headings, golf
rotation and shift) are treated as what the detections measured, with standard deviations ``s``
(default 0.1 m, 0.35 rad), counted once per frame of the window (``n``) so that it scales like the
likelihood. Without it a single camera lets a body that is smaller than the person slide towards
the camera and turn (depth-scale ambiguity), which fits the silhouettes and ruins the 3-D error; see
docs/refine.md for the measurements. ``state_weight = 0`` gives the paper's objective.

One evaluation decodes the reduced parameters, runs the motion model and forward kinematics for the window's frames at once, projects
every part with every frame's camera at once, and renders each frame's part labels only inside the
bounding box the body covers, on the likelihood's kept-pixel grid (``stride``).
"""
from __future__ import annotations

import numpy as np

from ..render.parts import capsule_outlines, project_parts_many, render_labels_many
from .cameras import stack_projections
from .likelihood import PixelLikelihood
from .poses import body_joints

__all__ = ["Objective", "model_joints"]


def model_joints(model, phase: np.ndarray, alpha: np.ndarray, root_xy: np.ndarray,
                 heading: np.ndarray, body_scale: float = 1.0) -> np.ndarray:
    """World joints (n, B, 3) of the motion model (``MotionModel.joints``) at ``body_scale`` times the
    standard body's size (:func:`keypose_flow.refine.poses.body_joints`)."""
    return body_joints(model, phase, alpha, root_xy, heading, body_scale)


class Objective:
    """Callable objective ``f(x) -> float`` of one refinement window.

    Parameters
    ----------
    model : MotionModel
        ``joints(mu, alpha, root_xy, heading)``, ``eigenvalues``.
    body : BodyModel
        ``segments(joints)``, ``radii``.
    parametrisation : WalkingParametrisation or GolfParametrisation
        Over the window's n frames.
    cameras : list of Camera, length n
        Full-resolution cameras of the window's frames.
    likelihood : PixelLikelihood
        Over the same n frames (its ``stride`` sets the rendering resolution).
    alpha_prior : ndarray of shape (m,), optional
        α of the initialisation (Eq. 7 centre); default the parametrisation's initial α.
    lam : float
        λ of Eq. 16 (per frame, per rad^2); ignored for golf.
    prior_weight : float
        Multiplies the Eq. 7 term.
    n_arc : int
        Outline points per part end (accuracy of the rendered caps).
    state_weight : float
        ``w_s`` of the root-state term (0: off).
    state_sigma : dict, optional
        Keyword arguments of the parametrisation's ``state_sigma`` (``position``, ``heading``).
    feet : callable, optional
        ``feet(joints (n, B, 3)) -> float``, the foot-contact term (``None``: off); a term with a true
        ``uses_phase`` attribute is called ``feet(joints, phase (n,))`` (labels that follow the phase).
    """

    def __init__(self, model, body, parametrisation, cameras, likelihood: PixelLikelihood,
                 alpha_prior: np.ndarray | None = None, lam: float = 0.0, prior_weight: float = 1.0,
                 n_arc: int = 5, state_weight: float = 1.0, state_sigma: dict | None = None,
                 feet=None):
        n = parametrisation.n
        if len(cameras) != n or likelihood.n_frames != n:
            raise ValueError(f"Objective: the window has {n} frames but {len(cameras)} cameras and "
                             f"{likelihood.n_frames} likelihood frames; build all three over the same "
                             "frames")
        self.model = model
        self.body = body
        self.param = parametrisation
        self.likelihood = likelihood
        self.lam = float(lam)
        self.prior_weight = float(prior_weight)
        self.n_arc = int(n_arc)
        self.state_weight = float(state_weight)
        self.feet = feet
        self.x_init = np.array(parametrisation.x0, float)
        self._inv_sigma = 1.0 / parametrisation.state_sigma(**(state_sigma or {}))
        self.eigenvalues = np.maximum(np.asarray(model.eigenvalues, float), 1e-12)
        self.alpha_prior = (parametrisation.alpha_of(parametrisation.x0) if alpha_prior is None
                            else np.asarray(alpha_prior, float))
        s = likelihood.stride
        KR, Kt, _ = stack_projections(cameras)
        S = np.diag([1.0 / s, 1.0 / s, 1.0])     # full pixels -> kept-pixel grid
        self.KR = S @ KR
        self.Kt = Kt @ S.T
        self.focal = np.array([0.5 * (c.K[0, 0] + c.K[1, 1]) for c in cameras]) / s
        self.radii = np.asarray(body.radii, float)
        W = np.asarray(body.weights, float)
        self._W = W.reshape(-1, W.shape[-1])     # (P * 2, B)
        self.n_evals = 0
        areas = [lab.astype(bool).sum() * likelihood.weight for lab, _ in self.label_maps(parametrisation.x0)]
        #: mean body pixels per frame at the initialisation (full-resolution pixels)
        self.body_pixels = float(max(np.mean(areas), 1.0))

    # -- pieces -------------------------------------------------------------------------------
    def motion(self, x: np.ndarray):
        """Decoded per-frame motion (:class:`~.parametrisation.WindowMotion`)."""
        return self.param.decode(x)

    def joints(self, x: np.ndarray) -> np.ndarray:
        """World joints (n, B, 3) of a parameter vector."""
        mo = self.param.decode(x)
        return model_joints(self.model, mo.phase, mo.alpha, mo.root_xy, mo.heading, mo.body_scale)

    def segments(self, joints: np.ndarray) -> np.ndarray:
        """Part end points (n, P, 2, 3)."""
        P = self.radii.shape[0]
        return np.einsum("kb,tbi->tki", self._W, joints).reshape(len(joints), P, 2, 3)

    def label_maps(self, x: np.ndarray):
        """Yield each frame's (labels, offset) on the kept-pixel grid (see :func:`render_labels_many`)."""
        seg = self.segments(self.joints(x))
        radii = self.radii * getattr(self.param, "body_scale", 1.0)
        uv, r, depth = project_parts_many(seg, radii, self.KR, self.Kt, self.focal)
        yield from render_labels_many(capsule_outlines(uv, r, self.n_arc), depth,
                                      self.likelihood.shape)

    def prior_terms(self, x: np.ndarray, motion) -> dict[str, float]:
        """The terms that need no image: ``prior`` (Eq. 7), ``heading`` (λΣφ²), ``state``."""
        d = self.param.alpha_of(x) - self.alpha_prior
        prior = self.prior_weight * 0.5 * float((d * d / self.eigenvalues).sum())
        heading = (self.lam * float((motion.facing_error ** 2).sum())
                   if self.param.kind == "walking" else 0.0)
        z = (x - self.x_init) * self._inv_sigma
        state = self.state_weight * 0.5 * self.param.n * float((z * z).sum())
        return {"prior": prior, "heading": heading, "state": state}

    def terms(self, x: np.ndarray) -> dict[str, float]:
        """The terms of L at ``x``: ``prior``, ``likelihood`` (−Σ G_t / N), ``heading`` (λΣφ²), ``state``,
        ``feet`` (0 without a foot term)."""
        x = np.asarray(x, float)
        mo = self.param.decode(x)
        joints = model_joints(self.model, mo.phase, mo.alpha, mo.root_xy, mo.heading, mo.body_scale)
        seg = self.segments(joints)
        uv, r, depth = project_parts_many(seg, self.radii * mo.body_scale, self.KR, self.Kt, self.focal)
        outlines = capsule_outlines(uv, r, self.n_arc)
        gain = 0.0
        L = self.likelihood
        for t, (lab, off) in enumerate(render_labels_many(outlines, depth, L.shape)):
            if lab.size:
                gain += L.gain(t, lab, off)
        out = self.prior_terms(x, mo)
        out["likelihood"] = -gain / self.body_pixels
        if self.feet is None:
            out["feet"] = 0.0
        elif getattr(self.feet, "uses_phase", False):
            out["feet"] = float(self.feet(joints, mo.phase))
        else:
            out["feet"] = float(self.feet(joints))
        return out

    def __call__(self, x: np.ndarray) -> float:
        self.n_evals += 1
        t = self.terms(x)
        return t["prior"] + t["likelihood"] + t["heading"] + t["state"] + t.get("feet", 0.0)
