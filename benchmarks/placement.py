"""Where the body stands: the bias of the detections' ground points, and the person's scale.

    python benchmarks/placement.py --cache CACHE [--only w33 w05 ...] [--code FINGERPRINT]
    python benchmarks/placement.py --cache CACHE --code FINGERPRINT --anchor [--only ...]
    python benchmarks/placement.py --cache CACHE --code FINGERPRINT --place fill_unplaced=false [--only ...]

Reads the scenes the stress benchmark rendered and ran (``CACHE/stress/scenes/<name>-<key>/``: the
truth ``truth.h5`` and a run manifest ``manifest-<code>.json``; ``benchmarks/stress.py`` makes both)
and prints per scene, measured against the truth only here (nothing reaches the pipeline):

* ``s_true`` — the person's size relative to the standard body (median head-marker height of the truth
  over that of the refined poses divided by their ``body_scale``);
* the hypotheses at a true key frame (±1 frame) that stand within 0.6 m of the person: their ground
  anchor's image error ``dv`` (pixels, + = below the true ground point under the root) and ``dv/h``
  (fraction of the person's true image height), the template's height over the person's
  (``h_tmpl/h``), and the ground error along the camera's horizontal line of sight (``los``, cm, + =
  beyond the person), all with the scene's *true* ground homography, so registration errors are left
  out; per view and template scale with ``--by``;
* the track's retained detections (``track los``, cm, with the estimated registration, as the linker
  used it), the initial and the refined root along the line of sight (``init los``, ``refine los``),
  the refined poses' ``body_scale``.

``--place NAME=VALUE ...``: ``placement/ground_contact`` run again on each scene's stored inputs (of
the manifest ``--code``) with its stored parameters and with these overrides, and the root's mean
|error| along the true line of sight and the fraction of frames placed, before / after (e.g.
``--place fill_unplaced=false``).

``--anchor``: the detector run again on each scene's stored scene, persons and templates artefacts (of
the manifest ``--code``) with ``anchor_refine`` off and on (:mod:`keypose_flow.detect.anchor`), and the
ground-anchor bias of the same hypotheses before / after — the best on-track hypothesis of each frame
within ±2 frames of a true key posture — per view and per matched template height over the person's
(``h_tmpl/h``, the template the chamfer match chose), with the true ground homography.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from keypose_flow.camera import apply_homography  # noqa: E402
from keypose_flow.engine.h5store import read_artefact  # noqa: E402
from keypose_flow.scenes.bundle import read_groundtruth  # noqa: E402


def _artefact(manifest: dict, stage: str) -> dict | None:
    st = manifest.get("stages", {}).get(stage)
    if not st or st.get("status") == "failed" or not st.get("artefacts"):
        return None
    return read_artefact(next(iter(st["artefacts"].values())))


def camera_centres(gt: dict) -> np.ndarray:
    """True camera centres (T, 3), metres."""
    R, t = np.asarray(gt["R"], float), np.asarray(gt["t"], float)
    return -np.einsum("tji,tj->ti", R, t)


def line_of_sight(gt: dict, frames: np.ndarray, xy_true: np.ndarray, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(along, across) the camera's horizontal line of sight of ``xy - xy_true`` (N, 2), metres."""
    C = camera_centres(gt)[frames, :2]
    d = xy_true - C
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    e = xy - xy_true
    return (e * d).sum(1), e[:, 0] * -d[:, 1] + e[:, 1] * d[:, 0]


def true_scale(gt: dict, poses: dict) -> float:
    """The person's size / the standard body's: head-marker heights, truth over the standard body."""
    s = float(poses.get("body_scale", 1.0))
    zt = np.asarray(gt["markers"])[:, 2, 2]
    zp = np.asarray(poses["markers"])[:, 2, 2] / s
    v = np.asarray(poses["valid"], bool)
    return float(np.median(zt[v]) / np.median(zp[v]))


