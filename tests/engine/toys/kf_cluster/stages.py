"""A bundle source, a slow bundle-independent stage every bundle shares, a per-bundle estimate.

Every computation appends ``stage_id pid`` to ``$KF_CLUSTER_LOG`` (counted across worker processes).
The shared stage sleeps ``seconds`` so that two workers reach its cache key at the same time and the
per-key lock decides which one computes it.
"""
from __future__ import annotations

import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from keypose_flow.engine.stage import Context, Stage, param


def _count(ctx: Context) -> None:
    path = os.environ.get("KF_CLUSTER_LOG")
    if path:
        fd = os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
        try:
            os.write(fd, f"{ctx.stage_id} {os.getpid()}\n".encode())
        finally:
            os.close(fd)


@dataclass
class BundleParams:
    bundle: str = param("", "bundle folder (camera.yaml with n, value)")


class Bundle(Stage):
    kind, name, version = "source", "kfc_bundle", "1"
    Params = BundleParams
    inputs: dict = {}
    outputs = {"scene": "values (n,), name"}

    def source_files(self, params):
        if not params.bundle:
            raise ValueError("source/kfc_bundle: set 'bundle'")
        return [str(Path(params.bundle) / "camera.yaml")]

    def run(self, inputs, params, ctx):
        _count(ctx)
        doc = yaml.safe_load((Path(params.bundle) / "camera.yaml").read_text())
        return {"scene": {"values": np.arange(doc["n"], dtype=float) * doc["value"],
                          "name": Path(params.bundle).name}}


@dataclass
class SlowParams:
    size: int = param(5, "weights")
    seconds: float = param(1.0, "time the computation takes")


class Slow(Stage):
    kind, name, version = "kfc_model", "slow", "1"
    Params = SlowParams
    inputs: dict = {}
    outputs = {"model": "w (size,)"}

    def run(self, inputs, params, ctx):
        _count(ctx)
        time.sleep(params.seconds)
        return {"model": {"w": np.linspace(0.0, 1.0, params.size)}}


@dataclass
class EstimateParams:
    gain: float = param(2.0, "multiplier")


class Estimate(Stage):
    kind, name, version = "kfc_estimate", "apply", "1"
    Params = EstimateParams
    inputs = {"scene": "values", "model": "w"}
    outputs = {"poses": "values"}

    def run(self, inputs, params, ctx):
        _count(ctx)
        return {"poses": {"values": inputs["scene"]["values"] * params.gain * inputs["model"]["w"].sum()}}
