"""Spatio-temporal templates: the body rendered at each key posture and one frame either side.

For every key posture k, training sample j (an α of the model's ``train_coeffs``, with its own camera
elevation spread over ``elevation_range``), view angle φ and scale s, the standard body is posed by
the motion model at phases ``μ_k − δμ, μ_k, μ_k + δμ`` (δμ: one frame at ``fps`` frames/s over the
activity's ``duration``), rendered with the part renderer from a virtual camera at that view angle and
elevation, and reduced to oriented contour points (``points_per_silhouette`` per silhouette) whose
offsets are relative to the *ground anchor*: the image of the ground point under the root at the key
frame. A template of scale s is rendered so that a ``nominal_height`` person is ``64 · 1.1^s`` pixels
tall (windows 52×64 … 92×113).

View angle φ = heading − azimuth of the ray from the camera to the person (docs/ARCHITECTURE.md):
φ = 0 sees the back, ±π the front; the default six views leave both out.

φ is measured from the key posture's own heading (its hip line, as the scenes' ground truth is), so a
golf finish, whose hips have turned towards the target, keeps its views on the 45° grid.

The bank as an artefact (``TemplateBank.to_artefact``), arrays over N templates and P points:
``point_start (N+1,)``, ``point_dx``, ``point_dy`` (P,) int pixels from the anchor,
``point_channel (P,)`` = slot · n_bins + bin (slot 0, 1, 2 = frames t−1, t, t+1),
``point_weight (P,)`` (sums to 1 per template; learned or uniform, ``weights`` attr),
``point_weight_uniform (P,)``, ``point_p_fg (P,)`` (hit rate on the foreground variations, for
weights re-estimated against a scene's background), ``point_coarse (P,)`` bool; per template ``key``, ``view``,
``view_angle`` (rad), ``scale``, ``height_px``, ``window (N, 2)`` (w, h) pixels, ``anchor_px (N, 2)``
(anchor inside the box of the template's points, pixels from its top-left corner), ``bbox (N, 4)``
(dx_min, dy_min, dx_max, dy_max), ``alpha (N, m)``, ``phase (N,)``, ``elevation (N,)`` rad,
``sample (N,)`` (row of ``train_coeffs``), ``joints (N, B, 3)`` (the key-frame pose in the model's
frame, root over the origin, metres), ``posture_heading (N,)`` (that pose's hip-line heading in the
model's frame, rad: the model's frame faces ``view_angle − posture_heading`` from the camera); attributes ``n_bins``, ``activity``, ``weights``, ``key_names (K,)``,
``view_angles (V,)``.
"""
from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from ..artefacts.schema import ArtefactError
from ..camera import Camera, look_at
from ..mocap.markers import heading_from_joints
from ..params import param
from ..render.parts import render_silhouette
from .chamfer import PointSet, build_point_set
from .contour import silhouette_contour
from .distance import oriented_distance_transforms
from .weights import (clutter_distance_stacks, hit_rates, llr_from_rates, point_distances,
                      uniform_weights)

__all__ = ["BankConfig", "TemplateBank", "build_bank", "six_views", "template_sizes",
           "view_camera", "DEFAULT_DURATION"]

log = logging.getLogger(__name__)

#: seconds per phase unit when the model does not say (a walking cycle; a golf swing)
DEFAULT_DURATION = {"walking": 1.1, "golf": 2.5}


def six_views() -> tuple[float, ...]:
    """View angles every 45° without front (±π) and back (0), radians."""
    return tuple(np.deg2rad([-135.0, -90.0, -45.0, 45.0, 90.0, 135.0]).tolist())


def template_sizes(n_scales: int = 7, base: tuple[int, int] = (52, 64), step: float = 1.1
                   ) -> np.ndarray:
    """Template windows (w, h), pixels, shape (n_scales, 2): 52×64 … 92×113 by default."""
    f = step ** np.arange(n_scales)
    return np.round(np.asarray(base, float)[None] * f[:, None]).astype(int)


#: the view sets of :class:`BankConfig`, degrees (φ = 0: seen from behind, ±180: from the front)
VIEW_SETS = {
    "six": (-135.0, -90.0, -45.0, 45.0, 90.0, 135.0),
    "eight": (-135.0, -90.0, -45.0, 0.0, 45.0, 90.0, 135.0, 180.0),
}
#: ``views: activity``: six for a walker (front and back are the least discriminant views, as in the
#: paper), eight for a golfer (filmed face-on, where the arms and club stand out)
ACTIVITY_VIEWS = {"walking": "six", "golf": "eight"}