def hypothesis_bias(gt: dict, hyp: dict, scene: dict, near: float = 0.6, key_tol: float = 2,
                    keep: np.ndarray | None = None) -> dict:
    """Per hypothesis near a true key posture: dv px, dv/h, h_tmpl/h, los m, view, scale (``keep`` (N,)
    bool: only those hypotheses, before the other tests)."""
    T = len(gt["root_pos"])
    f = np.asarray(hyp["frame"], int)
    s = float(np.asarray(scene["K"])[0, 0] / np.asarray(gt["K"])[0, 0, 0])   # scene pixels per truth pixel
    uv = np.stack([np.asarray(hyp["u"], float), np.asarray(hyp["v"], float)], -1) / s
    Hg = np.asarray(gt["H_ground"], float)
    xy_true = np.asarray(gt["root_pos"], float)[f, :2]
    a_true = apply_homography(Hg[f], xy_true[:, None])[:, 0]
    xy = apply_homography(np.linalg.inv(Hg[f]), uv[:, None])[:, 0]
    box = np.asarray(gt["person_box"], float)[f]
    h = box[:, 3] - box[:, 1]
    kf = np.asarray(gt["key_frames"], int)
    names = [str(n) for n in np.asarray(gt["key_names"]).tolist()]
    hk = [str(n) for n in np.asarray(hyp["key_names"]).tolist()]
    key = np.asarray(hyp["key"], int)
    ok = np.zeros(len(f), bool)
    for i in range(len(f)):
        same = kf[[n == hk[key[i]] for n in names]] if len(kf) else kf
        ok[i] = len(same) and np.abs(same - f[i]).min() <= key_tol
    along, across = line_of_sight(gt, f, xy_true, xy)
    ok &= np.hypot(along, across) < near
    if keep is not None:
        ok &= np.asarray(keep, bool)
    return {"dv": (uv[:, 1] - a_true[:, 1])[ok], "du": (uv[:, 0] - a_true[:, 0])[ok],
            "dv_h": ((uv[:, 1] - a_true[:, 1]) / h)[ok], "h_ratio": (np.asarray(hyp["height_px"]) / s / h)[ok],
            "los": along[ok], "across": across[ok], "view": np.asarray(hyp["view"])[ok],
            "scale": np.asarray(hyp["scale"])[ok], "score": np.asarray(hyp["score"])[ok], "n": int(ok.sum()),
            "T": T}


def root_los(gt: dict, poses: dict) -> float:
    """Median root error along the line of sight, metres, over the valid frames."""
    v = np.flatnonzero(np.asarray(poses["valid"], bool))
    rt = np.asarray(gt["root_pos"], float)[v, :2]
    along, _ = line_of_sight(gt, v, rt, np.asarray(poses["root_pos"], float)[v, :2])
    return float(np.median(along))


def track_los(gt: dict, track: dict) -> float:
    f = np.asarray(track["frame"], int)
    if not len(f):
        return float("nan")
    along, _ = line_of_sight(gt, f, np.asarray(gt["root_pos"], float)[f, :2], np.asarray(track["ground_xy"], float))
    return float(np.median(along))


def registration_los(gt: dict, track: dict, reg: dict, scene: dict) -> tuple[float, float]:
    """At the track's frames: the registration's error along the line of sight at the person (the true
    root's ground point through the true homography, back through the estimated one), and the retained
    hypotheses' error with the *true* homography (the detector's part), medians in metres."""
    f = np.asarray(track["frame"], int)
    if not len(f):
        return float("nan"), float("nan")
    s = float(np.asarray(scene["K"])[0, 0] / np.asarray(gt["K"])[0, 0, 0])
    Hg = np.asarray(gt["H_ground"], float)[f]
    He = np.asarray(reg["H_ground"], float)[f]
    S = np.diag([s, s, 1.0])
    xy_true = np.asarray(gt["root_pos"], float)[f, :2]
    px = apply_homography(S @ Hg, xy_true[:, None])[:, 0]
    back = apply_homography(np.linalg.inv(He), px[:, None])[:, 0]
    reg_err, _ = line_of_sight(gt, f, xy_true, back)
    track_px = apply_homography(He, np.asarray(track["ground_xy"], float)[:, None])[:, 0]
    det_xy = apply_homography(np.linalg.inv(S @ Hg), track_px[:, None])[:, 0]
    det_err, _ = line_of_sight(gt, f, xy_true, det_xy)
    return float(np.median(reg_err)), float(np.median(det_err))


