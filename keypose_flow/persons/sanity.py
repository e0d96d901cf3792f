"""Absolute sanity checks of recovered poses against the person track (core of ``check/sanity``).

Each check returns a named finding; none changes a pose except ``person_hidden``, which marks the frames
where the person is not found (for longer than ``hold_frames``) as not valid, so no pose is exported on
an occluder (foliage, a tree trunk) or on empty background.

| code | what |
|---|---|
| ``person_hidden`` | frames with a pose where the person track finds no person (occluded, out of view) |
| ``detections_far_from_person`` | retained key-pose detections away from the person's box (clutter) |
| ``detections_on_other_person`` | retained key-pose detections on another person's track, not the target's |
| ``pose_on_other_person`` | the recovered body, projected, covers another person's track rather than the target's |
| ``pose_far_from_person`` | in a run of frames the recovered body stands away from the target's box and every track |
| ``low_image_support`` | the refined body stands out from the background by less than an absolute floor |
| ``stature_mismatch`` | the recovered body's image height disagrees with the person's box |
| ``ground_position_mismatch`` | the recovered feet are not at the bottom of the person's box |
| ``near_frontal_walk`` | the walk is mostly along the line of sight: depth is weakly determined |
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..params import param
from .filter import hold_boxes
from .tracks import box_iou

__all__ = ["SanityConfig", "Finding", "check_poses", "frame_runs", "hold_ends", "other_person_boxes",
           "pose_boxes", "scene_tracks"]


@dataclass
class SanityConfig:
    """Thresholds of :func:`check_poses`."""

    hold_frames: int = param(10, "a pose stays valid this many frames into a run where the person is not found")
    support_floor: float = param(0.08, "median image support (body vs ring contrast) below this is too weak")
    stature_tolerance: float = param(1.4, "factor by which the recovered body's image height may differ "
                                          "from the person's box")
    ground_tolerance: float = param(0.25, "recovered feet this far from the box bottom (fraction of the box "
                                          "height) are off the ground position")
    far_distance: float = param(0.5, "a retained detection farther than this (box heights) from the box is "
                                     "far from the person")
    frontal_deg: float = param(30.0, "a walk within this angle of the line of sight is near frontal")
    frontal_fraction: float = param(0.6, "warn when this fraction of the walking frames is near frontal")
    min_speed: float = param(0.3, "frames moving slower than this (m/s) do not count for the frontal test")
    same_person_iou: float = param(0.3, "another track's box overlapping the target's box by this IoU is the "
                                        "target herself (a duplicate track), not another person")
    other_iou: float = param(0.3, "the recovered body's box overlaps another person's box by at least this IoU "
                                  "(and more than the target's by other_margin) to count as on that person")
    other_margin: float = param(0.15, "IoU by which the body's overlap with another person must exceed its "
                                      "overlap with the target")
    other_min_sightings: int = param(2, "pose_on_other_person: at least this many frames where the body is on "
                                        "another person's sighting", low=1)
    other_fraction: float = param(0.2, "pose_on_other_person: and at least this fraction of the frames where "
                                       "another person was sighted beside a valid pose", low=0)
    other_hold: int = param(5, "another track's sighting stands for this many frames either side (tracks are "
                               "seen at the whole-frame searches only; detections_on_other_person, "
                               "pose_far_from_person)", low=0)
    far_iou: float = param(0.05, "pose_far_from_person: a frame whose body box overlaps the target's box by "
                                 "less than this IoU ...", low=0)
    far_centre: float = param(0.75, "... and whose centre is farther than this (target box heights) from the "
                                    "box centre stands away from the person", low=0)
    far_min_run: int = param(8, "pose_far_from_person: warn for runs of at least this many such frames", low=1)


@dataclass
class Finding:
    code: str
    message: str
    details: dict = field(default_factory=dict)


def frame_runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Inclusive (first, last) runs of True in a (T,) mask."""
    m = np.asarray(mask, bool)
    runs, t = [], 0
    while t < len(m):
        if m[t]:
            s = t
            while t < len(m) and m[t]:
                t += 1
            runs.append((s, t - 1))
        else:
            t += 1
    return runs


