"""``linker/viterbi``: the paper's dynamic programme over (X, Y, O) (keypose_flow.linking.viterbi)."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from keypose_flow.artefacts import Track
from keypose_flow.engine.stage import Context, Port, Stage, param
from keypose_flow.linking import ViterbiParams, link_viterbi, rival_chain

from .ports import INPUTS, TRACK_DOC, finish, model_cycle, prepare, rival_fields


@dataclass
class Params(ViterbiParams):
    """The linking programme's constants (:class:`~keypose_flow.linking.ViterbiParams`) and the stage's own."""

    ambiguity_margin: float = param(0.0, "warn left_right_ambiguous when the best chain half a cycle away from "
                                         "the retained one scores within this many log units (scored with the "
                                         "retained pass's constants); 0 (default): the linker does not warn, "
                                         "the refiner decides between the chains on image evidence and warns "
                                         "on its refined margin (docs/link.md, 'Candidate chains'; the linker's "
                                         "gap does not separate mirrors from correct tracks)")
    cycle_from_model: bool = param(False, "with a motion_model input, take Nc and v from the model's cycle "
                                          "duration and stride for the hypotheses' α (off by default: the "
                                          "templates' α are the training samples', docs/link.md)")


class ViterbiLinker(Stage):
    """Link walking key-posture detections into one consistent track."""

    kind, name, version = "linker", "viterbi", "6"
    Params = Params
    inputs = INPUTS
    optional_inputs = frozenset({"motion_model"})
    outputs = {"track": Port(Track, TRACK_DOC + "; rival_frame (R,), rival_score_gap: the best chain away from the "
                                           "retained detections and how far below the retained one it scores; "
                                           "rival_ground_xy, rival_heading, rival_frame_heading, rival_alpha, "
                                           "rival_key, rival_hypothesis: its detections (a candidate chain of "
                                           "the initialiser and the refiner)")}

    def run(self, inputs, params: Params, ctx: Context):
        hyp, xy, hd, fps = prepare(inputs, "linker/viterbi")
        cycle_frames, speed = params.cycle_frames, params.speed
        pred = model_cycle(inputs.get("motion_model"), hyp, params.reference_fps) \
            if params.cycle_from_model else None
        if pred is not None:
            cycle_frames, speed = pred
            ctx.log.info("cycle from the motion model: Nc = %.1f frames at %g fps, v = %.2f m/s",
                         cycle_frames, params.reference_fps, speed)
        vp = replace(params, cycle_frames=cycle_frames, speed=speed)
        n_frames = self.input_view(inputs, "registration").n_frames
        track = link_viterbi(hyp, xy, hd, fps, vp, n_frames=n_frames)
        if not track.success:
            ctx.warn("few_detections", f"only {len(track.frame)} detection(s) could be linked; the initialiser "
                     "needs two or more (check the detector's output or loosen the linker)",
                     n_hypotheses=int(len(xy)))
        ctx.log.info("%s", track.message)
        out = finish(track.to_artefact(), hyp)
        rival = rival_chain(hyp, xy, hd, fps, track, vp)
        gap = float(track.score - rival.score) if rival.success and track.success else float("inf")
        out["rival_frame"] = rival.frame.astype(np.int64)
        out["rival_score_gap"] = gap
        out.update(rival_fields(rival, hyp))
        if gap < params.ambiguity_margin:
            ctx.warn("left_right_ambiguous",
                     f"a chain of detections away from the retained ones (frames {rival.frame.tolist()}) scores "
                     f"within {gap:.2f} of it: seen from the side, the key posture and its mirror (the other "
                     "leg in front) look alike, so the legs of the recovered motion may be swapped",
                     rival_frames=rival.frame.tolist(), score_gap=round(gap, 3))
        else:
            ctx.log.info("rival chain (frames %s) scores %.2f below the retained one (the refiner compares the "
                         "chains on image evidence)", rival.frame.tolist(), gap)
        return {"track": out}