def scene_rows(folder: Path, code: str | None) -> dict | None:
    mans = sorted(folder.glob("manifest-*.json"), key=lambda p: p.stat().st_mtime)
    if code:
        mans = [m for m in mans if m.name == f"manifest-{code}.json"]
    if not mans:
        return None
    man = json.loads(mans[-1].read_text())
    gt = read_groundtruth(folder / "truth.h5")
    scene, hyp, track = _artefact(man, "scene"), _artefact(man, "detect"), _artefact(man, "link")
    init, refine = _artefact(man, "init"), _artefact(man, "refine")
    if scene is None or hyp is None:
        return None
    b = hypothesis_bias(gt, hyp, scene)
    reg = _artefact(man, "registration")
    rl, dl = registration_los(gt, track, reg, scene) if (track and reg) else (float("nan"),) * 2
    out = {"scene": folder.name.rsplit("-", 1)[0], "code": mans[-1].stem.split("-", 1)[1], "bias": b,
           "s_true": true_scale(gt, refine or init) if (refine or init) else float("nan"),
           "track_los": track_los(gt, track) if track else float("nan"),
           "init_los": root_los(gt, init) if init else float("nan"),
           "refine_los": root_los(gt, refine) if refine else float("nan"),
           "body_scale": float((refine or {}).get("body_scale", 1.0)), "reg_los": rl, "det_los": dl}
    return out


def anchor_rows(folder: Path, code: str, key_tol: int = 2) -> dict | None:
    """The bias of the best on-track hypothesis per frame near a true key posture, anchor refinement off
    and on (``--anchor``); None without the manifest or its artefacts."""
    from keypose_flow.detect.detector import DetectorConfig, detect_keys
    from keypose_flow.detect.templates import TemplateBank
    from keypose_flow.persons.filter import on_track
    from keypose_flow_plugins.detector.chamfer import person_boxes

    path = folder / f"manifest-{code}.json"
    if not path.is_file():
        return None
    man = json.loads(path.read_text())
    gt = read_groundtruth(folder / "truth.h5")
    try:
        scene, persons, tb = _artefact(man, "scene"), _artefact(man, "persons"), _artefact(man, "templates")
    except OSError:
        return None
    if scene is None or persons is None or tb is None:
        return None
    bank = TemplateBank.from_artefact(tb)
    frames = np.asarray(scene["frames"])
    boxes = person_boxes(persons, len(frames))
    if boxes is None:
        return None
    keys = [k for k in ("left_front",) if k in bank.key_names] or list(bank.key_names)
    res = {m: detect_keys(frames, bank, DetectorConfig(anchor_refine=m), keys, boxes=boxes) for m in ("off", "on")}
    off = res["off"]
    f = np.asarray(off["frame"], int)
    kf = np.asarray(gt["key_frames"], int)
    near = np.array([len(kf) > 0 and np.abs(kf - x).min() <= key_tol for x in f], bool)
    ok = near & on_track(off, np.asarray(persons.get("boxes_scene", persons["boxes"]), float))
    best = np.zeros(len(f), bool)
    sc = np.asarray(off["score"], float)
    for t in np.unique(f[ok]):
        i = np.flatnonzero(ok & (f == t))
        best[i[np.argmax(sc[i])]] = True
    out = {}
    for m, hyp in res.items():
        b = hypothesis_bias(gt, hyp, scene, near=np.inf, key_tol=np.inf, keep=best)
        out[m] = b
    out["h_ratio_matched"] = out["off"]["h_ratio"]
    return out


