"""Does the image evidence tell a walk from its mirror? Truth vs the half-cycle-shifted walk, stress scenes.

    python benchmarks/edge_mirror.py                       # every rendered stress scene found
    python benchmarks/edge_mirror.py --scenes DIR --only w32 w33 --weights 0 1 2 4 8

For every walking scene of the stress world (``benchmarks/stress.py``: both legs in the same clothes,
``lr_clothing="same"``; body proportions and shading unlike the refiner's body), rendered once into
``--scenes`` (default the stress cache, ``cache/stress/scenes``; this script only reads it), the
*true* walk in the refiner's representation is the interpolated initialisation of the scene's true
key postures (the oracle track without noise: true key frames, root positions and headings; α the
training mean), and its *mirror* is the same walk half a cycle shifted (phase + 0.5: the other leg in
front, the same path, heading and α). Both are scored with :func:`keypose_flow.refine.evidence.
image_evidence` against the scene's frames, with the homography-mosaic background, the true cameras
and one normaliser N for both, and one appearance for both (as the refine stage has one) learned
either from the true walk (``app truth``) or from the mirror (``app mirror``: what the stage has when
the linker kept the mirror chain — the hard case, since the part histograms then carry the mirror's
shading; the edge term does not depend on the appearance), or each from its own poses (``app own``,
as ``keypose_flow.refine.chains`` screens candidates). The per-frame likelihood ``-G_t/N`` and edge
cost ``c_t`` are stored, so every edge weight w is scored at once: ``e_t = -G_t/N + w c_t``.

Printed per scene: the fraction of frames where the truth scores lower than the mirror, of 30-frame
windows (sums over the window), and whether the whole sequence does — without the edge term (w = 0)
and with it (each ``--weights``). Then, per split, the distribution: ``train`` scenes choose the weight
(the w with the most windows right, then the most frames right, ties to the smaller w), ``test`` scenes report it.

With ``--refined`` both candidates are also refined first by today's refiner (``refiner/nelder_mead``
defaults, colour and silhouette only, the appearance learned from the mirror — the case where the
linker kept the mirror chain and chains refines both) and the refined walks are scored (``refined``).

Per-scene results are cached in ``--cache`` (default ``cache/edge_mirror``) keyed by the scene folder
and the edge settings; ``--rerun`` ignores them. Run it under ``nice -n 10`` on a shared machine.
"""
from __future__ import annotations

import argparse
import dataclasses
import hashlib
import json
import os
import subprocess
import sys
import time
from dataclasses import asdict
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
WINDOW = 30


def prepare(folder: Path):
    """Frames, cameras, background, appearance and the true / mirrored joints of one stress scene."""
    from keypose_flow.body import standard_body
    from keypose_flow.engine.stage import Context
    from keypose_flow.motion_model import load_shipped
    from keypose_flow.camera import Camera
    from keypose_flow.refine.oracle import registration_from_groundtruth, track_from_groundtruth
    from keypose_flow.refine.poses import body_joints, poses_artefact, reference_root_xy
    from keypose_flow.scenes.bundle import read_groundtruth, read_video
    from keypose_flow_plugins.appearance.part_histograms import PartHistograms
    from keypose_flow_plugins.background.homography_mosaic import HomographyMosaicBackground
    from keypose_flow_plugins.initializer.interpolate import InterpolateInitializer

    spec = json.loads((folder / "spec.json").read_text())
    gt = read_groundtruth(folder / "truth.h5")
    video = next((folder / "bundle").glob("video.*"))
    frames = np.asarray(read_video(video)[0])
    T, H, W = frames.shape[:3]
    model = load_shipped("walking")
    static = spec["camera"] == "static"
    reg = registration_from_groundtruth(gt, static=static)
    track = track_from_groundtruth(gt, model.key_names, model.train_coeffs, rng=0, position_noise=0.0,
                                   heading_noise=0.0, alpha_noise=0.0, eigenvalues=model.eigenvalues,
                                   every=1, periodic=True)
    K = np.asarray(gt["K"], float)
    K = K[0] if K.ndim == 3 else K
    scene = {"frames": frames, "fps": 25.0, "width": W, "height": H, "K": K, "ref_frame": 0,
             "H_ground_ref": np.asarray(gt["H_ground"][0], float), "static_camera": static,
             "name": spec["name"], "groundtruth": None}
    mm = model.to_artefact()
    init = InterpolateInitializer().run({"track": track, "motion_model": mm, "registration": reg},
                                        InterpolateInitializer.Params(), Context("init"))["poses"]
    bg = HomographyMosaicBackground().run({"scene": scene, "registration": reg, "poses": init},
                                          HomographyMosaicBackground.Params(), Context("bg"))["background"]
    app = PartHistograms().run({"scene": scene, "registration": reg, "poses": init, "track": track},
                               PartHistograms.Params(), Context("app"))["appearance"]
    # the true cameras (the oracle registration's homographies lose their sign on some moving cameras)
    Ks, Rs, ts = (np.asarray(gt[k], float) for k in ("K", "R", "t"))
    cams = [Camera(Ks[i] if Ks.ndim == 3 else Ks, Rs[i], ts[i], W, H) for i in range(T)]
    head = np.unwrap(init["heading"])
    rxy = reference_root_xy(model, init["phase"], init["alpha"], init["root_pos"], head)
    truth = body_joints(model, init["phase"], init["alpha"], rxy, head)
    mirror = body_joints(model, np.mod(init["phase"] + 0.5, 1.0), init["alpha"], rxy, head)
    backgrounds = np.asarray(bg["frames"]) if bool(bg.get("enabled", True)) else None
    # the appearance a refine stage would have learned had the linker kept the mirror chain
    m_init = dict(init)
    m_init.update(poses_artefact(model, np.mod(init["phase"] + 0.5, 1.0), init["alpha"], rxy, head, init["valid"]))
    app_m = PartHistograms().run({"scene": scene, "registration": reg, "poses": m_init, "track": track},
                                 PartHistograms.Params(), Context("app"))["appearance"]
    return dict(spec=spec, frames=frames, cams=cams, body=standard_body(), hist=app["hist"], hist_m=app_m["hist"],
                space=str(app["space"]), bh=app["background_hist"], bh_m=app_m["background_hist"],
                backgrounds=backgrounds, valid=np.asarray(init["valid"], bool), truth=truth, mirror=mirror,
                model=model, init=init, rxy=rxy, head=head, track=track)


