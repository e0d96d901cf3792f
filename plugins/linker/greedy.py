"""``linker/greedy``: strongest hypothesis per expected cycle window (ablation baseline)."""
from __future__ import annotations

from dataclasses import dataclass, replace

from keypose_flow.engine.stage import Context, Stage, param
from keypose_flow.linking import GreedyParams, link_greedy

from .ports import INPUTS, OUTPUTS, finish, model_cycle, prepare


@dataclass
class Params(GreedyParams):
    """The greedy linker's constants (:class:`~keypose_flow.linking.GreedyParams`) and the stage's own."""

    cycle_from_model: bool = param(False, "with a motion_model input, take Nc from the model's cycle duration")


class GreedyLinker(Stage):
    """No consistency: the best hypothesis in each window of one cycle."""

    kind, name, version = "linker", "greedy", "2"
    Params = Params
    inputs = INPUTS
    optional_inputs = frozenset({"motion_model"})
    outputs = OUTPUTS

    def run(self, inputs, params: Params, ctx: Context):
        hyp, xy, hd, fps = prepare(inputs, "linker/greedy")
        pred = model_cycle(inputs.get("motion_model"), hyp, params.reference_fps) \
            if params.cycle_from_model else None
        cycle_frames = pred[0] if pred is not None else params.cycle_frames
        track = link_greedy(hyp, xy, hd, fps, replace(params, cycle_frames=cycle_frames))
        if not track.success:
            ctx.warn("few_detections", f"only {len(track.frame)} detection(s) retained")
        return {"track": finish(track.to_artefact(), hyp)}
