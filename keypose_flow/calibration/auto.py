"""What the automatic calibration measures in a clip besides the person's boxes.

:func:`person_measurements` is the one place the callers (``source/video``, ``keypose-flow calibrate``,
a camera.yaml without ground points) get them from, so all three estimate the same camera:

- a moving camera: the background's homography chain over keyframes
  (:func:`keypose_flow.calibration.chain.keyframe_chain`; ``chain="pairs"``: frame-to-frame homographies,
  :func:`keypose_flow.persons.pair_homographies`, the method before 2026-12-18c);
- a static camera with a walking person: her silhouette's principal axis at the leg crossings
  (:func:`keypose_flow.calibration.silhouette.silhouette_axes`; ``silhouettes=False``: boxes only).
  Not for a person who stays in place (``hold``: a golfer has no gait, and her boxes are one box).

:func:`auto_camera` is the one place the fallbacks live (``source/video`` and ``keypose-flow calibrate``):
the measurements fitted strictly, then loosely (``camera_uncertain``), a static camera's silhouette axes
before her boxes, and last a camera at eye height (``camera_assumed``).
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from .estimate import CameraEstimate, EstimateConfig, estimate_camera
from .gait import GaitMeasure

__all__ = ["person_measurements", "gait_measure", "auto_camera", "AutoCamera", "CHAINS"]

CHAINS = ("keyframes", "pairs")


def person_measurements(frames: np.ndarray, boxes: np.ndarray, static: bool, *, hold: bool = False,
                        chain: str = "keyframes", silhouettes: bool = True
                        ) -> tuple[np.ndarray | None, np.ndarray | None]:
    """``H_pair`` and ``axes`` for :func:`keypose_flow.calibration.estimate_camera`.

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3)
        uint8 BGR frames.
    boxes : ndarray of shape (T, 4)
        The person's boxes, pixels of ``frames``; NaN rows where she is not found.
    static : bool
        The camera is fixed.
    hold : bool
        The person stays in place (golf): no silhouette axes.
    chain : {"keyframes", "pairs"}
    silhouettes : bool

    Returns
    -------
    H_pair : ndarray of shape (T, 3, 3) or None
        Pixels of frame t-1 -> frame t (None for a static camera).
    axes : ndarray of shape (T, 4) or None
        ``(head_u, head_v, foot_u, foot_v)`` at leg crossings, NaN elsewhere (None: not measured).
    """
    if chain not in CHAINS:
        raise ValueError(f"person_measurements: chain must be one of {CHAINS}, got {chain!r}")
    H_pair = axes = None
    if not static:
        if chain == "keyframes":
            from .chain import keyframe_chain
            H_pair = keyframe_chain(frames, boxes)
        else:
            from ..persons import pair_homographies
            H_pair = pair_homographies(frames, boxes)
    elif silhouettes and not hold and np.isfinite(np.asarray(boxes, float)).all(axis=1).any():
        from .silhouette import silhouette_axes
        axes = silhouette_axes(frames, boxes)["axes"]
    return H_pair, axes


def gait_measure(frames: np.ndarray, boxes: np.ndarray, fps: float | None, *, hold: bool = False
                 ) -> GaitMeasure | None:
    """Her step period for :func:`auto_camera`'s gait prior
    (:func:`keypose_flow.calibration.gait.step_period`); None for a person who stays in place (``hold``:
    a golfer has no gait) or without a frame rate.

    Parameters
    ----------
    frames : ndarray of shape (T, H, W, 3)
    boxes : ndarray of shape (T, 4)
        Her boxes, pixels of ``frames``; NaN rows where she is not found.
    fps : float or None
    hold : bool

    Returns
    -------
    GaitMeasure or None
    """
    if hold or not fps or not np.isfinite(np.asarray(boxes, float)).all(axis=1).any():
        return None
    from .gait import step_period
    return step_period(frames, boxes, float(fps))


@dataclass
class AutoCamera:
    """What :func:`auto_camera` chose.

    Attributes
    ----------
    estimate : CameraEstimate
        ``success`` False only when even the eye-height camera could not be fitted (no person boxes).
    warnings : list of (code, message, details)
        ``camera_uncertain`` / ``camera_assumed`` findings for the caller to raise.
    measurements : str
        What the camera was fitted to: ``"axes"`` (a static camera's silhouette axes at the leg
        crossings), ``"boxes"`` (her boxes; with a moving camera also the homography chain).
    tier : str
        ``"strict"`` (within the tolerances), ``"loose"`` (within 3x: ``camera_uncertain``), ``"prior"``
        (a camera-height prior combined with the clip: ``camera_assumed``), ``"eye"`` (the horizon
        through her eyes: ``camera_assumed``) or ``"failed"``.
    """

    estimate: CameraEstimate
    warnings: list = field(default_factory=list)
    measurements: str = "boxes"
    tier: str = "failed"


#: a hand-held camera at eye height: its height / the person's stature (the eyes ~6 % below the top)
EYE_HEIGHT = 0.94
#: the prior step's fit is refused when its camera height lies further than this many prior sigmas
#: from the prior's median (the clip and the prior disagree: a model check, not a tolerance)
PRIOR_MAX_SIGMAS = 2.5


def _gait_finding(out: AutoCamera) -> AutoCamera:
    """Add ``camera_from_gait`` when the estimate's focal length rests on the gait prior."""
    g = out.estimate.gait
    if g.get("focal_from_gait"):
        e = out.estimate
        out.warnings.append((
            "camera_from_gait", f"the focal length f = {e.f_px:.0f} +- {e.sigma.get('focal_px', float('nan')):.0f} px "
            f"comes from the person's gait (a step every {g['period']:.1f} frames; steps assumed 0.49 x stature "
            f"x/÷ 1.12, CMU walking trials; hers {g['step_per_stature']:.2f} x on the fitted ground), not from the "
            "geometry: positions and distances scale with it; give focal_px in camera.yaml to replace it",
            {"f_px": float(e.f_px), "sigma_f_px": float(e.sigma.get("focal_px", float("nan"))), **g}))
    return out