def refine_candidate(data: dict, shift: float, hist, bh):
    """Joints (T, B, 3) of the walk ``shift`` cycles from the truth refined by today's refiner
    (``refiner/nelder_mead`` defaults: colour and silhouette only), with appearance ``hist``."""
    from keypose_flow.refine.initialize import InitialMotion
    from keypose_flow.refine.nelder_mead import NelderMeadOptions
    from keypose_flow.refine.poses import body_joints
    from keypose_flow.refine.windows import RefineSettings, TrackData, end_windows, refine_track, track_windows
    model, init, T = data["model"], data["init"], len(data["frames"])
    phase = np.mod(init["phase"] + shift, 1.0)
    im = InitialMotion(phase=phase, alpha=init["alpha"], root_xy=data["rxy"], heading=data["head"],
                       valid=data["valid"], window=np.full(T, -1))
    td = TrackData(model=model, body=data["body"], cameras=data["cams"], frames=data["frames"], hist=hist,
                   space=data["space"], backgrounds=data["backgrounds"], background_hist=bh, fps=25.0)
    det = np.sort(np.asarray(data["track"]["frame"]))
    wins = track_windows(det, np.zeros(len(det)), True)
    res = refine_track(td, im, wins, RefineSettings(), NelderMeadOptions(), ends=end_windows(det, data["valid"]))
    return body_joints(model, res.phase, res.alpha, res.root_xy, res.heading)


def score(data: dict, settings, refined: bool = False) -> dict:
    """Per-frame likelihood and edge cost of the truth and the mirror (one normaliser)."""
    from keypose_flow.refine.evidence import image_evidence
    args = (data["frames"], data["cams"], data["body"], data["hist"], data["space"], data["bh"],
            data["backgrounds"])
    a = image_evidence(data["truth"], *args, valid=data["valid"], settings=settings)
    b = image_evidence(data["mirror"], *args, valid=data["valid"], settings=settings, body_pixels=a.body_pixels)
    # the same with the appearance learned from the mirror (colour terms only; the edge cost does not
    # depend on the appearance)
    colour = dataclasses.replace(settings, edge_weight=0.0)
    args_m = (data["frames"], data["cams"], data["body"], data["hist_m"], data["space"], data["bh_m"],
              data["backgrounds"])
    am = image_evidence(data["truth"], *args_m, valid=data["valid"], settings=colour)
    bm = image_evidence(data["mirror"], *args_m, valid=data["valid"], settings=colour, body_pixels=am.body_pixels)
    out = dict(lik_t=a.likelihood, lik_m=b.likelihood, edge_t=a.edge_cost, edge_m=b.edge_cost,
               likM_t=am.likelihood, likM_m=bm.likelihood)
    if refined:
        # both candidates refined (colour only, the appearance learned from the mirror), then scored
        rt = refine_candidate(data, 0.0, data["hist_m"], data["bh_m"])
        rm = refine_candidate(data, 0.5, data["hist_m"], data["bh_m"])
        c = image_evidence(rt, *args_m, valid=data["valid"], settings=settings)
        d = image_evidence(rm, *args_m, valid=data["valid"], settings=settings, body_pixels=c.body_pixels)
        out.update(likR_t=c.likelihood, likR_m=d.likelihood, edgeR_t=c.edge_cost, edgeR_m=d.edge_cost)
    ok = np.ones(len(a.per_frame), bool)
    for v in out.values():
        ok &= np.isfinite(v)
    return {k: v[ok] for k, v in out.items()}


