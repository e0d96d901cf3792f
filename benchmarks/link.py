"""Registration and linking: accuracy and speed on 300-frame sequences, with baselines in the same run.

    python benchmarks/link.py              # registration (planar sequences; a synthetic scene) + linking
    python benchmarks/link.py --compare    # also the interest-point comparison (ORB, SIFT, Shi-Tomasi, AKAZE)
    python benchmarks/link.py --quick      # shorter sequences

Figures go to docs/figures/link_*.png. Registration baseline: a plain frame-to-frame descriptor chain
(every frame a keyframe); linking baseline: linker/greedy.
"""
from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import numpy as np

from keypose_flow.linking import (ViterbiParams, ground_positions, link_greedy, link_viterbi,
                                  world_headings)
from keypose_flow.linking.synthetic import score_track, synthetic_detections
from keypose_flow.registration import ChainParams, ground_to_image_error, register_sequence
from keypose_flow.registration.synthetic import planar_sequence

FIG = Path(__file__).resolve().parents[1] / "docs" / "figures"


def walker_error(H_est, H_true, walker_xy):
    """Mean pixel error (T,) of the ground -> image mapping at the walker and 8 points 0.5 m around."""
    ring = 0.5 * np.stack([np.cos(np.arange(8) * np.pi / 4), np.sin(np.arange(8) * np.pi / 4)], 1)
    pts = walker_xy[:, None, :] + np.concatenate([np.zeros((1, 2)), ring])[None]
    return ground_to_image_error(H_est, H_true, pts).mean(1)


def run_registration(frames, K, H_true, walker_xy, boxes, ref, params):
    t0 = time.perf_counter()
    res = register_sequence(frames, K, H_true[ref], ref, boxes=boxes, params=params)
    dt = time.perf_counter() - t0
    e = walker_error(res.H_ground, H_true, walker_xy)
    return res, e, dt


def synthetic_scene(n_frames, path, camera):
    """A keypose_flow.scenes walking scene (None when the scenes module is unavailable)."""
    try:
        from keypose_flow.scenes.synth import SynthConfig, synthesize
    except ImportError:
        return None
    sc = synthesize(SynthConfig(activity="walking", driver="model", n_frames=n_frames, width=320, height=240,
                                path=path, camera=camera, seed=1)).artefact()
    return sc


def registration_section(n, compare):
    curves = {}
    rows = []
    for kind in ("straight", "circle"):
        seq = planar_sequence(n, kind, rng=0)
        for label, cp in (("orb guided (default)", ChainParams()),
                          ("baseline: frame-to-frame descriptors", ChainParams(matching="descriptor", n_keyframes=1,
                                                                               keyframe_overlap=1.01))):
            res, e, dt = run_registration(seq.frames, seq.K, seq.H_ground, seq.walker_xy, seq.boxes, 0, cp)
            rows.append((f"planar {kind} 640x480", label, e[-1], e.mean(), e.max(), 1000 * dt / n,
                         len(res.keyframes), int((~res.valid).sum())))
            curves[f"planar {kind}, {label}"] = e
        if compare and kind == "straight":
            nc = min(n, 150)
            seq = planar_sequence(nc, kind, rng=0)
            dets = ["orb", "sift", "gftt", "akaze"]
            for det in dets:
                for matching in ("guided", "descriptor"):
                    try:
                        cp = ChainParams(detector=det, matching=matching)
                        res, e, dt = run_registration(seq.frames, seq.K, seq.H_ground, seq.walker_xy, seq.boxes,
                                                      0, cp)
                    except ValueError as exc:
                        rows.append((f"planar {kind} 640x480 ({nc} fr)", f"{det}: unavailable in this OpenCV",
                                     np.nan, np.nan, np.nan, np.nan, 0, 0))
                        break
                    rows.append((f"planar {kind} 640x480 ({nc} fr)", f"{det} {matching}", e[-1], e.mean(), e.max(),
                                 1000 * dt / nc, len(res.keyframes), int((~res.valid).sum())))
    for path, camera in (("circle", "follow"), ("straight", "pan"), ("s_curve", "handheld")):
        sc = synthetic_scene(n, path, camera)
        if sc is None:
            break
        gt = sc["groundtruth"]
        boxes = [b[None] for b in gt["person_box"]]
        res, e, dt = run_registration(sc["frames"], sc["K"], gt["H_ground"], gt["root_pos"][:, :2], boxes,
                                      int(sc["ref_frame"]), ChainParams())
        rows.append((f"scene {path}/{camera} 320x240", "orb guided (default)", e[-1], e.mean(), e.max(),
                     1000 * dt / n, len(res.keyframes), int((~res.valid).sum())))
        curves[f"scene {path}/{camera}, orb guided"] = e
    print(f"\nRegistration ({n} frames): error of the ground->image mapping at the walker, pixels")
    print(f"{'sequence':32s} {'method':40s} {'end':>6s} {'mean':>6s} {'max':>6s} {'ms/frame':>9s} {'keyfr':>6s} {'bridged':>7s}")
    for r in rows:
        print(f"{r[0]:32s} {r[1]:40s} {r[2]:6.2f} {r[3]:6.2f} {r[4]:6.2f} {r[5]:9.1f} {r[6]:6d} {r[7]:7d}")
    return curves


