"""``placement/golf_size``: the golfer's size (``body_scale``) from the linked key postures' template
heights at the depth the scene's camera gives (:mod:`keypose_flow.placement.golf`), between the
initializer and the appearance / refiner stages of the golf pipelines. The poses keep their ground
points; the body is scaled about them (the feet stay on z = 0). With ``stature_sigma`` > 0 (a static
camera) the ground point first moves along the camera's line of sight to where the feet's row and the
golfer's size, under a stature prior, agree best (:func:`keypose_flow.placement.golf.depth_from_stature`),
and the size is measured there."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.artefacts import Hypotheses, Poses, Registration, Scene, Track
from keypose_flow.engine.stage import Context, Port, Stage, param
from keypose_flow.motion_model import MotionModel
from keypose_flow.placement.golf import depth_from_stature, golf_body_scale, key_statures
from keypose_flow.refine.poses import poses_artefact, reference_root_xy


@dataclass
class Params:
    weight: float = param(1.0, "fraction of the measured log-scale kept (0: the standard body's size, "
                               "1: the keys' median)", low=0, high=1)
    min_scale: float = param(0.85, "smallest body scale", low=0, low_open=True)
    max_scale: float = param(1.2, "largest body scale", low=0, low_open=True)
    nominal_height: float = param(1.75, "metres a template's window height stands for (the templates "
                                        "stage's nominal_height)", low=0, low_open=True)
    stature_sigma: float = param(0.0, "static camera: σ of the golfer's stature about the standard body's "
                                      "(fraction) of the prior that makes the keys' heights a second "
                                      "measurement of his distance, combined with the feet's by their σ "
                                      "(keypose_flow/placement/golf.py); 0: off, the keys' place kept", low=0)
    anchor_sigma_tan: float = param(0.25, "stature_sigma: σ of the swing's ground anchor row times the tangent "
                                          "of the camera's elevation, pixels (the row's σ is this / "
                                          "tan(elevation); the RMS over the 12 stress train swings)", low=0,
                                    low_open=True)


class GolfSize(Stage):
    """The golfer's size from the matched templates' heights at the camera's depth."""

    kind, name, version = "placement", "golf_size", "2"
    Params = Params
    inputs = {"scene": Port(Scene, "K (3, 3)"),
              "registration": Port(Registration, "H_ground (T, 3, 3): each frame's camera"),
              "track": Port(Track, "the linked key postures (linker/golf_pair): frame, ground_xy, hypothesis"),
              "hypotheses": Port(Hypotheses, "height_px (N,) scene pixels of each detection's template (not "
                                             "connected: the poses pass unchanged, e.g. an oracle track)"),
              "poses": Port(Poses, "initial poses (initializer/*)"),
              "motion_model": Port(MotionModel, "the motion model the poses are posed with")}
    optional_inputs = frozenset({"hypotheses"})
    outputs = {"poses": Port(Poses, "the poses at the golfer's size (body_scale), same ground points "
                                    "(moved by golf_depth_shift (2,) m with stature_sigma); "
                                    "golf_key_statures (K,) per linked key (NaN: not measured)")}

    def run(self, inputs, params: Params, ctx: Context):
        scene, reg = self.input_view(inputs, "scene"), self.input_view(inputs, "registration")
        tr, poses = self.input_view(inputs, "track"), self.input_view(inputs, "poses")
        model = self.input_view(inputs, "motion_model")
        hyp = inputs.get("hypotheses")
        out = poses.to_artefact()
        if hyp is None:
            ctx.log.info("%s: no hypotheses connected: the poses keep their size", self.plugin_id())
            return {"poses": out}
        frames = np.asarray(tr.frame, int)
        if len(frames) == 0:
            ctx.warn("golf_size_unmeasured", "no linked key posture: the standard body's size kept")
            return {"poses": out}
        h = np.asarray(hyp["height_px"], float)[np.asarray(tr.hypothesis, int)]
        Hg = np.asarray(reg.H_ground, float)[frames]
        shift = np.zeros(2)
        if params.stature_sigma > 0 and scene.static_camera:
            dep = depth_from_stature(scene.K, Hg[0], np.asarray(tr.ground_xy, float).mean(0), h,
                                     params.anchor_sigma_tan, params.stature_sigma, params.nominal_height)
            ctx.log.info("%s: %s", self.plugin_id(), dep.message)
            shift = dep.shift
        st = key_statures(scene.K, Hg, np.asarray(tr.ground_xy, float) + shift, h, params.nominal_height)
        res = golf_body_scale(st, params.weight, params.min_scale, params.max_scale)
        ctx.log.info("%s: %s", self.plugin_id(), res.message)
        if not res.success:
            ctx.warn("golf_size_unmeasured", res.message)
            return {"poses": out}
        heading = np.unwrap(poses.heading)
        s_in = float(poses.body_scale)
        xy = reference_root_xy(model, poses.phase, poses.alpha, poses.root_pos, heading, s_in) + shift
        sized = poses_artefact(model, poses.phase, poses.alpha, xy, heading, poses.valid,
                               body_scale=res.body_scale * s_in, frame_kind=poses.frame_kind)
        for k, v in out.items():
            sized.setdefault(k, v)          # the fields the poses carry besides the motion (kept)
        sized["golf_key_statures"] = np.asarray(st, float)
        sized["golf_depth_shift"] = np.asarray(shift, float)
        return {"poses": sized}
