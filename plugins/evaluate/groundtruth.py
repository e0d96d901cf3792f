"""``evaluate/groundtruth``: the evaluation protocol of DESIGN.md against a scene's ``groundtruth`` group.

A thin adapter over :func:`keypose_flow.evaluation.evaluate_scene`. A scene without ground truth (a real
video) is the normal case, not an error: the stage records the diagnostic ``no_ground_truth`` and
returns an evaluation with ``has_groundtruth = False`` and no ``metrics`` group, so the run succeeds.
With ground truth it records ``metrics`` (an information record, not a problem): the headline figures
(MPJPE absolute and pelvis-relative, root |ΔX| |ΔY|, heading) in one line, which ``keypose-flow run``
prints in its summary with the other diagnostics.

Seconds per stage are not known to a stage (stages are pure; the engine times them): they come from the
run manifest (``cache/runs/*.json``), which ``tools/make_results.py`` reads with
:func:`keypose_flow.evaluation.timing_metrics`.
"""
from __future__ import annotations

from dataclasses import dataclass

from keypose_flow.artefacts.poses import chain_track
from keypose_flow.engine.stage import Context, Stage
from keypose_flow.evaluation import (EvalConfig, evaluate_scene, headline, key_heading_offsets,  # noqa: F401
                                     registration_ground_error)


@dataclass
class Params(EvalConfig):
    """The stage's parameters are :class:`keypose_flow.evaluation.EvalConfig`."""


class GroundTruthEvaluation(Stage):
    """Errors of recovered poses (and key-pose detections) against ground truth, when the scene has it."""

    kind, name, version = "evaluate", "groundtruth", "3"
    Params = Params
    inputs = {"scene": "scene; its `groundtruth` group (markers, root_pos, heading, key_frames, R, t) when "
                       "it has one (synthetic scenes); without one: 'no ground truth', no metrics",
              "poses": "recovered poses (T frames, world metres)",
              "track": "linker output: retained key-pose detections (frame, heading)",
              "hypotheses": "detector output: all hypotheses (frame, u, v, view_angle)",
              "registration": "estimated ground homographies: their error at the person is reported",
              "motion_model": "the motion model (only for key_heading='model')"}
    optional_inputs = frozenset({"track", "hypotheses", "motion_model", "registration"})
    outputs = {"evaluation": "`has_groundtruth` bool, `scene_name`, `trial`; with ground truth: group "
                             "`metrics` of scalars (mm, cm, degrees, seconds, fractions) and group "
                             "`per_frame` of (T,) arrays"}

    def run(self, inputs, params, ctx: Context):
        scene = inputs["scene"]
        ev = evaluate_scene(scene, inputs["poses"], track=chain_track(inputs["poses"], inputs.get("track")),
                            hypotheses=inputs.get("hypotheses"), registration=inputs.get("registration"),
                            motion_model=inputs.get("motion_model"), config=params)
        name = str(scene.get("name", ""))
        if not ev.has_groundtruth:
            ctx.warn("no_ground_truth", f"scene {name!r} has no ground truth (a real video): nothing to "
                     "evaluate; judge the overlay and contact sheet, and see the other diagnostics")
            return {"evaluation": {"has_groundtruth": False, "scene_name": name, "trial": ""}}
        for code, message in ev.notes:
            ctx.warn(code, message, n_frames=int(ev.metrics.get("n_frames", 0)))
        line = headline(ev.metrics)
        if line:
            ctx.warn("metrics", line, **{k: ev.metrics[k] for k in
                                         ("mpjpe_mm", "mpjpe_rel_mm", "root_dx_cm_mean", "root_dy_cm_mean",
                                          "heading_deg_mean", "coverage") if k in ev.metrics})
        return {"evaluation": {"has_groundtruth": True, "metrics": ev.metrics, "per_frame": ev.per_frame,
                               **ev.detections, "scene_name": name,
                               "trial": str(scene["groundtruth"].get("trial", ""))}}
