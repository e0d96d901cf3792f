"""Toy stages: tiny, deterministic, and counting their calls (``CALLS[stage_id]``).

Each call is also appended to the file named by ``$TOY_CALL_LOG`` (one line ``stage_id pid``), which
lets subprocess tests count computations across processes.
"""
from __future__ import annotations

import os
import time
from collections import Counter
from dataclasses import dataclass
from typing import Literal, Optional

import numpy as np

from keypose_flow.engine.stage import Context, Stage, param

from . import helper

CALLS: Counter = Counter()


def _count(ctx: Context) -> None:
    CALLS[ctx.stage_id] += 1
    path = os.environ.get("TOY_CALL_LOG")
    if path:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, f"{ctx.stage_id} {os.getpid()}\n".encode())
        finally:
            os.close(fd)


@dataclass
class SourceParams:
    n: int = param(5, "number of values")
    value: float = param(1.0, "value of every element")
    sleep: float = param(0.0, "seconds to sleep (concurrency tests)")
    mb: float = param(0.0, "extra payload in megabytes (kill tests)")
    label: str = param("toy", "a name stored in the artefact")
    mode: Literal["ones", "arange"] = param("ones", "ones * value, or arange * value")
    seed: int = param(0, "seed")


class Source(Stage):
    """Emit ``values`` (n,) float64."""

    kind, name, version = "toy", "source", "1"
    Params = SourceParams
    inputs = {}
    outputs = {"data": "values (n,)"}

    def run(self, inputs, params, ctx):
        _count(ctx)
        if params.sleep:
            time.sleep(params.sleep)
        base = np.ones(params.n) if params.mode == "ones" else np.arange(params.n, dtype=float)
        out = {"values": base * params.value, "label": params.label}
        if params.mb:
            out["payload"] = ctx.rng.integers(0, 255, size=int(params.mb * 2**20), dtype=np.uint8)
        return {"data": out}


@dataclass
class ScaleParams:
    gain: float = param(2.0, "multiplier")
    sleep: float = param(0.0, "seconds to sleep")


class Scale(Stage):
    """``values * gain`` through the first-party helper."""

    kind, name, version = "toy", "scale", "1"
    Params = ScaleParams
    inputs = {"x": "artefact with 'values'"}
    outputs = {"y": "artefact with 'values'"}

    def run(self, inputs, params, ctx):
        _count(ctx)
        if params.sleep:
            time.sleep(params.sleep)
        for _ in ctx.progress(range(3), desc="scaling"):
            pass
        return {"y": {"values": helper.scale(inputs["x"]["values"], params.gain)}}


@dataclass
class AddParams:
    offset: float = param(0.0, "added to the sum")


class Add(Stage):
    """``a + b (+ c) + offset``; ``c`` is optional."""

    kind, name, version = "toy", "add", "1"
    Params = AddParams
    inputs = {"a": "values", "b": "values", "c": "values (optional)"}
    optional_inputs = frozenset({"c"})
    outputs = {"sum": "values"}

    def run(self, inputs, params, ctx):
        _count(ctx)
        s = inputs["a"]["values"] + inputs["b"]["values"] + params.offset
        if "c" in inputs:
            s = s + inputs["c"]["values"]
        return {"sum": {"values": s}}


@dataclass
class SplitParams:
    threshold: float = param(0.5, "split point")


class Split(Stage):
    """Two outputs: values below and above a threshold."""

    kind, name, version = "toy", "split", "1"
    Params = SplitParams
    inputs = {"x": "values"}
    outputs = {"low": "values < threshold", "high": "values >= threshold"}

    def run(self, inputs, params, ctx):
        _count(ctx)
        v = inputs["x"]["values"]
        return {"low": {"values": v[v < params.threshold]}, "high": {"values": v[v >= params.threshold]}}


@dataclass
class NegateParams:
    pass


class Negate(Stage):
    """``-values`` (a drop-in swap for toy/scale)."""

    kind, name, version = "toy", "negate", "1"
    Params = NegateParams
    inputs = {"x": "values"}
    outputs = {"y": "values"}

    def run(self, inputs, params, ctx):
        _count(ctx)
        return {"y": {"values": -inputs["x"]["values"]}}


@dataclass
class FailParams:
    fail: bool = param(True, "raise")
    message: str = param("toy failure", "error message")


class Fail(Stage):
    """Raises ValueError when ``fail``."""

    kind, name, version = "toy", "fail", "1"
    Params = FailParams
    inputs = {"x": "values"}
    outputs = {"y": "values"}

    def run(self, inputs, params, ctx):
        _count(ctx)
        if params.fail:
            raise ValueError(params.message)
        return {"y": dict(inputs["x"])}


@dataclass
class DiagParams:
    threshold: int = param(3, "warn when fewer values")


class Diag(Stage):
    """Passes values through and warns when there are few."""

    kind, name, version = "toy", "diag", "1"
    Params = DiagParams
    inputs = {"x": "values"}
    outputs = {"y": "values"}

    def run(self, inputs, params, ctx):
        _count(ctx)
        n = len(inputs["x"]["values"])
        if n < params.threshold:
            ctx.warn("few_values", f"only {n} values (< {params.threshold})", n=n)
        return {"y": {"values": inputs["x"]["values"].copy()}}


@dataclass
class EvalParams:
    pass


class Evaluate(Stage):
    """Metrics of a values artefact: ``metrics/mean``, ``metrics/n``, ``metrics/max``."""

    kind, name, version = "toy", "evaluate", "1"
    Params = EvalParams
    inputs = {"x": "values"}
    outputs = {"report": "group metrics"}

    def run(self, inputs, params, ctx):
        _count(ctx)
        v = inputs["x"]["values"]
        return {"report": {"metrics": {"mean": float(v.mean()) if v.size else 0.0, "n": int(v.size),
                                       "max": float(v.max()) if v.size else 0.0}}}


@dataclass
class ReaderParams:
    path: str = param("data.txt", "text file of numbers, one per line")
    factor: Optional[float] = param(None, "optional multiplier")
    tags: list[str] = param(factory=list, doc="labels")


class Reader(Stage):
    """Read numbers from a user file (declared in ``source_files``)."""

    kind, name, version = "toy", "reader", "1"
    Params = ReaderParams
    inputs = {}
    outputs = {"data": "values"}

    def source_files(self, params):
        return [params.path]

    def run(self, inputs, params, ctx):
        _count(ctx)
        with open(params.path) as f:
            v = np.array([float(x) for x in f.read().split()])
        if params.factor is not None:
            v = v * params.factor
        return {"data": {"values": v, "tags": np.array(params.tags, dtype=str)}}


@dataclass
class AllTypesParams:
    pass


class AllTypes(Stage):
    """An artefact with every storable kind of leaf."""

    kind, name, version = "toy", "alltypes", "1"
    Params = AllTypesParams
    inputs = {}
    outputs = {"art": "everything"}

    def run(self, inputs, params, ctx):
        _count(ctx)
        return {"art": {
            "f64": np.linspace(0, 1, 7).reshape(7, 1), "i32": np.arange(6, dtype=np.int32).reshape(2, 3),
            "u8": np.zeros((2, 2, 3), np.uint8), "b": np.array([True, False]), "empty": np.zeros((0, 3)),
            "names": np.array(["pelvis", "thorax", "héad"]), "scalar0d": np.array(3.5),
            "i": 3, "f": 2.5, "flag": True, "s": "text", "none": None, "npf": np.float32(1.5),
            "lst": [1, 2, 3], "group": {"nested": {"x": np.ones(2)}, "k": "v"},
        }}