def _anchor_report(folders: list[Path], code: str) -> int:
    med = lambda x: float(np.median(x)) if len(x) else float("nan")  # noqa: E731
    print("| scene | n | h_tmpl/h off → on | dv/h off → on | los cm off → on | \|los\| cm off → on |")
    print("|---|---|---|---|---|---|")
    rows = []
    for p in folders:
        r = anchor_rows(p, code)
        if r is None:
            continue
        rows.append(r)
        a, b = r["off"], r["on"]
        print(f"| {p.name.rsplit('-', 1)[0]} | {a['n']} | {med(a['h_ratio']):.3f} → {med(b['h_ratio']):.3f} | "
              f"{med(a['dv_h']):+.3f} → {med(b['dv_h']):+.3f} | {100 * med(a['los']):+.1f} → {100 * med(b['los']):+.1f} | "
              f"{100 * med(np.abs(a['los'])):.1f} → {100 * med(np.abs(b['los'])):.1f} |")
    if not rows:
        print("no scene with the manifest's scene, persons and templates artefacts")
        return 1
    cat = {m: {k: np.concatenate([r[m][k] for r in rows]) for k in ("dv_h", "los", "h_ratio", "view")}
           for m in ("off", "on")}
    hm = np.concatenate([r["h_ratio_matched"] for r in rows])
    print("\n| group | n | dv/h off → on | los cm off → on | \|los\| cm off → on |")
    print("|---|---|---|---|---|")
    groups = [("all", np.ones(len(hm), bool))]
    groups += [(f"h_tmpl/h {lo:.2f}–{hi:.2f}", (hm >= lo) & (hm < hi))
               for lo, hi in ((0, 0.8), (0.8, 0.95), (0.95, 1.05), (1.05, 1.15), (1.15, 1.3), (1.3, np.inf))]
    groups += [(f"view {v}", cat["off"]["view"] == v) for v in np.unique(cat["off"]["view"])]
    for name, k in groups:
        if not k.any():
            continue
        a, b = cat["off"], cat["on"]
        print(f"| {name} | {int(k.sum())} | {med(a['dv_h'][k]):+.3f} → {med(b['dv_h'][k]):+.3f} | "
              f"{100 * med(a['los'][k]):+.1f} → {100 * med(b['los'][k]):+.1f} | "
              f"{100 * med(np.abs(a['los'][k])):.1f} → {100 * med(np.abs(b['los'][k])):.1f} |")
    return 0


def _stage_inputs(manifest: dict, stage: str) -> tuple[str, dict, dict]:
    """``(plugin id, params, {port: artefact})`` that fed ``stage`` in a run manifest (each input matched by
    its content digest to the stage that produced it)."""
    by_digest = {}
    for other in manifest["stages"].values():
        for out, dg in (other.get("digests") or {}).items():
            if out in (other.get("artefacts") or {}):
                by_digest[dg] = other["artefacts"][out]
    st = manifest["stages"][stage]
    paths = {port: by_digest[dg] for port, dg in st["key_inputs"]["inputs"].items()}
    return st["plugin"], dict(st["key_inputs"]["params"]), {k: read_artefact(v) for k, v in paths.items()}


def place_rows(folder: Path, code: str, overrides: dict) -> dict | None:
    """The placement stage run again on a stored run's inputs, with its parameters and with ``overrides``;
    the root's error along the true line of sight, mean |·| over the valid frames (metres) and the
    fraction of frames placed (finite ``placement_sigma``), each way."""
    from keypose_flow.engine.stage import Context
    from keypose_flow_plugins.placement.ground_contact import GroundContactPlacement

    path = folder / f"manifest-{code}.json"
    if not path.is_file():
        return None
    man = json.loads(path.read_text())
    if "place" not in man.get("stages", {}):
        return None
    gt = read_groundtruth(folder / "truth.h5")
    try:
        plugin, params, inputs = _stage_inputs(man, "place")
    except (KeyError, OSError):
        return None
    fields = set(GroundContactPlacement.Params.__dataclass_fields__)
    out = {}
    for name, extra in (("default", {}), ("overrides", overrides)):
        prm = GroundContactPlacement.Params(**{k: v for k, v in {**params, **extra}.items() if k in fields})
        poses = GroundContactPlacement().run(inputs, prm, Context("place"))["poses"]
        v = np.asarray(poses["valid"], bool)
        frames = np.flatnonzero(v)
        along, _ = line_of_sight(gt, frames, np.asarray(gt["root_pos"])[frames, :2],
                                 np.asarray(poses["root_pos"])[frames, :2])
        sig = np.asarray(poses.get("placement_sigma", np.full(len(v), np.inf)))
        out[name] = {"los": float(np.mean(np.abs(along))), "placed": float(np.isfinite(sig[v]).mean())}
    return out


