"""Refinement benchmark and experiments (issue 7).

    python benchmarks/refine.py                 # speed: objective evals/s + time per cycle / swing
    python benchmarks/refine.py --accuracy      # + marker / heading errors (init vs refined, ablations)
    python benchmarks/refine.py --figures       # + docs/figures/refine_fig3_*.png

Scenes are synthesised from the held-out CMU `test` trials (keypose_flow.scenes); tracks are made
from the true key-posture frames with noisy ground positions and headings (keypose_flow.refine.oracle),
so the refiner is measured alone. One core: run nothing else heavy at the same time.
"""
from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from keypose_flow.body import standard_body
from keypose_flow.engine.stage import Context
from keypose_flow.motion_model import load_shipped
from keypose_flow.refine.cameras import cameras_from_registration
from keypose_flow.refine.objective import Objective
from keypose_flow.refine.poses import reference_root_xy
from keypose_flow.refine.oracle import registration_from_groundtruth, track_artefact, track_from_groundtruth
from keypose_flow.refine.initialize import InitialMotion
from keypose_flow.refine.windows import RefineSettings, TrackData, build_objective, track_windows
from keypose_flow.render.parts import render_labels
from keypose_flow.scenes.synth import SynthConfig, synthesize
from keypose_flow_plugins.appearance.part_histograms import PartHistograms
from keypose_flow_plugins.background.homography_mosaic import HomographyMosaicBackground
from keypose_flow_plugins.background.none import NoBackground
from keypose_flow_plugins.background.static_median import StaticMedianBackground
from keypose_flow_plugins.initializer.interpolate import InterpolateInitializer
from keypose_flow_plugins.refiner.nelder_mead import NelderMeadRefiner
from keypose_flow_plugins.refiner.particle import ParticleRefiner

ROOT = Path(__file__).resolve().parents[1]


class FullFrameObjective(Objective):
    """Baseline: the reference renderer over the whole image and the likelihood summed over every
    pixel (no region of interest, no gain trick), at full resolution."""

    def terms(self, x):
        mo = self.param.decode(x)
        joints = self.model.joints(mo.phase, mo.alpha, mo.root_xy, mo.heading)
        seg = self.body.segments(joints)
        ll = 0.0
        for t, cam in enumerate(self.cameras):
            lab = render_labels(seg[t], self.body.radii, cam)
            ll += self.likelihood.log_likelihood(t, lab)
        out = self.prior_terms(np.asarray(x, float), mo)
        out["likelihood"] = -(ll - self.background_ll) / self.body_pixels
        return out


def make_case(activity: str, seed: int, n_frames: int = 0, every: int = 1, noise=(0.1, 0.25)):
    """Scene, model, registration, track, initial poses and the builders' outputs of one case."""
    cam = "follow" if activity == "walking" else "static"
    scene = synthesize(SynthConfig(activity=activity, camera=cam, n_frames=n_frames, seed=seed)).artefact()
    model = load_shipped(activity)
    gt = scene["groundtruth"]
    reg = registration_from_groundtruth(gt, static=cam == "static")
    track = track_from_groundtruth(gt, model.key_names, model.train_coeffs, rng=seed,
                                   position_noise=noise[0], heading_noise=noise[1], alpha_noise=0.5,
                                   eigenvalues=model.eigenvalues, every=every,
                                   periodic=bool(model.periodic))
    mm = model.to_artefact()
    init = InterpolateInitializer().run({"track": track, "motion_model": mm, "registration": reg},
                                        InterpolateInitializer.Params(), Context("init"))["poses"]
    if cam == "static":
        bg = StaticMedianBackground().run({"scene": scene}, StaticMedianBackground.Params(),
                                          Context("bg"))["background"]
    else:
        bg = HomographyMosaicBackground().run({"scene": scene, "registration": reg, "poses": init},
                                              HomographyMosaicBackground.Params(), Context("bg"))["background"]
    app = PartHistograms().run({"scene": scene, "registration": reg, "poses": init, "track": track},
                               PartHistograms.Params(), Context("app"))["appearance"]
    return dict(scene=scene, model=model, mm=mm, reg=reg, track=track, init=init, bg=bg, app=app)


def window_objective(case, window, stride=2, lam=None, with_bg=True):
    scene, model, init = case["scene"], case["model"], case["init"]
    H, W = scene["frames"].shape[1:3]
    cams = cameras_from_registration(scene["K"], case["reg"]["H_ground"], W, H)
    ta, tb = window
    sl = slice(ta, tb + 1)
    st = RefineSettings(stride=stride)
    if lam is not None:
        st.lam = lam
    head = np.unwrap(init["heading"])
    root_xy = reference_root_xy(model, init["phase"], init["alpha"], init["root_pos"], head)
    data = TrackData(model=model, body=standard_body(), cameras=cams, frames=scene["frames"],
                     hist=case["app"]["hist"], space=str(case["app"]["space"]),
                     backgrounds=case["bg"]["frames"] if with_bg else None,
                     background_hist=case["app"]["background_hist"])
    motion = InitialMotion(phase=init["phase"], alpha=init["alpha"], root_xy=root_xy, heading=head,
                           valid=np.asarray(init["valid"], bool), window=np.full(len(head), -1))
    return build_objective(data, motion, window, st), cams[sl]