@dataclass
class BankConfig:
    """How to sample the template bank: the ``templates/spatiotemporal`` stage's parameters (the stage
    adds ``seed``; the one-stage ``detector/*_chamfer`` stages take these and :class:`DetectorConfig`'s).

    Angles are given in degrees; the properties ``view_angles_for(activity)``, ``elevation_range`` and
    ``jitter_view`` give radians, ``base_size`` the smallest window (w, h).

    Attributes
    ----------
    views : {"activity", "six", "eight"}
        Virtual cameras every 45° (:data:`VIEW_SETS`); "activity": :data:`ACTIVITY_VIEWS`.
    n_scales, base_height, scale_step
        Template windows (:func:`template_sizes`; the window width is 52/64 of its height).
    n_samples : int
        Training samples (rows of ``train_coeffs``) per key posture.
    elevation_min_deg, elevation_max_deg : float
        Camera elevations, degrees, spread evenly over the samples.
    fps : float
        Frame rate of the temporal neighbours, frames/s.
    duration : float
        Seconds per unit of phase; 0: the model's ``cycle_duration(α)`` of each sample, else
        :data:`DEFAULT_DURATION`.
    n_bins : int
        Orientation bins.
    points_per_silhouette : int
    n_coarse : int
        Points per template of the coarse pass.
    nominal_height : float
        Metres that map to the window height.
    camera_distance : float
        Metres from the virtual camera to the person.
    keys : list of str
        Key postures to render (empty: all of the model's).
    weights : {"bayesian", "uniform"}
    n_variations : int
        Foreground variations per (key, sample, view) for the learned weights.
    n_clutter : int
        Clutter images for the learned weights.
    jitter_view_deg : float
        Half-range of the view-angle jitter of the variations, degrees.
    tau : float
        Distance truncation of the learned weights, pixels.
    """

    views: str = param("activity", "virtual cameras every 45°: 'six' leaves out front and back, 'eight' keeps "
                                   "them, 'activity': six walking, eight golf",
                       choices=("activity",) + tuple(VIEW_SETS))
    n_scales: int = param(7, "scales from base_height up, each scale_step larger", low=1)
    scale_step: float = param(1.1, "ratio of consecutive template heights (1.1: 64, 70, 77 … 113 px)", low=1)
    base_height: int = param(64, "height of the smallest template window, pixels (width 52/64 of it)", low=8)
    n_samples: int = param(3, "training samples (α of train_coeffs) per key posture", low=1)
    elevation_min_deg: float = param(0.0, "lowest virtual camera elevation, degrees", low=-90, high=90)
    elevation_max_deg: float = param(15.0, "highest virtual camera elevation, degrees", low=-90, high=90)
    camera_distance: float = param(8.0, "metres from the virtual cameras to the person (perspective)", low=0,
                                   low_open=True)
    fps: float = param(25.0, "frame rate of the neighbouring silhouettes, frames/s", low=0, low_open=True)
    duration: float = param(0.0, "seconds per unit of phase (0: the model's, or the activity default: "
                                 "walking 1.1 s, golf 2.5 s)", low=0)
    n_bins: int = param(8, "edge-orientation bins over [0, π)", low=1)
    points_per_silhouette: int = param(40, "contour points kept per silhouette", low=1)
    n_coarse: int = param(48, "points per template of the coarse pass", low=1)
    nominal_height: float = param(1.75, "metres that map to the window height", low=0, low_open=True)
    keys: list[str] = param(factory=list, doc="key postures to render (empty: all of the model's)")
    weights: str = param("bayesian", "contour weights", choices=("bayesian", "uniform"))
    n_variations: int = param(6, "foreground variations per template for the learned weights", low=0)
    n_clutter: int = param(4, "clutter images for the learned weights", low=0)
    jitter_view_deg: float = param(10.0, "half-range of the view jitter of the variations, degrees", low=0)
    tau: float = param(12.0, "distance truncation, pixels", low=0, low_open=True)

    def view_angles_for(self, activity: str) -> tuple[float, ...]:
        """φ of the virtual cameras, radians, for a model of ``activity``."""
        views = ACTIVITY_VIEWS.get(activity, "six") if self.views == "activity" else self.views
        return tuple(np.deg2rad(VIEW_SETS[views]).tolist())

    @property
    def base_size(self) -> tuple[int, int]:
        """The smallest window (w, h), pixels."""
        return int(round(self.base_height * 52 / 64)), int(self.base_height)

    @property
    def elevation_range(self) -> tuple[float, float]:
        """(lowest, highest) camera elevation, radians."""
        return float(np.deg2rad(self.elevation_min_deg)), float(np.deg2rad(self.elevation_max_deg))

    @property
    def jitter_view(self) -> float:
        """``jitter_view_deg`` in radians."""
        return float(np.deg2rad(self.jitter_view_deg))


