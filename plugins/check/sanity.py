"""``check/sanity``: absolute sanity checks of the refined poses against the person track
(:mod:`keypose_flow.persons.sanity`): ``person_hidden`` (those frames become not valid),
``detections_far_from_person``, ``detections_on_other_person``, ``pose_on_other_person``,
``pose_far_from_person``, ``low_image_support``, ``stature_mismatch``, ``ground_position_mismatch``,
``near_frontal_walk``; and here, so that no way of landing on a tree or a passer-by stays silent:

| code | what |
|---|---|
| ``image_support_lost`` | a run of valid frames where the body stands out from the background by less than the absolute floor (``low_image_support`` judges the median only, ``weak_image_support`` judges relative to the clip and only where the background was seen) |
| ``person_track_jump`` | the person track's box moves by more than ``jump_box_heights`` of its height from one sighting to the next beyond the camera's motion, or changes size by more than ``jump_size`` in log: the track may have switched to someone or something else |
| ``other_person_near`` | another person's track comes within ``near_other`` of her height of the target: a switch there cannot be told from the boxes |

The exports read this stage's poses."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.camera import apply_homography
from keypose_flow.engine.stage import Context, Stage, param
from keypose_flow.export.poses2d import project_markers
from keypose_flow.export.skeleton import camera_from_ground_homography
from keypose_flow.persons import others_near
from keypose_flow.persons.sanity import Finding, SanityConfig, check_poses, frame_runs, hold_ends, scene_tracks


@dataclass
class Params(SanityConfig):
    """:class:`keypose_flow.persons.sanity.SanityConfig` and the activity."""

    activity: str = param("walking", "walking (all checks) or golf (no frontal-walk test)",
                          choices=("walking", "golf"))
    hold_ends: bool = param(False, "golf: frames before the first / after the last valid pose where the golfer "
                                   "is seen hold that pose (address before the takeaway, the held finish)")
    support_min_run: int = param(8, "image_support_lost: at least this many consecutive valid frames under "
                                    "support_floor", low=1)
    jump_box_heights: float = param(0.35, "person_track_jump: the box centre moves more than this (box heights) "
                                          "between consecutive sightings, beyond the camera's motion (+ 0.05 a "
                                          "frame of gap)", low=0)
    jump_size: float = param(0.35, "person_track_jump: or its height changes by more than this in log between two "
                                   "HOG sightings (above log(4/3), the three pyramid steps persons/hog links "
                                   "as one person; 0.25 fired on good tracks)", low=0)
    near_other: float = param(0.6, "other_person_near: another track's centre within this (target box heights) "
                                   "of the target's", low=0)


def support_lost(valid: np.ndarray, support: np.ndarray | None, floor: float, min_run: int) -> list[Finding]:
    """``image_support_lost``: runs of at least ``min_run`` valid frames with ``support`` under ``floor``.

    Parameters
    ----------
    valid : ndarray of shape (T,) bool
    support : ndarray of shape (T,), optional
        The refiner's image support (body vs its ring, 0-1); NaN where not measured.
    floor : float
    min_run : int

    Returns
    -------
    list of Finding
    """
    if support is None:
        return []
    s = np.asarray(support, float)
    low = np.asarray(valid, bool) & np.isfinite(s) & (s < floor)
    runs = [r for r in frame_runs(low) if r[1] - r[0] + 1 >= min_run]
    if not runs:
        return []
    n = int(sum(b - a + 1 for a, b in runs))
    where = ", ".join(f"{a}-{b}" for a, b in runs)
    med = float(np.median(np.concatenate([s[a:b + 1] for a, b in runs])))
    return [Finding("image_support_lost", f"in frames {where} the recovered body stands out from the background by "
                    f"{med:.0%} (under the absolute floor {floor:.0%} for {min_run} frames or more): the poses "
                    "there do not rest on the person — a tree, a passer-by or the background, or she is hidden; "
                    "check the overlay", {"runs": [list(r) for r in runs], "n_frames": n, "support": med})]


def track_jumps(boxes: np.ndarray, shift: np.ndarray | None, box_heights: float, size: float,
                source: np.ndarray | None = None) -> list[Finding]:
    """``person_track_jump``: sightings of the person track that are not where the previous one was.

    Parameters
    ----------
    boxes : ndarray of shape (T, 4)
        The target's boxes, pixels; NaN where she is not found.
    shift : ndarray of shape (T, 2), optional
        Image shift of the background from frame t-1 to t, the same pixels (``persons``' ``shift_px``;
        None: a static camera).
    box_heights, size : float
        The centre may move ``box_heights`` (+ 0.05 a frame of gap) of the box height beyond the
        camera's shift, the height change by ``size`` in log.
    source : ndarray of shape (T,) int, optional
        Where each box came from (``persons``' ``source``: 1 a HOG detection, 2 a foreground blob, 0 none).
        Given, the size rule compares two HOG sightings only: a foreground blob's box is not drawn to
        HOG's proportions (it holds her shadow, or misses her feet), so a HOG box next to a blob box
        differs in size on a good track. None: every pair of sightings (the move rule always does).

    Returns
    -------
    list of Finding
    """
    b = np.asarray(boxes, float)
    ok = np.flatnonzero(np.isfinite(b).all(axis=1) & (b[:, 3] > b[:, 1]))
    if len(ok) < 2:
        return []
    sh = np.zeros((len(b), 2)) if shift is None else np.nan_to_num(np.asarray(shift, float))
    cum = np.cumsum(sh, axis=0)
    c = (b[ok, :2] + b[ok, 2:]) / 2 - cum[ok]
    h = b[ok, 3] - b[ok, 1]
    gap = np.diff(ok)
    d = np.linalg.norm(np.diff(c, axis=0), axis=1) / np.minimum(h[1:], h[:-1])
    dh = np.abs(np.diff(np.log(h)))
    if source is not None:
        hog = np.asarray(source)[ok] == 1
        dh = np.where(hog[1:] & hog[:-1], dh, 0.0)
    jump = (d > box_heights + 0.05 * (gap - 1)) | (dh > size)
    if not jump.any():
        return []
    frames = ok[1:][jump]
    return [Finding("person_track_jump", f"the person track jumps at frames {', '.join(str(int(f)) for f in frames[:8])}"
                    f"{' …' if len(frames) > 8 else ''} (its box moves by up to {float(d[jump].max()):.2f} of her "
                    f"height beyond the camera's motion, or changes size by up to {float(np.exp(dh[jump].max())):.2f}x, "
                    "from one sighting to the next): the track, and the poses on it, may have switched to someone "
                    "or something else there; check the overlay, or give the target with camera.yaml's person: "
                    "{frame, box}", {"frames": frames.tolist(), "max_move": float(d[jump].max()),
                                     "max_size": float(np.exp(dh[jump].max()))})]


def others_nearby(boxes: np.ndarray, tracks: np.ndarray | None, target: int, near: float,
                  valid: np.ndarray) -> list[Finding]:
    """``other_person_near``: frames with a valid pose where another person's track comes near the target
    (:func:`keypose_flow.persons.others_near`)."""
    if tracks is None:
        return []
    fr = others_near(boxes, tracks, target, near=near)
    fr = fr[np.asarray(valid, bool)[fr]] if len(fr) else fr
    if not len(fr):
        return []
    runs = frame_runs(np.isin(np.arange(len(boxes)), fr))
    where = ", ".join(f"{a}-{b}" if b > a else f"{a}" for a, b in runs[:8]) + (" …" if len(runs) > 8 else "")
    return [Finding("other_person_near", f"in frames {where} another person comes within {near:.1f} of her height of "
                    "the person followed: a switch of the track to them cannot be told from the boxes there; check "
                    "the overlay at those frames, or give the target with camera.yaml's person: {frame, box}",
                    {"frames": fr.tolist(), "runs": [list(r) for r in runs]})]


class SanityCheck(Stage):
    """Named warnings about the poses in absolute terms; hidden frames marked not valid."""

    kind, name, version = "check", "sanity", "2"
    Params = Params
    inputs = {"scene": "scene (K, H_ground_ref, fps, static_camera)", "poses": "refined poses",
              "persons": "persons/* output (boxes_scene)", "registration": "ground homographies per frame",
              "track": "linker output (retained detections: frame, ground_xy)"}
    optional_inputs = frozenset({"registration", "track"})
    outputs = {"poses": "the poses with `valid` False where the person is hidden; `person_hidden (T,)` bool; "
                        "golf with hold_ends: the end frames filled"}

    def run(self, inputs, params: Params, ctx: Context):
        scene, poses, per = inputs["scene"], inputs["poses"], inputs["persons"]
        T = len(poses["markers"])
        boxes = np.asarray(per.get("boxes_scene", per["boxes"]), float)
        if len(boxes) != T:
            raise ValueError(f"check/sanity: the person track has {len(boxes)} frames, the poses {T}; connect "
                             "the persons stage of the same scene")
        reg = inputs.get("registration")
        H = (np.asarray(reg["H_ground"], float) if reg is not None
             else np.broadcast_to(np.asarray(scene["H_ground_ref"], float), (T, 3, 3)))
        K = np.asarray(scene["K"], float)
        uv, _ = project_markers(poses["markers"], K, H, 1.0)
        R, t = camera_from_ground_homography(K, H)
        cam = -np.einsum("tji,tj->ti", R, t)[:, :2]
        det_f = det_uv = None
        tr = inputs.get("track")
        if tr is not None and len(np.asarray(tr["frame"])):
            det_f = np.asarray(tr["frame"], int)
            det_uv = apply_homography(H[det_f], np.asarray(tr["ground_xy"], float)[:, None, :])[:, 0]
        walking = params.activity == "walking"
        if params.hold_ends:
            poses, held = hold_ends(dict(poses), np.isfinite(boxes).all(axis=1))
            if held.any():
                runs = frame_runs(held)
                ctx.warn("ends_held", "frames " + ", ".join(f"{a}-{b}" for a, b in runs) + " hold the first / "
                         "last recovered pose (the golfer at address before the takeaway, the held finish): "
                         "not refined against those frames", runs=[list(r) for r in runs])
        valid0 = np.asarray(poses.get("valid", np.ones(T, bool)), bool)
        valid, findings = check_poses(valid0, uv, boxes, root_xy=np.asarray(poses["root_pos"], float)[:, :2],
                                      camera_xy=cam, fps=float(scene["fps"]),
                                      image_support=poses.get("image_support"), det_frame=det_f, det_uv=det_uv,
                                      walking=walking, cfg=params, tracks=scene_tracks(per, scene),
                                      target=int(per.get("target", -1)))
        findings += support_lost(valid, poses.get("image_support"), params.support_floor, params.support_min_run)
        shift = per.get("shift_px")
        if shift is not None and not bool(scene.get("static_camera", True)):
            shift = np.asarray(shift, float) * float(per.get("scale", scene.get("scale", 1.0)))
        else:
            shift = None
        if not params.hold_ends:       # a golfer's held box is one box: nothing to jump
            src = per.get("source")
            src = np.asarray(src) if src is not None and len(np.asarray(src)) == T else None
            findings += track_jumps(boxes, shift, params.jump_box_heights, params.jump_size, src)
        findings += others_nearby(boxes, scene_tracks(per, scene), int(per.get("target", -1)), params.near_other,
                                  valid)
        for f in findings:
            ctx.warn(f.code, f.message, **f.details)
        out = dict(poses)
        out["valid"] = valid
        out["person_hidden"] = valid0 & ~valid
        return {"poses": out}
