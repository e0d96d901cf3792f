"""``filter/person_track``: keep the key-pose hypotheses that lie on the target person's track.

The chamfer detector searches the whole frame; on a real clip its best responses can sit on a passer-by,
a tree line or a wall. This stage keeps a hypothesis when its ground anchor (the point under the root,
near the feet) lies within the person's box (widened by ``margin_u`` of its width, ``margin_v`` of its
height around the box bottom) and its template height is within ``height_ratio`` of the box height.
Frames where the box is NaN (the person hidden or not found) keep only hypotheses within the box held
from the nearest frame with one, for at most ``hold_frames`` frames; a track with no box at all (nobody
found) keeps every hypothesis. Core: :func:`keypose_flow.persons.
filter.on_track`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.engine.stage import Context, Stage
from keypose_flow.person_config import OnTrackConfig


@dataclass
class Params(OnTrackConfig):
    """The stage's parameters are :class:`keypose_flow.persons.filter.OnTrackConfig`."""


class PersonTrackFilter(Stage):
    """Hypotheses near the target person (the rest are dropped; the arrays keep the detector's layout)."""

    kind, name, version = "filter", "person_track", "2"
    Params = Params
    inputs = {"hypotheses": "detector output (frame, u, v ground anchor px, height_px, ...)",
              "persons": "persons/* output (boxes_scene (T, 4) scene px, NaN where not found)"}
    outputs = {"hypotheses": "the same artefact with the hypotheses off the track removed; `kept` (N0,) bool "
                             "over the input hypotheses"}

    def run(self, inputs, params: Params, ctx: Context):
        from keypose_flow.persons.filter import on_track, subset_hypotheses

        hyp, per = inputs["hypotheses"], inputs["persons"]
        boxes = np.asarray(per.get("boxes_scene", per["boxes"]), float)
        n_frames = int(hyp.get("n_frames", len(boxes)))
        if len(boxes) != n_frames:
            raise ValueError(f"filter/person_track: the person track has {len(boxes)} frames, the hypotheses "
                             f"{n_frames}; connect the persons stage of the same scene")
        if not np.isfinite(boxes).all(axis=1).any():
            # nobody found (persons/hog warned no_person): the detector searched everywhere; keep it all
            ctx.log.info("filter/person_track: no person box in any frame: every hypothesis kept")
            out = dict(hyp)
            out["kept"] = np.ones(len(np.asarray(hyp["frame"])), bool)
            return {"hypotheses": out}
        keep = on_track(hyp, boxes, params)
        n0, n1 = int(len(keep)), int(keep.sum())
        out = subset_hypotheses(hyp, keep)
        out["kept"] = keep
        ctx.log.info("filter/person_track: kept %d of %d hypotheses", n1, n0)
        if n0 and n1 == 0:
            ctx.warn("no_detections_on_track", f"none of the {n0} key-pose hypotheses lies on the person's "
                     "track: the person is not where the detector fired (check the persons boxes, or "
                     "the templates' views and the person's size)", n_hypotheses=n0)
        elif n0:
            # the detector's best response of a frame where the person is seen: on her, or elsewhere?
            f = np.asarray(hyp["frame"], int)
            sc = np.asarray(hyp.get("score", -np.asarray(hyp.get("distance", np.zeros(n0)), float)), float)
            seen = np.isfinite(boxes).all(axis=1)
            best = {}
            for i in np.argsort(-sc, kind="stable"):
                best.setdefault(int(f[i]), int(i))
            frames_seen = [t for t in best if seen[t]]
            off = [t for t in frames_seen if not keep[best[t]]]
            if frames_seen and len(off) > params.max_off_fraction * len(frames_seen):
                ctx.warn("detections_off_track", f"in {len(off)} of {len(frames_seen)} frames where the person "
                         "is seen, the detector's best key-pose response lies far from every person track "
                         "(clutter, passers-by, a tree line); those were dropped and the kept ones are weaker: "
                         "check the overlay", n_frames=len(frames_seen), n_off=len(off), n_hypotheses=n0,
                         n_kept=n1)
        return {"hypotheses": out}
