"""Toy stages standing in for a scene pipeline: a bundle source, a shared "model", an estimate, an
evaluation against ground truth and a report downstream of it.

Each computation appends ``stage_id pid`` to the file named by ``$KFW_TOY_LOG`` so tests can count
computations across processes and runs. A bundle is a folder with ``camera.yaml`` (keys ``n``,
``value``, optional ``fail``, ``warn``) and optionally ``groundtruth.h5`` (dataset ``values``).
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from keypose_flow.engine.stage import Context, Stage, param


def _count(ctx: Context) -> None:
    path = os.environ.get("KFW_TOY_LOG")
    if path:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, f"{ctx.stage_id} {os.getpid()}\n".encode())
        finally:
            os.close(fd)


@dataclass
class BundleParams:
    bundle: str = param("", "bundle folder")
    groundtruth: bool = param(True, "load groundtruth.h5 when present")


class BundleSource(Stage):
    """``values = arange(n) * value`` from the bundle's camera.yaml (+ ground truth)."""

    kind, name, version = "source", "toy_bundle", "1"
    Params = BundleParams
    inputs: dict = {}
    outputs = {"scene": "values, name, optional groundtruth"}

    def source_files(self, params):
        if not params.bundle:
            raise ValueError("source/toy_bundle: set 'bundle'")
        b = Path(params.bundle)
        files = [str(b / "camera.yaml")]
        if params.groundtruth and (b / "groundtruth.h5").is_file():
            files.append(str(b / "groundtruth.h5"))
        return files

    def run(self, inputs, params, ctx):
        _count(ctx)
        b = Path(params.bundle)
        doc = yaml.safe_load((b / "camera.yaml").read_text())
        if doc.get("fail"):
            raise ValueError(f"toy bundle {b.name} cannot be read (marked 'fail')")
        if doc.get("warn"):
            ctx.warn("few_detections", f"toy bundle {b.name}: too few detections", n=1)
            ctx.warn("gap_concatenated", f"toy bundle {b.name}: a gap forced cycle concatenation")
        scene = {"values": np.arange(doc["n"], dtype=float) * doc["value"], "name": b.name}
        if params.groundtruth and (b / "groundtruth.h5").is_file():
            import h5py
            with h5py.File(b / "groundtruth.h5", "r") as f:
                scene["groundtruth"] = {"values": f["values"][()]}
        return {"scene": scene}


@dataclass
class NoBundleParams:
    n: int = param(3, "values")


class NoBundleSource(Stage):
    """A source without a ``bundle`` parameter (like source/synthetic)."""

    kind, name, version = "source", "toy_generated", "1"
    Params = NoBundleParams
    inputs: dict = {}
    outputs = {"scene": "values"}

    def run(self, inputs, params, ctx):
        _count(ctx)
        return {"scene": {"values": np.zeros(params.n), "name": "generated"}}


@dataclass
class ModelParams:
    size: int = param(4, "weights")


class SharedModel(Stage):
    """The bundle-independent stage (the motion model of a real pipeline)."""

    kind, name, version = "toy_model", "shared", "1"
    Params = ModelParams
    inputs: dict = {}
    outputs = {"model": "w (size,)"}

    def run(self, inputs, params, ctx):
        _count(ctx)
        return {"model": {"w": np.full(params.size, 0.5)}}


@dataclass
class EstimateParams:
    gain: float = param(2.0, "multiplier")


class Estimate(Stage):
    """``values * gain * mean(w)``."""

    kind, name, version = "toy_estimate", "apply", "1"
    Params = EstimateParams
    inputs = {"scene": "values", "model": "w"}
    outputs = {"poses": "values"}

    def run(self, inputs, params, ctx):
        _count(ctx)
        return {"poses": {"values": inputs["scene"]["values"] * params.gain * inputs["model"]["w"].mean()}}


@dataclass
class ErrorParams:
    pass


class ErrorEval(Stage):
    """``metrics/mae_mm`` and ``metrics/n`` against the scene's ground truth (raises without it)."""

    kind, name, version = "evaluate", "toy_error", "1"
    Params = ErrorParams
    inputs = {"scene": "with groundtruth", "poses": "values"}
    outputs = {"evaluation": "group metrics"}

    def run(self, inputs, params, ctx):
        _count(ctx)
        gt = inputs["scene"].get("groundtruth")
        if gt is None:
            raise ValueError("evaluate/toy_error: the scene has no ground truth")
        e = np.abs(inputs["poses"]["values"] - gt["values"])
        return {"evaluation": {"metrics": {"mae_mm": float(e.mean() * 1000), "n": int(e.size)},
                               "per_frame": {"error": e}}}


@dataclass
class ReportParams:
    pass


class Report(Stage):
    """Downstream of the evaluation (dropped with it for bundles without ground truth)."""

    kind, name, version = "export", "toy_report", "1"
    Params = ReportParams
    inputs = {"evaluation": "metrics"}
    outputs = {"report": "text"}

    def run(self, inputs, params, ctx):
        _count(ctx)
        return {"report": {"text": f"mae {inputs['evaluation']['metrics']['mae_mm']:.3f} mm"}}
