"""The refiner stages' shared ports and run: the track's windows refined by :mod:`keypose_flow.refine`,
and its findings (:mod:`keypose_flow.refine.diagnostics`) raised as diagnostics."""
from __future__ import annotations

import dataclasses
import time

import numpy as np

from keypose_flow.artefacts import Poses, Registration, Scene, Track
from keypose_flow.body import standard_body
from keypose_flow.engine.stage import Context, Port, Stage
from keypose_flow.motion_model import MotionModel

from keypose_flow.refine import ahead as refine_ahead
from keypose_flow.refine.appearance import AppearanceSettings, learn_appearance
from keypose_flow.refine.cameras import cameras_from_registration
from keypose_flow.evaluation import heading_from_markers
from keypose_flow.mocap import MARKER_NAMES
from keypose_flow.refine.chains import (CANDIDATES, PHASE_SHIFTS, ChainCandidate, chain_key_postures, choose_chain,
                                        phase_shifted)
from keypose_flow.refine.initialize import InitialMotion, frame_kinds, whole_clip_windows
from keypose_flow.refine.likelihood import release_tables
from keypose_flow.refine.diagnostics import image_support, window_outcomes
from keypose_flow.refine.poses import poses_artefact, reference_root_xy
from keypose_flow.refine.windows import TrackData, end_windows, refine_track, track_windows

INPUTS = {
    "scene": Port(Scene, "frames (T, H, W, 3) uint8 BGR, K, fps"),
    "registration": Port(Registration, "H_ground (T, 3, 3) ground -> pixels of every frame"),
    "track": Port(Track, "retained detections (frame, key): the windows"),
    "motion_model": Port(MotionModel, "MotionModel.to_artefact()"),
    "poses": Port(Poses, "initial poses (initializer/*)"),
    "background": "frames (T, H, W, 3) + enabled (background/*; none: no background model)",
    "appearance": "hist (P, b, b, b), space, background_hist",
}
OUTPUTS = {"poses": Port(Poses, "refined poses (the initializer's fields) plus trace (E,), n_evals and "
                                "image_support (T,) (fraction of the body's pixels that differ from the "
                                "background; NaN without one); walking with candidate chains: chain (the "
                                "chain refined), chain_frame (K,), chain_names (C,), chain_evidence (C,) "
                                "(screened image evidence, nats per frame, lower is better), chain_margin "
                                "(runner-up minus winner), chain_span (2,), chain_phase_offset (C,) (median |phase "
                                "difference| from the winner, cycles), chain_screen_evals, chain_keys (the "
                                "chain's key postures: frame, ground_xy, heading, key; what the contact sheet, "
                                "trajectory and evaluation show), chain_ambiguous; when left_right_ambiguous: "
                                "runner_up (the runner-up chain's refined poses) and runner_up_chain (declared "
                                "fields of keypose_flow.artefacts.Poses)")}