def plot_registration(curves, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 3.6), dpi=100)
    for label, e in curves.items():
        ax.plot(e, label=label, lw=1.2, ls="--" if "baseline" in label else "-")
    ax.axhline(2.0, color="k", lw=0.6, ls=":")
    ax.set_yscale("symlog", linthresh=1.0)
    ax.set_ylim(0, None)
    ax.set_xlabel("frame")
    ax.set_ylabel("error at the walker (px)")
    ax.set_title("Ground-plane registration along 300 frames (reference frame 0)")
    ax.legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def _prep(ds):
    h = ds.hypotheses
    xy = ground_positions(h["frame"], np.stack([h["u"], h["v"]], 1), ds.H_ground)
    return h, xy, world_headings(h["frame"], xy, h["view_angle"], ds.H_ground, ds.K)


def linking_section(n, seeds):
    print(f"\nLinking ({n} frames; 30 % false positives, one in three key postures missed; seeds {seeds.start}-{seeds.stop - 1})")
    print(f"{'linker':10s} {'path':9s} {'precision':>9s} {'recall(det)':>11s} {'heading<45':>10s} {'ms/run':>7s}")
    for kind in ("straight", "circle"):
        for name, fn in (("viterbi", link_viterbi), ("greedy", link_greedy)):
            S, T = [], []
            for seed in seeds:
                ds = synthetic_detections(kind, n_frames=n, rng=seed)
                h, xy, hd = _prep(ds)
                t0 = time.perf_counter()
                tr = fn(h, xy, hd, ds.fps)
                T.append(time.perf_counter() - t0)
                S.append(score_track(tr, ds.key_frames, ds.key_heading, ds.detected))
            m = lambda k: np.mean([s[k] for s in S])
            print(f"{name:10s} {kind:9s} {m('precision'):9.3f} {m('recall_detected'):11.3f} {m('heading_ok'):10.3f} "
                  f"{1000 * np.mean(T):7.1f}")
    # a dense detector output: 20 hypotheses in every frame
    rng = np.random.default_rng(0)
    ds = synthetic_detections("circle", n_frames=n, rng=1)
    h, xy, hd = _prep(ds)
    extra = n * 20
    f = np.sort(rng.integers(0, n, extra))
    xy2 = np.concatenate([xy, ds.walker_xy[f] + rng.normal(0, 1.5, (extra, 2))])
    hd2 = np.concatenate([hd, rng.uniform(-np.pi, np.pi, extra)])
    h2 = {"frame": np.concatenate([h["frame"], f]), "score": np.concatenate([h["score"], rng.uniform(0.3, 0.9, extra)]),
          "key": np.zeros(len(xy2), int), "alpha": np.zeros((len(xy2), 5))}
    t0 = time.perf_counter()
    tr = link_viterbi(h2, xy2, hd2, ds.fps, ViterbiParams(max_per_frame=0))
    dt = time.perf_counter() - t0
    s = score_track(tr, ds.key_frames, ds.key_heading, ds.detected)
    print(f"dense: {len(xy2)} hypotheses (~20 per frame), viterbi {1000 * dt:.0f} ms, precision {s['precision']:.2f}, "
          f"recall(det) {s['recall_detected']:.2f}")
    return ds


def plot_fig8(ds, path):
    """Hypotheses, retained detections with headings, and the trajectory on the ground (paper's Fig. 8)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h, xy, hd = _prep(ds)
    tr = link_viterbi(h, xy, hd, ds.fps)
    tg = link_greedy(h, xy, hd, ds.fps)
    art = tr.to_artefact()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.6), dpi=100, sharex=True, sharey=True)
    for ax, t, title in ((axes[0], tr, "linker/viterbi"), (axes[1], tg, "linker/greedy (baseline)")):
        ax.plot(ds.walker_xy[:, 0], ds.walker_xy[:, 1], "k:", lw=0.8, label="true path")
        ax.quiver(xy[:, 0], xy[:, 1], np.cos(hd), np.sin(hd), color="0.6", scale=25, width=0.003,
                  label="hypotheses (heading)")
        fp = ds.truth < 0
        ax.plot(xy[fp, 0], xy[fp, 1], "x", color="tab:red", ms=5, label="false positives")
        ax.quiver(t.ground_xy[:, 0], t.ground_xy[:, 1], np.cos(t.heading), np.sin(t.heading), color="tab:blue",
                  scale=12, width=0.006, label="retained (heading)")
        if t is tr:
            ax.plot(art["traj_xy"][:, 0], art["traj_xy"][:, 1], "-", color="tab:blue", lw=1, alpha=0.6,
                    label="trajectory")
        else:
            ax.plot(t.ground_xy[:, 0], t.ground_xy[:, 1], "-", color="tab:blue", lw=1, alpha=0.6)
        s = score_track(t, ds.key_frames, ds.key_heading, ds.detected)
        ax.set_title(f"{title}: precision {s['precision']:.2f}, recall(det) {s['recall_detected']:.2f}", fontsize=9)
        ax.set_aspect("equal")
        ax.set_xlabel("X (m)")
    axes[0].set_ylabel("Y (m)")
    axes[0].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--compare", action="store_true", help="interest-point comparison")
    ap.add_argument("--quick", action="store_true", help="100-frame sequences")
    ap.add_argument("--no-registration", action="store_true")
    a = ap.parse_args()
    logging.basicConfig(level=logging.WARNING)
    n = 100 if a.quick else 300
    FIG.mkdir(parents=True, exist_ok=True)
    if not a.no_registration:
        curves = registration_section(n, a.compare)
        plot_registration(curves, FIG / "link_registration_error.png")
    linking_section(n, range(50, 70))
    plot_fig8(synthetic_detections("circle", n_frames=n, rng=4), FIG / "link_fig8.png")
    print(f"\nfigures: {FIG / 'link_registration_error.png'}, {FIG / 'link_fig8.png'}")


if __name__ == "__main__":
    main()
