"""``initializer/interpolate``: initial per-frame poses between the retained detections (step 6).

Golf: the detections give the ground point under the root, which moves with the golfer's weight shift
(the model's ``root_offset``); the model is placed at the mean of the detections' *reference points*
(:func:`keypose_flow.refine.poses.reference_root_xy`), so its root passes over every detection."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from keypose_flow.artefacts import Poses, Registration, Track
from keypose_flow.engine.stage import Context, Port, Stage
from keypose_flow.motion_model import MotionModel

from keypose_flow.refine.chains import CandidateSettings, candidate_names, mirror_frame_heading
from keypose_flow.refine.initialize import (InitSettings, frame_kinds, interpolate_track, phase_advances,
                                            stride_cycles)
from keypose_flow.refine.poses import poses_artefact, reference_root_xy


@dataclass
class Params(CandidateSettings, InitSettings):
    """The core settings of the initial motion (keypose_flow.refine.initialize.InitSettings) and of the
    candidate chains initialised beside the kept one (keypose_flow.refine.chains.CandidateSettings)."""


class InterpolateInitializer(Stage):
    """Average α, regular phase, spline root between detections; golf: reference point fixed, turning
    about z."""

    kind, name, version = "initializer", "interpolate", "8"
    Params = Params
    inputs = {"track": Port(Track, "retained detections: frame, ground_xy, frame_heading, alpha, key"),
              "motion_model": Port(MotionModel, "MotionModel.to_artefact() (key_phases, periodic, skeleton)"),
              "registration": Port(Registration, "H_ground (T, 3, 3): sets the number of frames T")}
    outputs = {"poses": Port(Poses, "phase, alpha, root_pos, heading, rotations, joints, markers, valid, "
                                    "frame_kind (T frames); walking: candidates {name: the same fields plus "
                                    "chain_frame (K,), chain_key_phase (K,), chain_ground_xy "
                                    "(K, 2), chain_heading (K,) and chain_key (K,)}, the other chains the "
                                    "refiner screens")}

    def run(self, inputs, params, ctx: Context):
        model = self.input_view(inputs, "motion_model")
        tr = self.input_view(inputs, "track")
        T = self.input_view(inputs, "registration").n_frames
        frames = tr.frame
        if len(frames) == 0:
            raise ValueError(f"{self.plugin_id()}: the track retains no detection, nothing to initialise "
                             "from; check the detector's threshold and the linker (its diagnostics)")
        if len(frames) < 2:
            ctx.warn("few_detections", f"the track retains {len(frames)} detection(s); poses are held "
                     "constant and only that frame is valid", n_detections=int(len(frames)))
        hint = self._cycles_hint(model, tr, frames) if params.cycles_from_stride else None
        if model.periodic and len(frames) >= 3:
            self._cycle_diagnostics(ctx, frames, tr.key, model, params, hint)
        anchors = self._impact(model, inputs["track"], ctx)
        init = interpolate_track(frames, tr.ground_xy, tr.frame_heading, tr.alpha, tr.key, model.key_phases, T,
                                 periodic=bool(model.periodic), settings=params, cycles_hint=hint, anchors=anchors)
        root_xy = init.root_xy
        if not model.periodic:
            root_xy = self._golf_reference(model, init, frames, tr.ground_xy)
        poses = poses_artefact(model, init.phase, init.alpha, root_xy, init.heading, init.valid)
        poses["frame_kind"] = frame_kinds(T, init.kind)
        if model.periodic and len(frames) >= 2 and params.candidates:
            cands = self._candidates(model, tr, T, params, float(poses.get("body_scale", 1.0)))
            if cands:
                poses["candidates"] = cands
                ctx.log.info("candidate chains initialised beside the kept one: %s", ", ".join(
                    f"{n} (frames {c['chain_frame'].tolist()})" for n, c in cands.items()))
        return {"poses": poses}

    def _candidates(self, model, tr: Track, T: int, params: Params, body_scale: float = 1.0) -> dict:
        """{name: poses fields + ``chain_frame (K,)``, ``chain_key_phase (K,)``} of the candidate chains
        (walking): ``mirror`` — the kept detections with every key phase + ½ and the hip twist turned the
        other way; ``shifted`` — the linker's rival chain (``rival_*`` fields of the track; skipped when
        it has fewer than two detections); ``shifted_mirror`` — the rival's detections, mirrored alike."""
        kp = np.asarray(model.key_phases, float)
        out = {}
        for name in candidate_names(params.candidates)[1:]:
            if name == "mirror":
                frames, xy, alpha, key, hip = tr.frame, tr.ground_xy, tr.alpha, tr.key, tr.heading
                fh = mirror_frame_heading(tr.frame_heading, tr.heading)
                phases = np.mod(kp + 0.5, 1.0)
            else:
                if tr.rival_frame is None or tr.rival_ground_xy is None or len(tr.rival_frame) < 2:
                    continue
                frames, xy, alpha, key = tr.rival_frame, tr.rival_ground_xy, tr.rival_alpha, tr.rival_key
                hip = tr.rival_heading if tr.rival_heading is not None else tr.rival_frame_heading
                fh, phases = tr.rival_frame_heading, kp
                if name == "shifted_mirror":        # the rival's detections, the other leg in front
                    fh, phases = mirror_frame_heading(tr.rival_frame_heading, hip), np.mod(kp + 0.5, 1.0)
            sub = Track(frame=frames, ground_xy=xy, heading=fh, frame_heading=fh, alpha=alpha, key=key,
                        hypothesis=np.zeros(len(frames), np.int64), rejected=np.zeros(0, bool),
                        traj_frame=np.zeros(0, np.int64), traj_xy=np.zeros((0, 2)), traj_heading=np.zeros(0),
                        score=0.0, success=True, message=name)
            hint = self._cycles_hint(model, sub, frames) if params.cycles_from_stride else None
            init = interpolate_track(frames, xy, fh, alpha, key, phases, T, periodic=True, settings=params,
                                     cycles_hint=hint)
            c = poses_artefact(model, init.phase, init.alpha, init.root_xy, init.heading, init.valid,
                               body_scale=body_scale)
            c["frame_kind"] = frame_kinds(T, init.kind)
            order = np.argsort(frames, kind="stable")
            c["chain_frame"] = np.asarray(frames, np.int64)[order]
            c["chain_key_phase"] = np.asarray(phases, float)[np.asarray(key, int)][order]
            c["chain_ground_xy"] = np.asarray(xy, float)[order]
            c["chain_heading"] = np.asarray(hip, float)[order]
            c["chain_key"] = np.asarray(key, np.int64)[order]
            out[name] = c
        return out

    @staticmethod
    def _impact(model, track: dict, ctx: Context) -> list | None:
        """Golf: [(the impact frame the linker saw in the image, the model's impact phase)], or None."""
        f = int(np.asarray(track.get("impact_frame_image", -1)).reshape(-1)[0]) if hasattr(track, "get") else -1
        if model.periodic or f < 0:
            return None
        from keypose_flow.motion_model import golf_impact_phase
        mu = golf_impact_phase(model)
        ctx.log.info("golf: the phase passes the model's impact (%.3f) at the image's impact, frame %d", mu, f)
        return [(f, mu)]

    @staticmethod
    def _golf_reference(model, init, frames: np.ndarray, ground_xy: np.ndarray) -> np.ndarray:
        """(T, 2) the model's ground reference point of a golf swing: the mean over the detections of
        their ground point (under the root) minus the model's horizontal root offset at that frame's
        phase, α and heading (the weight shift: top ≈ (0.02, −0.16) m, finish ≈ (0.05, 0.24) m in the
        model frame), so the placed model's root passes over every detection."""
        ref = reference_root_xy(model, init.phase[frames], init.alpha[frames],
                                np.concatenate([ground_xy, np.zeros((len(frames), 1))], axis=1),
                                init.heading[frames])
        return np.repeat(ref.mean(axis=0, keepdims=True), len(init.phase), axis=0)

    @staticmethod
    def _cycles_hint(model, tr: Track, frames: np.ndarray) -> np.ndarray | None:
        """(K-1,) cycles walked in each gap (distance / the model's stride at the gap's mean α), or None
        for golf or a single detection."""
        if not model.periodic or len(frames) < 2:
            return None
        order = np.argsort(frames, kind="stable")
        al = tr.alpha[order]
        stride = np.asarray(model.stride_length(0.5 * (al[1:] + al[:-1])), float).reshape(-1)
        return stride_cycles(frames, tr.ground_xy, stride)

    @staticmethod
    def _cycle_diagnostics(ctx: Context, frames, key, model, params, hint=None) -> None:
        """One ``cycle_concatenation`` diagnostic for the gaps that get whole extra cycles."""
        order = np.argsort(frames)
        f = frames[order]
        ph = np.asarray(model.key_phases, float)[key[order]]
        adv = phase_advances(f, ph, params.max_extra_cycles, hint)
        d0 = np.mod(np.diff(ph), 1.0)
        d0 = np.where(d0 < 1e-6, 1.0, d0)
        extra = np.round(adv - d0).astype(int)
        gaps = np.diff(f)
        long = np.flatnonzero(extra > 0)
        if long.size:
            med = float(np.median(gaps))
            per_cycle = float(np.median(gaps / adv))
            ctx.warn("cycle_concatenation",
                     f"{long.size} of {len(gaps)} gap(s) between retained detections span more than one cycle "
                     f"(~{per_cycle:.0f} frames) and are filled by concatenating whole gait cycles (missed "
                     "detections?): frames " + ", ".join(f"{f[i]}..{f[i + 1]} ({gaps[i]} frames, "
                                                         f"+{extra[i]} cycle(s))" for i in long),
                     frames=[[int(f[i]), int(f[i + 1])] for i in long], gaps=[int(gaps[i]) for i in long],
                     median_gap=med, frames_per_cycle=round(per_cycle, 2),
                     extra_cycles=[int(extra[i]) for i in long])
