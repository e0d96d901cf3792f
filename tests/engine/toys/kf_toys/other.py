"""A toy stage in its own module that does not import ``helper`` (its fingerprint ignores helper edits)."""
from dataclasses import dataclass

import numpy as np

from keypose_flow.engine.stage import Stage, param


@dataclass
class ConstantParams:
    value: float = param(7.0, "the constant")
    n: int = param(3, "length")
    shape: str = param("flat", "profile of the values", choices=["flat", "ramp"])


class Constant(Stage):
    """``values`` (n,) all equal to ``value``."""

    kind, name, version = "toy", "constant", "1"
    Params = ConstantParams
    outputs = {"data": "values"}

    def run(self, inputs, params, ctx):
        values = np.full(params.n, params.value)
        if params.shape == "ramp":
            values = values * np.arange(params.n)
        return {"data": {"values": values}}