KEYS = ("lik_t", "lik_m", "edge_t", "edge_m", "likM_t", "likM_m")
KEYS_R = ("likR_t", "likR_m", "edgeR_t", "edgeR_m")


def edge_only(r: dict, refined: bool = False) -> tuple[float, float, bool]:
    """:func:`fractions` of the edge cost alone (no colour, no silhouette likelihood)."""
    et, em = (r["edgeR_t"], r["edgeR_m"]) if refined else (r["edge_t"], r["edge_m"])
    return _fractions(et, em)


def _fractions(et: np.ndarray, em: np.ndarray) -> tuple[float, float, bool]:
    n = len(et)
    frames = float(np.mean(et < em)) if n else float("nan")
    k = max(n // WINDOW, 1)
    st = [et[i * WINDOW:(i + 1) * WINDOW].sum() for i in range(k)]
    sm = [em[i * WINDOW:(i + 1) * WINDOW].sum() for i in range(k)]
    return frames, float(np.mean(np.array(st) < np.array(sm))), bool(et.sum() < em.sum())


def fractions(r: dict, w: float, app: str = "truth") -> tuple[float, float, bool]:
    """Fraction of frames and of 30-frame windows where the truth scores lower, and the whole scene
    (``app``: the appearance learned from the ``truth`` or from the ``mirror``)."""
    if app == "refined":
        et = r["likR_t"] + w * r["edgeR_t"]
        em = r["likR_m"] + w * r["edgeR_m"]
    elif app == "own":
        et = r["lik_t"] + w * r["edge_t"]
        em = r["likM_m"] + w * r["edge_m"]
    else:
        lt, lm = (r["lik_t"], r["lik_m"]) if app == "truth" else (r["likM_t"], r["likM_m"])
        et = lt + w * r["edge_t"]
        em = lm + w * r["edge_m"]
    return _fractions(et, em)


def main(argv=None) -> int:
    from keypose_flow.refine.evidence import EvidenceSettings
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenes", default=str(ROOT / "cache" / "stress" / "scenes"),
                    help="folder of rendered stress scenes (benchmarks/stress.py --render-only)")
    ap.add_argument("--cache", default=str(ROOT / "cache" / "edge_mirror"))
    ap.add_argument("--only", nargs="*", help="scene name prefixes")
    ap.add_argument("--weights", nargs="*", type=float, default=[0.5, 1, 2, 4, 8, 16])
    ap.add_argument("--rerun", action="store_true")
    ap.add_argument("--cached-only", action="store_true", help="report the scenes already scored, score no other")
    ap.add_argument("--refined", action="store_true", help="also refine both candidates (today's refiner, "
                    "appearance from the mirror) and score the refined walks")
    for f in ("edge_truncation", "canny_low", "canny_high", "seam_radius", "foreground_threshold"):
        ap.add_argument("--" + f.replace("_", "-"), type=float, default=getattr(EvidenceSettings, f))
    ap.add_argument("--edge-bins", type=int, default=EvidenceSettings.edge_bins)
    ap.add_argument("--no-edge-background", action="store_true")
    a = ap.parse_args(argv)
    settings = EvidenceSettings(edge_weight=1.0, edge_truncation=a.edge_truncation, canny_low=a.canny_low,
                                canny_high=a.canny_high, seam_radius=a.seam_radius, edge_bins=a.edge_bins,
                                edge_background=not a.no_edge_background)
    key = hashlib.sha1((json.dumps(asdict(settings), sort_keys=True) + str(a.refined)).encode()).hexdigest()[:8]
    cache = Path(a.cache)
    cache.mkdir(parents=True, exist_ok=True)
    folders = sorted(p for p in Path(a.scenes).iterdir() if (p / "done").is_file() and p.name.startswith("w"))
    if a.only:
        folders = [p for p in folders if any(p.name.startswith(o) for o in a.only)]
    # train scenes first (they choose the weight), then test
    folders.sort(key=lambda p: (json.loads((p / "spec.json").read_text()).get("split") != "train", p.name))
    print("uptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    print(f"{len(folders)} scenes from {a.scenes}; edge settings {asdict(settings)} (key {key})")
    rows = []
    weights = [0.0] + [w for w in a.weights if w > 0]
    for folder in folders:
        out = cache / f"{folder.name}-{key}.npz"
        t0 = time.perf_counter()
        if a.cached_only and not out.is_file():
            continue
        if out.is_file() and not a.rerun:
            z = np.load(out, allow_pickle=False)
            r = {k: z[k] for k in KEYS + (KEYS_R if a.refined else ())}
            split = str(z["split"])
        else:
            data = prepare(folder)
            r = score(data, settings, a.refined)
            split = data["spec"]["split"]
            np.savez(out, split=split, **r)
        rows.append((folder.name, split, r))
        for app in ("truth", "mirror", "own") + (("refined",) if a.refined else ()):
            cells = " ".join("w=%g %3.0f%%/%3.0f%%/%s" % ((w,) + tuple(
                (100 * v if i < 2 else ("Y" if v else "n")) for i, v in enumerate(fractions(r, w, app))))
                for w in weights)
            print(f"{folder.name[:34]:34s} {split:5s} {len(r['lik_t']):3d} fr app {app:6s} {cells}"
                  + (f"  ({time.perf_counter() - t0:.1f} s)" if app == "truth" else ""), flush=True)
    print("\n(frames / windows of %d frames / whole scene where the truth scores lower than the mirror)" % WINDOW)
    for app in ("truth", "mirror", "own") + (("refined",) if a.refined else ()):
        print({"truth": "#### appearance learned from the truth", "mirror": "#### appearance learned from the mirror",
               "own": "#### each candidate with the appearance learned from its own poses",
               "refined": "#### both refined (today's refiner, appearance from the mirror), then scored"}[app])
        best = None
        for split in ("train", "test"):
            sel = [r for _, s_, r in rows if s_ == split]
            if not sel:
                continue
            print(f"== {split}: {len(sel)} scenes ==")
            for w in weights:
                f = np.array([fractions(r, w, app) for r in sel], dtype=float)
                print(f"  w = {w:5g}: frames median {100 * np.median(f[:, 0]):5.1f} % (worst {100 * f[:, 0].min():5.1f} %), "
                      f"windows {100 * f[:, 1].mean():5.1f} % of all (worst scene {100 * f[:, 1].min():5.1f} %), "
                      f"scenes {int(f[:, 2].sum())}/{len(sel)}")
            if split == "train":
                score_w = [(np.mean([fractions(r, w, app)[1] for r in sel]),
                            np.mean([fractions(r, w, app)[0] for r in sel]), -w) for w in weights]
                best = -max(score_w)[2]
                print(f"  chosen on train (most windows right, then most frames; ties: the smaller w): w = {best:g}")
        sel = [r for _, s_, r in rows if s_ == "test"]
        if best is not None and sel:
            f0 = np.array([fractions(r, 0.0, app) for r in sel], dtype=float)
            fb = np.array([fractions(r, best, app) for r in sel], dtype=float)
            print(f"== test with the train-chosen w = {best:g} vs without the edge term ==")
            print(f"  windows right: {100 * fb[:, 1].mean():.1f} % vs {100 * f0[:, 1].mean():.1f} %; "
                  f"scenes right: {int(fb[:, 2].sum())}/{len(sel)} vs {int(f0[:, 2].sum())}/{len(sel)}; "
                  f"frames median {100 * np.median(fb[:, 0]):.1f} % vs {100 * np.median(f0[:, 0]):.1f} %")
    print("#### the edge cost alone (no colour, no silhouette likelihood): "
          "frames median / windows / scenes where the truth's is lower")
    for split in ("train", "test"):
        sel = [r for _, s_, r in rows if s_ == split]
        for refined in (False, True) if a.refined else (False,):
            if not sel:
                continue
            f = np.array([edge_only(r, refined) for r in sel], dtype=float)
            print(f"  {split:5s} {'refined' if refined else 'initial'}: frames median {100 * np.median(f[:, 0]):5.1f} % "
                  f"(worst {100 * f[:, 0].min():5.1f} %), windows {100 * f[:, 1].mean():5.1f} % "
                  f"(worst scene {100 * f[:, 1].min():5.1f} %), scenes {int(f[:, 2].sum())}/{len(sel)}")
    print("uptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    return 0


if __name__ == "__main__":
    sys.exit(main())
