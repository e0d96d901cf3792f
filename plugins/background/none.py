"""``background/none``: no background model (the ablation of Fig. 3): the refiner's likelihood then
scores pixels outside the body with the global background colour histogram."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.artefacts import Scene
from keypose_flow.engine.stage import Context, Port, Stage


@dataclass
class Params:
    pass


class NoBackground(Stage):
    """A disabled background: ``enabled = False`` and empty frames."""

    kind, name, version = "background", "none", "1"
    Params = Params
    inputs = {"scene": Port(Scene, "scene bundle (only its presence is required)")}
    outputs = {"background": "frames of shape (0,), enabled = False"}

    def run(self, inputs, params, ctx: Context):
        return {"background": {"frames": np.zeros((0,), np.uint8), "enabled": False}}
