"""Where a stress scene's track goes wrong: the person track, the detections and the truth, per frame.

For one scene of the stress world and one stored run (the ``manifest-<code>.json`` that
``benchmarks/stress.py`` writes into the scene folder) it draws

- a strip of frames with the true person box (green), the person track's box (blue, ``persons``), the
  linker's retained detections (red: template height as a bar from the ground anchor) and the rival
  chain's (orange);
- the box centre's image column over time: truth, person track, every hypothesis kept by
  ``filter/person_track``, the retained and the rival detections;
- the box / template heights over time against the template bank's range (64–113 px),

and prints each retained detection's ground error against the true root (what the harness's
``track m`` averages). Figures of docs/notes/2026-12-18c-lost.md::

    python benchmarks/lost_figure.py w26_05 10fa4c0f0ade out.png --frames 0,9,21,30,41,49,68,82

(``SCENE`` is a scene-name prefix; ``CODE`` a code fingerprint of a stored run, or a manifest path.)
Reads only stored artefacts; runs nothing.
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

DEFAULT_SCENES = Path("/work/stress-cache/stress/scenes")
BANK_PX = (64.0, 113.0)


def load_run(scene_dir: Path, manifest: Path) -> dict:
    """The artefacts of one stored run and the scene's truth (scene pixels)."""
    import h5py

    from keypose_flow.engine.h5store import read_artefact
    from keypose_flow.scenes.bundle import read_groundtruth

    m = json.loads(manifest.read_text())

    def art(stage):
        return read_artefact(next(iter(m["stages"][stage]["artefacts"].values())))
    scene_h5 = next(iter(m["stages"]["scene"]["artefacts"].values()))
    with h5py.File(scene_h5, "r") as f:
        s = float(f.attrs["scale"])
        frames = f["frames"][:]
    t = read_groundtruth(scene_dir / "truth.h5")
    return {"scale": s, "frames": frames, "truth": t, "persons": art("persons"), "hyp": art("on_track"),
            "link": art("link"), "true_box": np.asarray(t["person_box"], float) * s}


def draw(run: dict, out: Path, frames_show: list[int] | None = None, title: str = "", dpi: int = 60) -> list[float]:
    """Write the figure; returns the retained detections' ground errors (metres)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tb, per, hyp, link = run["true_box"], run["persons"], run["hyp"], run["link"]
    bx = np.asarray(per["boxes_scene"], float)
    fr, hid = np.asarray(link["frame"], int), np.asarray(link["hypothesis"], int)
    rf, rh = np.asarray(link.get("rival_frame", []), int), np.asarray(link.get("rival_hypothesis", []), int)
    if not frames_show:
        frames_show = sorted(set(fr.tolist() + rf.tolist()))
    fig = plt.figure(figsize=(2.2 * max(len(frames_show), 4), 6.5))
    n = len(frames_show)
    for k, f in enumerate(frames_show):
        ax = fig.add_subplot(2, n, k + 1)
        ax.imshow(run["frames"][f][..., ::-1])
        ax.set_title(f"f{f}", fontsize=8)
        ax.axis("off")
        for b, c in ((tb[f], "lime"), (bx[f], "deepskyblue")):
            if np.isfinite(b).all():
                ax.add_patch(plt.Rectangle(b[:2], b[2] - b[0], b[3] - b[1], fill=False, ec=c, lw=1))
        for H, col in ((hid, "red"), (rh, "orange")):
            for h in H:
                if hyp["frame"][h] == f:
                    u, v, hh = hyp["u"][h], hyp["v"][h], hyp["height_px"][h]
                    ax.plot([u, u], [v, v - hh], color=col, lw=2)
                    ax.plot(u, v, "o", color=col, ms=3)
    ax = fig.add_subplot(2, 2, 3)
    ax.plot((tb[:, 0] + tb[:, 2]) / 2, "g-", label="truth box centre u")
    ax.plot((bx[:, 0] + bx[:, 2]) / 2, "b-", label="person track u")
    ax.plot(hyp["frame"], hyp["u"], "k.", ms=2, alpha=0.4, label="hypotheses on the track")
    ax.plot(hyp["frame"][hid], hyp["u"][hid], "rs", label="retained")
    if len(rh):
        ax.plot(hyp["frame"][rh], hyp["u"][rh], "o", color="orange", label="rival")
    ax.set_xlabel("frame")
    ax.set_ylabel("u, scene px")
    ax.legend(fontsize=6)
    ax = fig.add_subplot(2, 2, 4)
    ax.plot(tb[:, 3] - tb[:, 1], "g-", label="truth box height")
    ax.plot(bx[:, 3] - bx[:, 1], "b-", label="person track box height")
    ax.plot(hyp["frame"], hyp["height_px"], "k.", ms=2, alpha=0.4, label="template heights")
    ax.plot(hyp["frame"][hid], hyp["height_px"][hid], "rs")
    if len(rh):
        ax.plot(hyp["frame"][rh], hyp["height_px"][rh], "o", color="orange")
    for y in BANK_PX:
        ax.axhline(y, ls=":", c="gray")
    ax.set_xlabel("frame")
    ax.set_ylabel("px")
    ax.legend(fontsize=6)
    root = np.asarray(run["truth"]["root_pos"], float)
    err = [float(np.linalg.norm(np.asarray(link["ground_xy"])[i] - root[f, :2])) for i, f in enumerate(fr)]
    fig.suptitle(f"{title} scale {run['scale']:.2f}: retained {fr.tolist()} ground error m "
                 f"{np.round(err, 2).tolist()}; rival {rf.tolist()}", fontsize=9)
    fig.savefig(out, dpi=dpi)
    plt.close(fig)
    return err


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("scene", help="scene-name prefix (w26_05)")
    ap.add_argument("code", help="code fingerprint of a stored run, or a manifest path")
    ap.add_argument("out", help="PNG to write")
    ap.add_argument("--scenes", default=str(DEFAULT_SCENES), help="rendered scenes folder")
    ap.add_argument("--frames", default="", help="comma-separated frames of the strip (default: the retained "
                                                 "and rival ones)")
    ap.add_argument("--dpi", type=int, default=60)
    a = ap.parse_args(argv)
    dirs = sorted(Path(a.scenes).glob(f"{a.scene}*"))
    if not dirs:
        print(f"lost_figure: no scene {a.scene}* under {a.scenes}")
        return 2
    d = dirs[0]
    man = Path(a.code) if a.code.endswith(".json") else d / f"manifest-{a.code}.json"
    if not man.is_file():
        print(f"lost_figure: no stored run {man}")
        return 2
    run = load_run(d, man)
    frames = [int(x) for x in a.frames.split(",")] if a.frames else None
    err = draw(run, Path(a.out), frames, d.name.rsplit("-", 1)[0], a.dpi)
    print(f"{d.name}: retained {np.asarray(run['link']['frame']).tolist()}, ground error m "
          f"{np.round(err, 2).tolist()} -> {a.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
