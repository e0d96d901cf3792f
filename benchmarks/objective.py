"""Benchmark of the refiner's objective kernels: one window's objective, today's path vs packed kernels.

    python benchmarks/objective.py                 # 32-frame walking window, stride 2, beside the baseline
    python benchmarks/objective.py --optimise      # also both optimisers on every window, traces compared
    python benchmarks/objective.py --kernels       # also the kernels alone and the pre-population path
    python benchmarks/objective.py --repeats 5 --population 64 --stride 1

Builds a synthetic walking scene (held-out CMU trial, follow camera, 320x240), the oracle track and
registration, the interpolated initialisation, the homography-mosaic background and the part
histograms through the public functions and plugins, then one window's ``Objective``
(``keypose_flow.refine.windows.build_objective``). Prints, in the same run:

* the kernels alone: rendering the window's label maps (``render_labels_many``: one buffer and one
  ``fillConvexPoly`` per part and frame) vs ``render_labels_packed`` (the same fills into one canvas)
  vs a layered ``cv2.fillPoly`` renderer (one call per depth rank for all frames, defined here: it is
  not faster and rasterises edges differently, so the package does not use it), and the likelihood
  gather (32 ``PixelLikelihood.gain`` calls vs one ``PixelLikelihood.gains``);
* whole evaluations per second: ``Objective.__call__`` (today) vs the same terms with the packed
  kernels, and a population of N parameter vectors evaluated in one call (decode per member, one
  motion-model/FK call for all N x n frames, one projection, one render, one gather);
* the objective values of both paths at the same points (equal up to float summation order), and
  how far the layered ``fillPoly`` rasterisation would move them.

Times: process CPU seconds (``time.process_time``) beside wall seconds, best of ``--repeats`` short
runs; the load average is printed (2 cores shared by several agents).

Baseline beside the current code (``--baseline REF``, default the session's starting commit): the same
measurements run twice in fresh worker processes, once on the package at ``REF`` (``git archive`` into a
temporary folder put first on ``PYTHONPATH``) and once on the working tree, one after the other; the
table prints both, the objective values of both at the same seeded points (max difference) and, with
``--optimise``, the Nelder-Mead traces of every window (equal or not).
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import cv2  # noqa: E402
import numpy as np  # noqa: E402

cv2.setNumThreads(1)

from keypose_flow.body import standard_body  # noqa: E402
from keypose_flow.engine.stage import Context  # noqa: E402
from keypose_flow.motion_model import load_shipped  # noqa: E402
from keypose_flow.refine.cameras import cameras_from_registration  # noqa: E402
from keypose_flow.refine.batch_fk import model_joints_many  # noqa: E402
from keypose_flow.refine.objective import model_joints  # noqa: E402
from keypose_flow.refine.oracle import registration_from_groundtruth, track_from_groundtruth  # noqa: E402
from keypose_flow.refine.poses import reference_root_xy  # noqa: E402
from keypose_flow.refine.initialize import InitialMotion  # noqa: E402
from keypose_flow.refine.optimize import (CountingObjective, NelderMeadOptions, ParticleOptions,  # noqa: E402
                                          RefineResult, refine)
from keypose_flow.refine.windows import RefineSettings, TrackData, build_objective, track_windows  # noqa: E402
from keypose_flow.render.parts import (PackedLabels, capsule_outlines, project_parts_many,  # noqa: E402
                                       project_parts_population, render_labels_many,
                                       render_labels_packed)
from keypose_flow.scenes.synth import SynthConfig, synthesize  # noqa: E402
from keypose_flow_plugins.appearance.part_histograms import PartHistograms  # noqa: E402
from keypose_flow_plugins.background.homography_mosaic import HomographyMosaicBackground  # noqa: E402
from keypose_flow_plugins.initializer.interpolate import InterpolateInitializer  # noqa: E402


def load():
    return os.getloadavg()


def make_scene(seed: int, n_frames: int):
    """The synthetic walking scene's refinement inputs: ``(TrackData, InitialMotion, windows)``, built
    through the public functions (see the module doc)."""
    mocap = Path(__file__).resolve().parents[1].parent / "shared" / "mocap" / "cmu"   # beside this checkout
    scene = synthesize(SynthConfig(activity="walking", camera="follow", n_frames=n_frames, seed=seed,
                                   **({"mocap_dir": str(mocap)} if mocap.is_dir() else {}))).artefact()
    model = load_shipped("walking")
    gt = scene["groundtruth"]
    reg = registration_from_groundtruth(gt, static=False)
    track = track_from_groundtruth(gt, model.key_names, model.train_coeffs, rng=seed,
                                   position_noise=0.1, heading_noise=0.25, alpha_noise=0.5,
                                   eigenvalues=model.eigenvalues, every=1, periodic=True)
    mm = model.to_artefact()
    init = InterpolateInitializer().run({"track": track, "motion_model": mm, "registration": reg},
                                        InterpolateInitializer.Params(), Context("init"))["poses"]
    bg = HomographyMosaicBackground().run({"scene": scene, "registration": reg, "poses": init},
                                          HomographyMosaicBackground.Params(), Context("bg"))["background"]
    app = PartHistograms().run({"scene": scene, "registration": reg, "poses": init, "track": track},
                               PartHistograms.Params(), Context("app"))["appearance"]
    H, W = scene["frames"].shape[1:3]
    cams = cameras_from_registration(scene["K"], reg["H_ground"], W, H)
    wins = track_windows(track["frame"], model.key_phases[track["key"]], True)
    head = np.unwrap(init["heading"])
    root_xy = reference_root_xy(model, init["phase"], init["alpha"], init["root_pos"], head)
    data = TrackData(model, standard_body(), cams, scene["frames"], app["hist"], str(app["space"]),
                     bg["frames"], app["background_hist"])
    return data, InitialMotion(init["phase"], init["alpha"], root_xy, head, init["valid"], None), wins


def window_objective(built, window, stride: int, edge_weight: float = 0.0, image_every: int | None = None):
    """The Objective of one window ``(ta, tb)`` of :func:`make_scene`'s scene (``image_every``: that
    setting of ``RefineSettings``, None: its default; a code version without it has no such objective)."""
    data, init, _ = built
    extra = {} if image_every is None else {"image_every": int(image_every)}
    return build_objective(data, init, window, RefineSettings(stride=stride, edge_weight=edge_weight, **extra))


def has_image_every() -> bool:
    """Whether this code version's ``RefineSettings`` has ``image_every`` (the image terms on every k-th
    frame of a window, :func:`keypose_flow.refine.objective.image_frames`)."""
    return "image_every" in getattr(RefineSettings, "__dataclass_fields__", {})


def make_window(seed: int, n_frames: int, stride: int, window_len: int, edge_weight: float = 0.0):
    """The Objective of the window closest to ``window_len`` frames (and the window)."""
    built = make_scene(seed, n_frames)
    ta, tb = min(built[2], key=lambda w: abs((w[1] - w[0] + 1) - window_len))
    return window_objective(built, (ta, tb), stride, edge_weight), (ta, tb)


# --- baseline: one cv2.fillPoly per depth rank for all frames ---------------------------------------

def render_layered_fillpoly(outlines, depth, shape):
    """PackedLabels drawn with one ``cv2.fillPoly`` per depth rank over all frames (rank k + 1 codes
    the k-th farthest part; blocks are disjoint, so nearer ranks cover farther ones), converted to
    part labels; frames cut by the image border are drawn part by part through a view of their block."""
    R, P = depth.shape
    h, w = shape
    ok = np.isfinite(outlines).all(axis=(2, 3)) & (depth > 1e-3)
    okp = ok[..., None, None]
    lo = np.floor(np.where(okp, outlines, np.inf).min(axis=(1, 2)))
    hi = np.ceil(np.where(okp, outlines, -np.inf).max(axis=(1, 2))) + 2
    u0, v0 = np.clip(lo[:, 0], 0, w).astype(int), np.clip(lo[:, 1], 0, h).astype(int)
    u1, v1 = np.clip(hi[:, 0], 0, w).astype(int), np.clip(hi[:, 1], 0, h).astype(int)
    bh = np.where((u1 > u0) & (v1 > v0) & ok.any(axis=1), v1 - v0, 0)
    bw = np.where(bh > 0, u1 - u0, 0)
    row0 = np.cumsum(bh) - bh
    canvas = np.zeros((int(bh.sum()), int(max(bw.max(), 1))), np.uint8)
    order = np.argsort(-depth, axis=1)
    origin = np.stack([u0, v0 - row0], axis=-1).astype(float)[:, None, None, :]
    fixed = np.round((np.where(np.isfinite(outlines), outlines, 0.0) - origin) * 16).astype(np.int32)
    ranked = np.take_along_axis(fixed, order[:, :, None, None], axis=1)
    ok_r = np.take_along_axis(ok, order, axis=1)
    inside = (bh > 0) & (lo[:, 0] >= 0) & (lo[:, 1] >= 0) & (hi[:, 0] <= w) & (hi[:, 1] <= h)
    for k in range(P):
        sel = inside & ok_r[:, k]
        if sel.any():
            cv2.fillPoly(canvas, ranked[sel, k], k + 1, cv2.LINE_8, 4)
    for r in np.flatnonzero((bh > 0) & ~inside):
        view = canvas[row0[r]:row0[r] + bh[r], :bw[r]]
        for k in range(P):
            if ok_r[r, k]:
                cv2.fillPoly(view, [ranked[r, k] - np.array([0, row0[r] * 16], np.int32)], k + 1,
                             cv2.LINE_8, 4)
    lut = np.zeros((R, P + 1), np.uint8)
    lut[:, 1:] = order + 1
    item = np.repeat(np.arange(R), bh)
    canvas = lut[item[:, None], canvas]
    return PackedLabels(canvas, np.stack([u0, v0, u1, v1], -1), row0, item,
                        np.arange(len(item)) - row0[item] + v0[item], u0[item])


# --- today's path before the population work (c4c8375 .. f59a53f), kept here as the baseline ----------

def baseline_terms(obj, x):
    """``Objective.terms(x)`` as it was before populations: ``MotionModel.joints`` (bone-by-bone FK),
    one buffer and one ``fillConvexPoly`` per part and frame, one gather per frame."""
    x = np.asarray(x, float)
    mo = obj.param.decode(x)
    joints = model_joints(obj.model, mo.phase, mo.alpha, mo.root_xy, mo.heading, mo.body_scale)
    P = obj.radii.shape[0]
    seg = np.einsum("kb,tbi->tki", obj.image._W, joints).reshape(len(joints), P, 2, 3)
    X = seg.reshape(len(seg), P * 2, 3)                          # the projection as it was (einsum)
    hom = np.einsum("tij,tnj->tni", obj.KR, X) + obj.Kt[:, None, :]
    z = hom[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = (hom[..., :2] / np.where(z > 1e-6, z, np.nan)[..., None]).reshape(len(seg), P, 2, 2)
        r = obj.focal[:, None, None] * obj.radii[None] / np.maximum(z, 1e-6).reshape(len(seg), P, 2)
    depth = z.reshape(len(seg), P, 2).mean(axis=-1)
    L = obj.likelihood
    gain = 0.0
    for t, (lab, off) in enumerate(render_labels_many(capsule_outlines(uv, r, obj.n_arc), depth, L.shape)):
        if lab.size:
            gain += L.gain(t, lab, off)
    out = obj.prior_terms(x, mo)
    out["likelihood"] = -gain / obj.body_pixels
    out["feet"] = 0.0 if obj.feet is None else float(obj.feet(joints))
    return out


def population_values(obj, X, render):
    """Objective values (N,) with another label renderer (the layered ``fillPoly`` comparison): one
    batched FK, one projection, one ``render`` of all N x n frames, one gather."""
    X = np.asarray(X, float)
    N, n = len(X), obj.param.n
    mos = [obj.param.decode(x) for x in X]
    cat = lambda k: np.concatenate([getattr(m, k) for m in mos])  # noqa: E731
    joints = model_joints_many(obj.model, cat("phase"), cat("alpha"), cat("root_xy"), cat("heading"))
    seg = obj.segments(joints).reshape((N, n) + obj.radii.shape[:1] + (2, 3))
    uv, r, depth = project_parts_population(seg, obj.radii, obj.KR, obj.Kt, obj.focal)
    P = obj.radii.shape[0]
    L = obj.likelihood
    packed = render(capsule_outlines(uv, r, obj.n_arc).reshape(N * n, P, -1, 2), depth.reshape(N * n, P), L.shape)
    gains = L.gains(packed, np.tile(np.arange(n), N)).reshape(N, n).sum(axis=1)
    J = joints.reshape(N, n, -1, 3)
    vals = np.empty(N)
    for i, (x, mo) in enumerate(zip(X, mos)):
        t = obj.prior_terms(x, mo)
        feet = 0.0 if obj.feet is None else float(obj.feet(J[i]))
        vals[i] = t["prior"] + t["heading"] + t["state"] + feet - gains[i] / obj.body_pixels
    return vals


def scipy_nelder_mead(fun, x0, scale, o):
    """The refiner's Nelder-Mead before the port: scipy's minimize on a counted objective."""
    import warnings
    from scipy.optimize import minimize
    counted = CountingObjective(fun)
    sim = np.vstack([x0, x0 + np.diag(scale)])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        minimize(counted, x0, method="Nelder-Mead", options=dict(maxfev=int(o.maxfev), xatol=o.xatol, fatol=o.fatol,
                                                                initial_simplex=sim, adaptive=len(x0) > 6))
    return RefineResult(x=np.array(counted.best_x), fun=float(counted.best_f), success=True, status=0, message="",
                        nfev=len(counted.values), nit=0, budget=int(o.maxfev), method="nelder_mead",
                        trace=counted.trace)


def value(terms):
    return terms["prior"] + terms["likelihood"] + terms["heading"] + terms["state"] + terms.get("feet", 0.0)


def rate(fn, n_calls, repeats):
    """Best (calls per CPU second, calls per wall second) over ``repeats`` runs of ``fn``."""
    best_c = best_w = 0.0
    for _ in range(repeats):
        c0, w0 = time.process_time(), time.perf_counter()
        fn()
        c, w = time.process_time() - c0, time.perf_counter() - w0
        best_c, best_w = max(best_c, n_calls / max(c, 1e-9)), max(best_w, n_calls / max(w, 1e-9))
    return best_c, best_w


ROOT = Path(__file__).resolve().parents[1]
BASELINE_REF = "0f6f573"        # main at the start of the 2026-12-18b session


def worker(a) -> dict:
    """The measurements one code version runs (``--worker``): rates per CPU and wall second, the values
    at seeded points, the optimisers' results; returned as a JSON-able dict."""
    import keypose_flow
    import keypose_flow_plugins
    out = {"package": f"{Path(keypose_flow.__file__).resolve().parent} + "
                      f"{Path(keypose_flow_plugins.__file__).resolve().parent.name}", "load": [list(load())]}
    built = make_scene(a.seed, a.frames)
    ta, tb = min(built[2], key=lambda w: abs((w[1] - w[0] + 1) - a.window))
    out["window"] = [int(ta), int(tb)]
    rng = np.random.default_rng(a.seed)
    variants = [("plain", 0.0, None), ("edges", a.edge_weight, None)]
    if has_image_every():     # the same objectives with the image terms on every k-th frame, side by side
        variants += [(f"plain_k{k}", 0.0, k) for k in a.image_every] + \
                    [(f"edges_k{k}", a.edge_weight, k) for k in a.image_every]
    for label, ew, every in variants:
        obj = window_objective(built, (ta, tb), a.stride, ew, every)
        x0 = obj.param.x0
        step = obj.param.scale(obj.model.eigenvalues) * 0.3
        X = x0 + np.random.default_rng(a.seed + 1).normal(size=(a.evals, len(x0))) * step
        obj(x0)
        rec = {"one": rate(lambda: [obj(x) for x in X], len(X), a.repeats)}
        for Np in sorted({a.population, 60}):
            XP = x0 + np.random.default_rng(a.seed + Np).normal(size=(Np, len(x0))) * step
            obj.values(XP)
            rec[f"pop{Np}"] = rate(lambda: obj.values(XP), Np, a.repeats)
        XP = x0 + np.random.default_rng(a.seed + a.population).normal(size=(a.population, len(x0))) * step
        rec["values"] = obj.values(XP).tolist()
        rec["values_one"] = [float(obj(x)) for x in XP]
        out[label] = rec
    del rng
    if a.optimise:
        runs = []
        for (wa, wb) in built[2]:
            for label, ew in (("plain", 0.0), ("edges", a.edge_weight)):
                ob = window_objective(built, (wa, wb), a.stride, ew)
                scale = ob.param.scale(ob.model.eigenvalues)
                c0, w0 = time.process_time(), time.perf_counter()
                nm = refine(ob, ob.param.x0, scale=scale, options=NelderMeadOptions())
                c1, w1 = time.process_time(), time.perf_counter()
                pa = refine(ob, ob.param.x0, scale=scale, options=ParticleOptions(), seed=1)
                c2, w2 = time.process_time(), time.perf_counter()
                runs.append({"window": [int(wa), int(wb)], "objective": label, "nm_fun": float(nm.fun),
                             "nm_nfev": int(nm.nfev), "nm_x": np.asarray(nm.x).tolist(),
                             "nm_trace": np.asarray(nm.trace).tolist(), "nm_cpu": c1 - c0, "nm_wall": w1 - w0,
                             "pa_fun": float(pa.fun), "pa_trace": np.asarray(pa.trace).tolist(),
                             "pa_cpu": c2 - c1, "pa_wall": w2 - w1})
        out["optimise"] = runs
    out["load"].append(list(load()))
    return out


