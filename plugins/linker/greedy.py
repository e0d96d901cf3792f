"""``linker/greedy``: strongest hypothesis per expected cycle window (ablation baseline)."""
from __future__ import annotations

from dataclasses import dataclass

from keypose_flow.engine.stage import Context, Stage, param
from keypose_flow.linking import GreedyParams, link_greedy

from ._common import INPUTS, OUTPUTS, prepare


@dataclass
class Params:
    cycle_frames: float = param(30.0, "Nc: frames per key-posture cycle at reference_fps")
    reference_fps: float = param(25.0, "fps at which cycle_frames is given")
    min_score: float = param(0.0, "windows whose best score is lower keep nothing")


class GreedyLinker(Stage):
    """No consistency: the best hypothesis in each window of one cycle."""

    kind, name, version = "linker", "greedy", "1"
    Params = Params
    inputs = INPUTS
    outputs = OUTPUTS

    def run(self, inputs, params: Params, ctx: Context):
        hyp, xy, hd, fps = prepare(inputs, "linker/greedy")
        track = link_greedy(hyp, xy, hd, fps, GreedyParams(params.cycle_frames, params.reference_fps,
                                                           params.min_score))
        if not track.success:
            ctx.warn("few_detections", f"only {len(track.frame)} detection(s) retained")
        return {"track": track.to_artefact()}
