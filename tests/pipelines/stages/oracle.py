"""Diagnostic stages that stand in for the detector, linker and registration with the ground truth of a
synthetic scene (``keypose_flow.refine.oracle``). They isolate the downstream half of the method (the
initialiser, background, appearance, refiner, evaluation and exports); no shipped pipeline uses them.
Load them with ``plugin_paths: [../tests/pipelines/stages]`` in a pipeline."""
from __future__ import annotations

from dataclasses import dataclass

from keypose_flow.engine.stage import Stage, param
from keypose_flow.refine.oracle import registration_from_groundtruth, track_from_groundtruth


@dataclass
class TrackParams:
    position_noise: float = param(0.1, "ground position noise, metres")
    heading_noise: float = param(0.2, "heading noise, radians")
    alpha_noise: float = param(0.5, "α noise, units of sqrt(eigenvalue)")
    every: int = param(1, "keep every n-th true key pose")
    seed: int = param(0, "noise seed")


class OracleTrack(Stage):
    """A track made of the true key poses with noise."""

    kind, name, version = "oracle", "track", "1"
    Params = TrackParams
    inputs = {"scene": "synthetic scene with ground truth", "motion_model": "motion model"}
    outputs = {"track": "track contract"}

    def run(self, inputs, params, ctx):
        mm = inputs["motion_model"]
        # headings are those of the model frame: walking, the direction of travel; golf, the stance
        # at address (keypose_flow.refine.oracle)
        tr = track_from_groundtruth(inputs["scene"]["groundtruth"], mm["key_names"], mm["train_coeffs"],
                                    rng=ctx.rng, position_noise=params.position_noise,
                                    heading_noise=params.heading_noise, alpha_noise=params.alpha_noise,
                                    eigenvalues=mm["eigenvalues"], every=params.every,
                                    periodic=bool(mm["periodic"]))
        return {"track": tr}


@dataclass
class RegParams:
    pass


class OracleRegistration(Stage):
    """The registration contract from the true ground homographies."""

    kind, name, version = "oracle", "registration", "1"
    Params = RegParams
    inputs = {"scene": "synthetic scene with ground truth"}
    outputs = {"registration": "registration contract"}

    def run(self, inputs, params, ctx):
        sc = inputs["scene"]
        return {"registration": registration_from_groundtruth(sc["groundtruth"], bool(sc["static_camera"]))}


@dataclass
class ModelParams:
    activity: str = param("walking", "activity of the shipped model", choices=("walking", "golf"))


class ShippedModel(Stage):
    """The shipped motion model (``keypose_flow/data/models``), so tests need no ../shared."""

    kind, name, version = "oracle", "shipped_model", "1"
    Params = ModelParams
    inputs: dict = {}
    outputs = {"motion_model": "MotionModel.to_artefact()"}

    def run(self, inputs, params, ctx):
        from keypose_flow.motion_model import load_shipped
        return {"motion_model": load_shipped(params.activity).to_artefact()}