def _loose(cfg: EstimateConfig) -> EstimateConfig:
    return replace(cfg, max_sigma_pitch_deg=3 * cfg.max_sigma_pitch_deg,
                   max_rel_sigma_height=3 * cfg.max_rel_sigma_height)


def auto_camera(boxes: np.ndarray, width: int, height: int, *, stature_m: float, static: bool,
                H_pair: np.ndarray | None = None, axes: np.ndarray | None = None,
                focal_guess: float | None = None, partial: dict | None = None,
                config: EstimateConfig | None = None, height_prior_sigma: float = 0.3,
                gait: GaitMeasure | None = None) -> AutoCamera:
    """The camera of a clip without camera.yaml, with its fallbacks in a fixed order.

    The fits of steps 1-3 are refused when their roll lies beyond 2.5 sigma of the roll prior (5 deg; a
    fit rolled by 20 deg is the chain's or the gait's error; step 1 since 2026-12-18e). The guesses of
    step 4 are not (refusing them too moved the focal length of stress w15 from 9 % to 57 % off).

    1. the fit within the tolerances (:func:`estimate_camera`; the focal length assumed as
       ``focal_guess`` when the clip does not determine it);
    2. the same fit within 3x the tolerances (horizon sigma <= f tan 1.8 deg, height sigma <= 15 %):
       ``camera_uncertain``, with the sigmas — a data-driven horizon beats the guess at eye height,
       which is 20-50 px off for a camera 2 m up;
    1-2 are tried with the silhouette ``axes`` first and, when they do not determine the camera, with
       her boxes alone: the axes are unbiased (the leg crossings) but few, and on a walk along the line
       of sight the crossings are badly picked (the silhouette's width does not change); the boxes are
       many, biased by the gait (the front foot in mid-stride) but a measurement, where the next step
       is a guess;
    3. a log-normal prior on the camera height (median: a hand-held camera at eye height, 0.94 x
       stature; sigma ``height_prior_sigma`` in log) combined with the clip (Krahnstoever & Mendonca,
       "Bayesian autocalibration for surveillance", 2005): where the clip says little the prior
       decides, where it says more it moves the height and the horizon towards it: ``camera_assumed``
       with the posterior sigmas; refused when the posterior height lies more than
       ``PRIOR_MAX_SIGMAS`` (2.5) prior sigmas from the median (clip and prior disagree);
    4. the horizon through her eyes (the prior's median held exactly: 6 % of her height below the
       top of her box), then the focal length and the camera height 0.94 x stature:
       ``camera_assumed``.

    Parameters
    ----------
    boxes : ndarray of shape (T, 4)
        The person's boxes ``(u0, v0, u1, v1)``, pixels; NaN rows where she is not found.
    width, height : int
        Image size, pixels.
    stature_m : float
        Assumed height of the person, metres.
    static : bool
    H_pair : ndarray of shape (T, 3, 3), optional
        A moving camera's homographies (:func:`person_measurements`).
    axes : ndarray of shape (T, 4), optional
        A static camera's silhouette axes (:func:`person_measurements`).
    focal_guess : float, optional
        Focal length (pixels) assumed when the clip does not determine it (default ``max(width,
        height)``).
    partial : dict, optional
        Known values (``focal_px``, ``horizon_v``, ``camera_height_m``) held fixed in every step; the
        eye-height guesses never replace them.
    config : EstimateConfig, optional
        The strict tolerances (the loose ones are 3x its horizon and height tolerances).
    height_prior_sigma : float
        Standard deviation of the camera-height prior of step 3, in log (0.3: x/÷ 1.35).
    gait : GaitMeasure, optional
        Her step period (:func:`keypose_flow.calibration.gait.step_period`). When measured, every step
        fits with the gait prior (``EstimateConfig.gait_period``: her steps 0.494 x stature x/÷ 1.12, a
        focal-length prior x/÷ 1.65 around ``focal_guess``); a focal length the gait rather than the
        geometry fixes is reported (``camera_from_gait``). None or unsuccessful: no gait prior.

    Returns
    -------
    AutoCamera
    """
    cfg = config or EstimateConfig()
    if gait is not None and gait.success:
        cfg = replace(cfg, gait_period=float(gait.period))
    given = {k: float(v) for k, v in (partial or {}).items() if v is not None}
    f_guess = float(focal_guess) if focal_guess else float(max(width, height))
    boxes = np.asarray(boxes, float)
    ok = np.isfinite(boxes).all(axis=1)
    sources: list[tuple[str, np.ndarray | None]] = []
    if axes is not None and int(np.isfinite(np.asarray(axes, float)).all(axis=1).sum()) >= cfg.min_axis_frames:
        sources.append(("axes", axes))
    sources.append(("boxes", None))
    roll_max = 2.5 * cfg.roll_sigma_deg
    est = None
    first = ""
    tried = []
    # the axes strictly, then loosely, before her boxes (a confident box fit can be biased by the gait:
    # stress w06's boxes put the horizon 41 px low at +- 2 px, its loosely fitted axes 1.8 px off; on the
    # train scene w45 the boxes 26.2 px at +- 1.9 px, the axes 4.1 px at +- 10.2 px). A fit rolled beyond
    # 2.5 sigma of the roll prior is refused in the strict tier too: the clip contradicts a level camera
    # (w45's strict box fit at -8.7 deg; refused, its axes with the height prior: 26.2 -> 3.7 px)
    for kind, ax in sources:
        for tier, c in (("strict", cfg), ("loose", _loose(cfg))):
            e = estimate_camera(boxes, width, height, stature_m=stature_m, static=static, H_pair=H_pair,
                                partial=given, assume_focal_px=f_guess, axes=ax, config=c)
            est = est or e
            first = first or e.message
            tried.append(kind)
            if not e.success or abs(np.degrees(e.roll_rad)) > roll_max:
                continue
            assumed = [str(k) for k in e.assumed]
            note = "" if kind == sources[0][0] else \
                " (from her boxes: the silhouette axes at the leg crossings did not determine it)"
            out = AutoCamera(e, [], kind, tier)
            if tier == "loose":
                out.warnings.append((
                    "camera_uncertain",
                    f"the person's motion determines the camera only loosely{note}: horizon "
                    f"+- {e.sigma.get('horizon_v', float('nan')):.1f} px, camera height "
                    f"+- {e.sigma.get('camera_height_m', float('nan')):.2f} m ({e.message}); give "
                    "horizon_v / camera_height_m in camera.yaml to replace them",
                    {"sigma": dict(e.sigma), "assumed": assumed, "measurements": kind}))
            elif note:
                e.message += note
            _gait_finding(out)
            if assumed:
                out.warnings.append((
                    "camera_assumed", f"the clip does not determine {', '.join(assumed)}; assumed "
                    f"f = {e.f_px:.0f} px (max(width, height)): positions scale with this guess",
                    {"assumed": assumed, "f_px": float(e.f_px)}))
            return out
    if not ok.any():
        return AutoCamera(est, [], sources[0][0], "failed")
    # a prior on the camera height (a hand-held camera at eye height, x/÷ 1.35) combined with the clip
    # (Krahnstoever & Mendonca's Bayesian autocalibration): the posterior, not the prior alone
    h0 = EYE_HEIGHT * stature_m
    if "camera_height_m" not in given:
        pc = replace(cfg, height_prior_m=h0, height_prior_sigma=height_prior_sigma)
        for kind, ax in sources:
            e = estimate_camera(boxes, width, height, stature_m=stature_m, static=static, H_pair=H_pair,
                                partial=given, assume_focal_px=f_guess, axes=ax, config=pc)
            if not e.success or abs(np.degrees(e.roll_rad)) > roll_max:
                continue
            if not (e.camera_height_m > 0 and abs(np.log(e.camera_height_m / h0))
                    <= PRIOR_MAX_SIGMAS * height_prior_sigma):
                # the clip pulls the height far from the prior although it did not determine the camera
                # on its own: the prior and the clip disagree (stress w22, an orbit: 6.1 m, f 1698 px,
                # the horizon 437 px off), and the clip is the suspect
                continue
            assumed = sorted({"camera_height_m"} | {str(k) for k in e.assumed})
            return _gait_finding(AutoCamera(e, [(
                "camera_assumed", f"the person's motion determines the camera only loosely ({first}); the "
                f"camera height is a prior ({h0:.2f} m, a camera at eye height, x/÷ "
                f"{np.exp(height_prior_sigma):.2f}) combined with the clip: camera height "
                f"{e.camera_height_m:.2f} +- {e.sigma.get('camera_height_m', float('nan')):.2f} m, horizon at "
                f"v = {e.horizon_v:.0f} +- {e.sigma.get('horizon_v', float('nan')):.0f} px"
                + (f", f = {e.f_px:.0f} px assumed" if "focal_px" in e.assumed else "")
                + ": positions and stature scale with these; give focal_px / horizon_v / camera_height_m in "
                "camera.yaml to replace them",
                {"assumed": assumed, "f_px": float(e.f_px), "horizon_v": float(e.horizon_v),
                 "camera_height_m": float(e.camera_height_m), "sigma": dict(e.sigma),
                 "measurements": kind})], kind, "prior"))
    # the clip does not determine the horizon: a hand-held or tripod camera at eye height sees the horizon
    # through the person's eyes (~6 % of her height below the top of the head)
    eye = float(np.median(boxes[ok, 1] + 0.06 * (boxes[ok, 3] - boxes[ok, 1])))
    ax0 = sources[0][1]
    for guess in ({"horizon_v": eye}, {"horizon_v": eye, "focal_px": f_guess},
                  {"horizon_v": eye, "focal_px": f_guess, "camera_height_m": EYE_HEIGHT * stature_m}):
        guess = {k: v for k, v in guess.items() if k not in given}
        if not guess:
            continue
        # the guesses are held like given values and reported as assumed (the message is built so)
        e = estimate_camera(boxes, width, height, stature_m=stature_m, static=static, H_pair=H_pair,
                            partial={**given, **guess}, assume_focal_px=f_guess, axes=ax0, config=cfg,
                            assumed_keys=tuple(guess))
        if e.success:
            assumed = sorted(set(guess) | set(e.assumed))
            return _gait_finding(AutoCamera(e, [(
                "camera_assumed", f"the person's motion does not determine the camera ({first}); "
                f"assumed {', '.join(assumed)} (a camera at eye height: horizon through her "
                f"eyes at v = {eye:.0f} px): positions and stature scale with these guesses; "
                "give focal_px / horizon / camera height in camera.yaml to replace them",
                {"assumed": assumed, "horizon_v": eye, "f_px": float(e.f_px)})], sources[0][0], "eye"))
        est = e
    return AutoCamera(est, [], sources[0][0], "failed")