def _runs_text(runs: list[tuple[int, int]]) -> str:
    return ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in runs[:8]) + (" …" if len(runs) > 8 else "")


def _box_distance(uv: np.ndarray, box: np.ndarray) -> np.ndarray:
    """Distance (pixels) of points (N, 2) from boxes (N, 4): 0 inside."""
    du = np.maximum(np.maximum(box[:, 0] - uv[:, 0], uv[:, 0] - box[:, 2]), 0)
    dv = np.maximum(np.maximum(box[:, 1] - uv[:, 1], uv[:, 1] - box[:, 3]), 0)
    return np.hypot(du, dv)


def scene_tracks(persons: dict, scene: dict) -> np.ndarray | None:
    """The ``persons`` artefact's candidate tracks (``tracks (N, T, 4)``, original video pixels) in the
    scene's pixels (its ``scale``), or None when the artefact has none."""
    from .fit import boxes_to_scene

    tr = persons.get("tracks")
    if tr is None:
        return None
    return boxes_to_scene(np.asarray(tr, float), float(persons.get("scale", scene.get("scale", 1.0))))


def pose_boxes(marker_uv: np.ndarray) -> np.ndarray:
    """Image box (T, 4) (u0, v0, u1, v1) of the projected markers of each frame; NaN where any is missing."""
    uv = np.asarray(marker_uv, float)
    ok = np.isfinite(uv).all(axis=(1, 2))
    out = np.full((len(uv), 4), np.nan)
    if ok.any():
        out[ok] = np.c_[uv[ok, :, 0].min(axis=1), uv[ok, :, 1].min(axis=1),
                        uv[ok, :, 0].max(axis=1), uv[ok, :, 1].max(axis=1)]
    return out


def other_person_boxes(tracks: np.ndarray, target: int, boxes: np.ndarray, same_iou: float = 0.3,
                       hold: int = 0) -> np.ndarray:
    """The sightings of the people other than the target, (M, T, 4), NaN elsewhere.

    Parameters
    ----------
    tracks : ndarray of shape (N, T, 4)
        Every candidate track's boxes at its sightings (the ``persons`` artefact's ``tracks``, in the same
        pixels as ``boxes``), NaN elsewhere.
    target : int
        Index of the target track (−1: none).
    boxes : ndarray of shape (T, 4)
        The target's box per frame (NaN where not found).
    same_iou : float
        A sighting overlapping the target's box of its frame by at least this IoU is the target herself
        (two tracks of one person, or a track that once jumped onto her) and is dropped.
    hold : int
        Each remaining sighting also stands for the ``hold`` frames either side (where no sighting of the
        same track is nearer).

    Returns
    -------
    ndarray of shape (M, T, 4)
        M = N − 1 with a target, N without; pixels.
    """
    tr = np.asarray(tracks, float)
    if tr.ndim != 3 or tr.shape[-1] != 4:
        return np.zeros((0, len(boxes), 4))
    keep = [i for i in range(len(tr)) if i != target]
    out = tr[keep].copy()
    b = np.asarray(boxes, float)
    for m in range(len(out)):
        seen = np.isfinite(out[m]).all(axis=1)
        her = seen & np.isfinite(b).all(axis=1)
        if her.any():
            same = np.zeros(len(b), bool)
            same[her] = box_iou(out[m][her], b[her]) >= same_iou
            out[m][same] = np.nan
        if hold > 0:
            out[m] = hold_boxes(out[m], hold)
    return out