def evals_per_second(obj, n=60):
    x = obj.param.x0
    rng = np.random.default_rng(0)
    xs = x + rng.normal(size=(n, len(x))) * obj.param.scale(obj.model.eigenvalues) * 0.3
    obj(x)
    t0, c0 = time.perf_counter(), time.process_time()
    for y in xs:
        obj(y)
    return n / (time.process_time() - c0), n / (time.perf_counter() - t0)


def marker_error(poses, scene, frames=None):
    gt = scene["groundtruth"]["markers"]
    v = np.asarray(poses["valid"], bool) if frames is None else frames
    return float(np.linalg.norm(poses["markers"][v] - gt[v], axis=-1).mean() * 1000)


def heading_error(poses, scene, frames=None):
    v = np.asarray(poses["valid"], bool) if frames is None else frames
    d = np.angle(np.exp(1j * (poses["heading"][v] - scene["groundtruth"]["heading"][v])))
    return float(np.degrees(np.abs(d)).mean())


def run_refiner(case, cls, with_bg=True, **kw):
    bg = case["bg"] if with_bg else NoBackground().run({"scene": case["scene"]}, NoBackground.Params(),
                                                       Context("none"))["background"]
    inputs = {"scene": case["scene"], "registration": case["reg"], "track": case["track"],
              "motion_model": case["mm"], "poses": case["init"], "background": bg,
              "appearance": case["app"]}
    c0 = time.process_time()
    out = cls().run(inputs, cls.Params(**kw), Context("refine"))["poses"]
    return out, time.process_time() - c0


def speed(walk, golf):
    print("== objective speed (one core; CPU seconds of this process, the machine is shared) ==")
    win = track_windows(walk["track"]["frame"], walk["model"].key_phases[walk["track"]["key"]], True)[0]
    print(f"walking window frames {win[0]}..{win[1]} ({win[1] - win[0] + 1} frames) at 320x240")
    for stride in (2, 1):
        obj, _ = window_objective(walk, win, stride=stride)
        cpu, wall = evals_per_second(obj)
        print(f"  ROI renderer, stride {stride}: {cpu:7.1f} evals per CPU second ({wall:6.1f}/s wall)")
    obj, cams = window_objective(walk, win, stride=1)
    base = FullFrameObjective(obj.model, obj.body, obj.param, cams, obj.likelihood, lam=obj.lam,
                              state_weight=obj.state_weight)
    base.cameras = cams
    L = obj.likelihood
    base.background_ll = sum(L.weight * float(L.log_out[t].sum(dtype=np.float64)) for t in range(L.n_frames))
    cpu, wall = evals_per_second(base, 20)
    print(f"  baseline full-frame render + full-image likelihood, stride 1: {cpu:7.1f} evals per CPU second "
          f"({wall:6.1f}/s wall)")
    fb, fr = base(obj.param.x0), obj(obj.param.x0)
    print(f"  objective at x0: baseline {fb:.3f}, ROI renderer {fr:.3f} (same terms; outlines differ "
          f"slightly: the reference renderer hulls 12-gon discs, the fast one draws exact tangents)")
    print("== time to refine ==")
    for name, case in (("walking cycle", walk), ("golf swing", golf)):
        for cls in (ParticleRefiner, NelderMeadRefiner):
            w = track_windows(case["track"]["frame"], case["model"].key_phases[case["track"]["key"]],
                              bool(case["model"].periodic))
            sub = dict(case)
            tr = dict(case["track"])
            # one window: keep its two end detections (walking) / the swing (golf)
            keep = np.isin(tr["frame"], w[0]) if case["model"].periodic else np.ones(len(tr["frame"]), bool)
            sub["track"] = track_artefact(*(np.asarray(tr[k])[keep] for k in ("frame", "ground_xy", "heading",
                                                                              "alpha", "key")))
            out, dt = run_refiner(sub, cls)
            print(f"  {name:13s} {cls.name:11s}: {dt:6.1f} CPU s, {out['n_evals']} evaluations, "
                  f"frames {w[0][0]}..{w[0][1]}")


