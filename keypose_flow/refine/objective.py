"""The refinement objective of one window (Eq. 7, 9-10 and 16).

    L(x) = w_p * 0.5 * sum_i (α_i - α_i^0)^2 / σ_i            (Eq. 7: prior, α in units of sqrt(σ))
           - (1 / N) * sum_t G_t(pose_t(x))                   (Eq. 9-10: pixel log-likelihood gain)
           + λ * sum_t φ_t(x)^2                               (Eq. 16: facing vs moving, walking)
           + w_s * 0.5 * n * sum_j ((g_j - g_j^0) / s_j)^2     (root states near the detections)
           + F(joints(x))                                     (feet on the ground, optional)
           + w_e * sum_t c_t(pose_t(x))                       (edge term, optional)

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

``c_t`` is the edge term of :mod:`.edges` (mean truncated oriented chamfer distance of frame t's
visible contours — silhouette and internal occluding contours — to the image's edges, in [0, 1]),
weighted by ``w_e`` (``edge_weight``; 0: off).

**Image frames.** With ``image_every`` k > 1 the two image terms are rendered and scored on the frames
:func:`image_frames` picks (every k-th frame of the window and its last one) and their sums are scaled
by n / (frames picked), so that they keep their weight against the other terms; the motion model, the
prior, heading, state and foot terms stay on every frame. The motion model ties neighbouring frames
together (a smooth PCA motion over the window), so the frames in between follow; rendering and the
gathers are ~2/3 of an evaluation's work (docs/notes/2026-12-18f-objective.md). k = 1 is the full sum.

**Populations.** :meth:`Objective.values` evaluates N parameter vectors in one call: decoding and
the image-free terms per member (cheap), then the motion model and forward kinematics for all
N x n frames at once (:func:`~.batch_fk.model_joints_many`), one projection, one packed rendering of
every frame's part labels inside the bounding box its body covers, on the likelihood's kept-pixel grid
(``stride``; :func:`~keypose_flow.render.parts.render_labels_packed`), and one gather of the
likelihood tables (:meth:`~.likelihood.PixelLikelihood.gains`). ``f(x)`` is ``values(x[None])[0]``,
so one point and a population give the same values. The optimisers pass their populations (a particle
layer, Nelder-Mead's initial simplex and shrink steps) through ``values`` (:func:`.population.evaluate_many`).
"""
from __future__ import annotations

import numpy as np

from ..render.parts import capsule_outlines, project_parts_many, render_labels_many, render_labels_packed
from .batch_fk import model_joints_many
from .cameras import stack_projections
from .edges import EdgeMaps, body_seams, edge_costs, pair_table
from .likelihood import PixelLikelihood
from .poses import body_joints, scale_about_ground

__all__ = ["Objective", "ImageTerms", "model_joints", "image_frames"]

TERMS = ("prior", "likelihood", "heading", "state", "feet", "edge")


def model_joints(model, phase: np.ndarray, alpha: np.ndarray, root_xy: np.ndarray,
                 heading: np.ndarray, body_scale: float = 1.0) -> np.ndarray:
    """World joints (n, B, 3) of the motion model (``MotionModel.joints``) at ``body_scale`` times the
    standard body's size (:func:`keypose_flow.refine.poses.body_joints`)."""
    return body_joints(model, phase, alpha, root_xy, heading, body_scale)


def image_frames(n: int, every: int) -> np.ndarray:
    """The frames (m,) of an n-frame window whose image terms are scored: ``0, k, 2k, ...`` and ``n - 1``.

    Parameters
    ----------
    n : int
        Frames of the window (>= 1).
    every : int
        k >= 1; 1: every frame.

    Returns
    -------
    ndarray of int, shape (m,)
        Increasing frame indices into the window, the first and the last always among them.
    """
    if int(every) != every or every < 1:
        raise ValueError(f"image_frames: every must be an integer >= 1 (1: every frame), got {every!r}")
    if n < 1:
        raise ValueError(f"image_frames: a window needs at least one frame, got n = {n}")
    idx = np.arange(0, int(n), int(every))
    return idx if idx[-1] == n - 1 else np.append(idx, n - 1)


def _joints_many(model, phase, alpha, root_xy, heading, body_scale: float = 1.0) -> np.ndarray:
    """World joints (R, B, 3) at ``body_scale``: the batched motion model + FK for a
    :class:`~keypose_flow.motion_model.MotionModel` (:func:`~.batch_fk.model_joints_many`), else the
    model's own ``joints`` (any object with the refiner's model interface), then scaled about the
    ground reference point (:func:`~.poses.scale_about_ground`)."""
    if not hasattr(model, "mean_quats"):
        return model_joints(model, phase, alpha, root_xy, heading, body_scale)
    root_xy = np.asarray(root_xy, float)
    return scale_about_ground(model_joints_many(model, phase, alpha, root_xy, heading), root_xy, body_scale)