def check_poses(valid: np.ndarray, marker_uv: np.ndarray, boxes: np.ndarray, *, root_xy: np.ndarray | None = None,
                camera_xy: np.ndarray | None = None, fps: float = 25.0, image_support: np.ndarray | None = None,
                det_frame: np.ndarray | None = None, det_uv: np.ndarray | None = None,
                walking: bool = True, tracks: np.ndarray | None = None, target: int = -1,
                cfg: SanityConfig | None = None) -> tuple[np.ndarray, list[Finding]]:
    """The checks of the module docstring.

    Parameters
    ----------
    valid : ndarray of shape (T,) bool
        Frames with a pose.
    marker_uv : ndarray of shape (T, 15, 2)
        The recovered markers projected into the frames (HumanEva order: head index 2, ankles 11 and 14),
        pixels of the same image as ``boxes``.
    boxes : ndarray of shape (T, 4)
        The person's box per frame, NaN where not found.
    root_xy, camera_xy : ndarray of shape (T, 2), optional
        Ground positions of the root and of the camera centre, metres (frontal test; walking only).
    fps : float
    image_support : ndarray of shape (T,), optional
        The refiner's per-frame image support.
    det_frame : ndarray of shape (K,) int, det_uv : ndarray of shape (K, 2), optional
        Retained key-pose detections and their image positions (ground anchor), same pixels.
    walking : bool
    tracks : ndarray of shape (N, T, 4), optional
        Every candidate person track's sightings (the ``persons`` artefact's ``tracks``, converted to the
        same pixels), NaN elsewhere: the other people in the frame (``*_on_other_person``).
    target : int
        Index of the target in ``tracks`` (−1: none).
    cfg : SanityConfig, optional

    Returns
    -------
    valid : ndarray of shape (T,) bool
        ``valid`` without the hidden frames.
    findings : list of Finding
    """
    cfg = cfg or SanityConfig()
    valid = np.asarray(valid, bool).copy()
    boxes = np.asarray(boxes, float)
    T = len(valid)
    out: list[Finding] = []
    seen = np.isfinite(boxes).all(axis=1)
    if seen.any():
        held = np.isfinite(hold_boxes(boxes, cfg.hold_frames)).all(axis=1)
        hidden = valid & ~held
        if hidden.any():
            runs = frame_runs(hidden)
            out.append(Finding("person_hidden", f"in frames {_runs_text(runs)} the person track finds nobody "
                               "(occluded, out of view): those poses are marked not valid instead of being "
                               "drawn on what hides her", {"n_frames": int(hidden.sum()),
                                                           "runs": [list(r) for r in runs]}))
            valid &= ~hidden
    box_h = boxes[:, 3] - boxes[:, 1]
    others = (other_person_boxes(tracks, target, boxes, cfg.same_person_iou) if tracks is not None else None)
    out.extend(_pose_against_people(valid, marker_uv, boxes, others, cfg))
    both = valid & seen & np.isfinite(marker_uv).all(axis=(1, 2))
    if both.sum() >= 3:
        uv = np.asarray(marker_uv, float)
        top = uv[:, 2, 1]
        feet = np.maximum(uv[:, 11, 1], uv[:, 14, 1])
        r = np.median(((feet - top) / box_h)[both]) / 0.93   # head marker to ankles ~ 0.93 of the stature
        if not (1 / cfg.stature_tolerance <= r <= cfg.stature_tolerance):
            out.append(Finding("stature_mismatch", f"the recovered body is {r:.2f}x the person's height in the "
                               "image (median): the depth (ground position) or the camera's scale is off — "
                               "the assumed stature or the estimated camera may be wrong",
                               {"ratio": float(r)}))
        g = np.median((np.abs(feet - boxes[:, 3]) / box_h)[both])
        if g > cfg.ground_tolerance:
            out.append(Finding("ground_position_mismatch", f"the recovered feet are {g:.0%} of the person's "
                               "height away from the bottom of her box (median): the poses stand at another "
                               "ground position than the person", {"offset": float(g)}))
    if image_support is not None:
        s = np.asarray(image_support, float)
        ok = valid & np.isfinite(s)
        if ok.sum() >= 3:
            med = float(np.median(s[ok]))
            if med < cfg.support_floor:
                out.append(Finding("low_image_support", f"the refined body stands out from the background by "
                                   f"{med:.0%} (median over the valid frames; floor {cfg.support_floor:.0%}): "
                                   "the poses hardly rest on the image anywhere", {"median": med}))
    if det_frame is not None and det_uv is not None and len(det_frame):
        f = np.asarray(det_frame, int)
        hb = hold_boxes(boxes, cfg.hold_frames)[f]
        have = np.isfinite(hb).all(axis=1)
        d = np.full(len(f), np.inf)
        if have.any():
            d[have] = _box_distance(np.asarray(det_uv, float)[have], hb[have]) / (hb[have, 3] - hb[have, 1])
        far = d > cfg.far_distance
        on_other = np.zeros(len(f), bool)
        if others is not None and len(others):
            duv = np.asarray(det_uv, float)
            held_o = np.stack([hold_boxes(o, cfg.other_hold) for o in others])[:, f]     # (M, K, 4)
            for o in held_o:
                ok = np.isfinite(o).all(axis=1) & far
                if ok.any():
                    do = np.full(len(f), np.inf)
                    do[ok] = _box_distance(duv[ok], o[ok]) / (o[ok, 3] - o[ok, 1])
                    on_other |= do <= cfg.far_distance
        far_all = far & ~on_other
        if on_other.any():
            out.append(Finding("detections_on_other_person", f"{int(on_other.sum())} of {len(f)} retained key-pose "
                               f"detections (frames {', '.join(str(x) for x in f[on_other][:8])}) lie on another "
                               "person's track, not the target's: the linked chain (and the poses through it) may "
                               "follow someone else there; check the overlay, or give the target with camera.yaml's "
                               "person: {frame, box}",
                               {"n_other": int(on_other.sum()), "n": int(len(f)), "frames": f[on_other].tolist()}))
        if far_all.any():
            out.append(Finding("detections_far_from_person", f"{int(far_all.sum())} of {len(f)} retained key-pose "
                               f"detections (frames {', '.join(str(x) for x in f[far_all][:8])}) lie far from "
                               "every person track: the linked chain passes through clutter there",
                               {"n_far": int(far_all.sum()), "n": int(len(f)), "frames": f[far_all].tolist()}))
    if walking and root_xy is not None and camera_xy is not None and valid.sum() > 5:
        xy = np.asarray(root_xy, float)
        k = max(1, int(round(0.5 * fps)))
        vel = np.zeros_like(xy)
        vel[k:-k] = (xy[2 * k:] - xy[:-2 * k]) / (2 * k / fps) if T > 2 * k else 0.0
        ray = xy - np.asarray(camera_xy, float)
        speed = np.linalg.norm(vel, axis=1)
        use = valid & (speed > cfg.min_speed) & (np.linalg.norm(ray, axis=1) > 0)
        if use.sum() > 5:
            cosang = np.abs(np.sum(vel * ray, axis=1)) / (speed * np.linalg.norm(ray, axis=1) + 1e-12)
            frac = float(np.mean(cosang[use] > np.cos(np.radians(cfg.frontal_deg))))
            if frac >= cfg.frontal_fraction:
                out.append(Finding("near_frontal_walk", f"on {frac:.0%} of the walking frames the person walks "
                                   f"within {cfg.frontal_deg:.0f}° of the line of sight (towards or away from "
                                   "the camera): her distance comes from her image size and the assumed "
                                   "stature only, so expect larger depth errors", {"fraction": frac}))
    return valid, out


