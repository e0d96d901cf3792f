"""A toy stage that orders itself with files, not sleeps: it waits for a file to appear and/or creates one.

Ordering tests wire it so that a stage can only finish after another one has run (``wait_for`` names the
file the other stage ``touch``-es); a runner that ran them in the wrong order fails with a clear timeout
instead of passing or failing by the machine's load.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from keypose_flow.engine.stage import Stage, param


@dataclass
class GateParams:
    wait_for: str = param("", "a file to wait for before finishing ('' = do not wait)")
    touch: str = param("", "a file to create when done ('' = none)")
    timeout: float = param(60.0, "seconds to wait for wait_for before failing")
    n: int = param(3, "number of values emitted")


class Gate(Stage):
    """Emit ``values`` (n,) ones (or the input's values), after ``wait_for`` exists; then create ``touch``."""

    kind, name, version = "toy", "gate", "1"
    Params = GateParams
    inputs = {"x": "artefact with 'values' (optional)"}
    optional_inputs = frozenset({"x"})
    outputs = {"data": "values"}

    def run(self, inputs, params, ctx):
        if params.wait_for:
            deadline = time.monotonic() + params.timeout
            while not Path(params.wait_for).exists():
                if time.monotonic() > deadline:
                    raise TimeoutError(f"toy/gate: {params.wait_for} did not appear within {params.timeout} s")
                time.sleep(0.01)
        values = np.asarray(inputs["x"]["values"]) if "x" in inputs else np.ones(params.n)
        if params.touch:
            Path(params.touch).write_text("done\n")
        return {"data": {"values": values.copy()}}