def _place_report(folders: list[Path], code: str, overrides: dict) -> int:
    print(f"placement/ground_contact again on the stored inputs of {code}: its parameters → with {overrides}")
    print("| scene | \|los\| cm | placed |")
    print("|---|---|---|")
    rows = []
    for p in folders:
        r = place_rows(p, code, overrides)
        if r is None:
            continue
        rows.append(r)
        a, b = r["default"], r["overrides"]
        print(f"| {p.name.rsplit('-', 1)[0]} | {100 * a['los']:.1f} → {100 * b['los']:.1f} | "
              f"{a['placed']:.2f} → {b['placed']:.2f} |")
    if not rows:
        print("no scene with the manifest's placement inputs")
        return 1
    for k in ("default", "overrides"):
        x = 100 * np.array([r[k]["los"] for r in rows])
        print(f"{k}: {len(x)} scenes, |los| cm median {np.median(x):.1f}, p90 {np.percentile(x, 90):.1f}, "
              f"worst {x.max():.1f}, mean {x.mean():.1f}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cache", default=str(ROOT / "cache"))
    ap.add_argument("--only", nargs="*", default=None, help="scene name prefixes")
    ap.add_argument("--code", default=None, help="code fingerprint of the manifests (default: the newest)")
    ap.add_argument("--by", choices=("none", "view", "scale"), default="none")
    ap.add_argument("--anchor", action="store_true", help="the detector again with anchor_refine off / on "
                    "(needs --code): the ground-anchor bias before / after")
    ap.add_argument("--place", nargs="*", default=None, metavar="NAME=VALUE",
                    help="placement/ground_contact again on each scene's stored inputs (needs --code), with its "
                    "parameters and with these (JSON values, e.g. fill_unplaced=false): the root's error "
                    "along the line of sight before / after")
    a = ap.parse_args(argv)
    root = Path(a.cache) / "stress" / "scenes"
    folders = sorted(p for p in root.iterdir() if p.is_dir() and (p / "truth.h5").is_file())
    if a.only:
        folders = [p for p in folders if any(p.name.startswith(o) for o in a.only)]
    if a.place is not None:
        if not a.code:
            ap.error("--place needs --code (the manifest whose placement inputs are used)")
        try:
            overrides = {k: json.loads(v) for k, v in (x.split("=", 1) for x in a.place)}
        except ValueError:
            ap.error(f"--place: NAME=VALUE with a JSON value, got {a.place}")
        return _place_report([p for p in folders if p.name.startswith("w")], a.code, overrides)
    if a.anchor:
        if not a.code:
            ap.error("--anchor needs --code (the manifest whose scene, persons and templates are used)")
        return _anchor_report([p for p in folders if p.name.startswith("w")], a.code)
    print("| scene | s_true | body_scale | n | dv px | dv/h | h_tmpl/h | hyp los cm | track los cm | "
          "track det cm | reg cm | init los cm | refine los cm |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    allb = []
    for p in folders:
        r = scene_rows(p, a.code)
        if r is None:
            continue
        b = r["bias"]
        allb.append(b)
        med = lambda x: float(np.median(x)) if len(x) else float("nan")  # noqa: E731
        print(f"| {r['scene']} | {r['s_true']:.3f} | {r['body_scale']:.3f} | {b['n']} | {med(b['dv']):+.1f} | "
              f"{med(b['dv_h']):+.3f} | {med(b['h_ratio']):.3f} | {100 * med(b['los']):+.1f} | "
              f"{100 * r['track_los']:+.1f} | {100 * r['det_los']:+.1f} | {100 * r['reg_los']:+.1f} | {100 * r['init_los']:+.1f} | {100 * r['refine_los']:+.1f} |")
        if a.by != "none":
            g = b[a.by]
            for v in np.unique(g):
                k = g == v
                print(f"|   {a.by} {v} | | | {int(k.sum())} | {med(b['dv'][k]):+.1f} | {med(b['dv_h'][k]):+.3f} | "
                      f"{med(b['h_ratio'][k]):.3f} | {100 * med(b['los'][k]):+.1f} | | | | | |")
    if allb:
        cat = {k: np.concatenate([b[k] for b in allb]) for k in ("dv", "dv_h", "h_ratio", "los")}
        print(f"\nall: n {len(cat['dv'])}, dv {np.median(cat['dv']):+.2f} px, dv/h {np.median(cat['dv_h']):+.4f}, "
              f"h_tmpl/h {np.median(cat['h_ratio']):.3f}, los {100 * np.median(cat['los']):+.1f} cm")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