def _pose_against_people(valid: np.ndarray, marker_uv: np.ndarray, boxes: np.ndarray,
                         others: np.ndarray | None, cfg: SanityConfig) -> list[Finding]:
    """``pose_on_other_person`` and ``pose_far_from_person`` (see the module docstring)."""
    out: list[Finding] = []
    pb = pose_boxes(marker_uv)
    have = np.asarray(valid, bool) & np.isfinite(pb).all(axis=1)
    seen = np.isfinite(boxes).all(axis=1)
    iou_t = np.zeros(len(pb))
    both = have & seen
    iou_t[both] = box_iou(pb[both], boxes[both])
    iou_o = np.zeros(len(pb))
    sighted = np.zeros(len(pb), bool)
    if others is not None and len(others):
        for o in others:
            s = have & np.isfinite(o).all(axis=1)
            sighted |= s
            io = np.zeros(len(pb))
            io[s] = box_iou(pb[s], o[s])
            iou_o = np.maximum(iou_o, io)
    on_other = sighted & (iou_o >= cfg.other_iou) & (iou_o > iou_t + cfg.other_margin)
    near_other = on_other.copy()           # on another person's box held from her nearest sighting
    if others is not None and len(others):
        for o in others:
            oh = hold_boxes(o, cfg.other_hold)
            s = have & np.isfinite(oh).all(axis=1)
            near_other[s] |= box_iou(pb[s], oh[s]) >= cfg.other_iou
    n_sighted = int(sighted.sum())
    if on_other.sum() >= cfg.other_min_sightings and on_other.sum() >= cfg.other_fraction * max(n_sighted, 1):
        fr = np.flatnonzero(on_other)
        out.append(Finding("pose_on_other_person", f"at {len(fr)} of the {n_sighted} frames where another person was "
                           f"sighted (frames {', '.join(str(int(x)) for x in fr[:8])}) the recovered body covers that "
                           "person's box rather than the target's (the most persistent walker): the poses, or the "
                           "target's track, are on someone else there; check the overlay, or give the target with "
                           "camera.yaml's person: {frame, box}", {"n_frames": int(len(fr)), "n_sighted": n_sighted,
                                                                  "frames": fr.tolist()}))
    if both.any():
        h = np.maximum(boxes[:, 3] - boxes[:, 1], 1.0)
        cp = (pb[:, :2] + pb[:, 2:]) / 2
        cb = (boxes[:, :2] + boxes[:, 2:]) / 2
        dc = np.full(len(pb), np.nan)
        dc[both] = np.linalg.norm(cp[both] - cb[both], axis=1) / h[both]
        away = both & (iou_t < cfg.far_iou) & (dc > cfg.far_centre) & ~near_other
        runs = [r for r in frame_runs(away) if r[1] - r[0] + 1 >= cfg.far_min_run]
        if runs:
            n = int(sum(b - a + 1 for a, b in runs))
            out.append(Finding("pose_far_from_person", f"in frames {_runs_text(runs)} the recovered body stands away "
                               "from the person's box and from every other person track: the poses and the person "
                               "track disagree there — one of them is off the person (a lost chain: clutter, the "
                               "wrong scale or depth; or the track on something else); check the "
                               "overlay", {"n_frames": n, "runs": [list(r) for r in runs]}))
    return out


