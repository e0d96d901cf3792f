"""``linker/viterbi``: the paper's dynamic programme over (X, Y, O) (keypose_flow.linking.viterbi)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.artefacts import Track
from keypose_flow.engine.stage import Context, Port, Stage, param
from keypose_flow.linking import ViterbiParams, link_viterbi, rival_chain

from .ports import INPUTS, TRACK_DOC, finish, model_cycle, prepare


@dataclass
class Params:
    cycle_frames: float = param(30.0, "Nc: frames per key-posture cycle at reference_fps")
    cycle_tolerance: float = param(10.0, "Δt: frames at reference_fps")
    reference_fps: float = param(25.0, "fps at which cycle_frames and cycle_tolerance are given")
    speed: float = param(5.0 / 3.6, "v: walking speed, m/s (dc = v Nc / reference_fps)")
    ring_sigma: float = param(0.4, "Δdc: radial deviation from the ring per cycle, m")
    angle_sigma_deg: float = param(20.0, "Δφ: angle between displacement and heading, degrees")
    heading_bins: int = param(8, "discrete headings O")
    p_same_heading: float = param(0.6, "probability of keeping the heading bin over a cycle")
    max_cycles: int = param(3, "longest transition in cycles (bridges missed detections)")
    miss_penalty: float = param(6.0, "log penalty per key posture a path leaves unexplained (a skipped cycle, "
                                     "or a whole cycle before its first / after its last detection)")
    reward: float = param(4.0, "log reward per retained detection (only with reward_per: detection)")
    score_weight: float = param(5.0, "w, weight of log(b / b_ref)")
    reward_per: str = param("cycle", "'cycle': charge miss_penalty per unexplained key posture and nothing per "
                                     "detection; 'detection': the first version's reward per retained "
                                     "detection (a path fitting one more detection won by it: the mirror "
                                     "posture on side views), kept as an ablation",
                            choices=("cycle", "detection"))
    score_reference: str = param("quantile", "b_ref: the score_quantile of the per-frame best scores, or "
                                             "the median candidate score (first version)",
                                 choices=("quantile", "median"))
    score_quantile: float = param(0.5, "quantile of the per-frame best scores used as b_ref")
    edge_frames: int = param(1, "hypotheses this close to either end are ignored (the templates' t-1 / t+1 "
                                "slots fall outside the video)")
    heading_offsets_deg: list = param(factory=lambda: [0.0, 180.0],
                                      doc="heading hypotheses per detection, degrees from the detector's")
    heading_offset_logp: list = param(factory=lambda: [0.0, -3.0], doc="log prior of each heading offset")
    grid_cell: float = param(0.1, "ground grid cell, m")
    key_phases: list = param(factory=list, doc="cycle phase of each key posture (empty: evenly spaced)")
    max_per_frame: int = param(20, "strongest hypotheses per frame considered (0: all)")
    gap_sigma: float = param(5.0, "Gaussian on the frame gap around c Nc inside the window, frames at "
                                  "reference_fps (0: flat window)")
    motion_heading_weight: float = param(0.6, "retained headings move this fraction of the way from the "
                                              "detector's (45° template views) to the direction of travel "
                                              "between neighbouring detections (0: the detector's)")
    timing_window: float = param(5.0, "half-width (frames at reference_fps) of the response peak whose centroid "
                                      "gives a retained detection's frame and position (0: the retained "
                                      "hypothesis' frame; keypose_flow/linking/timing.py)")
    cycle_from_path: bool = param(True, "re-link once with Nc and dc measured on the first pass's path (frames "
                                        "and metres per cycle) when Nc is off by cycle_refit_min or more")
    cycle_refit_min: float = param(1.0, "smallest Nc correction (frames at reference_fps) that triggers the "
                                        "second pass")
    edge_count: str = param("floor", "key postures a path is charged for before its first / after its last "
                                     "detection: 'floor' ⌊(gap − e) / Nc⌋, or 'soft', the expected count under "
                                     "the gap model (c Nc ± gap_sigma √c; docs/link.md for the trade-off)",
                            choices=("floor", "soft"))
    ambiguity_margin: float = param(1.0, "warn left_right_ambiguous when the best chain half a cycle away from "
                                         "the retained one scores within this many log units (scored with the "
                                         "retained pass's constants; on the walking eval scenes the gaps of "
                                         "correct tracks were 0.73-3.21, the mirror track of 16_15 circle 0.27)")
    cycle_from_model: bool = param(False, "with a motion_model input, take Nc and v from the model's cycle "
                                         "duration and stride for the hypotheses' α (the paper's Nc = 30 "
                                         "is for 5 km/h adults). Off by default: the templates' α are the "
                                         "training samples', so the prediction is the same 26.9 frames for "
                                         "every scene (the eval subjects cycle in 30-31 frames)")


class ViterbiLinker(Stage):
    """Link walking key-posture detections into one consistent track."""

    kind, name, version = "linker", "viterbi", "5"
    Params = Params
    inputs = INPUTS
    optional_inputs = frozenset({"motion_model"})
    outputs = {"track": Port(Track, TRACK_DOC + "; rival_frame (R,), rival_score_gap: the best chain away from the "
                                           "retained detections and how far below the retained one it scores")}

    def run(self, inputs, params: Params, ctx: Context):
        hyp, xy, hd, fps = prepare(inputs, "linker/viterbi")
        cycle_frames, speed = params.cycle_frames, params.speed
        pred = model_cycle(inputs.get("motion_model"), hyp, params.reference_fps) \
            if params.cycle_from_model else None
        if pred is not None:
            cycle_frames, speed = pred
            ctx.log.info("cycle from the motion model: Nc = %.1f frames at %g fps, v = %.2f m/s",
                         cycle_frames, params.reference_fps, speed)
        vp = ViterbiParams(cycle_frames=cycle_frames, cycle_tolerance=params.cycle_tolerance,
                           reference_fps=params.reference_fps, speed=speed, ring_sigma=params.ring_sigma,
                           angle_sigma=np.deg2rad(params.angle_sigma_deg), heading_bins=params.heading_bins,
                           p_same_heading=params.p_same_heading, max_cycles=params.max_cycles,
                           miss_penalty=params.miss_penalty, reward=params.reward,
                           score_weight=params.score_weight,
                           heading_offsets=list(np.deg2rad(np.asarray(params.heading_offsets_deg, float))),
                           heading_offset_logp=list(params.heading_offset_logp), grid_cell=params.grid_cell,
                           key_phases=list(params.key_phases), max_per_frame=params.max_per_frame,
                           gap_sigma=params.gap_sigma, reward_per=params.reward_per,
                           score_reference=params.score_reference, score_quantile=params.score_quantile,
                           n_frames=self.input_view(inputs, "registration").n_frames,
                           edge_frames=params.edge_frames,
                           motion_heading_weight=params.motion_heading_weight,
                           timing_window=params.timing_window, cycle_from_path=params.cycle_from_path,
                           cycle_refit_min=params.cycle_refit_min, edge_count=params.edge_count)
        track = link_viterbi(hyp, xy, hd, fps, vp)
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
        if gap < params.ambiguity_margin:
            ctx.warn("left_right_ambiguous",
                     f"a chain of detections away from the retained ones (frames {rival.frame.tolist()}) scores "
                     f"within {gap:.2f} of it: seen from the side, the key posture and its mirror (the other "
                     "leg in front) look alike, so the legs of the recovered motion may be swapped",
                     rival_frames=rival.frame.tolist(), score_gap=round(gap, 3))
        else:
            ctx.log.info("rival chain (frames %s) scores %.2f below the retained one", rival.frame.tolist(), gap)
        return {"track": out}
