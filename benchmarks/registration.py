"""Registration of the stress world's moving cameras: ground error at the person and time, on the scene's
resized frames (the behaviour of main up to today) and on the working frames (the original video's).

For every moving-camera scene (follow, orbit, hand-held; ``--cameras static`` for the others) of
``benchmarks/stress.py``'s design, the walking pipeline runs up to ``on_track`` (engine-cached: scene,
persons, detector, the on-track filter; or a stored stress run's artefacts with ``--stored CODE``), then ``registration/homography_chain``'s computation runs on the same scene and hypotheses
in each mode, in this process, one after the other, and is scored against the truth:

- ``err_m``: mean over frames of the ground distance between the true root's ground point and where
  the estimated homography puts its image (the stress harness's ``reg. err``),
- ``max_m``: the worst frame; ``bridged``: frames refused and interpolated,
- ``s``: CPU time of the registration alone (this process, all threads: features, tracking, fits; the
  frames' reading included in the ``original`` mode), ``KEYPOSE_FLOW_FRAME_JOBS=1``. CPU time rather
  than wall time: on a shared machine the wall time measures the load.

Usage (a private cache whose ``stress/scenes`` links the rendered scenes; see docs/notes)::

    nice -n 10 python benchmarks/registration.py --cache /work/register-cache [--only w08 w10] \\
        [--modes scene original] [--json OUT.json]
"""
from __future__ import annotations

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("KEYPOSE_FLOW_FRAME_JOBS", "1")

import argparse  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))

MODES = ("scene", "original")


def person_error(H_est: np.ndarray, truth: dict, scale: float) -> tuple[float, float]:
    """(mean, max) over frames of the ground error (m) at the true root, as the stress harness scores it."""
    from keypose_flow.camera import apply_homography
    from keypose_flow.registration.resolution import pixel_map

    X = np.asarray(truth["root_pos"], float)[:, None, :2]
    uv = apply_homography(pixel_map(scale) @ np.asarray(truth["H_ground"], float), X)
    back = apply_homography(np.linalg.inv(np.asarray(H_est, float)), uv)
    e = np.linalg.norm(back - X, axis=-1)[:, 0]
    return float(np.nanmean(e)), float(np.nanmax(e))


def stage_inputs(spec, cache: Path, mocap: str, pipeline: Path, work: Path, stored: str = ""
                 ) -> tuple[dict, dict | None, dict]:
    """(scene, on-track hypotheses, truth) of a stress scene, from a pipeline run up to ``on_track``, or
    read from a stored stress run (``manifest-<stored>.json`` in the scene folder) when there is one."""
    import stress
    from keypose_flow.scenes.bundle import read_groundtruth

    folder = stress.render_scene(spec, cache / "stress" / "scenes", mocap)   # found, never rendered again
    man = folder / f"manifest-{stored}.json"
    ok = False
    if stored and man.is_file():
        st = json.loads(man.read_text()).get("stages", {})
        ok = all(Path(p).is_file() for k in ("scene", "on_track") for p in st.get(k, {}).get("artefacts", {}).values()) \
            and "scene" in st and "on_track" in st
    if not ok:
        man = work / f"{spec.name}-on_track.json"
        rc, text, _ = stress.run_pipeline(pipeline, folder / "bundle", cache, man, until="on_track")
        if rc != 0:
            raise RuntimeError(f"{spec.name}: the pipeline failed up to on_track: {text[-500:]}")
    m = json.loads(man.read_text())
    scene = stress._stage_artefact(m, "scene")
    hyp = stress._stage_artefact(m, "on_track")
    return scene, hyp, read_groundtruth(folder / "truth.h5")


def run_mode(scene: dict, hyp: dict | None, mode: str, params, max_side_px: float, track: bool = True) -> tuple:
    """One registration as the stage does it; (result, working frames, seconds). The ``scene`` mode is
    main's stage before this benchmark (the hypotheses' boxes only, the scene's frames)."""
    from keypose_flow.registration.resolution import register_scene, scene_person_boxes

    boxes = scene_person_boxes(scene, hyp, 1, track=track and mode != "scene")
    t0 = time.process_time()
    res, wf = register_scene(scene, boxes, params, max_side_px=max_side_px,
                             resolution="scene" if mode == "scene" else "original")
    return res, wf, time.process_time() - t0