def hold_ends(poses: dict, seen: np.ndarray) -> tuple[dict, np.ndarray]:
    """Golf: the frames before the first and after the last valid pose, where the person is seen, take
    the first / last valid pose (the golfer stands at address before the takeaway and holds the finish).

    Parameters
    ----------
    poses : dict
        A poses artefact; every array with T rows (except ``valid``) is filled from the nearest end.
    seen : ndarray of shape (T,) bool
        Frames where the person track has a box.

    Returns
    -------
    poses : dict
        A copy with the end frames filled and ``valid`` set there.
    held : ndarray of shape (T,) bool
        The frames filled.
    """
    valid = np.asarray(poses.get("valid"), bool)
    T = len(valid)
    held = np.zeros(T, bool)
    if not valid.any():
        return dict(poses), held
    first, last = int(np.argmax(valid)), int(T - 1 - np.argmax(valid[::-1]))
    seen = np.asarray(seen, bool)
    held[:first] = seen[:first]
    held[last + 1:] = seen[last + 1:]
    if not held.any():
        return dict(poses), held
    out = dict(poses)
    src = np.where(np.arange(T) < first, first, last)
    for k, v in poses.items():
        if k == "valid" or not isinstance(v, np.ndarray) or v.ndim == 0 or len(v) != T:
            continue
        a = np.array(v, copy=True)
        if k == "image_support":
            a[held] = np.nan
        else:
            a[held] = a[src[held]]
        out[k] = a
    out["valid"] = valid | held
    return out, held