@dataclass
class TemplateBank:
    """A bank of spatio-temporal templates (see the module docstring for the fields)."""

    points: PointSet
    weight_uniform: np.ndarray
    p_fg: np.ndarray
    key: np.ndarray
    view: np.ndarray
    view_angle: np.ndarray
    scale: np.ndarray
    height_px: np.ndarray
    window: np.ndarray
    bbox: np.ndarray
    alpha: np.ndarray
    phase: np.ndarray
    elevation: np.ndarray
    sample: np.ndarray
    joints: np.ndarray
    posture_heading: np.ndarray
    n_bins: int
    activity: str
    weights: str
    key_names: tuple[str, ...]
    view_angles: tuple[float, ...]

    def __len__(self) -> int:
        return self.points.n_templates

    @property
    def anchor_px(self) -> np.ndarray:
        """Anchor inside the box of each template's points, (N, 2) pixels from its top-left."""
        return -self.bbox[:, :2]

    def with_weights(self, kind: str) -> "TemplateBank":
        """The same bank with ``"uniform"`` weights or its stored ones (``"template"``)."""
        if kind == "template" or kind == self.weights:
            return self
        if kind != "uniform":
            raise ValueError(f"TemplateBank.with_weights: unknown weights {kind!r}; "
                             "use 'template' or 'uniform'")
        p = self.points
        pts = PointSet(p.start, p.dx, p.dy, p.channel, self.weight_uniform.astype(np.float32),
                       p.coarse, p.n_channels)
        return TemplateBank(**{**self.__dict__, "points": pts, "weights": "uniform"})

    def with_point_weights(self, weight: np.ndarray, kind: str) -> "TemplateBank":
        """The same bank with new point weights (P,), renormalised per template."""
        p = self.points
        w = np.asarray(weight, np.float64)
        tot = np.add.reduceat(w, p.start[:-1])
        w = w / np.repeat(np.where(tot > 0, tot, 1.0), np.diff(p.start))
        pts = PointSet(p.start, p.dx, p.dy, p.channel, w.astype(np.float32), p.coarse,
                       p.n_channels)
        return TemplateBank(**{**self.__dict__, "points": pts, "weights": kind})

    def subset(self, idx: np.ndarray) -> "TemplateBank":
        """Templates ``idx`` only (e.g. some keys or scales), in that order."""
        idx = np.asarray(idx, np.int64)
        p = self.points
        counts = np.diff(p.start)[idx]
        q = np.concatenate([np.arange(p.start[i], p.start[i + 1]) for i in idx]) if len(idx) \
            else np.zeros(0, np.int64)
        pts = PointSet(np.concatenate([[0], np.cumsum(counts)]).astype(np.int64), p.dx[q], p.dy[q],
                       p.channel[q], p.weight[q], p.coarse[q], p.n_channels)
        per = {k: getattr(self, k)[idx] for k in
               ("key", "view", "view_angle", "scale", "height_px", "window", "bbox", "alpha",
                "phase", "elevation", "sample", "joints", "posture_heading")}
        return TemplateBank(points=pts, weight_uniform=self.weight_uniform[q], p_fg=self.p_fg[q],
                            n_bins=self.n_bins,
                            activity=self.activity, weights=self.weights,
                            key_names=self.key_names, view_angles=self.view_angles, **per)

    def key_heading_offsets(self) -> np.ndarray:
        """Hip-line heading of each key posture in its motion model's frame, (K,) radians.

        A detection's view angle is measured from the posture's hip line (what the silhouette shows and
        what ground truth records); the motion model is placed by its *frame* heading. They differ by the
        model's own hip turn at the key posture (walking left_front about −6°, golf top about −46°,
        finish +95°): ``frame heading = hip-line heading − key_heading_offset[key]``. Circular mean over
        the bank's templates of each key; NaN for a key without templates.
        """
        K = len(self.key_names)
        key = np.asarray(self.key)
        ph = np.asarray(self.posture_heading, float)
        c = np.bincount(key, weights=np.cos(ph), minlength=K)
        s = np.bincount(key, weights=np.sin(ph), minlength=K)
        n = np.bincount(key, minlength=K)
        return np.where(n > 0, np.arctan2(s, c), np.nan)

    def to_artefact(self) -> dict:
        """φ is measured from the key posture's own heading (its hip line, as the scenes' ground truth is), so a
golf finish, whose hips have turned towards the target, keeps its views on the 45° grid.

The bank as an artefact dict (module docstring)."""
        p = self.points
        return {
            "point_start": p.start, "point_dx": p.dx, "point_dy": p.dy,
            "point_channel": p.channel, "point_weight": p.weight,
            "point_weight_uniform": self.weight_uniform.astype(np.float32),
            "point_p_fg": self.p_fg.astype(np.float32),
            "point_coarse": p.coarse, "key": self.key, "view": self.view,
            "view_angle": self.view_angle, "scale": self.scale, "height_px": self.height_px,
            "window": self.window, "anchor_px": self.anchor_px, "bbox": self.bbox,
            "alpha": self.alpha, "phase": self.phase, "elevation": self.elevation,
            "sample": self.sample, "joints": self.joints,
            "posture_heading": self.posture_heading, "n_bins": int(self.n_bins),
            "n_channels": int(p.n_channels), "activity": self.activity, "weights": self.weights,
            "key_names": np.array(self.key_names, dtype=str),
            "view_angles": np.asarray(self.view_angles, float),
        }

    @classmethod
    def from_artefact(cls, a: dict, where: str = "") -> "TemplateBank":
        """Inverse of :meth:`to_artefact`.

        Raises
        ------
        keypose_flow.artefacts.ArtefactError
            Naming the first missing field (``where`` prefixes the message).
        """
        if isinstance(a, TemplateBank):
            return a
        missing = [k for k in _ARTEFACT_KEYS if k not in a] if isinstance(a, dict) else ["(not a mapping)"]
        if missing:
            raise ArtefactError("templates", missing[0], f"missing ({len(missing)} of the bank's fields "
                                f"are: {', '.join(missing[:6])}{' ...' if len(missing) > 6 else ''})",
                                "connect the output of templates/spatiotemporal", where)
        pts = PointSet(np.asarray(a["point_start"], np.int64), np.asarray(a["point_dx"], np.int32),
                       np.asarray(a["point_dy"], np.int32),
                       np.asarray(a["point_channel"], np.int32),
                       np.asarray(a["point_weight"], np.float32),
                       np.asarray(a["point_coarse"], bool), int(a["n_channels"]))
        return cls(points=pts, weight_uniform=np.asarray(a["point_weight_uniform"], np.float32),
                   p_fg=np.asarray(a["point_p_fg"], np.float32),
                   key=np.asarray(a["key"], np.int64), view=np.asarray(a["view"], np.int64),
                   view_angle=np.asarray(a["view_angle"], float),
                   scale=np.asarray(a["scale"], np.int64),
                   height_px=np.asarray(a["height_px"], float),
                   window=np.asarray(a["window"], np.int64), bbox=np.asarray(a["bbox"], np.int64),
                   alpha=np.asarray(a["alpha"], float), phase=np.asarray(a["phase"], float),
                   elevation=np.asarray(a["elevation"], float),
                   sample=np.asarray(a["sample"], np.int64), joints=np.asarray(a["joints"], float),
                   posture_heading=np.asarray(a["posture_heading"], float),
                   n_bins=int(a["n_bins"]), activity=str(a["activity"]), weights=str(a["weights"]),
                   key_names=tuple(str(k) for k in np.asarray(a["key_names"]).tolist()),
                   view_angles=tuple(np.asarray(a["view_angles"], float).tolist()))


