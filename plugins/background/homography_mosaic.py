"""``background/homography_mosaic``: per-frame background of a moving camera, from neighbours warped
into each frame by the registration's frame-to-frame homographies, median in HSV."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.artefacts import Poses, Registration, Scene
from keypose_flow.body import standard_body
from keypose_flow.engine.stage import Context, Port, Stage
from keypose_flow.refine.background import MosaicSettings, homography_mosaic
from keypose_flow.refine.cameras import cameras_from_registration
from keypose_flow.refine.labels import PersonMaskSettings, person_masks


@dataclass
class Params(PersonMaskSettings, MosaicSettings):
    """The person mask and the builder's settings (both core)."""


class HomographyMosaicBackground(Stage):
    """Background of every frame by warping 2k neighbours into it and taking the HSV median."""

    kind, name, version = "background", "homography_mosaic", "1"
    Params = Params
    inputs = {"scene": Port(Scene, "frames (T, H, W, 3) uint8 BGR"),
              "registration": Port(Registration, "H_pair (T, 3, 3): pixels of frame t-1 -> frame t; H_ground for "
                                                 "the mask"),
              "poses": Port(Poses, "optional initial poses: the person's pixels are left out of the medians")}
    optional_inputs = frozenset({"poses"})
    outputs = {"background": "frames (T, H, W, 3) uint8 BGR, enabled"}

    def run(self, inputs, params, ctx: Context):
        scene, reg = self.input_view(inputs, "scene"), self.input_view(inputs, "registration")
        frames, H_pair, valid = scene.frames, reg.H_pair, reg.valid
        if not valid.all():
            ctx.warn("registration_gaps", f"{int((~valid).sum())} frame-to-frame homographies are "
                     "invalid; the mosaic is blurred around them", frames=np.flatnonzero(~valid).tolist())
        masks = None
        poses = self.input_view(inputs, "poses") if "poses" in inputs else None
        if poses is not None:
            T, H, W = frames.shape[:3]
            cams = cameras_from_registration(scene.K, reg.H_ground, W, H)
            masks = person_masks(poses.joints, poses.valid, standard_body(poses.body_scale), cams, (H, W), params.mask_scale,
                                 params.mask_margin)
        out = ctx.allocate(frames.shape, np.uint8)   # a long clip: chunks on disk
        # speed (#18): frame chunks in threads (OpenCV and numpy on whole images release the GIL), each
        # with its k * step neighbours either side, written out in order: the same backgrounds
        from keypose_flow.parallel import imap_chunks
        args = (frames, H_pair, params, masks)
        for (lo, hi), part in imap_chunks(_mosaic_chunk, len(frames), args, min_chunk=2 * params.k * params.step,
                                          max_chunk=MAX_CHUNK):
            out[lo:hi] = part
        return {"background": {"frames": out, "enabled": True}}


#: frames per chunk at most (a chunk and its neighbours are read into memory: ~ 60 MB at 320x240)
MAX_CHUNK = 256


def _mosaic_chunk(lo: int, hi: int, frames, H_pair: np.ndarray, params: Params, masks) -> np.ndarray:
    """Backgrounds of frames ``[lo, hi)``: the mosaic of the clip ``[lo − k step, hi + k step)`` (what those
    frames see of their neighbours) with only ``lo .. hi − 1`` as targets."""
    ctx_frames = params.k * params.step
    a, b = max(0, lo - ctx_frames), min(len(frames), hi + ctx_frames)
    return homography_mosaic(frames[a:b], H_pair[a:b], k=params.k, step=params.step,
                             min_samples=params.min_samples, gain=params.gain,
                             person_masks=None if masks is None else masks[a:b], targets=(lo - a, hi - a))
