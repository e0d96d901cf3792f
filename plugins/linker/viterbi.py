"""``linker/viterbi``: the paper's dynamic programme over (X, Y, O) (keypose_flow.linking.viterbi)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.engine.stage import Context, Stage, param
from keypose_flow.linking import ViterbiParams, link_viterbi

from ._common import INPUTS, OUTPUTS, prepare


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
    miss_penalty: float = param(1.0, "log penalty per skipped cycle")
    reward: float = param(4.0, "log reward per retained detection")
    score_weight: float = param(1.0, "weight of log(b / median b)")
    heading_offsets_deg: list = param(factory=lambda: [0.0, 180.0],
                                      doc="heading hypotheses per detection, degrees from the detector's")
    heading_offset_logp: list = param(factory=lambda: [0.0, -3.0], doc="log prior of each heading offset")
    grid_cell: float = param(0.1, "ground grid cell, m")
    key_phases: list = param(factory=list, doc="cycle phase of each key posture (empty: evenly spaced)")
    max_per_frame: int = param(20, "strongest hypotheses per frame considered (0: all)")
    gap_sigma: float = param(5.0, "Gaussian on the frame gap around c Nc inside the window, frames at "
                                  "reference_fps (0: flat window)")


class ViterbiLinker(Stage):
    """Link walking key-posture detections into one consistent track."""

    kind, name, version = "linker", "viterbi", "1"
    Params = Params
    inputs = INPUTS
    outputs = OUTPUTS

    def run(self, inputs, params: Params, ctx: Context):
        hyp, xy, hd, fps = prepare(inputs, "linker/viterbi")
        vp = ViterbiParams(cycle_frames=params.cycle_frames, cycle_tolerance=params.cycle_tolerance,
                           reference_fps=params.reference_fps, speed=params.speed, ring_sigma=params.ring_sigma,
                           angle_sigma=np.deg2rad(params.angle_sigma_deg), heading_bins=params.heading_bins,
                           p_same_heading=params.p_same_heading, max_cycles=params.max_cycles,
                           miss_penalty=params.miss_penalty, reward=params.reward,
                           score_weight=params.score_weight,
                           heading_offsets=list(np.deg2rad(np.asarray(params.heading_offsets_deg, float))),
                           heading_offset_logp=list(params.heading_offset_logp), grid_cell=params.grid_cell,
                           key_phases=list(params.key_phases), max_per_frame=params.max_per_frame,
                           gap_sigma=params.gap_sigma)
        track = link_viterbi(hyp, xy, hd, fps, vp)
        if not track.success:
            ctx.warn("few_detections", f"only {len(track.frame)} detection(s) could be linked; the initialiser "
                     "needs two or more (check the detector's output or loosen the linker)",
                     n_hypotheses=int(len(xy)))
        ctx.log.info("%s", track.message)
        return {"track": track.to_artefact()}