def view_camera(view_angle: float, elevation: float, px_per_m: float, distance: float,
                target_z: float, origin: tuple[float, float] = (0.0, 0.0),
                heading: float = 0.0) -> Camera:
    """Virtual camera looking at a person of heading ``heading`` over ``origin`` from view angle φ.

    The ray from the camera to the person has azimuth ``heading − φ``; the camera is ``distance`` metres
    away horizontally, raised by ``elevation`` radians above ``target_z``. The focal length gives
    ``px_per_m`` pixels per metre at the person. The principal point is at (2000, 2000) of a
    4000×4000 virtual image (render with an ``offset``).
    """
    az = heading - view_angle
    d = np.array([np.cos(az), np.sin(az), 0.0])
    target = np.array([origin[0], origin[1], target_z])
    eye = target - distance * d + np.array([0.0, 0.0, distance * np.tan(elevation)])
    R, t = look_at(eye, target)
    f = px_per_m * float(np.linalg.norm(eye - target))
    K = np.array([[f, 0.0, 2000.0], [0.0, f, 2000.0], [0.0, 0.0, 1.0]])
    return Camera(K, R, t, 4000, 4000)


def _render_slots(segments: np.ndarray, radii: np.ndarray, cam: Camera, ground: np.ndarray,
                  margin: int = 4) -> tuple[list[np.ndarray], np.ndarray, np.ndarray]:
    """Render the slot silhouettes on one canvas; returns masks, canvas offset (u0, v0) and the
    anchor pixel (x, y) of the ground point in canvas coordinates."""
    uv, z = cam.project(segments.reshape(-1, 3))
    u0, v0 = np.floor(uv.min(axis=0)).astype(int) - margin - 20
    u1, v1 = np.ceil(uv.max(axis=0)).astype(int) + margin + 20
    a_uv, _ = cam.project(ground)
    masks = [render_silhouette(seg, radii, cam, shape=(v1 - v0, u1 - u0), offset=(u0, v0))
             for seg in segments]
    return masks, np.array([u0, v0]), a_uv - np.array([u0, v0])


