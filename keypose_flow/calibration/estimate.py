"""Automatic camera calibration from a person's boxes over time (no ground points).

Single-view metrology of a walking person (Lv, Zhao & Nevatia, "Camera calibration from video of a
walking human", PAMI 2006; Krahnstoever & Mendonca, "Bayesian autocalibration for surveillance",
ICCV 2005): a standing or walking person is a vertical segment of roughly constant height whose foot
is on the ground. The head-to-foot segments of many frames converge to the vertical vanishing point;
heads and feet of two frames give two parallel 3-D lines whose images meet on the horizon; the
person's height in metres (an assumed stature) gives the metric scale.

Rather than intersecting lines and then fitting, we fit the model those constructions come from, which
handles a moving camera, outliers and partial knowledge in one place:

* The reference camera has four parameters (:mod:`keypose_flow.calibration.geometry`): focal length
  ``f`` (principal point at the image centre, square pixels), pitch, roll and height ``h`` above the
  ground. Its ground frame has the origin below the camera, X to the image right, Y ahead.
* Each valid frame t gives a foot point (bottom centre of the box) and a head point (top centre).
  Given the parameters, the foot is back-projected onto the ground through frame t's ground
  homography, a segment of ``stature_m`` is stood up there and projected with frame t's camera. The
  residual is the difference between the predicted and the observed head-minus-foot vectors (pixels):
  its direction carries the vertical vanishing point, its length the horizon and the scale.
* Static camera: every frame has the reference camera. Moving camera (``static=False``): the
  dominant-plane (ground) homographies ``H_pair`` (pixels of frame t-1 -> t) are chained into
  ``H[t <- ref]``, frame t's ground homography is ``H[t <- ref] H_ground_ref`` and its camera is that
  homography decomposed with ``K`` (``K^-1 H ~ [r1 r2 t]``). The estimate is therefore consistent
  with the homography chain by construction, and a wrong focal length shows up as inconsistent
  per-frame cameras (plane-based self-calibration) as well as in the person's geometry.
* Robustness: a coarse grid search over (f, pitch, h) with a truncated quadratic cost (a RANSAC-like
  consensus score, so outlier boxes do not steer the start), then ``scipy.optimize.least_squares``
  with a soft-L1 loss, then two rounds of inlier selection (residual under 3.5 robust sigmas) and a
  plain least-squares refit on the inliers. NaN rows of ``boxes`` are ignored.
* Observability: the parameter covariance ``s^2 (J^T J)^-1`` on the inliers, inflated by the
  residuals' integrated autocorrelation time (gait makes neighbouring frames' errors alike), gives
  standard deviations of focal length, horizon row and camera height. A quantity whose uncertainty
  exceeds its tolerance is reported as not observable: the estimate then has ``success=False`` and a
  message saying what is missing and which ``camera.yaml`` key to give instead — never a silent guess.
  Typical causes: a person at one depth (a golfer standing), a camera looking horizontally (the focal
  length trades off against distance exactly), a walk straight towards or away from the camera.

``partial`` fixes what the user knows (``focal_px``, ``horizon_v``, ``camera_height_m``); the other
parameters are estimated with those held.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import least_squares

from ..camera import normalize_homography
from .geometry import horizon_row, level_camera, pitch_from_horizon

__all__ = ["CameraEstimate", "EstimateConfig", "estimate_camera", "chain_from_pairs", "box_points",
           "PARTIAL_KEYS"]

PARTIAL_KEYS = ("focal_px", "horizon_v", "camera_height_m")
#: shortest focal length an estimate may have without being given, as a fraction of max(width, height):
#: 0.5 is a field of view of 90 deg across the longer side (0.3, 118 deg, before 2026-12-18e)
MIN_FOCAL = 0.5
_ADVICE = {
    "focal_px": "focal_px (pixels: focal length in mm / sensor width in mm x image width in pixels)",
    "horizon_v": "horizon_v (the image row where the level ground's horizon crosses the centre column; "
                 "it may lie outside the image)",
    "camera_height_m": "camera_height_m (the lens height above the ground, metres)",
}


@dataclass
class EstimateConfig:
    """Tolerances of :func:`estimate_camera`.

    Attributes
    ----------
    min_frames : int
        Fewest valid person boxes to try at all.
    min_axis_frames : int
        Fewest frames with a principal axis (``axes`` of :func:`estimate_camera`: the leg crossings, about
        two a gait cycle) for the axes to replace the boxes.
    max_rel_sigma_focal : float
        Largest accepted relative standard deviation of the focal length.
    max_sigma_pitch_deg : float
        Largest accepted standard deviation of the horizon, as the camera pitch it implies (degrees):
        the horizon row may be uncertain by ``f tan(max_sigma_pitch_deg)`` pixels (3.5-5 px for the
        320x240 synthetic scenes, 7.6 px at f = 722 px).
    max_rel_sigma_height : float
        Largest accepted relative standard deviation of the camera height (the stature's own
        uncertainty is not included: the height scales with the assumed stature).
    inlier_sigmas : float
        A frame is an outlier when its residual exceeds this many robust sigmas.
    min_inlier_fraction : float
        Fewer inliers than this fraction of the valid frames is a failure.
    chain_sigma : float
        Moving camera: smallest expected deviation of ``K^-1 H[t <- ref] H_ground_ref`` from
        orthonormal columns (cosine and relative length difference), the weight of the plane-based
        self-calibration residuals against the person's (which are in pixels, about 1 px each). After a
        first fit the weight follows the chain's own RMS deviation (if larger).
    chain_max_dev : float
        A chain whose RMS deviation at the first fit exceeds this does not fit a camera moving over a
        ground plane (wrong dominant plane, drift): it then only carries the frame-to-frame camera
        motion, without self-calibration residuals, and the message says so.
    roll_sigma_deg : float
        Standard deviation of a zero-mean prior on the camera roll, degrees. Boxes show roll only
        through how the person's image height changes along a row, weakly when the person stays near
        the centre column; the prior keeps it from absorbing the gait's periodic box changes.
    min_foot_spread_px : float
        Static camera: the horizon shows only through how the person's image height changes as her
        feet move up and down the image (her depth changes). When the inlier boxes' foot rows span less
        than this (5th to 95th percentile, pixels), the horizon is reported unobserved whatever the fit's
        uncertainty says: pose changes of a person at one spot (a golfer) must not pass for depth cues.
    pan_max_modulus_dev : float
        Moving camera: the camera only **turns** (pan and tilt on a tripod head, no travel) when every
        homography of the chain, scaled to determinant 1, has eigenvalues of modulus within this of 1
        (:func:`turning_chain`). A pan-tilt head keeps the horizon level, so every frame's roll is then
        held at zero (residual ``(R_rel,t R_ref)[0, 2] / pan_sigma``): with the camera turned to
        several directions this fixes the reference camera's tilt, hence the horizon. Hand-held and
        travelling cameras fail the test and are fitted as before.
    pan_max_rotation_dev : float
        ... and, with the first fit's K, every ``K^-1 H K`` (determinant 1) is within this (Frobenius
        norm of ``M Mᵀ − I``) of a rotation: a camera gliding over the ground at a constant height has
        unit-modulus eigenvalues too, but not rotations.
    pan_min_angle_deg : float
        The camera must turn at least this much for the test.
    pan_sigma_deg : float
        Standard deviation of a frame's roll under a tripod head, degrees.
    height_prior_m : float
        Median of a log-normal prior on the camera height, metres (NaN: no prior, the default).
        Krahnstoever & Mendonca (2005) calibrate with priors: where the person's motion leaves the
        horizon and the height loosely determined, the posterior of prior and clip is the estimate
        (``keypose_flow.calibration.auto.auto_camera``'s third step, a hand-held camera at eye height
        as the prior's median). With a prior the horizon and height are not judged against their
        tolerances (the prior determines them); their posterior sigmas are reported.
    height_prior_sigma : float
        Standard deviation of the prior on ``log(camera height)``.
    gait_period : float
        Frames per step of her walk (:func:`keypose_flow.calibration.gait.step_period`; NaN: no gait
        prior, the default). With it the fit has two more residuals: her step on the ground,
        ``log(step / (gait_step_per_stature x stature)) / gait_log_sigma``
        (:func:`keypose_flow.calibration.gait.step_length`, every frame with a box), and a weak prior on
        the focal length, ``log(f / f0) / gait_focal_log_sigma`` with ``f0`` the ``assume_focal_px`` (else
        max(width, height)); the focal length is then accepted with a relative sigma up to
        ``max_rel_sigma_focal_gait``.
    gait_step_per_stature, gait_log_sigma : float
        Step length / stature and the standard deviation of its log (CMU train walking trials:
        0.494, 0.115; :mod:`keypose_flow.calibration.gait`).
    gait_focal_log_sigma : float
        Standard deviation of the log of the focal-length prior that accompanies the gait residual.
    max_rel_sigma_focal_gait : float
        Largest accepted relative standard deviation of the focal length when the gait residual is on.
    """

    min_frames: int = 10
    min_axis_frames: int = 5
    max_rel_sigma_focal: float = 0.05
    max_sigma_pitch_deg: float = 0.6
    max_rel_sigma_height: float = 0.05
    inlier_sigmas: float = 3.5
    min_inlier_fraction: float = 0.5
    chain_sigma: float = 0.01
    chain_max_dev: float = 0.05
    roll_sigma_deg: float = 2.0
    min_foot_spread_px: float = 4.0
    pan_max_modulus_dev: float = 2e-3
    pan_max_rotation_dev: float = 0.01
    pan_min_angle_deg: float = 2.0
    pan_sigma_deg: float = 0.05
    height_prior_m: float = float("nan")
    height_prior_sigma: float = 0.3
    gait_period: float = float("nan")
    gait_step_per_stature: float = 0.494
    gait_log_sigma: float = 0.115
    gait_focal_log_sigma: float = 0.5
    max_rel_sigma_focal_gait: float = 0.15


@dataclass
class CameraEstimate:
    """Result of :func:`estimate_camera` (failure is a value: check ``success``).

    Attributes
    ----------
    success : bool
        Every quantity was observable (or given) and the fit is sane.
    message : str
        What was estimated and how well, or what is missing and what to give in ``camera.yaml``.
    f_px : float
        Focal length, pixels (NaN when not observable and not given).
    horizon_v : float
        Row of the horizon at the centre column, pixels.
    camera_height_m : float
        Height of the reference frame's camera above the ground, metres.
    K : ndarray of shape (3, 3)
    R : ndarray of shape (3, 3)
        World -> camera rotation of the reference frame.
    t : ndarray of shape (3,)
        World -> camera translation of the reference frame, metres.
    H_ground_ref : ndarray of shape (3, 3)
        Ground (X, Y, 1), metres -> pixels of ``ref_frame``; origin below the camera, X to the image
        right, Y ahead (:mod:`keypose_flow.calibration.geometry`). NaN when ``success`` is False.
    ref_frame : int
    pitch_rad, roll_rad : float
        Camera pitch (positive looking down) and roll, radians.
    stature_m : float
        The person's assumed height, metres.
    width, height : int
        Image size, pixels.
    static : bool
    sigma : dict
        Standard deviations of ``f_px``, ``horizon_v`` (pixels) and ``camera_height_m`` (metres);
        0 for given quantities.
    given : tuple of str
        Keys fixed from ``partial``.
    unobserved : tuple of str
        Keys the clip could not determine (give them as ``partial`` / in camera.yaml).
    assumed : tuple of str
        Keys the caller's fallback supplied because the clip could not determine them
        (``assume_focal_px``): the estimate holds, but only as well as that assumption.
    inliers : ndarray of shape (T,), bool
        Frames whose boxes agree with the fit.
    rms_px : float
        RMS residual of the inliers' head-minus-foot vectors, pixels.
    n_valid : int
        Frames with a finite box (and, for a moving camera, a finite homography chain).
    H_ground : ndarray of shape (T, 3, 3)
        Ground -> pixels of every frame (the chain applied to ``H_ground_ref``; one matrix repeated for a
        static camera). NaN where unknown.
    gait : dict
        With the gait residual (``EstimateConfig.gait_period``): ``period`` (frames per step), ``step_m``
        (her step on the fitted ground, metres), ``step_per_stature`` and ``focal_from_gait`` (the focal
        length was accepted only within ``max_rel_sigma_focal_gait``: the gait, not the geometry, fixes
        it). Empty without.
    """

    success: bool
    message: str
    f_px: float
    horizon_v: float
    camera_height_m: float
    K: np.ndarray
    R: np.ndarray
    t: np.ndarray
    H_ground_ref: np.ndarray
    ref_frame: int
    pitch_rad: float = float("nan")
    roll_rad: float = float("nan")
    stature_m: float = 1.70
    width: int = 0
    height: int = 0
    static: bool = True
    sigma: dict = field(default_factory=dict)
    given: tuple = ()
    unobserved: tuple = ()
    assumed: tuple = ()
    inliers: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    rms_px: float = float("nan")
    n_valid: int = 0
    H_ground: np.ndarray = field(default_factory=lambda: np.zeros((0, 3, 3)))
    gait: dict = field(default_factory=dict)

    def summary(self) -> dict[str, Any]:
        """Scalars of the estimate as plain Python values (for reports and YAML comments)."""
        return {"success": bool(self.success), "f_px": float(self.f_px),
                "horizon_v": float(self.horizon_v), "camera_height_m": float(self.camera_height_m),
                "pitch_deg": float(np.degrees(self.pitch_rad)), "roll_deg": float(np.degrees(self.roll_rad)),
                "stature_m": float(self.stature_m), "ref_frame": int(self.ref_frame),
                "sigma": {k: float(v) for k, v in self.sigma.items()}, "given": list(self.given),
                "unobserved": list(self.unobserved),
                "assumed": list(self.assumed), "rms_px": float(self.rms_px),
                "n_valid": int(self.n_valid), "n_inliers": int(np.sum(self.inliers)),
                "message": self.message}


def box_points(boxes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Head (top centre) and foot (bottom centre) points of person boxes.

    Parameters
    ----------
    boxes : ndarray of shape (T, 4)
        ``(u0, v0, u1, v1)`` pixels with an exclusive end (the box covers pixel centres u0 .. u1 - 1),
        so the box's edges are at ``u0 - 0.5`` and ``u1 - 0.5`` (pixel (0, 0) is the centre of the
        top-left pixel).

    Returns
    -------
    head, foot : ndarray of shape (T, 2)
        Pixels (u, v).
    """
    b = np.asarray(boxes, float)
    uc = 0.5 * (b[:, 0] + b[:, 2]) - 0.5
    head = np.stack([uc, b[:, 1] - 0.5], axis=1)
    foot = np.stack([uc, b[:, 3] - 0.5], axis=1)
    return head, foot


def chain_from_pairs(H_pair: np.ndarray, ref_frame: int) -> np.ndarray:
    """Chain pairwise homographies into ``H[t <- ref]`` for every frame.

    Parameters
    ----------
    H_pair : ndarray of shape (T, 3, 3)
        ``H_pair[t]`` maps pixels of frame t-1 to pixels of frame t (``H_pair[0]`` is ignored).
    ref_frame : int

    Returns
    -------
    ndarray of shape (T, 3, 3)
        Pixels of ``ref_frame`` -> pixels of frame t, ``[2, 2] = 1``; NaN beyond a non-finite or
        singular link.
    """
    H_pair = np.asarray(H_pair, float)
    T = len(H_pair)
    out = np.full((T, 3, 3), np.nan)
    out[ref_frame] = np.eye(3)

    def ok(M: np.ndarray) -> bool:
        return bool(np.isfinite(M).all() and abs(np.linalg.det(M)) > 1e-12 * np.abs(M).max() ** 3)

    for t in range(ref_frame + 1, T):
        if not (np.isfinite(out[t - 1]).all() and ok(H_pair[t])):
            break
        out[t] = normalize_homography(H_pair[t] @ out[t - 1])
    for t in range(ref_frame - 1, -1, -1):
        if not (np.isfinite(out[t + 1]).all() and ok(H_pair[t + 1])):
            break
        out[t] = normalize_homography(np.linalg.solve(H_pair[t + 1], out[t + 1]))
    return out


def turning_chain(chain: np.ndarray, max_modulus_dev: float = 2e-3, min_angle_deg: float = 2.0) -> bool:
    """Whether a homography chain is a camera that only turns (a tripod head), not one that travels.

    A camera turning about its centre maps the reference frame to frame t by ``K R_t K^-1``: scaled to
    determinant 1, its eigenvalues have modulus 1 (whatever K is). A travelling camera's ground-plane
    homographies have not.

    Parameters
    ----------
    chain : ndarray of shape (T, 3, 3)
        Homographies pixels of the reference frame -> frame t (NaN rows allowed).
    max_modulus_dev : float
        Largest deviation of an eigenvalue's modulus from 1.
    min_angle_deg : float
        The camera must turn at least this much in some frame (else nothing is shown).

    Returns
    -------
    bool
    """
    turned = 0.0
    n = 0
    for Ht in np.asarray(chain, float):
        if not np.isfinite(Ht).all():
            continue
        d = np.linalg.det(Ht)
        if not np.isfinite(d) or abs(d) < 1e-12:
            return False
        lam = np.linalg.eigvals(Ht / np.cbrt(d))
        if np.max(np.abs(np.abs(lam) - 1.0)) > max_modulus_dev:
            return False
        turned = max(turned, float(np.max(np.abs(np.angle(lam)))))
        n += 1
    return n >= 3 and turned >= np.radians(min_angle_deg)


class _Model:
    """Residuals of the observed person for camera parameters (see the module docstring).

    Two kinds of frame: an *axis* frame has separate head and foot points (the principal axis of a
    silhouette) and gives the 2-D residual of the head-minus-foot vector; a *box* frame has only an
    axis-aligned box, whose centre column is the middle of the (possibly slanted) person, and gives the
    1-D residual of the head row, the ground position being solved so that the predicted segment has
    the box's centre column and bottom row.
    """

    def __init__(self, head: np.ndarray, foot: np.ndarray, is_axis: np.ndarray, width: int, height: int,
                 stature: float, chain: np.ndarray | None, fixed: dict[str, float],
                 chain_sigma: float = 0.01, roll_sigma: float = np.radians(3.0)):
        self.head, self.foot = head, foot
        self.is_axis = is_axis
        self.obs = head - foot
        self.W, self.Hh = width, height
        self.S = stature
        self.chain = chain
        self.fixed = fixed
        self.free = [k for k in ("logf", "pitch", "roll", "logh") if k not in self._fixed_params()]
        self.big = 2.0 * float(np.median(np.linalg.norm(self.obs, axis=1)))
        self.dof_per_frame = np.where(is_axis, 2, 1)
        self.chain_sigma = chain_sigma
        self.roll_sigma = roll_sigma
        self.turning = False                # a camera that only turns: no roll in any frame
        self.pan_sigma = np.radians(0.05)
        self.h_prior: tuple[float, float] | None = None     # (log median, sigma) of the camera height
        # the gait prior (set_gait): her foot in every frame with a box, those frames' chain, the period
        self.gait: dict | None = None

    def set_gait(self, foot: np.ndarray, chain: np.ndarray | None, period: float, target_m: float,
                 log_sigma: float, f0: float, f_log_sigma: float) -> None:
        """Residuals of her step length (log, / ``log_sigma``) against ``target_m`` and of the focal
        length against ``f0`` (log, / ``f_log_sigma``); ``foot`` (T, 2) pixels with NaN rows, ``chain``
        (T, 3, 3) pixels of the reference frame -> frame t (None: a static camera)."""
        self.gait = {"foot": np.asarray(foot, float), "chain": chain, "period": float(period),
                     "target": float(np.log(target_m)), "sigma": float(log_sigma),
                     "f0": float(np.log(f0)), "f_sigma": float(f_log_sigma)}

    def step_m(self, f: float, pitch: float, roll: float, h: float) -> float:
        """Her step length on the ground of these camera parameters, metres (NaN: not measurable)."""
        from .gait import ground_points, step_from_ground

        g = self.gait
        H = level_camera(f, pitch, roll, h, self.W, self.Hh)[3]
        with np.errstate(all="ignore"):
            Ht = H if g["chain"] is None else g["chain"] @ H
            return step_from_ground(ground_points(Ht, g["foot"]), g["period"])

    def gait_residuals(self, f: float, pitch: float, roll: float, h: float) -> np.ndarray:
        """The gait's residuals (step, then focal length when free); empty without the gait prior."""
        if self.gait is None:
            return np.zeros(0)
        g = self.gait
        L = self.step_m(f, pitch, roll, h)
        # not measurable at these parameters (her feet beyond the horizon): no information, not a penalty
        r = [(np.log(L) - g["target"]) / g["sigma"] if np.isfinite(L) and L > 0 else 0.0]
        if "logf" in self.free:
            r.append((np.log(f) - g["f0"]) / g["f_sigma"])
        return np.array(r, float)

    def _fixed_params(self) -> set[str]:
        s = set()
        if "focal_px" in self.fixed:
            s.add("logf")
        if "horizon_v" in self.fixed:
            s.add("pitch")
        if "camera_height_m" in self.fixed:
            s.add("logh")
        return s

    def unpack(self, p: np.ndarray) -> tuple[float, float, float, float]:
        """(f, pitch, roll, h) from the free parameter vector."""
        d = dict(zip(self.free, p))
        f = self.fixed["focal_px"] if "focal_px" in self.fixed else float(np.exp(d["logf"]))
        roll = float(d.get("roll", 0.0))
        if "horizon_v" in self.fixed:
            pitch = pitch_from_horizon(self.fixed["horizon_v"], f, roll, self.Hh)
        else:
            pitch = float(d["pitch"])
        h = self.fixed["camera_height_m"] if "camera_height_m" in self.fixed else float(np.exp(d["logh"]))
        return f, pitch, roll, h

    def pack(self, f: float, pitch: float, roll: float, h: float) -> np.ndarray:
        d = {"logf": np.log(f), "pitch": pitch, "roll": roll, "logh": np.log(h)}
        return np.array([d[k] for k in self.free], float)

    def cameras(self, f: float, pitch: float, roll: float, h: float):
        """K, per-frame R (T', 3, 3), t (T', 3), H (T', 3, 3) (T' = 1 for a static camera)."""
        K, R, t, H = level_camera(f, pitch, roll, h, self.W, self.Hh)
        if self.chain is None:
            return K, R[None], t[None], H[None]
        Ht = self.chain @ H
        Rt, tt = _decompose(Ht, K)
        return K, Rt, tt, Ht

    def chain_residuals(self, f: float, pitch: float, roll: float, h: float) -> np.ndarray:
        """Plane-based self-calibration residuals of a moving camera, in units of ``chain_sigma``.

        Frame t's ground homography ``H[t <- ref] H_ground_ref`` must be ``K [r1 r2 t]`` with
        orthonormal r1, r2: the cosine between ``K^-1 H`` 's first two columns and their relative
        difference in length, per frame, shape (2 T,). Empty for a static camera.
        """
        if self.chain is None:
            return np.zeros(0)
        K, _, _, H = level_camera(f, pitch, roll, h, self.W, self.Hh)
        with np.errstate(all="ignore"):
            M = np.linalg.solve(K, self.chain @ H)
            m1, m2 = M[:, :, 0], M[:, :, 1]
            n1, n2 = np.linalg.norm(m1, axis=1), np.linalg.norm(m2, axis=1)
            c1 = np.einsum("ti,ti->t", m1, m2) / (n1 * n2)
            c2 = (n1 ** 2 - n2 ** 2) / (n1 ** 2 + n2 ** 2)
        if not np.isfinite(self.chain_sigma):
            return np.zeros(0)
        r = np.concatenate([c1, c2]) / self.chain_sigma
        if self.turning:
            # a pan-tilt head keeps the horizon level: frame t's camera x axis is horizontal, i.e.
            # (R_rel,t R_ref)[0, 2] = 0 with R_rel,t = K^-1 H[t <- ref] K (scaled to a rotation)
            Rr = level_camera(f, pitch, roll, h, self.W, self.Hh)[1]
            with np.errstate(all="ignore"):
                Rel = np.linalg.solve(K, self.chain) @ K
                Rel /= np.cbrt(np.linalg.det(Rel))[:, None, None]
                r = np.concatenate([r, (Rel[:, 0, :] @ Rr[:, 2]) / self.pan_sigma])
        return np.where(np.isfinite(r), r, 1e3)

    def _segment(self, K, R, t, Hinv, foot):
        """Project the vertical segment standing on the ground below pixel ``foot``: (uf, uh, ok)."""
        fh = np.c_[foot, np.ones(len(foot))]
        g = np.einsum("tij,tj->ti", Hinv, fh) if Hinv.shape[0] > 1 else fh @ Hinv[0].T
        X = g[:, :2] / g[:, 2:3]
        if R.shape[0] == 1:
            cf = X @ R[0, :, :2].T + t[0]
            ch = cf + self.S * R[0, :, 2]
        else:
            cf = np.einsum("tij,tj->ti", R[:, :, :2], X) + t
            ch = cf + self.S * R[:, :, 2]
        uf = (cf @ K.T)[:, :2] / cf[:, 2:3]
        uh = (ch @ K.T)[:, :2] / ch[:, 2:3]
        ok = np.isfinite(uh).all(axis=1) & np.isfinite(uf).all(axis=1) & (cf[:, 2] > 1e-3) & (ch[:, 2] > 1e-3)
        return uf, uh, ok

    def residuals_of(self, f: float, pitch: float, roll: float, h: float) -> np.ndarray:
        """(T, 2) residuals, pixels: axis frames (du, dv) of head-minus-foot; box frames (dv_head, 0)."""
        K, R, t, H = self.cameras(f, pitch, roll, h)
        with np.errstate(all="ignore"):
            Hinv = np.linalg.inv(H)
            uf, uh, ok = self._segment(K, R, t, Hinv, self.foot)
            r = (uh - uf) - self.obs
            box = ~self.is_axis
            if box.any():
                foot = self.foot.copy()
                for _ in range(2):       # the box's centre column is the segment's middle
                    ufb, uhb, okb = self._segment(K, R, t, Hinv, foot)
                    slant = np.where(np.isfinite(uhb[:, 0] - ufb[:, 0]), uhb[:, 0] - ufb[:, 0], 0.0)
                    foot[:, 0] = self.foot[:, 0] - 0.5 * slant
                ufb, uhb, okb = self._segment(K, R, t, Hinv, foot)
                rb = np.c_[uhb[:, 1] - self.head[:, 1], np.zeros(len(foot))]
                r = np.where(box[:, None], rb, r)
                ok = np.where(box, okb, ok)
        bad = ~(ok & np.isfinite(r).all(axis=1))
        r[bad] = self.big
        return r

    def residuals(self, p: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
        """Person residuals (pixels) of the frames in ``mask``, then the chain residuals."""
        q = self.unpack(p)
        r = self.residuals_of(*q)
        ax = self.is_axis
        if mask is not None:
            r, ax = r[mask], ax[mask]
        prior = np.array([q[2] / self.roll_sigma]) if "roll" in self.free else np.zeros(0)
        if self.h_prior is not None and "logh" in self.free:
            prior = np.append(prior, (np.log(q[3]) - self.h_prior[0]) / self.h_prior[1])
        return np.concatenate([r[:, 0], r[ax, 1], self.chain_residuals(*q), prior, self.gait_residuals(*q)])

    def prior_cost(self, f: float, pitch: float, roll: float, h: float) -> float:
        """Squared residuals of the camera-height prior and the gait (0 without them)."""
        c = float(np.sum(self.gait_residuals(f, pitch, roll, h) ** 2))
        if self.h_prior is None or "logh" not in self.free:
            return c
        return c + float(((np.log(h) - self.h_prior[0]) / self.h_prior[1]) ** 2)

    def frame_errors(self, p: np.ndarray) -> np.ndarray:
        """Per-frame residual size in units where the median is about one sigma."""
        r = self.residuals_of(*self.unpack(p))
        e = np.linalg.norm(r, axis=1)
        return np.where(self.is_axis, e / 1.1774, e / 0.6745)


def _decompose(H: np.ndarray, K: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Cameras of ground homographies: ``K^-1 H = s [r1 r2 t]`` (Gram-Schmidt on r1, r2; the sign
    of s puts the camera above the ground). H (T, 3, 3) -> R (T, 3, 3), t (T, 3)."""
    M = np.linalg.solve(K, H)
    m1, m2, m3 = M[:, :, 0], M[:, :, 1], M[:, :, 2]
    n1, n2 = np.linalg.norm(m1, axis=1), np.linalg.norm(m2, axis=1)
    r1 = m1 / n1[:, None]
    q = m2 - np.einsum("ti,ti->t", r1, m2)[:, None] * r1
    r2 = q / np.linalg.norm(q, axis=1)[:, None]
    r3 = np.cross(r1, r2)
    t = m3 / (0.5 * (n1 + n2))[:, None]
    flip = np.einsum("ti,ti->t", r3, t) > 0          # camera centre z = -r3 . t must be positive
    sg = np.where(flip, -1.0, 1.0)[:, None]
    R = np.stack([r1 * sg, r2 * sg, r3], axis=-1)
    return R, t * sg


def _autocorr_time(r: np.ndarray) -> float:
    """Integrated autocorrelation time of a (n, 2) residual series (1 = independent)."""
    n = len(r)
    if n < 8:
        return 1.0
    taus = []
    for c in range(r.shape[1]):
        x = r[:, c] - r[:, c].mean()
        v = x @ x
        if v <= 0:
            continue
        tau = 1.0
        for lag in range(1, min(n // 4, 60)):
            rho = (x[:-lag] @ x[lag:]) / v
            if rho <= 0.05:
                break
            tau += 2.0 * rho
        taus.append(tau)
    return float(np.clip(max(taus) if taus else 1.0, 1.0, max(1.0, n / 10.0)))


def _stats_message(head: np.ndarray, foot: np.ndarray) -> str:
    """A sentence on how much the person moves in the image (for failure messages)."""
    hpx = np.linalg.norm(head - foot, axis=1)
    du = np.ptp(foot[:, 0])
    dv = np.ptp(foot[:, 1])
    ratio = np.percentile(hpx, 95) / max(np.percentile(hpx, 5), 1e-9)
    return (f"the person's feet span {du:.0f} px across and {dv:.0f} px down the image and their "
            f"height in the image varies {ratio:.2f}x")


def estimate_camera(boxes: np.ndarray, width: int, height: int, *, stature_m: float = 1.70,
                    static: bool = True, H_pair: np.ndarray | None = None,
                    partial: dict | None = None, ref_frame: int | None = None,
                    assume_focal_px: float | None = None, config: EstimateConfig | None = None,
                    axes: np.ndarray | None = None, assumed_keys: tuple = ()) -> CameraEstimate:
    """Estimate focal length, horizon and camera height from a person's boxes.

    Parameters
    ----------
    boxes : ndarray of shape (T, 4)
        The target person's box per frame, ``(u0, v0, u1, v1)`` pixels of the original video (exclusive
        end, see :func:`box_points`); NaN rows where the person is not found. The box should be tight
        on the body: its top is taken as the top of the head, its bottom as the soles.
    width, height : int
        Image size, pixels.
    stature_m : float
        The person's assumed height, metres (sets the metric scale: the camera height scales with it).
    static : bool
        True for a fixed camera. False needs ``H_pair``.
    H_pair : ndarray of shape (T, 3, 3), optional
        Dominant-plane (ground) homographies, pixels of frame t-1 -> frame t (``H_pair[0]`` ignored).
        With ``static=True`` it is ignored.
    partial : dict, optional
        Known values, any of ``focal_px`` (pixels), ``horizon_v`` (row at the centre column, pixels),
        ``camera_height_m`` (metres); they are held fixed.
    assume_focal_px : float, optional
        Used only when the clip does not determine the focal length (the usual case for a static
        camera seen from a few metres up: the focal length trades off against the distance): the
        estimate is redone with this focal length held, succeeds if the rest is determined, and says
        so (``assumed == ("focal_px",)`` and the message). Horizon and camera height depend little on
        it (a 20 % error in focal length moves them by about 1 px and 1 % on the synthetic scenes).
        None: report the focal length as missing instead.
    ref_frame : int, optional
        Frame whose camera the estimate describes. Default: 0 for a static camera, else the valid frame
        nearest the middle of the valid ones (shortest chains).
    config : EstimateConfig, optional
    axes : ndarray of shape (T, 4), optional
        ``(head_u, head_v, foot_u, foot_v)`` pixels: the person's principal axis where it is known (the
        silhouette's at leg crossings, :func:`keypose_flow.calibration.silhouette.silhouette_axes`),
        NaN elsewhere. With at least ``config.min_axis_frames`` finite rows, only those frames are fitted,
        with 2-D head-minus-foot residuals (the lean shows the vertical vanishing point); the boxes of
        the other frames are not used. Fewer: ignored (the boxes are fitted).
    assumed_keys : tuple of str
        Keys of ``partial`` that are the caller's guesses, not the user's knowledge: held like the
        others, but reported as ``assumed`` (and in the message as "assumed: ..."), not as ``given``.

    Returns
    -------
    CameraEstimate
        ``success=False`` with a message naming what is missing when the clip does not determine the
        camera (too few frames, a person at one depth, a level camera, ...).

    Raises
    ------
    ValueError
        Malformed arguments (shapes, unknown ``partial`` keys, non-positive values, moving camera
        without ``H_pair``).
    """
    cfg = config or EstimateConfig()
    boxes = np.asarray(boxes, float)
    if boxes.ndim != 2 or boxes.shape[1] != 4:
        raise ValueError(f"estimate_camera: boxes must be (T, 4) (u0, v0, u1, v1), got {boxes.shape}")
    width, height = int(width), int(height)
    if width <= 0 or height <= 0:
        raise ValueError(f"estimate_camera: image size must be positive, got {width}x{height}")
    if not stature_m > 0:
        raise ValueError(f"estimate_camera: stature_m must be positive metres, got {stature_m}")
    partial = dict(partial or {})
    bad = sorted(set(partial) - set(PARTIAL_KEYS))
    if bad:
        raise ValueError(f"estimate_camera: unknown partial key(s) {bad}; allowed: {list(PARTIAL_KEYS)}")
    fixed = {k: float(v) for k, v in partial.items() if v is not None}
    guessed = tuple(sorted({str(k) for k in assumed_keys}))
    if set(guessed) - set(fixed):
        raise ValueError(f"estimate_camera: assumed_keys {sorted(set(guessed) - set(fixed))} are not in partial "
                         f"{sorted(fixed)}: an assumed value must be given in partial too")
    known = tuple(k for k in sorted(fixed) if k not in guessed)
    for k in ("focal_px", "camera_height_m"):
        if k in fixed and not (np.isfinite(fixed[k]) and fixed[k] > 0):
            raise ValueError(f"estimate_camera: partial {k} must be positive, got {fixed[k]}")
    if "horizon_v" in fixed and not np.isfinite(fixed["horizon_v"]):
        raise ValueError("estimate_camera: partial horizon_v must be finite")
    T = len(boxes)
    if not static:
        if H_pair is None:
            raise ValueError("estimate_camera: a moving camera (static=False) needs H_pair (T, 3, 3), the "
                             "ground homographies between consecutive frames (e.g. from "
                             "keypose_flow.registration), or static=True for a camera that barely moves")
        H_pair = np.asarray(H_pair, float)
        if H_pair.shape != (T, 3, 3):
            raise ValueError(f"estimate_camera: H_pair must be ({T}, 3, 3) like boxes, got {H_pair.shape}")
    good_box = np.isfinite(boxes).all(axis=1) & (boxes[:, 3] - boxes[:, 1] > 2) & (boxes[:, 2] > boxes[:, 0])
    with np.errstate(invalid="ignore"):     # a box cut by the image border does not reach head or feet
        clipped = good_box & ((boxes[:, 0] < 1) | (boxes[:, 1] < 1) | (boxes[:, 2] > width - 1) |
                              (boxes[:, 3] > height - 1))
    good_box &= ~clipped
    if ref_frame is None:
        idx = np.nonzero(good_box)[0]
        ref_frame = 0 if (static or len(idx) == 0) else int(idx[np.argmin(np.abs(idx - np.median(idx)))])
    ref_frame = int(ref_frame)
    if not 0 <= ref_frame < max(T, 1):
        raise ValueError(f"estimate_camera: ref_frame {ref_frame} outside 0..{T - 1}")
    chain = None if static else chain_from_pairs(H_pair, ref_frame)
    valid = good_box.copy()
    if chain is not None:
        valid &= np.isfinite(chain).all(axis=(1, 2))
    head, foot = box_points(boxes)
    is_axis = np.zeros(T, bool)        # box frames unless axes are given (see _Model: axis frames)
    if axes is not None:
        axes = np.asarray(axes, float)
        if axes.shape != (T, 4):
            raise ValueError(f"estimate_camera: axes must be ({T}, 4) (head_u, head_v, foot_u, foot_v) like "
                             f"boxes, got {axes.shape}")
        has = np.isfinite(axes).all(axis=1) & (axes[:, 3] - axes[:, 1] > 2)
        if chain is not None:
            has &= np.isfinite(chain).all(axis=(1, 2))
        if has.sum() >= cfg.min_axis_frames:
            head = np.where(has[:, None], axes[:, :2], head)
            foot = np.where(has[:, None], axes[:, 2:], foot)
            is_axis = has
            valid = has
    nan3 = np.full((3, 3), np.nan)

    def fail(msg: str, unobserved: tuple = (), **kw) -> CameraEstimate:
        return CameraEstimate(
            success=False, message=msg, f_px=float(kw.get("f", np.nan)), horizon_v=float(kw.get("hv", np.nan)),
            camera_height_m=float(kw.get("h", np.nan)), K=nan3, R=nan3, t=np.full(3, np.nan),
            H_ground_ref=nan3, ref_frame=ref_frame, pitch_rad=float(kw.get("pitch", np.nan)),
            roll_rad=float(kw.get("roll", np.nan)), stature_m=float(stature_m), width=width, height=height,
            static=bool(static), sigma=kw.get("sigma", {}), given=known, assumed=guessed,
            unobserved=tuple(unobserved), inliers=kw.get("inliers", np.zeros(T, bool)),
            rms_px=float(kw.get("rms", np.nan)), n_valid=int(valid.sum()), H_ground=np.full((T, 3, 3), np.nan))

    missing_all = tuple(k for k in PARTIAL_KEYS if k not in fixed)
    min_n = cfg.min_axis_frames if is_axis.any() else cfg.min_frames
    if valid.sum() < min_n:
        cut = f", {int(clipped.sum())} cut by the image border" if clipped.any() else ""
        return fail(f"too few frames with a person box ({int(valid.sum())} of {T}{cut}; need {min_n}) "
                    f"to estimate the camera; give ground points in camera.yaml, or "
                    + ", ".join(_ADVICE[k] for k in missing_all), missing_all)
    vi = np.nonzero(valid)[0]
    model = _Model(head[vi], foot[vi], is_axis[vi], width, height, float(stature_m),
                   None if chain is None else chain[vi], fixed, cfg.chain_sigma, np.radians(cfg.roll_sigma_deg))
    hpx = np.linalg.norm(model.obs, axis=1)
    tau_cost = max(3.0, 0.08 * float(np.median(hpx)))
    # a camera that only turns? (K-free eigenvalue test now; the rotation test with the fitted K below)
    pan = chain is not None and turning_chain(chain[vi], cfg.pan_max_modulus_dev, cfg.pan_min_angle_deg)
    model.pan_sigma = np.radians(cfg.pan_sigma_deg)
    prior_on = bool(np.isfinite(cfg.height_prior_m) and cfg.height_prior_m > 0)
    if prior_on:
        if not cfg.height_prior_sigma > 0:
            raise ValueError(f"estimate_camera: height_prior_sigma must be positive, got {cfg.height_prior_sigma}")
        model.h_prior = (float(np.log(cfg.height_prior_m)), float(cfg.height_prior_sigma))
    gait_on = bool(np.isfinite(cfg.gait_period) and cfg.gait_period > 0)
    if gait_on:
        if not (cfg.gait_log_sigma > 0 and cfg.gait_focal_log_sigma > 0 and cfg.gait_step_per_stature > 0):
            raise ValueError("estimate_camera: gait_step_per_stature, gait_log_sigma and gait_focal_log_sigma "
                             f"must be positive, got {cfg.gait_step_per_stature}, {cfg.gait_log_sigma}, "
                             f"{cfg.gait_focal_log_sigma}")
        # every frame with a box (not only the axis frames): the step needs a continuous track
        gfoot = np.where((good_box & (np.isfinite(chain).all(axis=(1, 2)) if chain is not None else good_box))[:, None],
                         box_points(boxes)[1], np.nan)
        # two strides with a foot point at least (a clip with her seen for less says nothing about her steps)
        gait_on = int(np.isfinite(gfoot).all(axis=1).sum()) >= 4 * cfg.gait_period
        if gait_on:
            model.set_gait(gfoot, chain, cfg.gait_period, cfg.gait_step_per_stature * float(stature_m),
                           cfg.gait_log_sigma, float(assume_focal_px or max(width, height)), cfg.gait_focal_log_sigma)

    # --- coarse consensus search (truncated quadratic cost) on at most 60 frames ---
    sub = np.unique(np.linspace(0, len(vi) - 1, min(len(vi), 60)).round().astype(int))
    coarse = _Model(head[vi][sub], foot[vi][sub], is_axis[vi][sub], width, height, float(stature_m),
                    None if chain is None else chain[vi][sub], fixed, cfg.chain_sigma, np.radians(cfg.roll_sigma_deg))
    L = max(width, height)
    f_grid = [fixed["focal_px"]] if "focal_px" in fixed else list(np.geomspace(0.3, 4.0, 10) * L)
    p_grid = [None] if "horizon_v" in fixed else list(np.radians(np.arange(-15.0, 46.0, 5.0)))
    h_grid = [fixed["camera_height_m"]] if "camera_height_m" in fixed else list(np.geomspace(0.4, 25.0, 10))
    cands = []
    for f in f_grid:
        for ph in p_grid:
            pitch = pitch_from_horizon(fixed["horizon_v"], f, 0.0, height) if ph is None else ph
            for h in h_grid:
                e2 = np.sum(coarse.residuals_of(f, pitch, 0.0, h) ** 2, axis=1)
                c2 = coarse.chain_residuals(f, pitch, 0.0, h) ** 2
                cands.append((float(np.minimum(e2, tau_cost ** 2).sum() + np.minimum(c2, 9.0).sum()
                                    + model.prior_cost(f, pitch, 0.0, h)), f, pitch, h))
    cands.sort(key=lambda c: c[0])

    lo = {"logf": np.log(0.05 * L), "pitch": -np.pi / 2.5, "roll": -np.pi / 4, "logh": np.log(0.02)}
    hi = {"logf": np.log(30.0 * L), "pitch": np.pi / 2.2, "roll": np.pi / 4, "logh": np.log(500.0)}
    lb = np.array([lo[k] for k in model.free])
    ub = np.array([hi[k] for k in model.free])

    def clip(p):
        return np.clip(p, lb + 1e-9, ub - 1e-9)

    best = None
    n = len(vi)
    for _, f, pitch, h in cands[:3]:
        p0 = clip(model.pack(f, pitch, 0.0, h))
        if len(p0) == 0:
            res_p = p0
        else:
            r = least_squares(model.residuals, p0, bounds=(lb, ub), loss="soft_l1",
                              f_scale=tau_cost / 2.0, method="trf", x_scale="jac", max_nfev=100)
            res_p = r.x
        e = model.frame_errors(res_p) * 0.6745
        c2 = model.chain_residuals(*model.unpack(res_p)) ** 2
        score = float(np.minimum(e ** 2, tau_cost ** 2).sum() + np.minimum(c2, 9.0).sum()
                      + model.prior_cost(*model.unpack(res_p)))
        if best is None or score < best[0]:
            best = (score, res_p)
    p = best[1]
    chain_note = ""
    if pan and len(p):
        # with the fitted K, is every K^-1 H[t <- ref] K a rotation? (a camera gliding over the ground
        # at constant height also has unit-modulus eigenvalues, but not rotations)
        K0 = level_camera(*model.unpack(p), width, height)[0]
        with np.errstate(all="ignore"):
            M = np.linalg.solve(K0, chain[vi]) @ K0
            M /= np.cbrt(np.linalg.det(M))[:, None, None]
            rot_dev = float(np.nanmax(np.linalg.norm(M @ np.swapaxes(M, 1, 2) - np.eye(3), axis=(1, 2))))
        if rot_dev < cfg.pan_max_rotation_dev:
            model.turning = True
            chain_note = "; the camera only turns (a tripod head): its horizon taken as level in every frame"
            p = least_squares(model.residuals, clip(p), bounds=(lb, ub), loss="soft_l1", f_scale=tau_cost / 2.0,
                              method="trf", x_scale="jac", max_nfev=100).x
    if chain is not None and len(p):
        turning, model.turning = model.turning, False       # the ground-plane part of the chain only
        dev = float(np.sqrt(np.mean((model.chain_residuals(*model.unpack(p)) * model.chain_sigma) ** 2)))
        model.turning = turning
        if dev > cfg.chain_max_dev:
            model.chain_sigma = np.inf
            chain_note = (f"; the homography chain does not fit a camera over a ground plane (deviation "
                          f"{dev:.2f}), used for the camera motion only")
            r = least_squares(model.residuals, clip(p), bounds=(lb, ub), loss="soft_l1",
                              f_scale=tau_cost / 2.0, method="trf", x_scale="jac", max_nfev=100)
            p = r.x
        elif dev > model.chain_sigma:
            model.chain_sigma = dev

    # --- inliers and plain least squares on them ---
    inl = np.ones(n, bool)
    for _ in range(2):
        e = model.frame_errors(p)
        sig = max(0.5, float(np.median(e[inl])))
        inl = e < cfg.inlier_sigmas * sig
        if inl.sum() < max(min_n, cfg.min_inlier_fraction * n):
            break
        if len(p):
            r = least_squares(model.residuals, clip(p), args=(inl,), bounds=(lb, ub), method="trf",
                              x_scale="jac", max_nfev=100)
            p = r.x
    f, pitch, roll, h = model.unpack(p)
    inliers = np.zeros(T, bool)
    inliers[vi[inl]] = True
    rin = model.residuals_of(f, pitch, roll, h)[inl]
    rms = float(np.sqrt(np.sum(rin ** 2) / max(1, model.dof_per_frame[inl].sum())))
    hv = horizon_row(f, pitch, roll, height)
    common = dict(f=f, hv=hv, h=h, pitch=pitch, roll=roll, inliers=inliers, rms=rms)
    if inl.sum() < max(min_n, cfg.min_inlier_fraction * n):
        return fail(f"the person boxes do not agree with any camera: only {int(inl.sum())} of {n} frames "
                    f"fit (the boxes may follow several people or be loose); check the person track or give "
                    "ground points in camera.yaml", missing_all, **common)

    # --- uncertainty of the derived quantities ---
    sd_geo = np.full(3, np.inf)
    f_rel_tol = max(cfg.max_rel_sigma_focal, cfg.max_rel_sigma_focal_gait) if gait_on else cfg.max_rel_sigma_focal
    sigma = {k: 0.0 for k in PARTIAL_KEYS}
    if len(p):
        eps = 1e-6
        base = model.residuals(p, inl)
        J = np.empty((len(base), len(p)))
        derived0 = np.array([f, hv, h])
        G = np.empty((3, len(p)))
        for j in range(len(p)):
            dp = np.zeros(len(p))
            dp[j] = eps * max(1.0, abs(p[j]))
            J[:, j] = (model.residuals(p + dp, inl) - base) / dp[j]
            f2, pi2, ro2, h2 = model.unpack(p + dp)
            G[:, j] = (np.array([f2, horizon_row(f2, pi2, ro2, height), h2]) - derived0) / dp[j]
        dof = max(1, J.shape[0] - len(p))
        s2 = float(base @ base) / dof
        s2 = max(s2, 0.25)       # boxes are quantised to pixels: never trust a sub-half-pixel fit
        tau = _autocorr_time(rin)
        # the gait's rows (last) are in units of their own sigma: the pixel residuals' noise scale
        # s2 tau must not inflate them (it would make a x/÷ 1.12 step prior a x/÷ 1.6 one)
        ng = len(model.gait_residuals(*model.unpack(p)))
        if ng:
            J[-ng:] /= np.sqrt(s2 * tau)

        def derived_sd(cols: list[int], rows: slice = slice(None)) -> np.ndarray:
            Jc, Gc = J[rows][:, cols], G[:, cols]
            JTJ = Jc.T @ Jc
            d = np.sqrt(np.maximum(np.diag(JTJ), 1e-300))
            lam, V = np.linalg.eigh(JTJ / np.outer(d, d))
            # a direction the data does not constrain gets a huge (not a dropped) variance
            lam = np.maximum(lam, 1e-12 * max(float(lam.max()), 1e-300))
            cov = (V / lam) @ V.T / np.outer(d, d) * s2 * tau
            return np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", Gc, cov, Gc), 0.0))

        sd = derived_sd(list(range(len(p))))
        # the focal length's sigma without the gait's rows: does the geometry alone determine it?
        sd_geo = derived_sd(list(range(len(p))), slice(0, len(J) - ng)) if ng else sd
        for k, v in zip(PARTIAL_KEYS, sd):
            if k not in fixed:
                sigma[k] = float(v)
        if "logf" in model.free and not sigma["focal_px"] <= f_rel_tol * f:
            # focal length not determined: judge horizon and height as they would be with it given
            sdc = derived_sd([j for j, k in enumerate(model.free) if k != "logf"])
            for k, v in zip(PARTIAL_KEYS[1:], sdc[1:]):
                if k not in fixed:
                    sigma[k] = float(v)
    common["sigma"] = sigma
    unobs = []
    if "focal_px" not in fixed and not sigma["focal_px"] <= f_rel_tol * f:
        unobs.append("focal_px")
    # the horizon's tolerance is an angle; with the focal length undetermined, at a typical focal length
    f_tol = float(assume_focal_px or L) if unobs[:1] == ["focal_px"] else f
    # with a prior on the camera height, the posterior sigmas of horizon and height are reported, not
    # judged (the prior determines them) — but a person who never changes depth still shows no horizon
    judge = not (prior_on and "camera_height_m" not in fixed)
    if judge and "horizon_v" not in fixed and \
            not sigma["horizon_v"] <= f_tol * np.tan(np.radians(cfg.max_sigma_pitch_deg)):
        unobs.append("horizon_v")
    if chain is None and "horizon_v" not in fixed and "horizon_v" not in unobs:
        fv = foot[vi][inl, 1]
        if float(np.percentile(fv, 95) - np.percentile(fv, 5)) < cfg.min_foot_spread_px:
            unobs.append("horizon_v")       # the person never changes depth: nothing shows the horizon
    if judge and "camera_height_m" not in fixed and not sigma["camera_height_m"] <= cfg.max_rel_sigma_height * h:
        unobs.append("camera_height_m")
    if "focal_px" not in fixed and "focal_px" not in unobs and not (MIN_FOCAL * L < f < 15 * L):
        # fields of view over 90 deg across the longer side (an ultra-wide lens, whose distortion the
        # pinhole model lacks anyway) or under 4 deg: the person's boxes alone do not make that credible
        # (the gait's box-height changes fit a wide lens's perspective: stress w25's f = 122 +- 2 px at
        # 320 px, true 654); the focal length is then assumed and said so — give focal_px for such a lens
        unobs.insert(0, "focal_px")
    desc = (f"f = {f:.0f} +- {sigma['focal_px']:.0f} px, horizon at v = {hv:.1f} +- {sigma['horizon_v']:.1f} px, "
            f"camera height {h:.2f} +- {sigma['camera_height_m']:.2f} m (stature {stature_m:.2f} m), "
            f"pitch {np.degrees(pitch):.1f} deg, roll {np.degrees(roll):.1f} deg; {int(inl.sum())} of "
            f"{n} frames fit, RMS {rms:.1f} px{chain_note}"
            + (f"; camera height prior {cfg.height_prior_m:.2f} m x/÷ {np.exp(cfg.height_prior_sigma):.2f}"
               if prior_on and "camera_height_m" not in fixed else ""))
    gait = {}
    step = float(model.step_m(f, pitch, roll, h)) if gait_on else float("nan")
    if np.isfinite(step):
        gait = {"period": float(cfg.gait_period), "step_m": step, "step_per_stature": step / float(stature_m),
                "focal_from_gait": bool("logf" in model.free and not sd_geo[0] <= cfg.max_rel_sigma_focal * f)}
        desc += (f"; her steps {step:.2f} m = {step / stature_m:.2f} x stature every {cfg.gait_period:.1f} frames "
                 f"(gait prior {cfg.gait_step_per_stature:.3f} x/÷ {np.exp(cfg.gait_log_sigma):.2f}"
                 + (", which fixes the focal length" if gait["focal_from_gait"] else "") + ")")
    if "focal_px" in unobs and assume_focal_px is not None:
        # the rest is judged again with the focal length held (thresholds depend on it)
        if not assume_focal_px > 0:
            raise ValueError(f"estimate_camera: assume_focal_px must be positive, got {assume_focal_px}")
        # held like a given value, reported as assumed (the message says so, built once)
        est = estimate_camera(boxes, width, height, stature_m=stature_m, static=static, H_pair=H_pair,
                              partial={**fixed, "focal_px": float(assume_focal_px)}, ref_frame=ref_frame,
                              config=cfg, axes=axes, assumed_keys=(*guessed, "focal_px"))
        if est.success:
            est.message = (f"the person's motion does not determine the focal length (+-{sigma['focal_px']:.0f} px); "
                           f"ASSUMED focal_px = {assume_focal_px:.0f} (give focal_px in camera.yaml to replace it). "
                           + est.message)
        else:
            est.unobserved = tuple(sorted(set(est.unobserved) | {"focal_px"}))
            est.message = (f"the person's motion determines neither the focal length (+-{sigma['focal_px']:.0f} px) "
                           f"nor, with focal_px = {assume_focal_px:.0f} assumed, the rest: " + est.message)
        return est
    if unobs:
        why = _stats_message(model.head[inl], model.foot[inl])
        return fail(f"the person's motion does not determine {', '.join(unobs)} ({why}; best fit: {desc}). "
                    f"Give " + " and ".join(_ADVICE[k] for k in unobs) + " in camera.yaml (or as "
                    "partial=), or four ground points", tuple(unobs), **common)
    K, R, t, H = level_camera(f, pitch, roll, h, width, height)
    if chain is None:
        Hall = np.repeat(H[None], T, axis=0)
    else:
        with np.errstate(all="ignore"):
            Hall = normalize_homography(chain @ H)
    said = ([f"assumed: {', '.join(guessed)}"] if guessed else []) + ([f"given: {', '.join(known)}"] if known else [])
    given = f" ({'; '.join(said)})" if said else ""
    return CameraEstimate(
        success=True, message=f"estimated from the person{given}: {desc}", f_px=float(f), horizon_v=float(hv),
        camera_height_m=float(h), K=K, R=R, t=t, H_ground_ref=H, ref_frame=ref_frame, pitch_rad=float(pitch),
        roll_rad=float(roll), stature_m=float(stature_m), width=width, height=height, static=bool(static),
        sigma=sigma, given=known, assumed=guessed, unobserved=(), inliers=inliers, rms_px=rms,
        n_valid=int(valid.sum()), H_ground=Hall, gait=gait)
