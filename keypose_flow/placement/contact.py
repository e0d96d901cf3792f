"""The person's scale and the depth from the ground contact (single-view metrology on the silhouette).

With the ground plane known (the registration's ``H_ground`` and ``K`` give each frame's camera), the
point where a planted foot touches the ground fixes how far away the person stands — the ray through
the lowest foreground pixel under the feet meets z = 0 in one point — and the top of the head over it
fixes the person's height. The standard body (:mod:`keypose_flow.mocap.standard`, 1.57 m) is not the
person's size: a detection or a refinement that fits a too small body to the silhouette puts it too close
to the camera (a smaller body nearer looks the same), and with the feet seen a few degrees below the
horizon 1 cm of height is several centimetres of depth.

Per frame t (the initial poses' camera, pose and ground reference point ``g_t``):

* the person's foreground: pixels whose colour differs from the background model (``background/*``)
  by more than ``fg_threshold``, without the cast shadow (darker by a common factor in every channel)
  (:func:`foreground_mask`);
* the body's predicted extremes (:func:`frame_extremes`): the crown (the end of the CMU head bone; the
  standard body's round head cap reaches about 4 cm higher, which made every person 2.6 % too small on
  the stress worlds) and the lowest point of the feet and shins' capsules, each with the image columns
  it covers; the observed ones are the highest / lowest foreground pixel in those columns, near the
  prediction (:func:`measure_extremes`);
* two unknowns, the body scale ``s`` (about the ground point, :func:`keypose_flow.refine.poses.
  scale_about_ground`) and a shift ``d`` of the body along the camera's horizontal line of sight,
  solved so that the predicted top and bottom land on the observed ones (:func:`solve_frame`, Gauss-Newton
  on two pixel residuals).

The scale is one number for the whole clip: the median of the per-frame scales (in log), drawn towards
1 by a Gaussian prior of ``scale_sigma`` (per frame measurements count ``1 / scale_noise²`` each), and
clipped to ``[min_scale, max_scale]``. With the scale fixed, each frame's bottom alone gives ``d_t`` —
the depth follows from the ground contact — using only frames whose own scale agrees with the clip's
within ``scale_tol`` (otherwise the top or the bottom seen is not the body's), and the shifts are
smoothed: walking, a running median over ``smooth_frames``; frames with fewer than three measured ones
near take the shift of the placed frames around them, more loosely (``fill_unplaced``,
:func:`_fill_unplaced`); golf (``periodic=False``: the golfer stands still), one shift, their median.
Each frame's uncertainty (``PlacementResult.sigma``) is the spread of the measurements around it; a
shift beyond ``max_shift`` is not believed. The
result (:func:`place_poses`) moves each frame's ground reference point by ``d_t`` along its line of
sight and sets ``body_scale``; the feet stay on z = 0 (scaling about the ground point keeps them there).
"""
from __future__ import annotations

from dataclasses import dataclass, field

from keypose_flow.lazy import cv2
import numpy as np

from ..params import param
from ..refine.poses import scale_about_ground
from .background import CleanBackgroundSettings

__all__ = ["PlacementSettings", "PlacementResult", "difference", "foreground_mask", "frame_extremes", "measure_extremes",
           "solve_frame", "place_poses", "lowest_point"]

_TOP_PARTS = ("head",)
#: the bone whose end is the top of the head (the crown) in the CMU skeleton
CROWN_BONE = "head"
_BOTTOM_PARTS = ("l_foot", "r_foot", "l_shin", "r_shin")
_FEET = ("l_foot", "r_foot")