class RefinerBase(Stage):
    """Shared run(); subclasses set kind/name/version and a Params that subclasses
    ``keypose_flow.refine`` `RefineSettings`, `DiagnosticSettings` and the method's options."""

    inputs = INPUTS
    outputs = OUTPUTS

    def run(self, inputs, params, ctx: Context):
        try:
            return self._run(inputs, params, ctx)
        finally:
            refine_ahead.cancel_pending()     # objective (#18): children this stage started and did not collect
            release_tables()   # objective (#18): the per-frame tables are not kept for the rest of the run,
            #                    whether the stage succeeded or raised

    def _run(self, inputs, params, ctx: Context):
        ahead = refine_ahead.Refinements()    # objective (#18): the runner-up refined in a child process
        scene, init_poses = self.input_view(inputs, "scene"), self.input_view(inputs, "poses")
        model = self.input_view(inputs, "motion_model")
        frames = scene.frames
        T, H, W = frames.shape[:3]
        if init_poses.n_frames != T:
            raise ValueError(f"{self.plugin_id()}: the initial poses cover {init_poses.n_frames} "
                             f"frames, the scene {T}; connect the initializer run on this scene")
        bg = inputs["background"]
        backgrounds = bg["frames"] if bool(bg.get("enabled", True)) else None  # a long clip's stays lazy
        app = inputs["appearance"]
        cams = cameras_from_registration(scene.K, self.input_view(inputs, "registration").H_ground, W, H)
        tr = self.input_view(inputs, "track")
        det = tr.frame
        order = np.argsort(det)
        key_ph = np.asarray(model.key_phases, float)[tr.key]
        kept = ChainCandidate("kept", det[order], key_ph[order], self._initial_motion(model, init_poses),
                              frame_kind=init_poses.frame_kind, ground_xy=tr.ground_xy[order],
                              heading=tr.heading[order], key=tr.key[order])
        body_scale = init_poses.body_scale
        data = TrackData(model=model, body=standard_body(), cameras=cams, frames=frames, hist=app["hist"],
                         space=str(app["space"]), backgrounds=backgrounds, background_hist=app["background_hist"],
                         fps=float(scene.fps), body_scale=body_scale,
                         depth_uncertainty=init_poses.extras.get("placement_sigma"))
        cands = self._candidates(model, init_poses, kept, params) if model.periodic and params.chains else [kept]
        choice = None
        if len(cands) > 1 and len(det) >= 2:
            t0 = time.perf_counter()
            learn = self._appearance_learner(scene, cams, standard_body(body_scale), app)

            def data_of(c):                      # a candidate's own appearance, learned when it is screened
                if c.name != "kept" and c.appearance is None:
                    c.appearance = learn(c)
                return self._data_of(data, c)
            # the screenings without the heading term: it tells no leg from the other, and the margins were
            # calibrated without it (docs/refine.md, 'Heading'); and with the image terms on every frame
            # (image_every 1): the margins were calibrated so, image_every only speeds the final refinement
            # (docs/notes/2026-12-18f-objective.md)
            screen = dataclasses.replace(params, heading_sigma=0.0, image_every=1)
            choice = choose_chain(data_of, cands, screen, params, params)
            ctx.log.info("chains screened in %.1f s (%d evaluations): %s", time.perf_counter() - t0,
                         choice.n_evals, ", ".join(f"{n} {e:.3f}" for n, e in zip(choice.names, choice.evidence)))
        win = cands[choice.winner] if choice is not None else kept
        ru = cands[choice.runner_up] if choice is not None and choice.ambiguous(params.ambiguity_margin) else None
        if ru is not None:                                          # the runner-up beside the winner
            ahead.start(ru.name, lambda: self._track_refinement(ru, self._data_of(data, ru), model, params))
        poses = self._refine_chain(win, self._data_of(data, win), model, params, ctx, cams, frames, backgrounds,
                                   main=True, res=ahead.result(win.name))
        if choice is not None:
            poses.update(self._choice_fields(choice, win, model, poses, params))
            self._report_choice(ctx, choice, params)
            if choice.ambiguous(params.ambiguity_margin):
                ru = cands[choice.runner_up]
                runner = self._refine_chain(ru, self._data_of(data, ru), model, params, ctx, cams, frames,
                                            backgrounds, main=False, res=ahead.result(ru.name))
                runner["chain"] = ru.name
                runner["chain_frame"] = np.asarray(ru.frames, np.int64)
                poses["runner_up"] = runner
                poses["runner_up_chain"] = ru.name
        return {"poses": poses}

    @staticmethod
    def _windows(cand, model):
        """A chain's refinement windows and (walking) its extrapolated end windows."""
        windows = track_windows(cand.frames, cand.key_phases, bool(model.periodic))
        ends = end_windows(cand.frames, cand.init.valid) if model.periodic else None
        if not model.periodic:             # golf: the stand and the follow-through join their swing's window
            windows = whole_clip_windows(windows, cand.init.valid)
        return windows, ends

    def _track_refinement(self, cand, data, model, params, progress=None):
        """The full refinement of a chain's windows (a TrackRefinement)."""
        windows, ends = self._windows(cand, model)
        return refine_track(data, cand.init, windows, params, params, progress=progress, ends=ends)

    def _refine_chain(self, cand, data, model, params, ctx, cams, frames, backgrounds, main: bool,
                      res=None) -> dict:
        """The full refinement of one chain (the kept chain's is the refiner's run before candidate chains),
        its diagnostics (``main``: raised; the runner-up's only logged) and its poses artefact; ``res``: its
        refinement when already computed (in a child process: keypose_flow.refine.ahead)."""
        init = cand.init
        windows, _ = self._windows(cand, model)
        if not windows and main:
            ctx.warn("no_window", "fewer than two retained detections: nothing to refine, the initial "
                     "poses are returned", n_detections=int(len(cand.frames)))
        t0 = time.perf_counter()
        if res is None:
            res = self._track_refinement(cand, data, model, params, ctx.progress if main else None)
        windows = res.windows                  # the end windows (extrapolated motion) come last
        outcomes = window_outcomes(res.results, windows, res.alpha, init.alpha, model.eigenvalues,
                                   params.min_improvement)
        for f in outcomes.findings():
            if main:
                ctx.warn(f.code, f.message, **f.details)
            else:
                ctx.log.info("runner-up chain %s: %s: %s", cand.name, f.code, f.message)
        if outcomes.at_cap.any() and not outcomes.still_improving.any():
            ctx.log.info("%d of %d windows stopped at the evaluation cap, with the objective flat over the "
                         "last quarter of the budget (no diagnostic)", int(outcomes.at_cap.sum()), len(windows))
        ctx.log.info("%s (%s chain): %d windows, %d evaluations, %.1f s; relative improvement per window %s; "
                     "foot term start -> end %s", self.plugin_id(), cand.name, len(windows), res.n_evals,
                     time.perf_counter() - t0, np.round(outcomes.improvement, 3).tolist(),
                     [(round(a["feet"], 1), round(b["feet"], 1))
                      for a, b in zip(res.terms_start, res.terms_end)])
        poses = poses_artefact(model, res.phase, res.alpha, res.root_xy, res.heading, init.valid,
                               body_scale=data.body_scale)
        poses["frame_kind"] = frame_kinds(len(init.phase), cand.frame_kind, windows)
        poses["trace"] = res.trace
        poses["n_evals"] = int(res.n_evals)
        poses["image_support"], findings = image_support(frames, backgrounds, poses["joints"], poses["valid"],
                                                         standard_body(data.body_scale), cams, params)
        for f in findings:
            if main:
                ctx.warn(f.code, f.message, **f.details)
        return poses

    @staticmethod
    def _initial_motion(model, p: Poses) -> InitialMotion:
        """The refiner's initial motion from a poses view (the model's ground reference point)."""
        heading = np.unwrap(p.heading)
        return InitialMotion(phase=p.phase, alpha=p.alpha, heading=heading,
                             root_xy=reference_root_xy(model, p.phase, p.alpha, p.root_pos, heading,
                                                       p.body_scale),
                             valid=p.valid, window=np.full(p.n_frames, -1))

    def _candidates(self, model, init_poses: Poses, kept: ChainCandidate, params=None) -> list[ChainCandidate]:
        """``kept`` and the initialiser's candidate chains (``candidates`` of its poses), in
        :data:`~keypose_flow.refine.chains.CANDIDATES` order, then (``phase_candidates``) the kept detections
        a quarter cycle on and back (:func:`~keypose_flow.refine.chains.phase_shifted`)."""
        given = init_poses.candidates
        out = [kept]
        for name in CANDIDATES[1:]:
            view = getattr(given, name, None) if given is not None else None
            if view is None:
                continue
            if view.chain_frame is None or view.chain_key_phase is None:
                raise ValueError(f"{self.plugin_id()}: candidate chain {name!r} of the input poses has no "
                                 "chain_frame / chain_key_phase; connect the poses of initializer/interpolate")
            fr = np.asarray(view.chain_frame, np.int64)
            kp = np.asarray(view.chain_key_phase, float)
            if len(fr) >= 2:
                out.append(ChainCandidate(name, fr, kp, self._initial_motion(model, view), joints=view.joints,
                                          frame_kind=view.frame_kind, ground_xy=view.chain_ground_xy,
                                          heading=view.chain_heading, key=view.chain_key))
        if len(out) > 1 and len(kept.frames) >= 2 and bool(getattr(params, "phase_candidates", False)):
            base = {c.name: c for c in out}
            out += [phase_shifted(base[of], model, d, name, init_poses.body_scale)
                    for name, (of, d) in PHASE_SHIFTS.items() if of in base]
        return out

    @staticmethod
    def _appearance_learner(scene, cams, body, app):
        """``learn(candidate) -> appearance``: part histograms where the candidate's own initial poses
        project at its detections (the ``appearance/part_histograms`` method with the input's bins and
        colour space), so that the colours learned from the kept chain favour no candidate."""
        settings = AppearanceSettings(bins=int(np.asarray(app.get("bins", AppearanceSettings.bins))),
                                      space=str(app["space"]))
        def learn(c: ChainCandidate) -> dict:
            return learn_appearance(scene.frames, c.joints, c.init.valid,
                                    lambda use: [cams[i] for i in np.asarray(use, int)], c.frames, body, settings)
        return learn

    @staticmethod
    def _data_of(data: TrackData, c: ChainCandidate) -> TrackData:
        """The refinement data of a candidate: its own appearance, when it has one."""
        if c.appearance is None:
            return data
        return dataclasses.replace(data, hist=c.appearance["hist"], space=str(c.appearance["space"]),
                                   background_hist=c.appearance["background_hist"])

    @staticmethod
    def _choice_fields(choice, win: ChainCandidate, model, poses: dict, params) -> dict:
        """The declared chain fields of the refined poses (keypose_flow.artefacts.poses.Poses), with the
        key postures of the chain refined (``chain_keys``: what the contact sheet, trajectory and
        evaluation show)."""
        hip = heading_from_markers(poses["markers"], list(MARKER_NAMES))
        keys = chain_key_postures(win, model.key_phases, poses["phase"], poses["root_pos"], hip, poses["valid"])
        return {"chain": win.name, "chain_frame": np.asarray(win.frames, np.int64), "chain_keys": keys,
                "chain_ambiguous": bool(choice.ambiguous(params.ambiguity_margin)),
                "chain_names": np.array(choice.names), "chain_evidence": np.asarray(choice.evidence, float),
                "chain_margin": float(choice.margin), "chain_span": np.asarray(choice.span, np.int64),
                "chain_phase_offset": np.asarray(choice.phase_offset, float),
                "chain_screen_evals": int(choice.n_evals),
                "chain_likelihood": np.asarray(choice.likelihood, float), "chain_edge": np.asarray(choice.edge, float),
                "chain_cues_disagree": bool(choice.cues_disagree), "chain_margin_z": float(choice.margin_z)}

    @staticmethod
    def _report_choice(ctx: Context, choice, params) -> None:
        """The ``chains`` record of the run summary, and ``left_right_ambiguous`` on a small margin."""
        ev = ", ".join(f"{n} {e:.3f}" for n, e in zip(choice.names, choice.evidence) if np.isfinite(e))
        a, b = choice.span
        ctx.warn("chains", f"refined the {choice.winner_name!r} chain: margin {choice.margin:.3f} nats per frame "
                 f"over {choice.runner_up_name or 'none'!r} (screened image evidence per frame on frames {a}..{b}, "
                 f"lower is better: {ev})", chain=choice.winner_name, runner_up=choice.runner_up_name,
                 margin=round(float(choice.margin), 4), phase_margin=(round(float(choice.phase_margin), 4)
                                                                    if np.isfinite(choice.phase_margin) else None),
                 evidence={n: round(float(e), 4) for n, e in zip(choice.names, choice.evidence) if np.isfinite(e)})
        fin = np.asarray(choice.evidence, float)[np.isfinite(choice.evidence)]
        blind = len(fin) > 1 and bool(np.ptp(fin) < 1e-9)      # every candidate scores the same
        if blind:
            ctx.log.warning("no candidate chain's body projects onto a single pixel of frames %d..%d: the images "
                            "cannot decide (check the cameras of the registration)", a, b)
        if choice.ambiguous(params.ambiguity_margin):
            if choice.margin < params.ambiguity_margin:
                why = (f"explains the images within {choice.margin:.3f} nats per frame of the "
                       f"{choice.winner_name!r} one (threshold {params.ambiguity_margin:g})")
            elif choice.cue_check and choice.cues_disagree:
                why = (f"is behind the {choice.winner_name!r} one by {choice.margin:.3f} nats per frame, but the "
                       "two image cues disagree (the pixel likelihood prefers one leg in front, the edge term "
                       "the other)")
            elif not (choice.margin_z >= params.ambiguity_z):
                why = (f"is behind the {choice.winner_name!r} one by {choice.margin:.3f} nats per frame, only "
                       f"{choice.margin_z:.1f} standard errors of the per-frame differences (threshold "
                       f"{params.ambiguity_z:g}: too few or too noisy frames)")
            else:
                why = (f"is behind the {choice.winner_name!r} one by {choice.margin:.3f} nats per frame, but the "
                       "images preferred the linker's rival chain to its kept detections: where the walker is, "
                       "and so which leg is in front, is in doubt")
            ctx.warn("left_right_ambiguous",
                     f"after screening the {choice.runner_up_name!r} chain (the other leg in front) {why}: the legs "
                     "of the recovered motion may be swapped; the runner-up is exported too (poses_runner_up.bvh "
                     "/ .csv)", chain=choice.winner_name, runner_up=choice.runner_up_name,
                     margin=round(float(choice.margin), 4), margin_z=round(float(choice.margin_z), 2),
                     cues_disagree=bool(choice.cues_disagree))