def run_worker(argv, pythonpath: str | None) -> dict:
    """This script as a ``--worker`` in a fresh process (``pythonpath`` first on its path)."""
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = pythonpath + os.pathsep + env.get("PYTHONPATH", "")
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
        path = f.name
    try:
        subprocess.run([sys.executable, __file__, "--worker", path] + argv, check=True, env=env, cwd=ROOT)
        return json.loads(Path(path).read_text())
    finally:
        os.unlink(path)


#: the objective's files (helper "objective"): ``--only-objective`` takes just these from the baseline ref
OBJECTIVE_FILES = ("keypose_flow/refine/objective.py", "keypose_flow/refine/likelihood.py",
                   "keypose_flow/refine/edges.py", "keypose_flow/refine/batch_fk.py",
                   "keypose_flow/refine/population.py", "keypose_flow/refine/nelder_mead.py",
                   "keypose_flow/refine/particle.py", "keypose_flow/render/parts.py")


def baseline_tree(ref: str, only: tuple[str, ...] | None = None) -> str:
    """A temporary folder holding the packages ``keypose_flow`` and ``keypose_flow_plugins`` (the
    repository's ``plugins/``) at git ``ref``; with ``only``, at ``HEAD`` except the files ``only``,
    which are taken at ``ref`` (the other helpers' changes since ``ref`` stay in, so what differs is
    these files alone)."""
    tmp = tempfile.mkdtemp(prefix="objective-baseline-")
    arch = subprocess.run(["git", "archive", "HEAD" if only else ref, "keypose_flow", "plugins"], cwd=ROOT,
                          check=True, capture_output=True).stdout
    subprocess.run(["tar", "-x", "-C", tmp], input=arch, check=True)
    for path in only or ():
        text = subprocess.run(["git", "show", f"{ref}:{path}"], cwd=ROOT, check=True, capture_output=True).stdout
        Path(tmp, path).write_bytes(text)
    os.rename(os.path.join(tmp, "plugins"), os.path.join(tmp, "keypose_flow_plugins"))
    return tmp