@dataclass
class PlacementSettings(CleanBackgroundSettings):
    """Settings of :func:`place_poses` (and of the person-free background it measures against)."""

    scale: str = param("image", "the body scale: image (estimated from the silhouette's height) or fixed "
                       "(fixed_scale)", choices=("image", "fixed"))
    fixed_scale: float = param(1.0, "body scale when scale: fixed (1.0: the standard body)", low=0, low_open=True)
    depth: bool = param(True, "move the body along the line of sight so the feet touch the observed ground "
                        "contact")
    fg_threshold: float = param(28.0, "foreground: largest channel difference from the background, grey "
                                "levels", low=1)
    remove_shadows: bool = param(True, "leave out pixels darker than the background by a common factor "
                                 "between shadow_low and shadow_high (the person's cast shadow, which "
                                 "otherwise lowers the measured ground contact)")
    shadow_low: float = param(0.60, "cast shadow: darker than the background by a common factor between "
                              "shadow_low and shadow_high", low=0, high=1)
    shadow_high: float = param(0.90, "upper end of the shadow's brightness ratio", low=0, high=1)
    shadow_chroma: float = param(0.08, "cast shadow: largest spread of the per-channel ratios", low=0)
    min_blob: int = param(6, "foreground blobs smaller than this (pixels) are noise", low=1)
    search: float = param(0.25, "observed extremes are searched within this fraction of the body's image "
                          "height of the predicted ones", low=0, low_open=True)
    min_scale: float = param(0.80, "smallest body scale", low=0, low_open=True)
    max_scale: float = param(1.25, "largest body scale", low=0, low_open=True)
    scale_sigma: float = param(0.08, "prior on the log scale around 1 (the standard body)", low=0, low_open=True)
    scale_noise: float = param(0.06, "noise of one frame's log-scale measurement", low=0, low_open=True)
    max_shift: float = param(1.0, "a larger move along the line of sight is not believed (the frame keeps its "
                             "depth), metres", low=0)
    smooth_frames: int = param(25, "walking: running median of the per-frame shifts over this many frames",
                               low=1)
    scale_tol: float = param(0.06, "a frame's ground contact is used when its own scale is within this (log) "
                             "of the clip's", low=0, low_open=True)
    min_sigma: float = param(0.03, "smallest uncertainty of a placed depth, metres", low=0, low_open=True)
    min_frames: int = param(5, "fewer measured frames: the poses are returned unchanged", low=1)
    min_height_px: float = param(24.0, "frames where the body is smaller than this (pixels) are not measured",
                                 low=0)
    min_near: int = param(3, "walking (median): a frame takes the running median of its own window only when "
                          "at least this many measured frames are in it; the others are filled (fill_unplaced) "
                          "from the frames that are", low=1)
    fill_unplaced: bool = param(True, "walking: frames with no ground contact measured near them take the shift "
                                "of the placed frames around them (linear in time between two, the nearest "
                                "one's beyond the first or the last), their uncertainty growing with the gap "
                                "(fill_drift); false: they keep the detections' depth, unanchored")
    fill_drift: float = param(0.25, "growth of a filled frame's depth uncertainty with its distance in time from "
                              "the nearest placed frame, metres per second", low=0, low_open=True)
    smoother: str = param("median", "walking: how the per-frame ground-contact shifts become each frame's shift: "
                          "median (a running median over smooth_frames, fill_unplaced beyond) or robust (a "
                          "Huber fit of a smooth shift curve, :func:`robust_shift`: a clip-wide offset of "
                          "prior shift_prior plus a drift of prior shift_drift correlated over shift_time, "
                          "each frame's measurement weighed by its agreement with the curve)",
                          choices=("median", "robust"))
    shift_prior: float = param(0.3, "robust: prior spread of the clip-wide shift (the detections' common depth "
                               "error), metres", low=0, low_open=True)
    shift_drift: float = param(0.3, "robust: prior spread of the shift's deviation from the clip-wide one (each "
                               "retained detection's own error), metres", low=0, low_open=True)
    shift_time: float = param(1.2, "robust: time over which that deviation stays correlated (about the time "
                              "between retained detections), seconds", low=0, low_open=True)
    noise_frames: float = param(5.0, "robust: consecutive frames whose measurements count as one (their errors "
                                "are correlated: the same feet, the same background)", low=1)
    huber: float = param(1.5, "robust: measurements beyond this many noise spreads from the curve are "
                         "down-weighted (Huber)", low=0, low_open=True)
    stand_on_ground: bool = param(True, "predict each frame's silhouette with the body's lowest point on z = 0 "
                                  "(the planted foot, as the person's is), whatever height the motion model's "
                                  "root puts the body at (it sinks it 1-5 cm into the ground)")
    max_beside: float = param(1.0, "a top with more than this fraction of foreground on both sides of the head "
                              "at its height is not the person's (clutter the background model does not hold, "
                              ":func:`beside_fraction`): the frame gives a depth from its bottom at the clip's "
                              "scale, no scale; 1: no test", low=0, high=1)
    min_trusted: float = param(0.9, "an extreme (top or bottom) is measured only where at least this fraction "
                               "of its search window has a person-free background "
                               "(:mod:`keypose_flow.placement.background`)", low=0, high=1)


@dataclass
class PlacementResult:
    """What :func:`place_poses` found.

    Attributes
    ----------
    body_scale : float
        The person's size / the standard body's.
    shift : ndarray of shape (T,)
        Move along each frame's horizontal line of sight, metres (+: away from the camera).
    root_xy : ndarray of shape (T, 2)
        The new ground reference points, metres.
    frame_scale : ndarray of shape (T,)
        Per-frame scale measurements (NaN where a frame was not measured).
    measured : ndarray of shape (T,) bool
    success : bool
    sigma : ndarray of shape (T,)
        Uncertainty of each frame's placed depth, metres: the spread (1.4826 MAD) of the per-frame
        ground-contact depths around it, at least ``min_sigma``; a frame with nothing measured near it
        filled from its placed neighbours (``fill_unplaced``) has their uncertainty grown with its distance
        in time to them; inf where nothing was placed (the shift is 0 there) — the refiner's depth anchor
        holds each frame by it.
    message : str
    """

    body_scale: float
    shift: np.ndarray
    root_xy: np.ndarray
    frame_scale: np.ndarray
    measured: np.ndarray
    success: bool
    sigma: np.ndarray | None = None
    message: str = ""
    details: dict = field(default_factory=dict)


def difference(frame: np.ndarray, background: np.ndarray) -> np.ndarray:
    """The largest channel difference (H, W) float32 of a frame from its background, grey levels."""
    return np.abs(np.asarray(frame).astype(np.float32) - np.asarray(background).astype(np.float32)).max(axis=2)


