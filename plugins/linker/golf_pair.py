"""``linker/golf_pair``: the best ordered address -> (top) -> finish of each swing."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.engine.stage import Context, Stage, param
from keypose_flow.linking import GolfParams, golf_trajectory, link_golf

from ._common import INPUTS, OUTPUTS, finish, prepare


@dataclass
class Params:
    order: list = param(factory=lambda: ["address", "top", "finish"],
                        doc="key names of a swing in order; first and last required")
    min_gap: float = param(0.2, "shortest time between consecutive keys, s")
    max_gap: float = param(4.0, "longest time between consecutive keys, s")
    max_distance: float = param(0.5, "ground distance allowed between a swing's keys, m")
    max_heading_change_deg: float = param(50.0, "change of the model frame heading allowed between keys "
                                          "(the hips turn ~140° from top to finish; the frame does not), degrees")
    skip_penalty: float = param(3.0, "log penalty for a missing middle key")
    reward: float = param(4.0, "log reward per key")
    score_weight: float = param(1.0, "weight of log(b / median b)")
    max_swings: int = param(1, "swings to extract")
    min_swing_score: float = param(0.0, "objective a further swing must exceed")


class GolfPairLinker(Stage):
    """Golf: one chain of address, top, finish per swing; the root stays put and turns."""

    kind, name, version = "linker", "golf_pair", "2"
    Params = Params
    inputs = INPUTS
    optional_inputs = frozenset({"motion_model"})
    outputs = OUTPUTS

    def run(self, inputs, params: Params, ctx: Context):
        hyp, xy, hd, fps = prepare(inputs, "linker/golf_pair")
        gp = GolfParams(order=list(params.order), min_gap=params.min_gap, max_gap=params.max_gap,
                        max_distance=params.max_distance,
                        max_heading_change=float(np.deg2rad(params.max_heading_change_deg)),
                        skip_penalty=params.skip_penalty, reward=params.reward,
                        score_weight=params.score_weight, max_swings=params.max_swings,
                        min_swing_score=params.min_swing_score)
        track = link_golf(hyp, xy, hd, fps, [str(k) for k in np.asarray(hyp["key_names"]).tolist()], gp)
        if not track.success:
            ctx.warn("no_swing", "no ordered address -> finish pair was found; check the detector's golf "
                     "hypotheses or widen min_gap/max_gap/max_distance")
        return {"track": finish(track.to_artefact(golf_trajectory(track)), hyp)}