def best_of(runs: list[dict]) -> dict:
    """The first run's record with every rate replaced by the best over ``runs`` (the load of all)."""
    out = json.loads(json.dumps(runs[0]))
    out["load"] = [r["load"][0] for r in runs] + [runs[-1]["load"][-1]]
    for label in [k for k in out if k.startswith(("plain", "edges"))]:
        for k in out[label]:
            if k == "one" or k.startswith("pop"):
                out[label][k] = [max(r[label][k][0] for r in runs), max(r[label][k][1] for r in runs)]
    return out


def variant_title(label: str, edge_weight: float) -> str:
    """The table's name of a worker's objective variant (``plain``, ``edges``, ``plain_k2``, ...)."""
    base, _, k = label.partition("_k")
    title = "today's objective" if base == "plain" else f"with the edge term (w {edge_weight:g})"
    return title + (f", image terms every {k} frames" if k else "")


def compare(a, argv) -> None:
    """Baseline (``a.baseline``) and current code side by side (see the module doc)."""
    tree = baseline_tree(a.baseline)
    try:
        print(f"== baseline {a.baseline} vs this tree: {a.rounds} round(s) of fresh worker processes, baseline "
              "then now; the best rate of every row over the rounds ==")
        bases, nows = [], []
        for _ in range(a.rounds):
            bases.append(run_worker(argv, tree))
            nows.append(run_worker(argv, None))
    finally:
        shutil.rmtree(tree, ignore_errors=True)
    base, now = best_of(bases), best_of(nows)
    for name, r in (("baseline", base), ("now", now)):
        print(f"  {name:8s} package {r['package']}: load {' / '.join(f'{x[0]:.1f}' for x in r['load'])} "
              "(1-min average at each worker's start, and at the last one's end)")
    print(f"  window {now['window'][0]}..{now['window'][1]}, stride {a.stride}, evaluations per CPU second "
          f"(wall), best of {a.repeats}:")
    print(f"  {'objective':62s} {'baseline ' + a.baseline:>22s} {'now':>22s}   x CPU")
    labels = [k for k in now if k.startswith(("plain", "edges"))]
    for label in labels:
        title = variant_title(label, a.edge_weight)
        # a variant the baseline's code has not: beside the baseline's objective with every frame
        ref = base.get(label) or base[label.partition("_k")[0]]
        for k in [k for k in now[label] if k == "one" or k.startswith("pop")]:
            (cb, wb), (cn, wn) = ref[k], now[label][k]
            what = "one point" if k == "one" else f"population of {k[3:]}"
            print(f"  {title + ', ' + what:62s} {cb:12.1f} ({wb:7.1f}) {cn:12.1f} ({wn:7.1f})   x{cn / cb:.2f}")
    for label in labels:
        ref = base.get(label) or base[label.partition("_k")[0]]
        vb, vn = np.array(ref["values"]), np.array(now[label]["values"])
        on = np.array(now[label]["values_one"])
        rank = np.corrcoef(np.argsort(np.argsort(vb)), np.argsort(np.argsort(vn)))[0, 1]
        print(f"  values at {len(vn)} points, {label}: max |now - baseline{'' if label in base else ' (every frame)'}| "
              f"{np.abs(vn - vb).max():.2e} (values {vb.min():.3f}..{vb.max():.3f}; rank correlation {rank:.4f}, "
              f"same best point {int(np.argmin(vb)) == int(np.argmin(vn))}); population vs one point now "
              f"{np.abs(vn - on).max():.2e}")
    if a.optimise:
        print("  optimisers on every window (baseline -> now): fun, nfev, traces equal, CPU s")
        for rb, rn in zip(base["optimise"], now["optimise"]):
            same = rb["nm_trace"] == rn["nm_trace"]
            dx = np.abs(np.array(rb["nm_x"]) - np.array(rn["nm_x"])).max()
            pt = rb["pa_trace"] == rn["pa_trace"]
            print(f"  window {rn['window'][0]}..{rn['window'][1]} {rn['objective']:5s}: nelder_mead {rb['nm_fun']:.6f} -> "
                  f"{rn['nm_fun']:.6f} (nfev {rb['nm_nfev']} -> {rn['nm_nfev']}, trace equal {same}, max |x diff| "
                  f"{dx:.1e}; {rb['nm_cpu']:.2f} -> {rn['nm_cpu']:.2f} CPU s, {rb['nm_wall']:.2f} -> "
                  f"{rn['nm_wall']:.2f} wall); particle {rb['pa_fun']:.6f} -> {rn['pa_fun']:.6f} (trace equal {pt}; "
                  f"{rb['pa_cpu']:.2f} -> {rn['pa_cpu']:.2f} CPU s)")