def foreground_mask(frame: np.ndarray, background: np.ndarray, settings: PlacementSettings = PlacementSettings()
                    ) -> np.ndarray:
    """The person's pixels: different from the background (and, with ``remove_shadows``, not its cast
    shadow).

    Parameters
    ----------
    frame, background : ndarray of shape (H, W, 3), uint8 BGR
    settings : PlacementSettings
        ``fg_threshold``, ``remove_shadows``, ``shadow_low``, ``shadow_high``, ``shadow_chroma``.

    Returns
    -------
    ndarray of shape (H, W), bool
    """
    # no blur: it spreads the body's colour a pixel beyond its edge and moves the ground contact with
    # it (1 px is 5-10 cm of depth); small blobs are dropped instead
    f = np.asarray(frame).astype(np.float32)
    b = np.asarray(background).astype(np.float32)
    diff = difference(frame, background)
    ratio = (f + 1.0) / (b + 1.0)
    mean = ratio.mean(axis=2)
    shadow = settings.remove_shadows & ((mean > settings.shadow_low) & (mean < settings.shadow_high)
              & (np.abs(ratio - mean[..., None]).max(axis=2) < settings.shadow_chroma))
    m = ((diff > settings.fg_threshold) & ~shadow).astype(np.uint8)
    # isolated noise out, the body's edges untouched (a morphological opening moves them)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=8)
    small = np.flatnonzero(stats[:, cv2.CC_STAT_AREA] < settings.min_blob)
    keep = np.ones(n, bool)
    keep[small] = False
    keep[0] = False
    return keep[lab]


def _project(body, joints: np.ndarray, cam):
    seg = body.segments(joints)                                   # (P, 2, 3)
    uv, z = cam.project(seg)
    f = 0.5 * (cam.K[0, 0] + cam.K[1, 1])
    r = f * np.asarray(body.radii, float) / np.maximum(z, 1e-6)   # (P, 2)
    return uv, r, z


def frame_extremes(body, joints: np.ndarray, cam) -> dict:
    """The body's predicted top (head) and bottom (feet) in one frame.

    Parameters
    ----------
    body : BodyModel
        At the size of ``joints`` (``standard_body(scale)``).
    joints : ndarray of shape (B, 3)
        World metres.
    cam : Camera

    Returns
    -------
    dict
        ``top`` (v of the crown, the end of the CMU head bone), ``top_cols`` (u0, u1) of the head part, ``bottom`` (v of the lowest
        point of the feet and shins), ``bottom_cols`` (u0, u1) of both feet, ``height``
        (bottom − top), pixels; ``ok`` False when a part is behind the camera.
    """
    uv, r, z = _project(body, joints, cam)
    if not (z > 1e-3).all():
        return {"ok": False}
    names = list(body.part_names)
    ti = [names.index(p) for p in _TOP_PARTS]
    bi = [names.index(p) for p in _BOTTOM_PARTS]
    # the crown: the end of the CMU head bone (not the head part's round cap, which reaches ~4 cm higher)
    crown, _ = cam.project(np.asarray(joints, float)[list(body.bone_names).index(CROWN_BONE)])
    p = ti[0]
    top_cols = (float(uv[p, :, 0].min() - r[p].max()), float(uv[p, :, 0].max() + r[p].max()))
    bot_v = uv[bi, :, 1] + r[bi]
    # the columns of both feet: the observed lowest edge is the planted foot's even when the pose
    # has the other one lower
    feet = [names.index(p) for p in _FEET]
    bottom_cols = (float((uv[feet, :, 0] - r[feet]).min()), float((uv[feet, :, 0] + r[feet]).max()))
    top, bottom = float(crown[1]), float(bot_v.max())
    return {"ok": True, "top": top, "top_cols": top_cols, "bottom": bottom, "bottom_cols": bottom_cols,
            "height": bottom - top}


def _half_contrast(prof: np.ndarray, k: int) -> float:
    """Sub-pixel edge of a profile ``prof`` (R,) that is the body from index 0 to ``k`` (its last pixel
    above the threshold) and background after: where it falls to half the body's contrast (the median
    of the three pixels inside), as an offset from ``k`` in pixels (−1 … 1). Symmetric blur leaves the
    half-contrast point where the edge is; a fixed threshold moves it with the contrast."""
    inside = prof[max(k - 3, 0):k] if k > 0 else prof[:1]
    half = 0.5 * float(np.median(inside))
    d0 = float(prof[k])
    d1 = float(prof[k + 1]) if k + 1 < len(prof) else 0.0
    if d0 >= half:
        return (d0 - half) / (d0 - d1) if d0 > d1 else 0.5
    dm = float(prof[k - 1]) if k > 0 else d0
    return -1.0 + ((dm - half) / (dm - d0) if dm > d0 else 0.5)