class ImageTerms:
    """The image terms of many body poses at once: likelihood gains and edge costs per frame.

    Parameters
    ----------
    body : BodyModel
        ``weights (P, 2, B)``, ``radii (P, 2)`` metres.
    cameras : list of Camera, length n
        Full-resolution cameras of the n frames.
    likelihood : PixelLikelihood
        Over the same n frames (its ``stride`` sets the rendering resolution).
    edges : EdgeMaps, optional
        Over the same n frames and stride; None: no edge term.
    rest_joints : ndarray of shape (B, 3), optional
        A rest pose of the skeleton (the seams of :func:`~.edges.body_seams`); needed with ``edges``.
    seam_radius : float
        See :class:`~.edges.EdgeSettings`.
    n_arc : int
        Outline points per part end.
    body_scale : float
        The radii (and seams) are the body's times this factor (the joints given are already at it).
    """

    def __init__(self, body, cameras, likelihood: PixelLikelihood, edges: EdgeMaps | None = None,
                 rest_joints: np.ndarray | None = None, seam_radius: float = 2.0, n_arc: int = 5,
                 body_scale: float = 1.0):
        n = likelihood.n_frames
        if len(cameras) != n or (edges is not None and (edges.n_frames != n or edges.shape != likelihood.shape)):
            raise ValueError(f"ImageTerms: {len(cameras)} cameras, {n} likelihood frames and edge maps of "
                             f"{None if edges is None else (edges.n_frames, edges.shape)}; build all over "
                             f"the same frames and stride (kept grid {likelihood.shape})")
        self.likelihood = likelihood
        self.edges = edges
        self.n_arc = int(n_arc)
        s = likelihood.stride
        KR, Kt, _ = stack_projections(cameras)
        S = np.diag([1.0 / s, 1.0 / s, 1.0])     # full pixels -> kept-pixel grid
        self.KR = S @ KR
        self.Kt = Kt @ S.T
        self.focal = np.array([0.5 * (c.K[0, 0] + c.K[1, 1]) for c in cameras]) / s
        self.radii = np.asarray(body.radii, float) * float(body_scale)
        W = np.asarray(body.weights, float)
        self._W = W.reshape(-1, W.shape[-1])     # (P * 2, B)
        self._seams = None
        if edges is not None:
            if rest_joints is None:
                raise ValueError("ImageTerms: the edge term needs rest_joints (the skeleton's rest pose, "
                                 "Skeleton.rest_joints()) to find the parts' seams")
            pairs, sw, sr = body_seams(body, rest_joints, seam_radius)
            self._seams = (pair_table(pairs, len(self.radii)), sw, sr * float(body_scale))

    def segments(self, joints: np.ndarray) -> np.ndarray:
        """Part end points (R, P, 2, 3) of joints (R, B, 3)."""
        P = self.radii.shape[0]
        return np.matmul(self._W, joints).reshape(len(joints), P, 2, 3)     # BLAS: ~20x einsum

    def render(self, joints: np.ndarray, frame: np.ndarray):
        """Packed labels (ranks with the edge term) of joints (R, B, 3) seen in frames ``frame`` (R,),
        and the projected part end points (R, P, 2, 2) on the kept grid."""
        frame = np.asarray(frame, np.intp)
        uv, r, depth = project_parts_many(self.segments(joints), self.radii, self.KR[frame], self.Kt[frame],
                                          self.focal[frame])
        packed = render_labels_packed(capsule_outlines(uv, r, self.n_arc), depth, self.likelihood.shape,
                                      ranks=self.edges is not None, gap=1 if self.edges is not None else 0)
        return packed, uv, depth

    def __call__(self, joints: np.ndarray, frame: np.ndarray, areas: bool = False):
        """Likelihood gains (R,) (:meth:`PixelLikelihood.gains`, full-resolution pixels x nats) and
        edge costs (R,) in [0, 1] (None without edge maps) of joints (R, B, 3) seen in ``frame`` (R,);
        with ``areas`` also the body pixels (R,) of each pose (full-resolution pixels)."""
        frame = np.asarray(frame, np.intp)
        packed, uv, depth = self.render(joints, frame)
        nz = packed.body_nonzero()
        gains = self.likelihood.gains(packed, frame, nz=nz)
        area = (np.bincount(packed.item_of_row[nz // packed.canvas.shape[1]], minlength=packed.n_items)
                * self.likelihood.weight) if areas else None
        if self.edges is None:
            return (gains, None, area) if areas else (gains, None)
        tab, sw, sr = self._seams
        seams = np.matmul(sw, joints)                                               # (R, S, 3) world
        h = np.matmul(seams, self.KR[frame].transpose(0, 2, 1)) + self.Kt[frame][:, None, :]
        z = np.maximum(h[..., 2], 1e-6)
        suv = h[..., :2] / z[..., None]
        srad = self.focal[frame][:, None] * sr[None] / z
        cost, _ = edge_costs(packed, frame, self.edges, uv, suv, srad, tab, self.likelihood.shape, nz=nz)
        return (gains, cost, area) if areas else (gains, cost)

    def body_areas(self, joints: np.ndarray, frame: np.ndarray) -> np.ndarray:
        """Body pixels (R,) of each pose, full-resolution pixels (kept pixels x stride^2)."""
        packed, _, _ = self.render(joints, frame)
        return packed.areas() * self.likelihood.weight


class Objective:
    """Callable objective ``f(x) -> float`` of one refinement window, and ``values(X)`` of many.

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
    edges : EdgeMaps, optional
        The window's edge tables (:class:`~.edges.EdgeMaps`, same frames and stride as ``likelihood``);
        None: no edge term.
    edge_weight : float
        ``w_e``, nats per frame (0: the edge term is neither computed nor added; ``edge`` is 0).
    seam_radius : float
        See :class:`~.edges.EdgeSettings`.
    image_every : int
        The image terms on every k-th frame of the window and its last (:func:`image_frames`), their sums
        scaled by n / (frames scored); 1: every frame.

    The body's size is the parametrisation's ``body_scale`` (1.0 when it has none): joints scaled about
    the ground reference point and radii times the factor (:mod:`.poses`).
    """

    def __init__(self, model, body, parametrisation, cameras, likelihood: PixelLikelihood,
                 alpha_prior: np.ndarray | None = None, lam: float = 0.0, prior_weight: float = 1.0,
                 n_arc: int = 5, state_weight: float = 1.0, state_sigma: dict | None = None,
                 feet=None, edges: EdgeMaps | None = None, edge_weight: float = 0.0, seam_radius: float = 2.0,
                 image_every: int = 1):
        n = parametrisation.n
        if len(cameras) != n or likelihood.n_frames != n:
            raise ValueError(f"Objective: the window has {n} frames but {len(cameras)} cameras and "
                             f"{likelihood.n_frames} likelihood frames; build all three over the same "
                             "frames")
        if edge_weight < 0:
            raise ValueError(f"Objective: edge_weight must be >= 0, got {edge_weight}")
        self.model = model
        self.body = body
        self.param = parametrisation
        self.likelihood = likelihood
        self.skeleton = getattr(model, "skeleton", None)
        self.body_scale = float(getattr(parametrisation, "body_scale", 1.0))
        self.lam = float(lam)
        self.prior_weight = float(prior_weight)
        self.n_arc = int(n_arc)
        self.state_weight = float(state_weight)
        self.feet = feet
        self.edge_weight = float(edge_weight)
        use_edges = edges is not None and self.edge_weight > 0
        rest = None
        if use_edges:
            rest = (self.skeleton.rest_joints() if self.skeleton is not None
                    else self.joints(parametrisation.x0)[0])
        self.image = ImageTerms(body, cameras, likelihood, edges if use_edges else None, rest, seam_radius, n_arc,
                                body_scale=self.body_scale)
        self.x_init = np.array(parametrisation.x0, float)
        self._inv_sigma = 1.0 / parametrisation.state_sigma(**(state_sigma or {}))
        self.eigenvalues = np.maximum(np.asarray(model.eigenvalues, float), 1e-12)
        self.alpha_prior = (parametrisation.alpha_of(parametrisation.x0) if alpha_prior is None
                            else np.asarray(alpha_prior, float))
        #: frames (m,) of the window whose image terms are scored (:func:`image_frames`) and their weight n / m
        self.image_frames = image_frames(n, image_every)
        self.image_every = int(image_every)
        self._image_scale = n / len(self.image_frames)
        self.n_evals = 0
        areas = self.image.body_areas(self.joints(parametrisation.x0), np.arange(n))
        #: mean body pixels per frame at the initialisation (full-resolution pixels)
        self.body_pixels = float(max(np.mean(areas), 1.0))

    # convenience views of the image terms' projection (the benchmarks and tests read them)
    @property
    def KR(self) -> np.ndarray:
        return self.image.KR

    @property
    def Kt(self) -> np.ndarray:
        return self.image.Kt

    @property
    def focal(self) -> np.ndarray:
        return self.image.focal

    @property
    def radii(self) -> np.ndarray:
        return self.image.radii

    # -- pieces -------------------------------------------------------------------------------
    def motion(self, x: np.ndarray):
        """Decoded per-frame motion (:class:`~.parametrisation.WindowMotion`)."""
        return self.param.decode(x)

    def joints(self, x: np.ndarray) -> np.ndarray:
        """World joints (n, B, 3) of a parameter vector."""
        mo = self.param.decode(x)
        return _joints_many(self.model, mo.phase, mo.alpha, mo.root_xy, mo.heading, mo.body_scale)

    def segments(self, joints: np.ndarray) -> np.ndarray:
        """Part end points (n, P, 2, 3)."""
        return self.image.segments(joints)

    def label_maps(self, x: np.ndarray):
        """Yield each frame's (labels, offset) on the kept-pixel grid (see :func:`render_labels_many`)."""
        seg = self.segments(self.joints(x))
        uv, r, depth = project_parts_many(seg, self.radii, self.KR, self.Kt, self.focal)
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

    #: frames rendered per call at most (a larger population is evaluated in chunks of members: beyond
    #: ~1,000 frames the packed canvas outgrows the caches and a member costs more, benchmarks/objective.py)
    max_frames_per_call = 1024

    def terms_many(self, X: np.ndarray) -> dict[str, np.ndarray]:
        """The terms of L at N points ``X (N, d)``: a dict of arrays (N,) — ``prior``, ``likelihood``
        (−Σ G_t / N), ``heading``, ``state``, ``feet``, ``edge`` (w_e Σ c_t; 0 without the term)."""
        X = np.atleast_2d(np.asarray(X, float))
        step = max(1, self.max_frames_per_call // self.param.n)
        if len(X) > step:
            parts = [self._terms_many(X[i:i + step]) for i in range(0, len(X), step)]
            return {k: np.concatenate([p[k] for p in parts]) for k in TERMS}
        return self._terms_many(X)

    def _terms_many(self, X: np.ndarray) -> dict[str, np.ndarray]:
        N, n = len(X), self.param.n
        mos = [self.param.decode(x) for x in X]
        cat = lambda k: np.concatenate([getattr(m, k) for m in mos])  # noqa: E731
        joints = _joints_many(self.model, cat("phase"), cat("alpha"), cat("root_xy"), cat("heading"),
                              self.body_scale)
        J = joints.reshape(N, n, -1, 3)
        sub = self.image_frames
        m = len(sub)
        seen = joints if m == n else J[:, sub].reshape(N * m, -1, 3)
        gains, edge = self.image(seen, np.tile(sub, N))
        out = {k: np.zeros(N) for k in TERMS}
        scale = 1.0 if m == n else self._image_scale
        out["likelihood"] = -gains.reshape(N, m).sum(axis=1) * scale / self.body_pixels
        if edge is not None:
            out["edge"] = self.edge_weight * edge.reshape(N, m).sum(axis=1) * scale
        for i, (x, mo) in enumerate(zip(X, mos)):
            for k, v in self.prior_terms(x, mo).items():
                out[k][i] = v
            if self.feet is not None:
                out["feet"][i] = (self.feet(J[i], mo.phase) if getattr(self.feet, "uses_phase", False)
                                  else self.feet(J[i]))
        return out

    def values(self, X: np.ndarray) -> np.ndarray:
        """Objective values (N,) of N parameter vectors ``X (N, d)`` in one call (counted)."""
        t = self.terms_many(X)
        self.n_evals += len(t["prior"])
        return sum(t[k] for k in TERMS)

    def terms(self, x: np.ndarray) -> dict[str, float]:
        """The terms of L at ``x``: ``prior``, ``likelihood`` (−Σ G_t / N), ``heading`` (λΣφ²), ``state``,
        ``feet`` (0 without a foot term), ``edge`` (0 without the edge term); L is their sum."""
        return {k: float(v[0]) for k, v in self.terms_many(np.asarray(x, float)[None]).items()}

    def __call__(self, x: np.ndarray) -> float:
        return float(self.values(np.asarray(x, float)[None])[0])
