"""``linker/golf_pair``: the best ordered address -> (top) -> finish of each swing."""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from keypose_flow.artefacts import Scene, Track
from keypose_flow.detect.templates import TemplateBank
from keypose_flow.engine.stage import Context, Port, Stage
from keypose_flow.linking import GolfParams, golf_trajectory, link_golf
from keypose_flow.linking.golf import stance_heading, time_finish, time_top
from keypose_flow.linking.stillness import box_motion

from .ports import INPUTS, TRACK_DOC, finish, prepare


class GolfPairLinker(Stage):
    """Golf: one chain of address, top, finish per swing; the root stays put and turns."""

    kind, name, version = "linker", "golf_pair", "10"
    Params = GolfParams
    inputs = {**INPUTS, "templates": Port(TemplateBank, "optional: the bank the hypotheses were matched "
                                                        "with (view_interpolation)")}
    optional_inputs = frozenset({"motion_model", "templates"})
    outputs = {"track": Port(Track, TRACK_DOC + "; motion (T,): the golfer's frame-difference motion (static "
                                           "camera, hold_weight > 0); top_from_image: top_motion (T,) "
                                           "upper-body motion, top_shaft_angle (T,) rad, top_shaft_segment "
                                           "(T, 4) px (NaN: no shaft), top_frame_image (-1: none), top_source, "
                                           "impact_frame_image (-1: none; the initializer's phase passes "
                                           "the model's impact there), finish_frame_image (-1: none; "
                                           "finish_from_image: the hands' stop after the impact)")}

    def run(self, inputs, params: GolfParams, ctx: Context):
        hyp, xy, hd, fps = prepare(inputs, "linker/golf_pair")
        gp = params
        if params.key_phases is None and inputs.get("motion_model") is not None and params.timing_sigma > 0:
            model = self.input_view(inputs, "motion_model")
            names = [str(k) for k in model.key_names]
            lacking = [k for k in params.order if k not in names]
            if lacking:
                raise ValueError(f"{self.plugin_id()}: the motion model's key postures {names} lack "
                                 f"{lacking}; set 'order' to golf keys or connect the golf motion model")
            gp = replace(params, key_phases=[float(model.key_phases[names.index(k)]) for k in params.order])
        elif params.key_phases is None and params.timing_sigma > 0:
            ctx.warn("no_timing", "no motion_model connected: the keys are linked without the timing term "
                     "(connect motion_model for the keys' phases)")
        scene = self.input_view(inputs, "scene")
        near = self._near_mover(scene, hyp, xy, params, ctx)
        linked = hyp if near is None else {**hyp, "score": np.where(near, hyp["score"], 0.0)}
        motion = self._motion(scene, linked if near is not None else hyp, params, ctx, near)
        track = link_golf(linked, xy, hd, fps, [str(k) for k in np.asarray(hyp["key_names"]).tolist()], gp,
                          motion=motion)
        if not track.success and near is not None:
            # the hypotheses near where something moves hold no whole swing (stress train g19: a camera
            # 0.65 m high, 1 px of the moving region's bottom is 0.3 m of ground): link them all, as when
            # nothing moves near a first / last key
            ctx.warn("mover_no_swing", f"no swing among the {int(near.sum())} hypotheses within "
                     f"{params.mover_radius} m of where the golfer moves: all hypotheses are linked")
            motion = self._motion(scene, hyp, params, ctx)
            track = link_golf(hyp, xy, hd, fps, [str(k) for k in np.asarray(hyp["key_names"]).tolist()], gp,
                              motion=motion)
        if not track.success:
            ctx.warn("no_swing", "no ordered address -> finish pair was found; check the detector's golf "
                     "hypotheses or widen min_gap/max_gap/max_distance")
        names = [str(k) for k in np.asarray(hyp["key_names"]).tolist()]
        top_info = None
        if params.top_from_image and track.success and "top" in names and "top" in params.order:
            track, top_info = self._time_top(scene, hyp, xy, hd, fps, track, names, params, ctx, motion)
        if (params.view_interpolation and track.success and inputs.get("templates") is not None
                and "template" in hyp):
            track = self._interpolate_views(scene, hyp, self.input_view(inputs, "templates"), track, ctx,
                                            params.view_resize)
        if params.one_stance and track.success and params.order[0] in names:
            track = stance_heading(track, names.index(params.order[0]))
        if (params.address_feet != "off" and track.success and inputs.get("templates") is not None
                and scene.static_camera and scene.n_frames > 0 and params.order[0] in names):
            track = self._address_feet(scene, self.input_view(inputs, "registration").H_ground, hyp,
                                       self.input_view(inputs, "templates"), track, names.index(params.order[0]),
                                       params, ctx, params.view_resize)
        out = finish(track.to_artefact(golf_trajectory(track)), hyp)
        if motion is not None:
            out["motion"] = motion
        if top_info is not None:
            out.update(top_info)
        return {"track": out}

    @staticmethod
    def _interpolate_views(scene: Scene, hyp: dict, bank: TemplateBank, track, ctx: Context, resize: float = 1.0):
        """The track with each retained key's frame heading between the bank's views
        (:func:`keypose_flow.detect.golf_view.view_offset`, on the detector's default edges and distances of
        the frames resized by ``resize``, as the detector's)."""
        import cv2

        from keypose_flow.detect.detector import DetectorConfig, frame_distances
        from keypose_flow.detect.golf_view import view_offset

        tid = np.asarray(hyp["template"], int)
        if len(tid) and tid.max() >= len(bank.key):
            raise ValueError(f"linker/golf_pair: hypothesis template {int(tid.max())} is not in the {len(bank.key)}"
                             "-template bank connected as 'templates'; connect the bank the detector matched")
        w = str(hyp.get("weights", "template"))
        bank = bank.with_weights(w if w in ("template", "uniform") else "template")
        cfg = DetectorConfig(resize=resize)
        frames = scene.frames
        T = len(frames)
        dist: dict[int, np.ndarray] = {}
        heading = np.asarray(track.heading, float).copy()
        offs = []
        for k, i in enumerate(np.asarray(track.hypothesis, int)):
            f = int(hyp["frame"][i])
            for j in (f - 1, f, f + 1):
                j = min(max(j, 0), T - 1)
                if j not in dist:
                    im = np.asarray(frames[j])
                    if resize != 1.0:
                        im = cv2.resize(im, None, fx=resize, fy=resize, interpolation=cv2.INTER_AREA)
                    dist[j] = frame_distances(im, bank.n_bins, cfg)
            D = np.concatenate([dist[min(max(j, 0), T - 1)] for j in (f - 1, f, f + 1)])
            x, y = ((float(hyp[c][i]) + 0.5) * resize - 0.5 for c in ("u", "v"))   # the detector's pixels
            off, _ = view_offset(D, bank, int(tid[i]), x, y, cfg.tau,
                                 cfg.anchor_gamma, cfg.anchor_r_min, cfg.anchor_r_max)
            heading[k] = np.angle(np.exp(1j * (heading[k] + off)))
            offs.append(round(float(np.degrees(off)), 1))
        ctx.log.info("view interpolation: the keys' headings moved by %s degrees", offs)
        return replace(track, heading=heading, message=track.message + f"; views interpolated by {offs} deg")

    @staticmethod
    def _address_feet(scene: Scene, H_ground: np.ndarray, hyp: dict, bank: TemplateBank, track, first_key: int,
                      params: GolfParams, ctx: Context, resize: float = 1.0):
        """The track with each swing's address anchor row from its template's feet on the clip's median
        image (:func:`keypose_flow.placement.golf.feet_row`; the detector's default edges and distances
        of the frames resized by ``resize``): the address key's ground point ("key") or every key's of
        its swing ("swing") moves there along the image column."""
        import cv2

        from keypose_flow.camera import apply_homography
        from keypose_flow.detect.detector import DetectorConfig, frame_distances
        from keypose_flow.placement.golf import feet_row

        key = np.asarray(track.key, int)
        tid = np.asarray(hyp["template"], int)
        sel = np.asarray(track.hypothesis, int)
        if len(tid) and tid.max() >= len(bank.key):
            raise ValueError(f"linker/golf_pair: hypothesis template {int(tid.max())} is not in the {len(bank.key)}"
                             "-template bank connected as 'templates'; connect the bank the detector matched")
        cfg = DetectorConfig(resize=resize)
        med = np.median(np.asarray(scene.frames), axis=0).astype(np.uint8)
        if resize != 1.0:
            med = cv2.resize(med, None, fx=resize, fy=resize, interpolation=cv2.INTER_AREA)
        D1 = frame_distances(med, bank.n_bins, cfg)
        D = np.concatenate([D1] * (int(bank.points.channel.max()) // bank.n_bins + 1))
        xy = np.asarray(track.ground_xy, float).copy()
        swing = np.cumsum((key == first_key) & np.r_[True, key[:-1] != first_key])
        moved = []
        p = bank.points
        for k in np.flatnonzero(key == first_key):
            i, t = int(sel[k]), int(tid[sel[k]])
            a, b = p.start[t], p.start[t + 1]
            x, y = ((float(hyp[c][i]) + 0.5) * resize - 0.5 for c in ("u", "v"))
            y2, ok = feet_row(D, p.dx[a:b], p.dy[a:b], p.channel[a:b], x, y, float(bank.height_px[t]),
                              params.feet_band, params.feet_search, cfg.tau)
            if not ok:
                moved.append(None)
                continue
            uv = np.array([[[float(hyp["u"][i]), (y2 + 0.5) / resize - 0.5]]])
            g = apply_homography(np.linalg.inv(np.asarray(H_ground, float)[int(hyp["frame"][i])]), uv)[0, 0]
            rows = (swing == swing[k]) if params.address_feet == "swing" else (np.arange(len(key)) == k)
            xy[rows] = g
            moved.append(round((y2 - y) / resize, 2))
        ctx.log.info("address feet: the address anchor's row moved by %s px (%s)", moved, params.address_feet)
        return replace(track, ground_xy=xy, message=track.message + f"; address feet moved its row by {moved} px")

    @staticmethod
    def _time_top(scene: Scene, hyp: dict, xy, hd, fps: float, track, names, params: GolfParams, ctx: Context,
                  motion=None):
        """The track with its top timed by the image (hands and shaft), and the evidence as artefact fields."""
        from keypose_flow.detect.shaft import finish_from_motion, image_top, top_from_motion, track_shaft

        if not scene.static_camera or scene.n_frames < 8:
            return track, None
        sel = track.hypothesis
        u, v, h = (float(np.median(np.asarray(hyp[k], float)[sel])) for k in ("u", "v", "height_px"))
        body = 0.89 * h                                   # the standard body fills 1.56 / 1.75 of a window
        upper = box_motion(scene.frames, (u - 0.7 * h, v - 1.3 * h, u + 0.7 * h, v - 0.5 * h))
        shaft = track_shaft(scene.frames, np.array([u - 0.35 * h, v - body, u + 0.35 * h, v]))
        top_key = names.index("top")
        fr, key = np.asarray(track.frame, int), np.asarray(track.key, int)
        first, last = names.index(params.order[0]), names.index(params.order[-1])
        addr, fin = fr[key == first], fr[key == last]
        if not len(addr) or not len(fin) or fin.max() <= addr.min():
            return track, None
        a = int(addr.min())
        f = int(fin[fin > a].min())
        # the impact: the whole golfer's largest motion (hands and club head low, in his box); the top:
        # the hands' stop in the upper body before it, and the shaft's
        whole = motion if motion is not None else box_motion(scene.frames, (u - 0.6 * h, v - 1.2 * h,
                                                                            u + 0.6 * h, v + 0.1 * h))
        _, impact = top_from_motion(whole, a, f)
        t_top, source = image_top(upper, shaft.angle, a, f, impact=impact)
        before = fr[key == top_key]
        ok_impact = t_top is not None and impact is not None and t_top + 2 <= impact < f
        info = {"top_motion": upper, "top_shaft_angle": shaft.angle, "top_shaft_segment": shaft.segment,
                "top_frame_image": int(-1 if t_top is None else t_top), "top_source": source,
                "impact_frame_image": int(impact if ok_impact else -1)}
        if t_top is None:
            ctx.log.info("top from the image: not found (%s); the linker's top is kept", source)
            return track, info
        track = time_top(track, hyp, xy, hd, t_top, top_key, fps, params)
        ctx.log.info("top from the image (%s): frame %d (the linker's top: %s; shaft found on %d of %d frames)",
                     source, t_top, before.tolist() or "none", int(shaft.found.sum()), scene.n_frames)
        if params.finish_from_image and ok_impact:
            t_fin = finish_from_motion(upper, impact, fps)
            info["finish_frame_image"] = int(-1 if t_fin is None else t_fin)
            if t_fin is not None:
                track = time_finish(track, t_fin, last, fps, params)
                ctx.log.info("finish from the image (the hands' stop after the impact %d): frame %d (linked: %d)",
                             impact, t_fin, f)
        return track, info

    @staticmethod
    def _near_mover(scene: Scene, hyp: dict, xy: np.ndarray, params: GolfParams, ctx: Context):
        """(N,) bool: hypotheses within ``mover_radius`` of where the golfer stands, or None (off, moving
        camera, nothing moves, or no first / last key near it)."""
        from keypose_flow.camera import apply_homography
        from keypose_flow.detect.bank_camera import ground_mask, person_foot_pixel

        if params.mover_radius <= 0 or not scene.static_camera or scene.n_frames < 8 or len(hyp["frame"]) == 0:
            return None
        H = np.asarray(scene.H_ground_ref, float)
        try:
            foot = person_foot_pixel(scene.frames, ground=ground_mask(H, scene.width, scene.height))
        except np.linalg.LinAlgError:
            return None
        if foot is None:
            return None
        g = apply_homography(np.linalg.inv(H), np.asarray(foot, float)[None, None])[0, 0]
        d = np.linalg.norm(np.asarray(xy, float) - g, axis=1)
        near = np.isfinite(d) & (d <= params.mover_radius)
        names = [str(k) for k in np.asarray(hyp["key_names"]).tolist()]
        key = np.asarray(hyp["key"], int)
        need = [names.index(k) for k in (params.order[0], params.order[-1]) if k in names]
        if not all((near & (key == k)).any() for k in need):
            ctx.warn("mover_not_matched", f"no {params.order[0]} / {params.order[-1]} hypothesis within "
                     f"{params.mover_radius} m of where the golfer moves ({g.round(2).tolist()} m): all "
                     "hypotheses are linked", ground_xy=g.round(3).tolist())
            return None
        ctx.log.info("golfer at %s m on the ground (pixel %s): %d of %d hypotheses within %.2f m",
                     g.round(2).tolist(), [round(x) for x in foot], int(near.sum()), len(near), params.mover_radius)
        return near

    @staticmethod
    def _motion(scene: Scene, hyp: dict, params: GolfParams, ctx: Context, near=None):
        """The golfer's frame-difference motion (T,), or None (moving camera, no frames, holds off)."""
        if params.hold_weight <= 0 or len(hyp["frame"]) == 0:
            return None
        if not scene.static_camera or scene.n_frames == 0:
            ctx.log.info("no still holds: the camera moves (or the scene has no frames)")
            return None
        sel = np.ones(len(hyp["frame"]), bool) if near is None else near
        u, v, h = (float(np.median(np.asarray(hyp[k], float)[sel])) for k in ("u", "v", "height_px"))
        return box_motion(scene.frames, (u - 0.6 * h, v - 1.2 * h, u + 0.6 * h, v + 0.1 * h))
