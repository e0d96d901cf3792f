"""``placement/ground_contact``: the person's scale and the depth from the ground contact
(:mod:`keypose_flow.placement.contact`), between the initializer and the refiner: the initial poses at the
person's size (``body_scale``), moved along each frame's line of sight so that the feet touch the ground
where the silhouette's feet do."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.artefacts import Poses, Registration, Scene
from keypose_flow.body import standard_body
from keypose_flow.engine.stage import Context, Port, Stage, param
from keypose_flow.motion_model import MotionModel
from keypose_flow.placement import PlacementSettings, place_poses
from keypose_flow.placement.background import person_free_background
from keypose_flow.refine.cameras import cameras_from_registration
from keypose_flow.refine.labels import person_masks
from keypose_flow.refine.poses import poses_artefact, reference_root_xy, scale_about_ground


@dataclass
class Params(PlacementSettings):
    """:class:`keypose_flow.placement.PlacementSettings` and the golf address frames."""

    address_margin: float = param(0.03, "golf: frames whose phase is at most the model's address key phase plus "
                                  "this are measured (the stand and the address: feet planted, the club low)",
                                  low=0, high=1)


class GroundContactPlacement(Stage):
    """Scale of the standard body from the silhouette's height; depth from where the feet touch the ground."""

    kind, name, version = "placement", "ground_contact", "2"
    Params = Params
    inputs = {"scene": Port(Scene, "frames (T, H, W, 3) uint8 BGR, K"),
              "registration": Port(Registration, "H_ground (T, 3, 3): each frame's camera"),
              "poses": Port(Poses, "initial poses (initializer/*)"),
              "motion_model": Port(MotionModel, "the motion model the poses are posed with"),
              "background": "frames (T, H, W, 3) + enabled (background/*): the person's foreground; with "
                            "trusted (T, H, W) (placement/person_free_background) it is used as it is, "
                            "else (clean_background) the region around the person is rebuilt here"}
    outputs = {"poses": Port(Poses, "the poses at the person's size (body_scale), moved along the line of "
                                    "sight to the ground contact; placement_shift (T,) metres along the "
                                    "line of sight, placement_frame_scale (T,) (NaN: not measured), "
                                    "placement_sigma (T,) metres (the depth's uncertainty, inf: not placed)")}

    def run(self, inputs, params: Params, ctx: Context):
        scene, poses = self.input_view(inputs, "scene"), self.input_view(inputs, "poses")
        model = self.input_view(inputs, "motion_model")
        frames = scene.frames
        T, H, W = frames.shape[:3]
        if poses.n_frames != T:
            raise ValueError(f"{self.plugin_id()}: the poses cover {poses.n_frames} frames, the scene {T}; "
                             "connect the initializer run on this scene")
        bg = inputs["background"]
        heading = np.unwrap(poses.heading)
        s_in = float(poses.body_scale)
        root_xy = reference_root_xy(model, poses.phase, poses.alpha, poses.root_pos, heading, s_in)
        out = poses.to_artefact()
        if not bool(bg.get("enabled", True)):
            ctx.warn("placement_skipped", "no background model (background/none): the person's silhouette "
                     "cannot be measured, the poses keep the standard body's size and the detections' depth")
            return {"poses": out}
        cams = cameras_from_registration(scene.K, self.input_view(inputs, "registration").H_ground, W, H)
        J1 = scale_about_ground(poses.joints, root_xy, 1.0 / s_in)
        measure = None if model.periodic else self._address_frames(model, poses.phase, params.address_margin)
        backgrounds, trusted = bg["frames"], bg.get("trusted")
        if trusted is not None:           # placement/person_free_background did it
            if getattr(trusted, "dtype", None) != bool:
                trusted = np.asarray(trusted, bool)   # (a long clip's bool one stays lazy: read per frame)
        elif params.clean_background:
            # the background model's median holds a walker seen front-on or from behind: rebuild it
            # around her from frames where she stands elsewhere
            masks = person_masks(poses.joints, poses.valid, standard_body(s_in), cams, (H, W),
                                 allocate=ctx.allocate)
            backgrounds, trusted = person_free_background(
                frames, backgrounds, self.input_view(inputs, "registration").H_ground, masks,
                frames_to_clean=poses.valid if measure is None else (measure & poses.valid), settings=params,
                allocate=ctx.allocate)     # a long clip's masks and backgrounds go to the stage's spool file
        res = place_poses(J1, root_xy, poses.valid, cams, frames, backgrounds, standard_body,
                          bool(model.periodic), params, measure=measure, trusted=trusted, fps=float(scene.fps))
        ctx.log.info("%s: %s", self.plugin_id(), res.message)
        if not res.success:
            ctx.warn("placement_unmeasured", res.message, **res.details)
            return {"poses": out}
        placed = poses_artefact(model, poses.phase, poses.alpha, res.root_xy, heading, poses.valid,
                                body_scale=res.body_scale, frame_kind=poses.frame_kind)
        for k, v in out.items():
            placed.setdefault(k, v)            # the fields the poses carry besides the motion (kept)
        if isinstance(out.get("candidates"), dict):
            placed["candidates"] = self._place_candidates(model, out["candidates"], res, cams, frames, backgrounds,
                                                          trusted, measure, params, float(scene.fps), ctx)
        placed["placement_shift"] = res.shift
        placed["placement_frame_scale"] = res.frame_scale
        placed["placement_sigma"] = res.sigma
        return {"poses": placed}

    def _place_candidates(self, model, cands: dict, res, cams, frames, backgrounds, trusted, measure,
                          params: Params, fps: float, ctx: Context) -> dict:
        """The initializer's rival chains at the clip's scale, each moved by the shift of its detections.

        The depth error the shift corrects is the detections' (their ground points, along the ray), so the
        chains on the kept chain's detections (``mirror``; :data:`keypose_flow.chain_groups.SAME_DETECTIONS`)
        take the kept chain's shift, and the chains on other detections (``shifted``, ``shifted_mirror``)
        the shift of their own group's first chain, measured by its own ground contact at the clip's
        scale (the kept chain's shift put them 10-70 cm off: their detections are not the kept ones).
        Each placed chain carries the uncertainty of its shift, ``placement_sigma`` (T,) metres: the kept
        chain's for the chains on its detections, its group's own where its own contact placed the frame."""
        from keypose_flow.chain_groups import SAME_DETECTIONS
        group = {name: base for base, names in SAME_DETECTIONS.items() for name in names}
        shifts = {"kept": (np.asarray(res.shift, float), None, np.asarray(res.sigma, float))}
        placed = {}
        for name, c in cands.items():
            base = group.get(name, name)
            if base not in shifts:
                src = cands.get(base, c)
                shifts[base] = self._own_shift(model, src, res, cams, frames, backgrounds, trusted, measure,
                                               params, fps)
            placed[name] = self._moved(model, c, res.body_scale, shifts[base][0], cams)
            placed[name]["placement_sigma"] = shifts[base][2]
        own = [f"{b} {n} frames" for b, (_, n, _) in shifts.items() if n is not None]
        if own:
            ctx.log.info("%s: candidate chains on other detections placed by their own ground contact: %s "
                         "(the others take the kept chain's shift)", self.plugin_id(), ", ".join(own))
        return placed

    @staticmethod
    def _own_shift(model, cand: dict, res, cams, frames, backgrounds, trusted, measure, params: Params,
                   fps: float) -> tuple[np.ndarray, int, np.ndarray]:
        """A candidate chain's shift (T,) along each frame's line of sight: its own ground contact at the
        clip's scale where that places the frame, the kept chain's (``res.shift``) elsewhere; the number
        of frames placed by its own; and the shift's uncertainty (T,) metres, its own or the kept
        chain's (``res.sigma``) likewise."""
        view = Poses.from_artefact(cand)
        head = np.unwrap(view.heading)
        s_in = float(view.body_scale)
        xy = reference_root_xy(model, view.phase, view.alpha, view.root_pos, head, s_in)
        J1 = scale_about_ground(view.joints, xy, 1.0 / s_in)
        own = place_poses(J1, xy, view.valid, cams, frames, backgrounds, standard_body, bool(model.periodic),
                          params, measure=measure, trusted=trusted, fps=fps, body_scale=res.body_scale)
        if not own.success:
            return np.asarray(res.shift, float), 0, np.asarray(res.sigma, float)
        mine = np.isfinite(own.sigma)
        return np.where(mine, own.shift, res.shift), int(mine.sum()), np.where(mine, own.sigma, res.sigma)

    @staticmethod
    def _moved(model, cand: dict, body_scale: float, shift: np.ndarray, cams) -> dict:
        """A candidate chain's poses at the clip's scale, each frame moved by ``shift`` (T,) metres along
        its line of sight."""
        view = Poses.from_artefact(cand)
        head = np.unwrap(view.heading)
        xy = reference_root_xy(model, view.phase, view.alpha, view.root_pos, head, view.body_scale)
        for t in np.flatnonzero(shift):
            d = xy[t] - cams[t].center[:2]
            xy[t] += shift[t] * d / max(float(np.linalg.norm(d)), 1e-9)
        moved = poses_artefact(model, view.phase, view.alpha, xy, head, view.valid, body_scale=body_scale,
                               frame_kind=view.frame_kind)
        for k, v in cand.items():
            moved.setdefault(k, v)
        return moved

    @staticmethod
    def _address_frames(model, phase: np.ndarray, margin: float) -> np.ndarray:
        """Golf: (T,) bool, the frames up to the address key posture (+ ``margin`` of phase); the first
        key posture when the model has no ``address``."""
        names = [str(k) for k in model.key_names]
        ph = np.asarray(model.key_phases, float)
        limit = ph[names.index("address")] if "address" in names else float(ph.min())
        return np.asarray(phase, float) <= limit + margin