def _slot_stack(masks: list[np.ndarray], n_bins: int, tau: float) -> np.ndarray:
    """Oriented distance stack (n_slots · n_bins, h, w) of the contours of slot silhouettes."""
    out = []
    for m in masks:
        xy, b = silhouette_contour(m, n_bins)
        e = np.zeros(m.shape, bool)
        bins = np.full(m.shape, -1, np.int8)
        e[xy[:, 1], xy[:, 0]] = True
        bins[xy[:, 1], xy[:, 0]] = b
        out.append(oriented_distance_transforms(e, bins, n_bins, tau))
    return np.concatenate(out)


def build_bank(model, body, config: BankConfig = BankConfig(),
               rng: np.random.Generator | int = 0) -> TemplateBank:
    """Render the template bank of a motion model.

    Parameters
    ----------
    model : keypose_flow.motion_model.MotionModel
        Needs ``key_names``, ``key_phases``, ``train_coeffs``, ``joints(mu, alpha, root_xy, heading)``.
    body : keypose_flow.body.BodyModel
        ``segments(joints) -> (n, P, 2, 3)`` and ``radii (P, 2)``.
    config : BankConfig
    rng : numpy.random.Generator or int
        Chooses the training samples and the variations, and draws the clutter.

    Returns
    -------
    TemplateBank
    """
    if config.weights not in ("bayesian", "uniform"):
        raise ValueError(f"build_bank: weights must be 'bayesian' or 'uniform', got {config.weights!r}")
    return _BankBuilder(model, body, config, np.random.default_rng(rng)).build()