def measure_extremes(mask: np.ndarray, pred: dict, search: float = 0.25, diff: np.ndarray | None = None,
                     trusted: np.ndarray | None = None, min_trusted: float = 0.9) -> tuple[float, float]:
    """Observed top and bottom (v, pixels; NaN when not found) of the foreground near the prediction.

    The top: the highest foreground pixel in the head's columns within ``search`` × the predicted
    height of the predicted top; the bottom: the lowest in the columns of the feet. Per column the
    extreme foreground pixel; the most extreme one that a neighbouring column's comes within a pixel of
    is taken (one stray column is not the body's edge); an extreme at the search window's border is no
    edge. With ``diff`` (:func:`difference`) the edge is placed, per column, where the difference falls
    to half the body's contrast (sub-pixel: symmetric blur leaves that point on the edge, a fixed
    threshold moves with the contrast); without, half a pixel beyond the extreme foreground pixel (pixel
    centres sit at integer coordinates, :meth:`Camera.project`). With ``trusted`` (H, W) bool (where the
    background is known to be person-free, :func:`keypose_flow.placement.background.person_free_background`)
    an extreme whose search window is less than ``min_trusted`` trusted is not measured (NaN): a
    background that holds the person leaves only her outline as foreground.
    """
    H, W = mask.shape
    h = max(pred["height"], 1.0)
    out = []
    for key, cols, sign in (("top", pred["top_cols"], -1), ("bottom", pred["bottom_cols"], 1)):
        u0, u1 = int(np.floor(max(cols[0], 0))), int(np.ceil(min(cols[1], W - 1)))
        v0 = int(np.floor(max(pred[key] - search * h, 0)))
        v1 = int(np.ceil(min(pred[key] + search * h, H - 1)))
        if u1 < u0 or v1 <= v0:
            out.append(np.nan)
            continue
        if trusted is not None and trusted[v0:v1 + 1, u0:u1 + 1].mean() < min_trusted:
            out.append(np.nan)
            continue
        rows = np.arange(v0, v1 + 1) if sign > 0 else np.arange(v1, v0 - 1, -1)   # inside -> outside
        sub = mask[rows][:, u0:u1 + 1]
        has = sub.any(axis=0)
        R = len(rows)
        k_ext = R - 1 - np.argmax(sub[::-1], axis=0)          # the outermost foreground pixel per column
        edge = np.full(sub.shape[1], -np.inf)
        dsub = None if diff is None else diff[rows][:, u0:u1 + 1]
        for c in np.flatnonzero(has):
            k = int(k_ext[c])
            if k >= R - 1:
                continue                                     # at the window's border: no edge
            edge[c] = k + (0.5 if dsub is None else _half_contrast(dsub[:, c], k))
        nb = np.maximum(np.r_[-np.inf, edge[:-1]], np.r_[edge[1:], -np.inf])
        ok = np.isfinite(edge) & (nb >= edge - 1.0)
        if not ok.any():
            out.append(np.nan)
            continue
        out.append(float(rows[0] + sign * edge[ok].max()))
    return out[0], out[1]


