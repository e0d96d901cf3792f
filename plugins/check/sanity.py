"""``check/sanity``: absolute sanity checks of the refined poses against the person track
(:mod:`keypose_flow.persons.sanity`): ``person_hidden`` (those frames become not valid),
``detections_far_from_person``, ``low_image_support``, ``stature_mismatch``, ``ground_position_mismatch``,
``near_frontal_walk``. The exports read this stage's poses."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.camera import apply_homography
from keypose_flow.engine.stage import Context, Stage, param
from keypose_flow.export.poses2d import project_markers
from keypose_flow.export.skeleton import camera_from_ground_homography
from keypose_flow.persons.sanity import SanityConfig, check_poses, frame_runs, hold_ends, scene_tracks


@dataclass
class Params(SanityConfig):
    """:class:`keypose_flow.persons.sanity.SanityConfig` and the activity."""

    activity: str = param("walking", "walking (all checks) or golf (no frontal-walk test)",
                          choices=("walking", "golf"))
    hold_ends: bool = param(False, "golf: frames before the first / after the last valid pose where the golfer "
                                   "is seen hold that pose (address before the takeaway, the held finish)")


class SanityCheck(Stage):
    """Named warnings about the poses in absolute terms; hidden frames marked not valid."""

    kind, name, version = "check", "sanity", "1"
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
        for f in findings:
            ctx.warn(f.code, f.message, **f.details)
        out = dict(poses)
        out["valid"] = valid
        out["person_hidden"] = valid0 & ~valid
        return {"poses": out}
