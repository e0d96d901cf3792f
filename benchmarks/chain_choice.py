"""The chain choice (which leg is in front, #15) re-run on stored stress runs, scored as the stress harness does.

For every walking scene with a stored run of the stress harness (``manifest-<code>.json`` in its scene
folder), the stages that decide and refine the chain — ``initializer/interpolate`` (the candidate chains),
``placement/ground_contact``, ``appearance/part_histograms`` and ``refiner/nelder_mead`` — run again in this
process with this checkout's code, on the stored artefacts of the stages above them (scene, detections,
person track, registration, link, background, motion model: their code is not what this measures, and
re-running them costs minutes a scene). The refined poses are scored by ``benchmarks/stress.py``'s
``score_scene`` (chain judged on the output's leg order at mid-stride, MPJPE over all frames), with the
stored run's diagnostics of the other stages.

Per scene it prints the chain chosen, the margin, whether ``left_right_ambiguous`` fired (and why), the
legs and MPJPE, and each candidate's screened evidence and leg order (the truth's verdict on every
candidate: what a calibration needs). ``--baseline A.json`` (a ``stress.py --json`` or this script's
``--json``) prints then -> now per scene.

Usage::

    nice -n 10 python benchmarks/chain_choice.py --cache CACHE --code 0b3f50c47861 [--only w32 w33 ...] \\
        [--json OUT.json] [--baseline BASE.json] [--set leg_switch_margin=0.1 ...]

Runs one scene at a time on one core (``KEYPOSE_FLOW_FRAME_JOBS=1`` is set); 15-60 s a scene.

``--margins`` runs nothing: it reads every stored run's chain choice (the ``refine`` artefact's ``chain``,
``chain_margin``, ``chain_margin_z``, ``chain_cues_disagree``), judges it with the stress harness's
``--rescore`` (right, wrong, lost), and prints the margins of the right and the wrong chains side by side and
what each ``ambiguity_margin`` × ``ambiguity_z`` × ``cue_agreement`` would warn (wrong chains warned and silent,
false alarms); ``--plot P.png`` draws margin against z (docs/figures/refine_chain_margins.png)::

    python benchmarks/chain_choice.py --cache /work/stress-cache --code fb5a8726afb8 --margins --plot m.png
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
os.environ.setdefault("KEYPOSE_FLOW_FRAME_JOBS", "1")
os.environ.setdefault("KEYPOSE_FLOW_JOBS", "1")

UPSTREAM = {"scene": "scene", "registration": "registration", "track": "link", "motion_model": "motion_model",
            "background": "background"}
RERUN = ("init", "place", "appearance", "refine")


def _value(text: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def run_scene(man_path: Path, overrides: dict) -> dict:
    """Re-run init -> place -> appearance -> refine on one stored run and score it (a stress row)."""
    import stress
    from keypose_flow.engine.stage import Context
    from keypose_flow.scenes.bundle import read_groundtruth
    from keypose_flow_plugins.appearance.part_histograms import PartHistograms
    from keypose_flow_plugins.initializer.interpolate import InterpolateInitializer
    from keypose_flow_plugins.placement.ground_contact import GroundContactPlacement
    from keypose_flow_plugins.refiner.nelder_mead import NelderMeadRefiner

    folder = man_path.parent
    man = json.loads(man_path.read_text())
    art = {k: stress._stage_artefact(man, v) for k, v in UPSTREAM.items()}
    missing = [k for k, v in art.items() if v is None]
    if missing:
        return {"name": folder.name.rsplit("-", 1)[0], "status": "not_run", "error": f"missing {missing}"}
    spec = stress.SceneSpec(**json.loads((folder / "spec.json").read_text()))
    t0 = time.perf_counter()
    init = InterpolateInitializer().run({"track": art["track"], "motion_model": art["motion_model"],
                                         "registration": art["registration"]},
                                        InterpolateInitializer.Params(), Context("init"))["poses"]
    place = GroundContactPlacement().run({"scene": art["scene"], "registration": art["registration"], "poses": init,
                                          "motion_model": art["motion_model"], "background": art["background"]},
                                         GroundContactPlacement.Params(), Context("place"))["poses"]
    app = PartHistograms().run({"scene": art["scene"], "registration": art["registration"], "poses": place,
                                "track": art["track"]}, PartHistograms.Params(), Context("appearance"))["appearance"]
    params = NelderMeadRefiner.Params(**overrides)
    ctx = Context("refine")
    poses = NelderMeadRefiner().run({"scene": art["scene"], "registration": art["registration"],
                                     "track": art["track"], "motion_model": art["motion_model"], "poses": place,
                                     "background": art["background"], "appearance": app}, params, ctx)["poses"]
    wall = time.perf_counter() - t0
    warnings = [d["code"] for sid, st in man.get("stages", {}).items() if sid not in RERUN
                for d in st.get("diagnostics", [])] + [d.code for d in ctx.diagnostics]
    truth = read_groundtruth(folder / "truth.h5")
    row = stress.score_scene(spec, truth, poses, art["track"], warnings, art["registration"],
                             stress.resize_factor(man))
    row.update(name=spec.name, split=spec.split, trial=spec.trial, camera=spec.camera, direction=spec.direction,
               person_px=spec.person_px, run_s=round(wall, 1), scene_dir=str(folder))
    if "chain" in poses:
        names = [str(n) for n in np.asarray(poses["chain_names"]).astype(str)]
        row.update(chain_choice=str(poses["chain"]), chain_margin=float(poses["chain_margin"]),
                   chain_ambiguous=bool(poses["chain_ambiguous"]),
                   chain_cues_disagree=bool(poses.get("chain_cues_disagree", False)),
                   chain_margin_z=float(poses.get("chain_margin_z", float("nan"))),
                   chain_evidence={n: float(e) for n, e in zip(names, poses["chain_evidence"]) if np.isfinite(e)})
        ru = poses.get("runner_up")
        if ru is not None:        # the truth's verdict on the runner-up the user also gets
            names15 = [str(n) for n in np.asarray(truth["marker_names"]).astype(str)]
            row["runner_up_legs"] = stress.leg_order_agreement(np.asarray(ru["markers"], float),
                                                               np.asarray(truth["markers"], float), names15,
                                                               np.asarray(ru["valid"], bool))[0]
    return row


def line(r: dict) -> str:
    if r.get("status") != "ok":
        return f"{r.get('name', '?')[:34]:34s} {r.get('status')} {r.get('error', '')}"
    verdict = ("lost" if r.get("lost") else "ok" if r.get("chain_ok") else
               "MIRROR (warned)" if r.get("warned_lr") else "MIRROR silent")
    why = " cues disagree" if r.get("chain_cues_disagree") else ""
    ev = " ".join(f"{k} {v:.3f}" for k, v in r.get("chain_evidence", {}).items())
    return (f"{r['name'][:34]:34s} {r['split']:5s} {verdict:15s} chose {r.get('chain_choice', '-'):14s} "
            f"margin {r.get('chain_margin', float('nan')):+.3f} warn {int(bool(r.get('warned_lr')))}{why:14s} "
            f"legs {r.get('legs_agree', float('nan')):.2f} MPJPE {r.get('mpjpe_mm', float('nan')):7.1f} mm | {ev}")


def counts(rows: list[dict]) -> str:
    ok = [r for r in rows if r.get("status") == "ok"]
    n = len(ok)
    c = sum(bool(r.get("chain_ok")) for r in ok)
    sil = sum(bool(r.get("silent_mirror")) for r in ok)
    war = sum(bool(r.get("mirror")) and bool(r.get("warned_lr")) for r in ok)
    lost = sum(bool(r.get("lost")) for r in ok)
    fa = sum(bool(r.get("chain_ok")) and bool(r.get("warned_lr")) for r in ok)
    mp = np.array([r["mpjpe_mm"] for r in ok if np.isfinite(r.get("mpjpe_mm", np.nan))])
    q = (f"MPJPE median {np.median(mp):.0f} / p90 {np.percentile(mp, 90):.0f} / worst {mp.max():.0f} mm"
         if len(mp) else "")
    return (f"chain correct {c}/{n}, silent mirrors {sil}, warned mirrors {war}, lost {lost}, "
            f"false alarms {fa}; {q}")


def stored_choice(man_path: Path) -> dict:
    """The chain choice of one stored run as its ``refine`` artefact records it (chain, margin, its z, whether
    the cues disagree, whether ``left_right_ambiguous`` fired), judged by the stress harness's ``--rescore``
    (``chain_ok``, ``mirror``, ``lost``, ``warned_lr``): nothing runs."""
    import stress

    folder = man_path.parent
    code = man_path.stem.split("-", 1)[1]
    spec = stress.SceneSpec(**json.loads((folder / "spec.json").read_text()))
    row = stress.measure_scene(spec, folder.parents[2], str(stress.DEFAULT_MOCAP), ROOT / "pipelines" / "walking.yaml",
                               code, rescore=True)
    ref = stress._stage_artefact(json.loads(man_path.read_text()), "refine") or {}
    if "chain" in ref:
        row.update(chain_choice=str(ref["chain"]), chain_margin=float(ref["chain_margin"]),
                   chain_margin_z=float(ref.get("chain_margin_z", np.nan)),
                   chain_cues_disagree=bool(ref.get("chain_cues_disagree", False)),
                   chain_ambiguous=bool(ref.get("chain_ambiguous", False)))
    return row


def verdict(r: dict) -> str:
    """``lost``, ``right`` or ``wrong`` (the output's leg in front, as the stress harness judges it)."""
    return "lost" if r.get("lost") else "right" if r.get("chain_ok") else "wrong"


def would_warn(r: dict, margin: float, z: float, cues: bool) -> bool:
    """Whether ``left_right_ambiguous`` fires on a stored choice under these thresholds (``ChainChoice.ambiguous``
    with ``rival_warns`` off): the margin below ``margin``, its z below ``z`` (NaN counts), or the cues
    disagreeing (with ``cues``). A choice with no runner-up (its margin NaN) never warns, as in
    ``ChainChoice.ambiguous``."""
    m, zz = r.get("chain_margin", np.nan), r.get("chain_margin_z", np.nan)
    if not np.isfinite(m):
        return False
    return bool(m < margin or not (zz >= z) or (cues and r.get("chain_cues_disagree", False)))


def margin_table(rows: list[dict], margins=(0.0, 0.05, 0.07, 0.1, 0.12, 0.15, 0.2), zs=(0.0, 1.0, 2.0)) -> str:
    """The margins of the right and the wrong chains side by side, and what each warning rule would warn."""
    ok = [r for r in rows if "chain_margin" in r]
    out = ["| scene | split | verdict | chain | margin | z | cues disagree | warned |", "|---|---|---|---|---|---|---|---|"]
    for r in sorted(ok, key=lambda r: r["chain_margin"]):
        out.append(f"| {r['name']} | {r['split']} | {verdict(r)} | {r['chain_choice']} | {r['chain_margin']:+.3f} | "
                   f"{r['chain_margin_z']:.2f} | {'yes' if r['chain_cues_disagree'] else ''} | "
                   f"{'yes' if r.get('warned_lr') else ''} |")
    out += ["", "| ambiguity_margin | ambiguity_z | cue_agreement | test: wrong warned | wrong silent | false alarms "
            "| train: wrong warned | wrong silent | false alarms |", "|---|---|---|---|---|---|---|---|---|"]
    for cues in (True, False):
        for z in zs:
            for m in margins:
                cells = []
                for split in ("test", "train"):
                    rs = [r for r in ok if r.get("split") == split and verdict(r) != "lost"]
                    w = [r["name"][:3] for r in rs if verdict(r) == "wrong" and would_warn(r, m, z, cues)]
                    s = [r["name"][:3] for r in rs if verdict(r) == "wrong" and not would_warn(r, m, z, cues)]
                    f = [r["name"][:3] for r in rs if verdict(r) == "right" and would_warn(r, m, z, cues)]
                    cells += [" ".join([str(len(x))] + x) for x in (w, s, f)]
                out.append(f"| {m:g} | {z:g} | {'on' if cues else 'off'} | " + " | ".join(cells) + " |")
    return "\n".join(out)


def margin_plot(rows: list[dict], path: str, margin: float = 0.15, z: float = 1.0, title: str = "") -> None:
    """The chain margin (nats per frame) against its z for every stored choice, right and wrong chains apart,
    the cues' disagreement marked, and the warning thresholds drawn."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ok = [r for r in rows if "chain_margin" in r and verdict(r) != "lost"]
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    style = {"right": dict(c="tab:blue", marker="o"), "wrong": dict(c="tab:red", marker="X", s=90)}
    for v in ("right", "wrong"):
        for cues in (False, True):
            rs = [r for r in ok if verdict(r) == v and bool(r["chain_cues_disagree"]) == cues]
            if not rs:
                continue
            x = np.array([r["chain_margin"] for r in rs])
            y = np.clip(np.nan_to_num(np.array([r["chain_margin_z"] for r in rs]), nan=-2.0), -2.0, 12.0)
            kw = dict(style[v])
            if cues:
                kw.update(facecolors="none", edgecolors=kw.pop("c"), linewidths=1.5)
            ax.scatter(x, y, label=f"{v} chain{', cues disagree' if cues else ''} ({len(rs)})", **kw)
            for r, xi, yi in zip(rs, x, y):
                if xi < 0.4 or v == "wrong":
                    ax.annotate(r["name"][:3], (xi, yi), fontsize=7, xytext=(3, 3), textcoords="offset points")
    ax.axvline(margin, color="grey", ls="--", lw=1, label=f"ambiguity_margin {margin:g}")
    ax.axhline(z, color="grey", ls=":", lw=1, label=f"ambiguity_z {z:g}")
    ax.set_xlabel("margin: runner-up minus winner, nats per frame (the winner's mirror)")
    ax.set_ylabel("margin in standard errors (z, clipped to [-2, 12])")
    ax.set_title(f"chain choice of {len(ok)} walking stress scenes (lost tracks left out){title}", fontsize=10)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cache", required=True, help="cache root whose stress/scenes hold the stored runs")
    ap.add_argument("--code", required=True, help="code fingerprint of the stored runs (manifest-<code>.json)")
    ap.add_argument("--only", nargs="*", default=[], help="scene name prefixes")
    ap.add_argument("--set", nargs="*", default=[], help="refiner parameters, key=value (JSON values)")
    ap.add_argument("--json", default="", help="write the rows here")
    ap.add_argument("--baseline", default="", help="a stress.py / chain_choice.py --json file: then -> now")
    ap.add_argument("--margins", action="store_true", help="run nothing: the stored runs' chain margins, right and "
                    "wrong chains side by side, and what each warning threshold would warn (a Markdown table)")
    ap.add_argument("--plot", default="", help="with --margins: also draw margin against z to this PNG")
    ap.add_argument("--plot-margin", type=float, default=0.15, help="the ambiguity_margin the plot draws (the "
                    "stored runs' setting)")
    ap.add_argument("--plot-z", type=float, default=1.0, help="the ambiguity_z the plot draws")
    a = ap.parse_args(argv)
    overrides = {k: _value(v) for k, v in (s.split("=", 1) for s in a.set)}
    paths = sorted(Path(p) for p in glob.glob(f"{a.cache}/stress/scenes/w*/manifest-{a.code}.json"))
    if a.only:
        paths = [p for p in paths if any(p.parent.name.startswith(o) for o in a.only)]
    if not paths:
        print(f"chain_choice: no stored run of code {a.code} under {a.cache}/stress/scenes", file=sys.stderr)
        return 2
    if a.margins:
        rows = [stored_choice(p) for p in paths]
        print(margin_table(rows))
        if a.plot:
            margin_plot(rows, a.plot, margin=a.plot_margin, z=a.plot_z, title=f": stored runs of code {a.code}")
        if a.json:
            Path(a.json).write_text(json.dumps(rows, indent=1, default=lambda o: o.item() if hasattr(o, "item")
                                               else str(o)))
        return 0
    base = {}
    if a.baseline:
        b = json.loads(Path(a.baseline).read_text())
        base = {r["name"]: r for r in (b["rows"] if isinstance(b, dict) else b)}
    print(f"chain_choice: {len(paths)} scenes, code {a.code}, overrides {overrides}, load "
          f"{os.getloadavg()[0]:.1f}", flush=True)
    rows = []
    for p in paths:
        r = run_scene(p, overrides)
        rows.append(r)
        print(line(r), flush=True)
        if r["name"] in base:
            print("    then: " + line(base[r["name"]]), flush=True)
        if a.json:
            Path(a.json).write_text(json.dumps(rows, indent=1, default=lambda o: o.item() if hasattr(o, "item")
                                               else str(o)))
    for split in ("test", "train"):
        rs = [r for r in rows if r.get("split") == split]
        if rs:
            print(f"{split} ({len(rs)}): {counts(rs)}")
            bs = [base[r["name"]] for r in rs if r["name"] in base]
            if bs:
                print(f"  then ({len(bs)}): {counts(bs)}")
    print(f"load {os.getloadavg()[0]:.1f} at the end")
    return 0


if __name__ == "__main__":
    sys.exit(main())