def accuracy(cases):
    print("== accuracy (mean 3-D marker error over valid frames, mm; heading error, deg) ==")
    rows = []
    for name, case in cases:
        init_e = marker_error(case["init"], case["scene"])
        init_h = heading_error(case["init"], case["scene"])
        res = {}
        for cls in (ParticleRefiner, NelderMeadRefiner):
            out, dt = run_refiner(case, cls)
            none, _ = run_refiner(case, cls, with_bg=False)
            res[cls.name] = (marker_error(out, case["scene"]), marker_error(none, case["scene"]),
                             heading_error(out, case["scene"]), dt)
        line = f"  {name:20s} init {init_e:6.1f} mm {init_h:5.1f} deg"
        for k, (e, en, h, dt) in res.items():
            line += f" | {k}: {e:6.1f} mm (none {en:6.1f}) {h:5.1f} deg {dt:5.1f} s"
        print(line)
        rows.append((name, init_e, res))
        if case["model"].periodic:
            for lam in (0.0,):
                out0, _ = run_refiner(case, NelderMeadRefiner, lam=lam)
                outl, _ = run_refiner(case, NelderMeadRefiner)
                print(f"  {name:20s} heading error NM: lambda=0 {heading_error(out0, case['scene']):5.1f} deg,"
                      f" lambda={NelderMeadRefiner.Params().lam:g} {heading_error(outl, case['scene']):5.1f} deg")
    return rows


def overlay(frame, joints, cam, colour):
    """Frame with the standard body's part outlines drawn (BGR uint8)."""
    import cv2
    body = standard_body()
    lab = render_labels(body.segments(joints[None])[0], body.radii, cam)
    img = frame.copy()
    edges = cv2.morphologyEx((lab > 0).astype(np.uint8), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0
    inner = cv2.Canny(lab * 20, 1, 1) > 0
    img[inner] = (0.5 * img[inner] + 0.5 * np.array(colour)).astype(np.uint8)
    img[edges] = colour
    return img


def fig3(case, runner, path, n_show=3):
    """The paper's Fig. 3: input, initialisation, refinement with and without background model."""
    import cv2
    scene = case["scene"]
    refined, _ = runner(case, NelderMeadRefiner)
    nobg, _ = runner(case, NelderMeadRefiner, with_bg=False)
    H, W = scene["frames"].shape[1:3]
    cams = cameras_from_registration(scene["K"], case["reg"]["H_ground"], W, H)
    valid = np.flatnonzero(case["init"]["valid"])
    det = set(np.asarray(case["track"]["frame"]).tolist())
    cand = [t for t in valid if t not in det]
    frames = [cand[int(i)] for i in np.linspace(len(cand) * 0.15, len(cand) * 0.85, n_show)]
    rows = []
    for t in frames:
        f = scene["frames"][t]
        panels = [f, overlay(f, case["init"]["joints"][t], cams[t], (0, 200, 255)),
                  overlay(f, refined["joints"][t], cams[t], (0, 255, 0)),
                  overlay(f, nobg["joints"][t], cams[t], (255, 80, 255))]
        rows.append(np.concatenate(panels, axis=1))
    img = np.concatenate(rows, axis=0)
    head = np.full((22, img.shape[1], 3), 255, np.uint8)
    for i, txt in enumerate(["input", "initialisation", "refined (background)", "refined (no background)"]):
        cv2.putText(head, txt, (i * W + 6, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    img = np.concatenate([head, img], axis=0)
    img = cv2.resize(img, (img.shape[1] * 3 // 4, img.shape[0] * 3 // 4), interpolation=cv2.INTER_AREA)
    cv2.imwrite(str(path), img, [cv2.IMWRITE_PNG_COMPRESSION, 9])
    e = (marker_error(case["init"], scene), marker_error(refined, scene), marker_error(nobg, scene))
    print(f"  fig3 frames {frames}: marker error init {e[0]:.1f} mm, refined {e[1]:.1f} mm, "
          f"no background {e[2]:.1f} mm")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--accuracy", action="store_true")
    ap.add_argument("--figures", action="store_true")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--more-seeds", type=int, nargs="*", default=[],
                    help="extra scene seeds for the accuracy table (averaged with --seed)")
    a = ap.parse_args(argv)
    t0 = time.perf_counter()
    walk = make_case("walking", a.seed, n_frames=100)
    golf = make_case("golf", a.seed)
    print(f"scenes and builders: {time.perf_counter() - t0:.1f} s")
    speed(walk, golf)
    if a.accuracy:
        rows = accuracy([("walking (follow cam)", walk), ("golf (static cam)", golf)])
        for sd in a.more_seeds:
            rows += accuracy([(f"walking s{sd}", make_case("walking", sd, n_frames=100)),
                              (f"golf s{sd}", make_case("golf", sd))])
        if a.more_seeds:
            print("== mean over seeds ==")
            for act in ("walking", "golf"):
                sel = [r for r in rows if r[0].startswith(act)]
                line = f"  {act:8s} init {np.mean([r[1] for r in sel]):6.1f} mm"
                for k in sel[0][2]:
                    line += (f" | {k}: {np.mean([r[2][k][0] for r in sel]):6.1f} mm, none "
                             f"{np.mean([r[2][k][1] for r in sel]):6.1f} mm")
                print(line)
    if a.figures:
        for name, case in (("walking", walk), ("golf", golf)):
            p = ROOT / "docs" / "figures" / f"refine_fig3_{name}.png"
            fig3(case, run_refiner, p)
            print(f"wrote {p.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