def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--frames", type=int, default=80, help="frames of the synthetic scene")
    ap.add_argument("--window", type=int, default=32, help="wanted window length (closest is used)")
    ap.add_argument("--stride", type=int, default=2)
    ap.add_argument("--evals", type=int, default=40, help="evaluations per timed run")
    ap.add_argument("--repeats", type=int, default=3, help="timed runs (best is printed)")
    ap.add_argument("--population", type=int, default=32, help="members per population call")
    ap.add_argument("--edge-weight", type=float, default=4.0, help="edge_weight of the edge-term objective")
    ap.add_argument("--image-every", type=int, nargs="*", default=[2], help="also the objectives with the image "
                    "terms on every k-th frame (RefineSettings.image_every), where the code has the setting")
    ap.add_argument("--optimise", action="store_true", help="also run both optimisers on every window, before "
                    "(scipy's Nelder-Mead, per-point particles on the old path) and after")
    ap.add_argument("--baseline", default=BASELINE_REF, help="git ref of the baseline run beside this tree "
                    "(fresh worker processes); '' skips it")
    ap.add_argument("--kernels", action="store_true", help="also the in-process kernel and pre-population "
                    "comparisons of this tree (render, gather, per-point path)")
    ap.add_argument("--rounds", type=int, default=2, help="baseline/now worker pairs (the best rate is printed)")
    ap.add_argument("--worker", default="", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        Path(a.worker).write_text(json.dumps(worker(a)))
        return
    argv = list(sys.argv[1:] if argv is None else argv)
    print(f"load average before: {load()[0]:.2f} {load()[1]:.2f} {load()[2]:.2f} (2 cores shared)")
    if a.baseline:
        compare(a, [x for i, x in enumerate(argv) if x != "--kernels"
                    and not (x in ("--baseline", "--rounds") or (i and argv[i - 1] in ("--baseline", "--rounds")))])
    if not a.kernels:
        print(f"load average after: {load()[0]:.2f} {load()[1]:.2f} {load()[2]:.2f}")
        print("uptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
        return

    print(f"load average before: {load()[0]:.2f} {load()[1]:.2f} {load()[2]:.2f} (2 cores shared)")
    print("uptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())
    t0 = time.perf_counter()
    built = make_scene(a.seed, a.frames)
    ta, tb = min(built[2], key=lambda w: abs((w[1] - w[0] + 1) - a.window))
    obj = window_objective(built, (ta, tb), a.stride)
    L = obj.likelihood
    n = obj.param.n
    print(f"walking window frames {ta}..{tb} ({n} frames), stride {a.stride}, kept grid {L.shape}, "
          f"{obj.radii.shape[0]} parts (built in {time.perf_counter() - t0:.1f} s)")

    rng = np.random.default_rng(a.seed)
    x0 = obj.param.x0
    step = obj.param.scale(obj.model.eigenvalues) * 0.3
    X = x0 + rng.normal(size=(a.evals, len(x0))) * step

    # -- kernels alone, at x0 -------------------------------------------------------------------
    mo = obj.param.decode(x0)
    joints = model_joints(obj.model, mo.phase, mo.alpha, mo.root_xy, mo.heading)
    uv, r, depth = project_parts_many(obj.segments(joints), obj.radii, obj.KR, obj.Kt, obj.focal)
    outl = capsule_outlines(uv, r, obj.n_arc)
    reps = 50
    print("== kernels (one window at x0; calls per CPU second, wall in brackets) ==")
    old_maps = lambda: [m for m in render_labels_many(outl, depth, L.shape)]  # noqa: E731
    c, w = rate(lambda: [old_maps() for _ in range(reps)], reps, a.repeats)
    base_render = c
    print(f"  render, render_labels_many ({n} buffers, {n * obj.radii.shape[0]} fillConvexPoly): "
          f"{c:8.0f} /s ({w:8.0f})  {1e3 / c:.3f} ms")
    for name, fn in (("render_labels_packed (416 fillConvexPoly, one canvas)", render_labels_packed),
                     ("layered fillPoly (13 calls)", render_layered_fillpoly)):
        c, w = rate(lambda: [fn(outl, depth, L.shape) for _ in range(reps)], reps, a.repeats)
        print(f"  render, {name:52s}: {c:8.0f} /s ({w:8.0f})  {1e3 / c:.3f} ms  x{c / base_render:.2f}")
    maps = old_maps()
    packed = render_labels_packed(outl, depth, L.shape)
    frames = np.arange(n)

    def per_frame_gather():
        return sum(L.gain(t, lab, off) for t, (lab, off) in enumerate(maps) if lab.size)
    c_old, w_old = rate(lambda: [per_frame_gather() for _ in range(reps)], reps, a.repeats)
    c_new, w_new = rate(lambda: [L.gains(packed, frames) for _ in range(reps)], reps, a.repeats)
    print(f"  gather, {n} x PixelLikelihood.gain: {c_old:8.0f} /s ({w_old:8.0f})  {1e3 / c_old:.3f} ms")
    print(f"  gather, one PixelLikelihood.gains: {c_new:8.0f} /s ({w_new:8.0f})  {1e3 / c_new:.3f} ms  "
          f"x{c_new / c_old:.2f}")
    g_old, g_new = per_frame_gather(), float(L.gains(packed, frames).sum())
    same = all(np.array_equal(m, packed.labels(t)[0]) and off == packed.labels(t)[1]
               for t, (m, off) in enumerate(maps))
    print(f"  packed labels identical to render_labels_many: {same}; window gain {g_old:.6f} vs "
          f"{g_new:.6f} (rel. diff {abs(g_new - g_old) / abs(g_old):.1e})")
    lay = render_layered_fillpoly(outl, depth, L.shape)
    diff = sum(int((packed.labels(t)[0] != lay.labels(t)[0]).sum()) for t in range(n))
    body = int((packed.canvas > 0).sum())
    print(f"  layered fillPoly vs fillConvexPoly: {diff} of {body} body pixels differ ({100 * diff / max(body, 1):.1f} %; "
          f"areas {int((lay.canvas > 0).sum())} vs {body} px)")

    # -- whole evaluations ----------------------------------------------------------------------
    print(f"== evaluations per second ({a.evals} perturbed points; CPU, wall in brackets) ==")
    obj(x0)
    c_base, w_base = rate(lambda: [value(baseline_terms(obj, x)) for x in X], len(X), a.repeats)
    print(f"  before (per point, per-frame buffers):   {c_base:7.1f} /s ({w_base:7.1f})")
    c, w = rate(lambda: [obj(x) for x in X], len(X), a.repeats)
    print(f"  Objective.__call__ (one point):          {c:7.1f} /s ({w:7.1f})  x{c / c_base:.2f}")
    pops = {}
    for Np in sorted({a.population, 60}):
        XP = x0 + rng.normal(size=(Np, len(x0))) * step
        pops[Np] = XP
        c, w = rate(lambda: obj.values(XP), Np, a.repeats)
        print(f"  Objective.values, population of {Np:3d}:   {c:7.1f} /s ({w:7.1f})  x{c / c_base:.2f}")
    t0 = time.perf_counter()
    obj_e = window_objective(built, (ta, tb), a.stride, a.edge_weight)
    t_edges = time.perf_counter() - t0
    obj_e(x0)
    print(f"  -- with the edge term (edge_weight {a.edge_weight}; window objective with its edge maps "
          f"built in {t_edges:.2f} s) --")
    c, w = rate(lambda: [obj_e(x) for x in X], len(X), a.repeats)
    print(f"  Objective.__call__ + edges (one point):  {c:7.1f} /s ({w:7.1f})  x{c / c_base:.2f}")
    for Np, XP in pops.items():
        c, w = rate(lambda: obj_e.values(XP), Np, a.repeats)
        print(f"  Objective.values + edges, population {Np:3d}: {c:7.1f} /s ({w:7.1f})  x{c / c_base:.2f}")

    # -- values -----------------------------------------------------------------------------------
    XP = pops[a.population]
    ref = np.array([value(baseline_terms(obj, x)) for x in XP])
    one = np.array([obj(x) for x in XP])
    pop = obj.values(XP)
    layv = population_values(obj, XP, render_layered_fillpoly)
    print("== objective values at the population's points ==")
    print(f"  max |Objective (one point) - before| = {np.abs(one - ref).max():.2e} "
          f"(values {ref.min():.3f}..{ref.max():.3f})")
    print(f"  max |Objective.values - before|      = {np.abs(pop - ref).max():.2e}")
    pe = obj_e.terms_many(XP)
    print(f"  edge term at these points: {pe['edge'].min():.2f}..{pe['edge'].max():.2f} nats "
          f"(window of {obj.param.n} frames); population vs one point with edges: max |diff| "
          f"{np.abs(obj_e.values(XP) - np.array([obj_e(x) for x in XP])).max():.2e}")
    print(f"  layered fillPoly - before: mean {np.mean(layv - ref):+.4f}, max |.| {np.abs(layv - ref).max():.4f}; "
          f"rank correlation {np.corrcoef(np.argsort(np.argsort(ref)), np.argsort(np.argsort(layv)))[0, 1]:.4f}; "
          f"same best point: {int(np.argmin(ref)) == int(np.argmin(layv))}")
    if a.optimise:
        print("== optimiser results before / after, every window of the scene (objective without the edge term) ==")
        for (wa, wb) in built[2]:
            ob = window_objective(built, (wa, wb), a.stride)
            scale = ob.param.scale(ob.model.eigenvalues)
            before_f = lambda x, ob=ob: value(baseline_terms(ob, x))  # noqa: E731
            c0 = time.process_time()
            nm_b = scipy_nelder_mead(before_f, ob.param.x0, scale, NelderMeadOptions())
            c1 = time.process_time()
            nm_a = refine(ob, ob.param.x0, scale=scale, options=NelderMeadOptions())
            c2 = time.process_time()
            pa_b = refine(before_f, ob.param.x0, scale=scale, options=ParticleOptions(), seed=1)
            c3 = time.process_time()
            pa_a = refine(ob, ob.param.x0, scale=scale, options=ParticleOptions(), seed=1)
            c4 = time.process_time()
            print(f"  window {wa}..{wb}: nelder_mead fun {nm_b.fun:.6f} -> {nm_a.fun:.6f} (nfev {nm_b.nfev} -> "
                  f"{nm_a.nfev}, max |x diff| {np.abs(nm_a.x - nm_b.x).max():.1e}; {c1 - c0:.2f} -> {c2 - c1:.2f} CPU s); "
                  f"particle fun {pa_b.fun:.6f} -> {pa_a.fun:.6f} (nfev {pa_b.nfev}; {c3 - c2:.2f} -> {c4 - c3:.2f} CPU s)")
    print(f"load average after: {load()[0]:.2f} {load()[1]:.2f} {load()[2]:.2f}")
    print("uptime:", subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip())


if __name__ == "__main__":
    main()