class _BankBuilder:
    """The steps of :func:`build_bank`; the random draws keep their order (samples, clutter, then per
    key and sample the variations, per view and scale the clutter anchors)."""

    ROWS = ("key", "view", "view_angle", "scale", "height_px", "window", "bbox", "alpha", "phase",
            "elevation", "sample", "joints", "posture_heading")

    def __init__(self, model, body, cfg: BankConfig, rng: np.random.Generator):
        self.model, self.body, self.cfg, self.rng = model, body, cfg, rng
        self.key_names = tuple(str(k) for k in model.key_names)
        self.activity = str(getattr(model, "activity", ""))
        self.view_angles = cfg.view_angles_for(self.activity)
        self.coeffs = np.asarray(model.train_coeffs, float)
        self.periodic = bool(getattr(model, "periodic", False))
        self.radii = np.asarray(body.radii, float)
        self.sizes = template_sizes(cfg.n_scales, cfg.base_size, cfg.scale_step)
        self.rows: dict[str, list] = {k: [] for k in self.ROWS}
        self.points: dict[str, list] = {k: [] for k in ("dx", "dy", "ch", "w", "wu", "pf")}

    def duration_of(self, alpha) -> float:
        """Seconds per unit of phase for coefficients ``alpha``."""
        cfg, model = self.cfg, self.model
        if cfg.duration:
            return float(cfg.duration)
        if hasattr(model, "cycle_duration"):
            d = float(np.asarray(model.cycle_duration(alpha)).ravel()[0])
            if np.isfinite(d) and d > 0:
                return d
        d = getattr(model, "duration", None) or DEFAULT_DURATION.get(self.activity)
        if d is None:
            raise ValueError("build_bank: the model has no duration and the activity "
                             f"{self.activity!r} has no default; set BankConfig.duration (seconds)")
        return float(d)

    def pose(self, mu: float, alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Joints (3, B, 3) and body segments of the three slots t−1, t, t+1 around phase ``mu``."""
        dmu = 1.0 / (self.cfg.fps * self.duration_of(alpha))
        ph = mu + dmu * np.array([-1.0, 0.0, 1.0])
        ph = np.mod(ph, 1.0) if self.periodic else np.clip(ph, 0.0, 1.0)
        m = self.coeffs.shape[1]
        J = np.asarray(self.model.joints(ph, np.broadcast_to(alpha, (3, m)), np.zeros((3, 2)), np.zeros(3)), float)
        return J, np.asarray(self.body.segments(J), float)

    def build(self) -> TemplateBank:
        cfg, rng = self.cfg, self.rng
        keys = [_key_index(self.key_names, k) for k in cfg.keys] if cfg.keys else range(len(self.key_names))
        S, m = self.coeffs.shape
        n_s = min(cfg.n_samples, S)
        samples = np.sort(rng.choice(S, n_s, replace=False))
        elevations = (np.linspace(*cfg.elevation_range, n_s) if n_s > 1
                      else np.array([np.mean(cfg.elevation_range)]))
        self.clutter = clutter_distance_stacks(rng, cfg.n_clutter, (200, 200), cfg.n_bins, cfg.tau) \
            if cfg.weights == "bayesian" else []
        for k in keys:
            mu = float(np.asarray(self.model.key_phases, float)[k])
            for si, el in zip(samples, elevations):
                self._sample(k, mu, si, el)
            log.info("templates: key %s done (%d templates so far)", self.key_names[k], len(self.points["dx"]))
        P = self.points
        pts = build_point_set(P["dx"], P["dy"], P["ch"], P["w"], 3 * cfg.n_bins, cfg.n_coarse)
        per = {k: np.asarray(v) for k, v in self.rows.items()}
        per["alpha"] = per["alpha"].reshape(len(P["dx"]), m)
        return TemplateBank(points=pts, weight_uniform=np.concatenate(P["wu"]).astype(np.float32),
                            p_fg=np.concatenate(P["pf"]).astype(np.float32),
                            n_bins=cfg.n_bins, activity=self.activity, weights=cfg.weights,
                            key_names=self.key_names, view_angles=self.view_angles, **per)

    def _sample(self, k: int, mu: float, si: int, el: float) -> None:
        """Every view and scale of key ``k`` posed with training sample ``si`` at elevation ``el``."""
        alpha = self.coeffs[si]
        J, seg = self.pose(mu, alpha)
        root = J[1, 0]
        # the posture's own heading (hip line): φ is measured from it (golf turns a lot)
        head = float(heading_from_joints(self.model.skeleton, J[1:2])[0]) if hasattr(self.model, "skeleton") else 0.0
        ground = np.array([root[0], root[1], 0.0])
        var = self._variations(mu, el) if self.cfg.weights == "bayesian" else []
        for v, phi in enumerate(self.view_angles):
            var_stacks = self._variation_stacks(var, phi, root, head, ground)
            for s, (w_px, h_px) in enumerate(self.sizes):
                dx, dy, ch = self._contour(seg, phi, el, h_px, root, head, ground, k, v, s)
                self._add_weights(dx, dy, ch, h_px, var_stacks)
                row = dict(key=k, view=v, view_angle=phi, scale=s, height_px=float(h_px), window=(w_px, h_px),
                           bbox=(dx.min(), dy.min(), dx.max(), dy.max()), alpha=alpha, phase=mu, elevation=el,
                           sample=si, joints=J[1], posture_heading=head)
                for name, value in row.items():
                    self.rows[name].append(value)

    def _variations(self, mu: float, el: float) -> list[tuple[np.ndarray, float, float]]:
        """Foreground variations for the learned weights: other training samples, jittered in phase,
        view and elevation; (segments, Δφ, elevation) each."""
        cfg, rng = self.cfg, self.rng
        S = self.coeffs.shape[0]
        out = []
        for o in rng.choice(S, min(cfg.n_variations, S), replace=False):
            dmu = 1.0 / (cfg.fps * self.duration_of(self.coeffs[o]))
            _, sv = self.pose(mu + dmu * rng.uniform(-0.5, 0.5), self.coeffs[o])
            out.append((sv, rng.uniform(-cfg.jitter_view, cfg.jitter_view),
                        float(np.clip(el + rng.normal(0, np.deg2rad(3.0)), 0, None))))
        return out

    def _variation_stacks(self, var, phi: float, root, head: float, ground) -> list:
        """Distance stacks of the variations rendered at the largest scale, with their anchors."""
        cfg = self.cfg
        ppm_ref = self.sizes[-1][1] / cfg.nominal_height
        out = []
        for sv, dphi, elv in var:
            cam = view_camera(phi + dphi, elv, ppm_ref, cfg.camera_distance, cfg.nominal_height / 2,
                              (root[0], root[1]), head)
            masks, _, a = _render_slots(sv, self.radii, cam, ground)
            out.append((_slot_stack(masks, cfg.n_bins, cfg.tau), np.round(a)))
        return out

    def _contour(self, seg, phi, el, h_px, root, head, ground, k, v, s):
        """Oriented contour points (dx, dy, channel) of one template, relative to its ground anchor."""
        cfg = self.cfg
        cam = view_camera(phi, el, h_px / cfg.nominal_height, cfg.camera_distance, cfg.nominal_height / 2,
                          (root[0], root[1]), head)
        masks, _, a = _render_slots(seg, self.radii, cam, ground)
        a = np.round(a).astype(int)
        dx, dy, ch = [], [], []
        for slot, msk in enumerate(masks):
            xy, b = silhouette_contour(msk, cfg.n_bins, cfg.points_per_silhouette)
            dx.append(xy[:, 0] - a[0])
            dy.append(xy[:, 1] - a[1])
            ch.append(slot * cfg.n_bins + b.astype(np.int32))
        dx, dy, ch = np.concatenate(dx), np.concatenate(dy), np.concatenate(ch)
        if len(dx) == 0:
            raise RuntimeError(f"build_bank: empty silhouette for key {self.key_names[k]} "
                               f"view {phi:.2f} scale {s}; check the body and model")
        return dx, dy, ch

    def _add_weights(self, dx, dy, ch, h_px, var_stacks) -> None:
        """Learned (foreground vs clutter hit rates) or uniform weights of one template's points."""
        cfg, rng = self.cfg, self.rng
        wu = uniform_weights(len(dx))
        if cfg.weights == "bayesian":
            r = self.sizes[-1][1] / h_px
            d_fg = np.stack([point_distances(st, av, np.round(dx * r), np.round(dy * r), ch, cfg.tau)
                             for st, av in var_stacks])
            d_fg = d_fg / r
            d_bg = np.concatenate([point_distances(st, rng.integers(40, 160, (24, 2)), dx, dy, ch, cfg.tau)
                                   for st in self.clutter])
            pf = hit_rates(d_fg)
            wt = llr_from_rates(pf, hit_rates(d_bg))
        else:
            pf = np.full(len(dx), 0.5)
            wt = wu
        for name, value in (("dx", dx), ("dy", dy), ("ch", ch), ("w", wt), ("wu", wu), ("pf", pf)):
            self.points[name].append(value)


#: the fields of the ``templates`` artefact that :meth:`TemplateBank.from_artefact` reads
_ARTEFACT_KEYS = ("point_start", "point_dx", "point_dy", "point_channel", "point_weight", "point_coarse",
                  "n_channels", "point_weight_uniform", "point_p_fg", "key", "view", "view_angle", "scale",
                  "height_px", "window", "bbox", "alpha", "phase", "elevation", "sample", "joints",
                  "posture_heading", "n_bins", "activity", "weights", "key_names", "view_angles")


def _key_index(names: tuple[str, ...], key: str) -> int:
    if key not in names:
        raise ValueError(f"build_bank: unknown key posture {key!r}; the model has {list(names)}")
    return names.index(key)
