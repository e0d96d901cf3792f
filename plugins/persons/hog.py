"""``persons/hog``: the target person's box in every frame, from HOG pedestrian detections linked into
tracks (plus MOG2 background subtraction for a static camera); :mod:`keypose_flow.persons`.

Output ``persons``: ``boxes (T, 4)`` (u0, v0, u1, v1) in pixels of the **original video** (before the
resize of ``source/video``), NaN where the person is not found; ``boxes_scene`` the same in the scene's
pixels; ``found``, ``source``, ``score``, ``static``, ``tracks``, ``target``, ``scale``. When the scene
already carries the track ``source/video`` computed to fit its resize (``scene["persons"]``) and
``reuse`` is on, that track is passed on instead of being computed again.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.engine.stage import Context, Stage, param
from keypose_flow.person_config import PersonConfig


@dataclass
class Params(PersonConfig):
    hint_frame: int = param(-1, "frame of a box around the person to follow (-1: the most persistent track; "
                                "camera.yaml's person: {frame, box} is used when the scene carries it)")
    hint_box: list[float] = param(factory=list, doc="(u0, v0, u1, v1) of that box, original video pixels")
    reuse: bool = param(True, "pass on the track source/video computed (scene['persons']) when present")


class HogPersons(Stage):
    """Target person's box per frame (HOG + tracks; MOG2 for a static camera)."""

    kind, name, version = "persons", "hog", "2"
    Params = Params
    inputs = {"scene": "frames (T, H, W, 3) uint8 BGR; `scale` (resize from the original video) if resized"}
    outputs = {"persons": "boxes (T, 4) original video px (NaN: not found), boxes_scene (T, 4) scene px, "
                          "found (T,), source (T,) 0/1 HOG/2 foreground, score, static, tracks (N, T, 4) "
                          "original px, target, scale, success, message"}

    def run(self, inputs, params: Params, ctx: Context):
        from keypose_flow.persons import track_person
        from keypose_flow.persons.fit import boxes_to_scene, persons_artefact

        scene = inputs["scene"]
        s = float(scene.get("scale", 1.0))
        pre = scene.get("persons")
        if params.reuse and isinstance(pre, dict) and "boxes" in pre:
            out = dict(pre)
            out["boxes_scene"] = boxes_to_scene(np.asarray(pre["boxes"], float), s)
            ctx.log.info("persons: the track of source/video (%s)", pre.get("message", ""))
        else:
            hint = None
            if params.hint_frame >= 0:
                if len(params.hint_box) != 4:
                    raise ValueError("persons/hog: hint_box must be [u0, v0, u1, v1] (original video pixels) "
                                     "when hint_frame is set")
                hint = (params.hint_frame, boxes_to_scene(np.asarray(params.hint_box, float)[None], s)[0])
            elif isinstance(scene.get("person_hint"), dict):
                h = scene["person_hint"]
                hint = (int(h["frame"]), boxes_to_scene(np.asarray(h["box"], float)[None], s)[0])
            fps = scene.get("fps")
            tr = track_person(scene["frames"], params, hint=hint,
                              progress=lambda it: ctx.progress(it, desc="persons"),
                              fps=float(fps) if fps else None)
            out = persons_artefact(tr, s)
        if not out["success"]:
            ctx.warn("no_person", "no person found in the video: the HOG pedestrian detector fired on no "
                     "frame; a person must be upright and at least ~60 px tall", n_frames=len(scene["frames"]))
        return {"persons": out}