def main(argv=None) -> int:
    import stress
    from keypose_flow.registration import ChainParams

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cache", default=str(ROOT / "cache"), help="cache root (engine cache and stress/scenes)")
    ap.add_argument("--mocap", default=str(stress.DEFAULT_MOCAP))
    ap.add_argument("--only", nargs="*", default=None, help="scene names or prefixes (default: every moving camera)")
    ap.add_argument("--split", choices=("train", "test", "all"), default="all")
    ap.add_argument("--cameras", nargs="+", default=["follow", "orbit", "handheld"],
                    choices=("static", "follow", "orbit", "handheld"), help="cameras of the design measured "
                    "(walking.yaml registers static cameras with the chain too)")
    ap.add_argument("--modes", nargs="+", default=list(MODES), choices=MODES)
    ap.add_argument("--max-side", type=float, default=480.0, help="working frames' longest side (original mode; "
                    "the stage's max_side_px)")
    ap.add_argument("--no-track", action="store_true", help="original mode: mask the hypotheses' boxes only "
                    "(not also the person track's)")
    ap.add_argument("--set", nargs="*", default=[], metavar="PARAM=VALUE", help="ChainParams overrides")
    ap.add_argument("--stored", default="", help="code fingerprint of a stored stress run whose scene and "
                    "on_track artefacts to use where the scene folder has one (else the pipeline runs to on_track)")
    ap.add_argument("--json", default="")
    args = ap.parse_args(argv)

    specs = stress.walking_design(stress.read_splits(Path(args.mocap)), 48)
    specs = [s for s in specs if s.camera in args.cameras]
    if args.split != "all":
        specs = [s for s in specs if s.split == args.split]
    if args.only:
        specs = [s for s in specs if any(s.name.startswith(o) for o in args.only)]
    params = ChainParams()
    for kv in args.set:
        k, v = kv.split("=", 1)
        cur = getattr(params, k)
        setattr(params, k, type(cur)(v) if not isinstance(cur, bool) else v.lower() in ("1", "true", "yes"))
    cache = Path(args.cache).resolve()
    work = cache / "registration-bench"
    work.mkdir(parents=True, exist_ok=True)
    load0 = os.getloadavg()[0]
    rows = []
    print(f"{'scene':<34} {'split':<5} {'px':>4} {'scale':>5} " + " ".join(
        f"{m + ' size':>13} {'err_m':>6} {'max_m':>6} {'brdg':>4} {'s':>5}" for m in args.modes), flush=True)
    for spec in specs:
        try:
            scene, hyp, truth = stage_inputs(spec, cache, args.mocap, stress.PIPELINES["walking"], work,
                                             args.stored)
        except RuntimeError as e:
            print(e, file=sys.stderr)
            continue
        s = float(scene.get("scale", 1.0))
        row = {"name": spec.name, "split": spec.split, "camera": spec.camera, "person_px": spec.person_px,
               "scale": s}
        cells = []
        for mode in args.modes:
            res, wf, sec = run_mode(scene, hyp, mode, params, args.max_side, not args.no_track)
            err, worst = person_error(res.H_ground, truth, s)
            row[mode] = {"err_m": err, "max_m": worst, "bridged": int((~res.valid).sum()), "s": sec,
                         "size": list(wf.size), "source": wf.source}
            cells.append(f"{wf.size[0]:>6}x{wf.size[1]:<6} {err:6.3f} {worst:6.3f} {int((~res.valid).sum()):4d} "
                         f"{sec:5.1f}")
        rows.append(row)
        print(f"{spec.name:<34} {spec.split:<5} {spec.person_px:4.0f} {s:5.2f} " + " ".join(cells), flush=True)
    load1 = os.getloadavg()[0]
    for split in ("test", "train"):
        sel = [r for r in rows if r["split"] == split]
        if not sel:
            continue
        for mode in args.modes:
            e = np.array([r[mode]["err_m"] for r in sel])
            t = sum(r[mode]["s"] for r in sel)
            print(f"{split} ({len(sel)}), {mode}: err median {np.median(e):.3f} m, p90 {np.percentile(e, 90):.3f}, "
                  f"worst {e.max():.3f}; <= 0.05 m: {int((e <= 0.05).sum())}/{len(e)}; time {t:.1f} s")
    print(f"load {load0:.1f} -> {load1:.1f}")
    if args.json:
        Path(args.json).write_text(json.dumps({"rows": rows, "load": [load0, load1], "params": vars(params),
                                               "max_side": args.max_side}, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