def beside_fraction(mask: np.ndarray, v: float, cols: tuple[float, float]) -> float:
    """How much foreground stands beside a head whose top edge is at row ``v``: the smaller of the
    foreground fractions of two strips, one head width wide, from 0.75 to 1.75 head widths left and right
    of the top's column, from row ``v`` down half a head width.

    At the height of a walker's crown nothing of her is beside her head (the shoulders are lower, the
    arms hang), so foreground on both sides there is something the background model does not hold — an
    upright object seen with parallax in a ground-plane mosaic, a tree — and the top found is its top,
    not hers. The top's column: the middle one of the head's columns ``cols`` (u0, u1) whose foreground
    reaches from row ``v`` down a quarter head width (NaN when none does). A strip off the mask counts as
    full (it cannot be checked): the other side alone decides.

    Parameters
    ----------
    mask : ndarray of shape (H, W) bool
    v : float
        Row of the top edge, pixels (the mask's).
    cols : (float, float)
        The head's columns, pixels.

    Returns
    -------
    float
        In [0, 1].
    """
    H, W = mask.shape
    u0, u1 = max(int(np.floor(cols[0])), 0), min(int(np.ceil(cols[1])), W - 1)
    if u1 < u0:
        return float("nan")
    w = max(u1 - u0 + 1, 2)
    r0 = min(max(int(np.ceil(v)), 0), H - 1)
    r = min(max(int(round(v + 0.25 * w)), 0), H - 1)
    hit = np.flatnonzero(mask[r0:r + 1, u0:u1 + 1].any(axis=0) & mask[r, u0:u1 + 1]) + u0
    if not len(hit):
        return float("nan")
    c = int(hit[len(hit) // 2])
    r1 = min(int(np.ceil(v + 0.5 * w)) + 1, H)
    fr = []
    for a, b in ((c - int(1.75 * w), c - int(0.75 * w)), (c + int(0.75 * w) + 1, c + int(1.75 * w) + 1)):
        a, b = max(a, 0), min(b, W)
        fr.append(float(mask[r0:r1, a:b].mean()) if b > a and r1 > r0 else 1.0)
    return min(fr)


def _search_box(pred: dict, search: float, shape: tuple[int, int], margin: int) -> tuple[int, int, int, int]:
    """The box (x0, y0, x1, y1; ends exclusive) of the windows :func:`measure_extremes` searches for the
    prediction ``pred``, widened by ``margin`` pixels and clipped to the image ``shape`` (H, W)."""
    H, W = shape
    h = max(pred["height"], 1.0)
    w = 2 * (pred["top_cols"][1] - pred["top_cols"][0]) + 2   # the strips beside the head (beside_fraction)
    cols = (pred["top_cols"][0] - w, pred["top_cols"][1] + w, pred["bottom_cols"][0], pred["bottom_cols"][1])
    u0 = int(np.floor(max(min(cols[0], cols[2]), 0))) - margin
    u1 = int(np.ceil(min(max(cols[1], cols[3]), W - 1))) + margin + 1
    v0 = int(np.floor(max(pred["top"] - search * h, 0))) - margin
    v1 = int(np.ceil(min(pred["bottom"] + search * h, H - 1))) + margin + 1
    x0, y0, x1, y1 = max(u0, 0), max(v0, 0), min(u1, W), min(v1, H)
    if x1 <= x0 or y1 <= y0:                 # the prediction is off the image: nothing to crop to
        return 0, 0, W, H
    return x0, y0, x1, y1


def _shifted(pred: dict, x0: int, y0: int) -> dict:
    """The prediction in the pixels of a crop whose top-left is (x0, y0)."""
    out = dict(pred)
    out["top"], out["bottom"] = pred["top"] - y0, pred["bottom"] - y0
    out["top_cols"] = (pred["top_cols"][0] - x0, pred["top_cols"][1] - x0)
    out["bottom_cols"] = (pred["bottom_cols"][0] - x0, pred["bottom_cols"][1] - x0)
    return out


def lowest_point(body, joints: np.ndarray) -> np.ndarray:
    """Height (n,) metres of the lowest point of each pose's parts (capsule ends minus their radii) of
    ``joints`` (n, B, 3): 0 for a body standing on z = 0."""
    seg = body.segments(np.asarray(joints, float))                 # (n, P, 2, 3)
    return (seg[..., 2] - np.asarray(body.radii, float)).min(axis=(-2, -1))


def _los(cam, g: np.ndarray) -> np.ndarray:
    d = np.asarray(g, float)[:2] - cam.center[:2]
    n = np.linalg.norm(d)
    return d / n if n > 1e-9 else np.array([1.0, 0.0])


def _placed(joints: np.ndarray, g: np.ndarray, e: np.ndarray, s: float, d: float) -> np.ndarray:
    J = scale_about_ground(joints[None], g[None], s)[0]
    return J + np.array([e[0] * d, e[1] * d, 0.0])


def solve_frame(body_at, joints: np.ndarray, g: np.ndarray, cam, top: float, bottom: float,
                hold_scale: float | None = None, iters: int = 4) -> tuple[float, float, bool]:
    """The scale ``s`` and shift ``d`` (metres along the line of sight) that put one frame's predicted
    top and bottom on the observed ones.

    Parameters
    ----------
    body_at : callable
        ``body_at(s) -> BodyModel`` at scale s.
    joints : ndarray of shape (B, 3)
        The standard body's joints (scale 1) at the ground reference point ``g`` (2,).
    cam : Camera
    top, bottom : float
        Observed v, pixels (``top`` unused when ``hold_scale`` is given).
    hold_scale : float, optional
        Hold the scale; only ``d`` is solved, from the bottom.

    Returns
    -------
    (s, d, ok)
    """
    e = _los(cam, g)
    s, d = (1.0 if hold_scale is None else float(hold_scale)), 0.0

    def resid(s_, d_):
        p = frame_extremes(body_at(s_), _placed(joints, g, e, s_, d_), cam)
        if not p["ok"]:
            return None
        return np.array([p["top"] - top, p["bottom"] - bottom])

    for _ in range(iters):
        r = resid(s, d)
        if r is None:
            return s, d, False
        if hold_scale is None:
            rs, rd = resid(s + 0.01, d), resid(s, d + 0.02)
            if rs is None or rd is None:
                return s, d, False
            Jm = np.column_stack([(rs - r) / 0.01, (rd - r) / 0.02])
            try:
                step = np.linalg.solve(Jm, -r)
            except np.linalg.LinAlgError:
                return s, d, False
            s = float(np.clip(s + step[0], 0.5, 2.0))
            d = float(np.clip(d + step[1], -3.0, 3.0))
        else:
            rd = resid(s, d + 0.02)
            if rd is None:
                return s, d, False
            slope = (rd[1] - r[1]) / 0.02
            if abs(slope) < 1e-6:
                return s, d, False
            d = float(np.clip(d - r[1] / slope, -3.0, 3.0))
    r = resid(s, d)
    ok = r is not None and (abs(r[1]) < 1.0 and (hold_scale is not None or abs(r[0]) < 1.0))
    return s, d, bool(ok)


def _running_stats(x: np.ndarray, ok: np.ndarray, width: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Median, median absolute deviation and count of the ``ok`` values within ``width`` frames of each
    frame (NaN, NaN, 0 where there are none)."""
    T = len(x)
    med, mad, cnt = np.full(T, np.nan), np.full(T, np.nan), np.zeros(T, int)
    idx = np.flatnonzero(ok)
    h = width // 2
    for t in range(T):
        sel = idx[(idx >= t - h) & (idx <= t + h)]
        if len(sel):
            med[t] = np.median(x[sel])
            mad[t] = np.median(np.abs(x[sel] - med[t]))
            cnt[t] = len(sel)
    return med, mad, cnt


def _why_summary(why: np.ndarray, valid: np.ndarray) -> str:
    """``"; no depth measured on N valid frames (reason n, ...)"`` or ``""``."""
    w = why[np.asarray(valid, bool) & (why != "")]
    if not len(w):
        return ""
    names, counts = np.unique(w.astype(str), return_counts=True)
    order = np.argsort(-counts, kind="stable")
    return (f"; no depth measured on {len(w)} valid frames ("
            + ", ".join(f"{names[i]} {counts[i]}" for i in order) + ")")


def _fill_unplaced(shift: np.ndarray, sigma: np.ndarray, valid: np.ndarray,
                   drift: float) -> tuple[np.ndarray, np.ndarray, int]:
    """The valid frames no ground contact placed (``sigma`` inf) take the shift of the placed ones around
    them: linear in time between the placed frames before and after, the nearest one's beyond the first
    or the last; their uncertainty is the nearest placed frame's, grown by ``drift`` (metres per frame)
    times the number of frames to it (in quadrature).

    The detections' depth error, which the shift corrects, comes from the ground points of the track's
    few retained detections and the spline the initializer draws between them: it changes smoothly from
    frame to frame, so a frame whose own ground contact is not measurable (the background holds her feet,
    a foot cut off) is better served by its neighbours' correction than by none.

    Returns
    -------
    (shift (T,), sigma (T,), number of frames filled)
    """
    shift, sigma = np.asarray(shift, float).copy(), np.asarray(sigma, float).copy()
    placed = valid & np.isfinite(sigma)
    todo = valid & ~placed
    if not placed.any() or not todo.any():
        return shift, sigma, 0
    idx = np.flatnonzero(placed)
    t = np.flatnonzero(todo)
    shift[t] = np.interp(t, idx, shift[idx])                 # holds the end values beyond the ends
    k = np.clip(np.searchsorted(idx, t), 1, len(idx) - 1) if len(idx) > 1 else np.zeros(len(t), int)
    if len(idx) > 1:
        k = np.where(np.abs(idx[k - 1] - t) <= np.abs(idx[k] - t), k - 1, k)
    near = idx[k]
    sigma[t] = np.hypot(sigma[near], drift * np.abs(t - near))
    return shift, sigma, int(len(t))


def robust_shift(depth: np.ndarray, valid: np.ndarray, fps: float, prior: float = 0.3, drift: float = 0.3,
                 time: float = 1.2, noise_frames: float = 5.0, huber: float = 1.5, min_sigma: float = 0.03,
                 iterations: int = 10) -> tuple[np.ndarray, np.ndarray, float]:
    """A smooth shift curve through the per-frame ground-contact shifts, robust to bad measurements.

    The depth error the shift corrects is that of the track's retained detections (their ground points)
    carried by the initializer's spline between them: a part common to the clip (the detections' bias:
    the template's size against the person's) and a part that changes from one detection to the next.
    So the shift is modelled as a Gaussian process over time, ``x_t = m + z_t``: ``m`` of spread
    ``prior``, ``z`` of spread ``drift`` with the correlation ``exp(-|t - t'| / (time · fps))``. Each
    measured frame's shift is ``x_t`` plus noise of spread ``σ_n`` (1.4826 MAD of the residuals, at least
    ``min_sigma``); ``noise_frames`` consecutive measurements count as one (``σ_n² · noise_frames`` per
    frame: the same feet and background make their errors correlated), and a measurement more than
    ``huber`` noise spreads from the curve is down-weighted (Huber weights, iterated). A frame far from
    any measurement takes the clip-wide part; a single measurement cannot hold a gap: it moves the curve
    only as much as its weight against the prior.

    Parameters
    ----------
    depth : ndarray of shape (T,)
        Each frame's measured shift along the line of sight, metres; NaN where not measured.
    valid : ndarray of shape (T,) bool
        Frames to give a shift (the others get 0 and inf).
    fps : float
        Frames per second (``time`` is in seconds).
    prior, drift, time, noise_frames, huber, min_sigma : float
        See :class:`PlacementSettings` (``shift_prior``, ``shift_drift``, ``shift_time``, ...).
    iterations : int
        Reweighting passes (Huber).

    Returns
    -------
    (shift (T,) metres, sigma (T,) metres — the posterior spread, inf on invalid frames, noise spread σ_n)
    """
    d = np.asarray(depth, float)
    valid = np.asarray(valid, bool)
    T = len(d)
    if d.shape != (T,) or valid.shape != (T,):
        raise ValueError(f"robust_shift: depth and valid must both be (T,), got {d.shape} and {valid.shape}")
    m = np.flatnonzero(np.isfinite(d) & valid)
    shift, sigma = np.zeros(T), np.full(T, np.inf)
    if not len(m):
        return shift, sigma, float("nan")
    t = np.arange(T, dtype=float)
    ell = max(float(time) * float(fps), 1e-6)
    K = prior ** 2 + drift ** 2 * np.exp(-np.abs(t[:, None] - t[None, m]) / ell)     # (T, n)
    Kmm = K[m]
    y = d[m]
    w = np.ones(len(m))
    sn = max(1.4826 * float(np.median(np.abs(y - np.median(y)))), min_sigma)
    for _ in range(iterations):
        R = sn ** 2 * noise_frames / w
        A = Kmm + np.diag(R)
        alpha = np.linalg.solve(A, y)
        fit = Kmm @ alpha
        r = y - fit
        sn = max(1.4826 * float(np.median(np.abs(r))), min_sigma)
        a = np.abs(r) / sn
        w_new = np.where(a <= huber, 1.0, huber / np.maximum(a, 1e-12))
        if np.allclose(w_new, w, atol=1e-4):
            w = w_new
            break
        w = w_new
    A = Kmm + np.diag(sn ** 2 * noise_frames / w)
    x = K @ np.linalg.solve(A, y)
    var = prior ** 2 + drift ** 2 - np.einsum("tn,nt->t", K, np.linalg.solve(A, K.T))
    shift = np.where(valid, x, 0.0)
    sigma = np.where(valid, np.maximum(np.sqrt(np.maximum(var, 0.0)), min_sigma), np.inf)
    return shift, sigma, sn


def place_poses(joints: np.ndarray, root_xy: np.ndarray, valid: np.ndarray, cameras: list, frames: np.ndarray,
                backgrounds: np.ndarray, body_at, periodic: bool, settings: PlacementSettings = PlacementSettings(),
                measure: np.ndarray | None = None, trusted: np.ndarray | None = None,
                fps: float = 25.0, body_scale: float | None = None) -> PlacementResult:
    """The person's scale and each frame's depth from the ground contact (module doc).

    Parameters
    ----------
    joints : ndarray of shape (T, B, 3)
        The standard body's joints (scale 1) of the initial poses, world metres.
    root_xy : ndarray of shape (T, 2)
        Their ground reference points, metres.
    valid : ndarray of shape (T,) bool
    cameras : list of Camera, length T
    frames, backgrounds : ndarray of shape (T, H, W, 3) uint8
    body_at : callable
        ``body_at(s) -> BodyModel`` (``keypose_flow.body.standard_body``).
    periodic : bool
        Walking (a shift per frame, smoothed) or golf (one shift).
    settings : PlacementSettings
    measure : ndarray of shape (T,) bool, optional
        Frames to measure (default: the valid ones); golf: the frames where the golfer stands at address.
    trusted : ndarray of shape (T, H, W) bool, optional
        Where the background is person-free (:func:`keypose_flow.placement.background.person_free_background`):
        a top or bottom whose search window is not (``min_trusted``) is not measured. A frame whose top
        is not measurable but whose bottom is still gives a depth (at the clip's scale). When fewer than
        ``min_frames`` frames have a measurable top, the scale comes from the tops measured without that
        check (``details["scale_source"]`` "outline": the head's outline on a background that holds it),
        else it is the prior's, 1 ("prior").
    fps : float
        Frames per second (the growth of a filled frame's uncertainty, ``fill_drift``, is per second).
    body_scale : float, optional
        The person's scale, already measured (on another chain of the same person's detections): each
        frame's silhouette is still measured and its own scale still has to agree with this one
        (``scale_tol``), but the clip's scale is this one and only the depths are placed at it.

    Returns
    -------
    PlacementResult
        ``success`` False (scale 1 or the fixed scale, no shift) when fewer than ``min_frames`` frames
        could be measured. ``details["why"]`` (T,) str: why a frame gave no depth of its own ("" where
        it did): "not searched" (not valid, or not a frame to measure), "small", "no bottom" (not found,
        or its window not person-free), "no solution", "far" (beyond ``max_shift``), "scale" (its
        silhouette's height disagrees with the clip's scale); ``details["n_filled"]``; ``details["depth"]``
        (T,) metres: each frame's own ground-contact shift at the clip's scale (NaN where it gave none);
        ``details["observed"]``, ``details["predicted"]`` (T, 2) pixels: the top and bottom seen and those
        of the body at the detections' depth (scale 1, or the fixed scale), NaN where not measured.
    """
    J = np.asarray(joints, float)
    root_xy = np.asarray(root_xy, float)
    T = len(J)
    if settings.stand_on_ground:
        J = J - lowest_point(body_at(1.0), J)[:, None, None] * np.array([0.0, 0.0, 1.0])
    valid = np.asarray(valid, bool)
    use = valid.copy() if measure is None else (np.asarray(measure, bool) & valid)
    fixed = settings.scale == "fixed"
    s0 = float(settings.fixed_scale) if fixed else 1.0
    fs = np.full(T, np.nan)
    fd = np.full(T, np.nan)
    obs = np.full((T, 2), np.nan)
    predicted = np.full((T, 2), np.nan)  # the body's top and bottom at scale s0 where the detections put it
    bottom_only = np.zeros(T, bool)
    beside = np.full(T, np.nan)          # foreground beside the head at its top (beside_fraction)
    loose_top = np.full(T, np.nan)       # the top measured where the background may hold the person
    why = np.where(use, "", "not searched").astype(object)   # why a frame gave no depth ("": it did)
    for t in np.flatnonzero(use):
        cam = cameras[t]
        pred = frame_extremes(body_at(s0), _placed(J[t], root_xy[t], _los(cam, root_xy[t]), s0, 0.0), cam)
        predicted[t] = pred["top"], pred["bottom"]
        if not pred["ok"] or pred["height"] < settings.min_height_px:
            why[t] = "small"
            continue
        # only the windows measure_extremes searches, with a margin of min_blob pixels: every blob that
        # reaches into them keeps min_blob of its pixels inside the crop, so the foreground there is the
        # whole frame's (and the measurement with it)
        x0, y0, x1, y1 = _search_box(pred, settings.search, frames[t].shape[:2], settings.min_blob + 2)
        fr, bgc = frames[t][y0:y1, x0:x1], backgrounds[t][y0:y1, x0:x1]
        mask = foreground_mask(fr, bgc, settings)
        diff = difference(fr, bgc)
        loc = _shifted(pred, x0, y0)
        tr = None if trusted is None else trusted[t][y0:y1, x0:x1]
        top, bottom = measure_extremes(mask, loc, settings.search, diff=diff, trusted=tr,
                                       min_trusted=settings.min_trusted)
        if np.isfinite(top):
            beside[t] = beside_fraction(mask, top, loc["top_cols"])
        cluttered = bool(beside[t] > settings.max_beside)      # not her top: clutter as high as her head
        top, bottom = (np.nan if cluttered else top + y0), bottom + y0
        obs[t] = top, bottom
        if np.isnan(bottom):
            why[t] = "no bottom"
            continue
        if not fixed and np.isnan(top):
            # the top not measurable (the background holds the head, or clutter stands as high beside it):
            # the bottom alone, at the clip's scale
            if trusted is not None or cluttered:
                bottom_only[t] = True
                if not cluttered:
                    lt = measure_extremes(mask, loc, settings.search, diff=diff)[0]
                    if np.isfinite(lt) and not beside_fraction(mask, lt, loc["top_cols"]) > settings.max_beside:
                        loose_top[t] = lt + y0
            continue
        s, d, ok = solve_frame(body_at, J[t], root_xy[t], cam, top, bottom, hold_scale=s0 if fixed else None)
        if ok and abs(d) <= settings.max_shift:     # the silhouette seen is where the body is believed to be
            fs[t], fd[t] = s, d
        else:
            why[t] = "far" if ok else "no solution"
    got = np.isfinite(fs)
    n = int(got.sum())
    scale_source = "fixed" if fixed else "top"
    if not fixed and n < settings.min_frames and bottom_only.any():
        # too few tops on a person-free background (a walker seen front-on or from behind holds her head
        # at the same pixels for seconds): the scale from the tops measured on the background as it is
        # (her outline), each frame's depth still from its ground contact
        for t in np.flatnonzero(bottom_only & np.isfinite(loose_top)):
            s, d, ok = solve_frame(body_at, J[t], root_xy[t], cameras[t], loose_top[t], obs[t, 1])
            if ok and abs(d) <= settings.max_shift:
                fs[t], fd[t] = s, d
        got = np.isfinite(fs)
        n = int(got.sum())
        scale_source = "outline"
    scale_measured = fixed or n >= settings.min_frames
    if not scale_measured and int(bottom_only.sum()) >= settings.min_frames:
        scale_source = "prior"          # the depth from the ground contacts at the prior's scale
    elif n < settings.min_frames:
        return PlacementResult(s0, np.zeros(T), root_xy.copy(), fs, got, False, sigma=np.full(T, np.inf),
                               message=f"{n} frame(s) measured (of {int(use.sum())}); fewer than min_frames "
                               f"= {settings.min_frames}: the poses are kept", details={"n_measured": n})
    if body_scale is not None:
        s_hat = float(body_scale)
        scale_source = "given"
    elif fixed or not scale_measured:
        s_hat = s0
    else:
        logs = np.log(fs[got])
        w_obs = n / settings.scale_noise ** 2
        w_pri = 1.0 / settings.scale_sigma ** 2
        s_hat = float(np.exp(w_obs * np.median(logs) / (w_obs + w_pri)))
        s_hat = float(np.clip(s_hat, settings.min_scale, settings.max_scale))
    shift = np.zeros(T)
    sigma = np.full(T, np.inf)
    n_filled = 0
    dd = np.full(T, np.nan)
    if settings.depth:
        # a frame's ground contact counts when its silhouette's height agrees with the clip's scale
        # (otherwise its top or its bottom is not the body's: clutter, a cut-off foot, the club)
        agree = ~np.isfinite(fs) | (np.abs(np.log(np.where(np.isfinite(fs), fs, 1.0) / s_hat)) <= settings.scale_tol)
        agree &= np.isfinite(fs) | fixed | bottom_only
        if scale_source == "prior":
            agree = np.ones(T, bool)
        why[np.isfinite(obs[:, 1]) & use & ~agree & (why == "")] = "scale"
        for t in np.flatnonzero(np.isfinite(obs[:, 1]) & use & agree):
            _, d, ok = solve_frame(body_at, J[t], root_xy[t], cameras[t], obs[t, 0], obs[t, 1], hold_scale=s_hat)
            if ok and (not bottom_only[t] or abs(d) <= settings.max_shift):
                dd[t] = d
                why[t] = ""
            elif why[t] == "":
                why[t] = "far" if ok else "no solution"
        okd = np.isfinite(dd)
        if okd.sum() >= settings.min_frames:
            if periodic and settings.smoother == "robust":
                shift, sigma, _ = robust_shift(dd, valid, fps, settings.shift_prior, settings.shift_drift,
                                               settings.shift_time, settings.noise_frames, settings.huber,
                                               settings.min_sigma)
                n_filled = int((valid & ~okd).sum())
            elif periodic:
                sm, spread, count = _running_stats(dd, okd, settings.smooth_frames)
                near = count >= settings.min_near
                shift = np.where(valid & near, sm, 0.0)
                sigma = np.where(valid & near, np.maximum(1.4826 * spread, settings.min_sigma), np.inf)
            else:
                med = float(np.median(dd[okd]))
                shift = np.where(valid, med, 0.0)
                mad = float(np.median(np.abs(dd[okd] - med)))
                sigma = np.where(valid, max(1.4826 * mad, settings.min_sigma), np.inf)
            big = np.abs(np.nan_to_num(shift)) > settings.max_shift   # beyond what the detections are off by
            shift = np.where(big, 0.0, np.nan_to_num(shift))
            sigma = np.where(big, np.inf, sigma)
            if periodic and settings.fill_unplaced and settings.smoother == "median":
                shift, sigma, n_filled = _fill_unplaced(shift, sigma, valid, settings.fill_drift / float(fps))
    new_xy = root_xy.copy()
    for t in range(T):
        if shift[t]:
            new_xy[t] += shift[t] * _los(cameras[t], root_xy[t])
    return PlacementResult(s_hat, shift, new_xy, fs, got, True, sigma=sigma, message=
                           f"scale {s_hat:.3f} from {n} frames (per-frame median "
                           f"{np.exp(np.median(np.log(fs[got]))) if n else float('nan'):.3f}); "
                           f"shift along the line of sight median {np.median(shift[valid]) if valid.any() else 0:+.3f} m, "
                           f"{int(np.isfinite(sigma).sum())} frames placed"
                           + (f" ({n_filled} of them from their neighbours' ground contact)" if n_filled else "")
                           + _why_summary(why, valid)
                           + {"top": "", "fixed": "", "given": "", "outline": "; the scale from the head's outline (the "
                              "background holds the person there)", "prior": "; the scale not measured, held at "
                              f"{s_hat:.3f}"}[scale_source],
                           details={"n_measured": n, "scale_source": scale_source, "why": why, "n_filled": n_filled,
                                    "n_bottom_only": int(bottom_only.sum()), "depth": dd,
                                    "observed": obs, "predicted": predicted,
                                    "beside": beside, "n_cluttered_top": int((beside > settings.max_beside).sum())})
