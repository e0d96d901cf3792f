"""Regenerate docs/results.md (tables and pictures) by one command.

    python tools/make_results.py                  # everything (about an hour on 2 idle cores, cold cache,
                                                  # plus the stress worlds: about 1.5 h more)
    python tools/make_results.py --only stress --stress-json walk.json golf.json   # stress runs already made
    python tools/make_results.py --only accuracy timing   # some sections; the others keep their numbers
    python tools/make_results.py --only accuracy --seeds 0  # seed 0 of every scene; other seeds' rows kept
    python tools/make_results.py --quick          # short scenes, one seed: a smoke run of the tool
                                                  # (accuracy alone: 9 min at load 9 on 2 cores)

Sections (each stores its numbers in ``<cache>/results/<section>.json``, so a section can be rerun
alone and the page is always composed from the latest numbers of every section):

- ``accuracy``: walking_eval.yaml on 07_03 (circle) and 05_01 (straight), golf_eval.yaml on 64_08-64_10,
  seeds 0, 1, 2: mean and standard deviation over seeds of the evaluate stage's metrics; pictures of
  the first seed (trajectory, contact sheet, side view).
- ``stress``: the stress worlds of ``benchmarks/stress.py`` (walking 48 scenes, golf 24; scenes the
  settings were not chosen on, given as plain bundles): the distributions per split, the issues' targets on
  the test-trial scenes, golf per elevation, every scene in a fold-out. ``--stress-json FILE ...`` takes
  the ``--json`` files of harness runs already made (what the notes record) instead of running it.
- ``oracle``: the eval pipelines with detection, linking and registration replaced by the ground truth
  (diagnostic: how far the initialiser and refiner get from near-perfect key poses).
- ``experiments``: every ``pipelines/experiments/*.yaml`` through ``keypose-flow sweep``'s engine
  (tables as the sweep prints them, plus a mean over seeds per variant).
- ``timing``: walking.yaml (200 frames, 320x240) cold in a fresh cache, rerun from the cache, and
  ``--from refine``, each timed as a ``keypose-flow run`` subprocess; per-stage seconds.
- ``real``: golf_real.yaml on the real clip; its contact sheet and overlay video go to docs/figures/.

The accuracy section stores its rows after every run (an interrupted section keeps what it measured)
and, with ``--seeds``, replaces only the rows of those seeds; every row records the commit it was
measured on. The hand-written "Status" of docs/results.md (between ``<!-- status:begin -->`` and
``<!-- status:end -->``) is kept as it is. The page is reference-style: each section says what it
measures and the command that regenerates it; when and on which commit each section was measured is
listed once, at the end of the page.
"""
from __future__ import annotations

import argparse
import json
import logging
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
FIG = DOCS / "figures"
PIPES = ROOT / "pipelines"  # --pipelines changes it (e.g. to try the tool on stand-in pipelines)
SECTIONS = ("accuracy", "stress", "oracle", "experiments", "timing", "real")
STRESS = ROOT / "benchmarks" / "stress.py"
ORACLE_STAGES = ROOT / "tests" / "pipelines" / "stages"

WALK_SCENES = [("07_03 circle", {"scene.trial": "07_03", "scene.path": "circle"}),
               ("05_01 straight", {"scene.trial": "05_01", "scene.path": "straight"})]
GOLF_SCENES = [(t, {"scene.trial": t}) for t in ("64_08", "64_09", "64_10")]
SEEDS = (0, 1, 2)
TARGETS = {"walking": {"mpjpe_mm": 120.0, "root_dx_cm_mean": 10.0, "root_dy_cm_mean": 10.0,
                       "heading_deg_mean": 5.0},
           "golf": {"mpjpe_mm": 100.0}}
SHOWN = ["mpjpe_mm", "mpjpe_rel_mm", "root_dx_cm_mean", "root_dx_cm_std", "root_dy_cm_mean", "root_dy_cm_std",
         "heading_deg_mean", "heading_deg_std", "track_precision", "track_recall", "hyp_recall", "coverage",
         "registration_err_m_mean", "registration_err_m_max", "track_ground_err_m_mean", "track_ground_err_m_max"]

log = logging.getLogger("make_results")


# ----------------------------------------------------------------------------------------------- helpers
def _json_default(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


def _provenance() -> dict:
    """When and on which code a section was measured (the other stages change while we measure)."""
    def git(*args):
        try:
            return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True, timeout=20).stdout
        except (OSError, subprocess.TimeoutExpired):
            return ""
    dirty = [ln[3:] for ln in git("status", "--porcelain", "--untracked-files=no").splitlines()]
    try:
        load = round(os.getloadavg()[0], 1)
    except OSError:
        load = None
    return {"utc": time.strftime("%Y-%m-%d %H:%M", time.gmtime()), "commit": git("rev-parse", "--short", "HEAD").strip(),
            "dirty": [d for d in dirty if d.endswith(".py") or d.endswith(".yaml")][:20], "load": load}


def _provenance_text(p: dict | None) -> str:
    """``"2026-12-18 01:50 UTC, commit abc1234 (load 3.1)"`` for the provenance table at the end of the page."""
    if not p:
        return "—"
    dirty = f", uncommitted changes in {', '.join(p['dirty'])}" if p.get("dirty") else ""
    load = f" (load {p['load']})" if p.get("load") is not None else ""
    return f"{p['utc']} UTC, commit {p['commit']}{dirty}{load}"


def save_section(cache: Path, name: str, data: dict) -> None:
    d = cache / "results"
    d.mkdir(parents=True, exist_ok=True)
    (d / f"{name}.json").write_text(json.dumps(data, indent=1, default=_json_default))


def load_section(cache: Path, name: str) -> dict | None:
    p = cache / "results" / f"{name}.json"
    return json.loads(p.read_text()) if p.is_file() else None


class CliRun:
    """One ``keypose-flow run`` in a fresh subprocess, read back from its run manifest.

    A subprocess per run (not the engine's Python API in this long-lived process) so that a module edited
    while the tool runs is never executed stale under the new code's cache key.
    """

    def __init__(self, pipeline: Path, sets: dict, cache: Path, extra: list[str] = ()):
        from keypose_flow.engine.h5store import read_artefact
        self._read = read_artefact
        args = [str(pipeline), "--cache", str(cache)]
        for k, v in sets.items():  # values are YAML: quote strings ("07_03" is a base-60 int in YAML 1.1)
            args += ["--set", f"{k}={json.dumps(v)}"]
        with tempfile.TemporaryDirectory(prefix="kf-run-") as tmp:
            man = Path(tmp) / "manifest.json"
            self.wall_s, self.output, self.rc = _cli_run(args + ["--manifest", str(man), *extra], ROOT)
            self.manifest = json.loads(man.read_text()) if man.is_file() else {"stages": {}}
        self.stages = self.manifest.get("stages", {})
        self.ok = self.rc == 0
        self.failed = next((sid for sid, r in self.stages.items() if r.get("status") == "failed"), None)
        if self.failed:
            r = self.stages[self.failed]
            self.error = f"{self.failed} ({r.get('plugin')}): {str(r.get('error', ''))[:400]}"
        elif not self.ok:
            self.error = self.output[-600:]
        else:
            self.error = ""

    def seconds(self) -> dict[str, float]:
        return {sid: float(r.get("seconds", 0.0)) for sid, r in self.stages.items()}

    def artefact(self, stage_id: str, output: str | None = None) -> dict:
        arts = self.stages[stage_id]["artefacts"]
        return self._read(arts[output] if output else next(iter(arts.values())))


def _run(pipeline: Path, sets: dict, cache: Path) -> CliRun:
    res = CliRun(pipeline, sets, cache)
    if not res.ok:
        log.error("%s %s failed: %s", pipeline.name, sets, res.error)
    return res


def _fmt(x, nd=1):
    if x is None:
        return "—"
    if isinstance(x, float):
        if not np.isfinite(x):
            return "nan"
        return f"{x:.{nd}f}"
    return str(x)


def _mean_std(vals):
    v = np.array([x for x in vals if x is not None and np.isfinite(x)], float)
    if len(v) == 0:
        return None, None
    return float(v.mean()), float(v.std())


def _bytes(art: dict) -> bytes:
    return np.asarray(art["bytes"], np.uint8).tobytes()


# ------------------------------------------------------------------------------------------ accuracy
def _pictures(res, tag: str) -> dict[str, str]:
    """Contact sheet, side view and trajectory of one run into docs/figures/results_<tag>_*.png."""
    from keypose_flow.export.contact import contact_sheet, person_crops, pick_frames
    from keypose_flow.export.images import encode_png
    from keypose_flow.export.overlay import overlay_frames
    from keypose_flow.export.sideview import filmstrip, sideview_frames
    from keypose_flow.export.skeleton import camera_from_ground_homography, project_points

    out = {}
    FIG.mkdir(parents=True, exist_ok=True)
    scene = res.artefact("scene")
    poses = res.artefact("refine")
    reg = res.artefact("registration")
    gt = scene.get("groundtruth") or {}
    names = [str(n) for n in np.asarray(gt["marker_names"]).astype(str)]
    valid = np.asarray(poses["valid"], bool)
    idx = pick_frames(len(valid), 8, valid)
    R, t = camera_from_ground_homography(np.asarray(scene["K"], float), np.asarray(reg["H_ground"], float)[idx])
    ov = overlay_frames(np.asarray(scene["frames"])[idx], np.asarray(poses["markers"])[idx], scene["K"], R, t,
                        names, valid=valid[idx], gt_markers=np.asarray(gt["markers"])[idx], label=False)
    uv = project_points(scene["K"], R, t, np.asarray(gt["markers"])[idx])[0]
    crops = person_crops(ov, uv, size=(136, 102))
    p = FIG / f"results_{tag}_contact.png"
    p.write_bytes(encode_png(contact_sheet(crops, range(len(idx)), cols=8, thumb_width=102,
                                           labels=[f"t={i}" for i in idx])))
    out["contact"] = p.name
    sv = sideview_frames(np.asarray(poses["markers"]), names, np.asarray(poses["root_pos"])[:, :2], valid=valid,
                         heading=np.asarray(poses["heading"]), gt_markers=np.asarray(gt["markers"]),
                         size=(160, 120))
    p = FIG / f"results_{tag}_sideview.png"
    p.write_bytes(encode_png(filmstrip(sv, idx)))
    out["sideview"] = p.name
    if "trajectory" in res.stages:
        p = FIG / f"results_{tag}_trajectory.png"
        p.write_bytes(_bytes(res.artefact("trajectory", "image")))
        out["trajectory"] = p.name
    return out


def _row_key(r: dict) -> tuple:
    return r["activity"], r["scene"], r["seed"]


def section_accuracy(cache: Path, quick: bool, seeds=None, on_row=None) -> dict:
    """Every eval scene x seed; ``seeds`` a subset of SEEDS (default all; quick: the first).
    ``on_row(rows)`` is called after every run with the rows so far."""
    seeds = tuple(seeds) if seeds else (SEEDS[:1] if quick else SEEDS)
    extra = {"scene.n_frames": 80} if quick else {}
    rows = []
    for activity, pipe, scenes in (("walking", PIPES / "walking_eval.yaml", WALK_SCENES),
                                   ("golf", PIPES / "golf_eval.yaml", GOLF_SCENES)):
        for label, sets in scenes:
            for seed in seeds:
                s = {**sets, **extra, "scene.seed": seed}
                res = _run(pipe, s, cache)
                row = {"activity": activity, "scene": label, "seed": seed, "ok": bool(res.ok),
                       "wall_s": res.wall_s, "stage_seconds": res.seconds(), "measured": _provenance()}
                if res.ok:
                    row["metrics"] = res.artefact("evaluate")["metrics"]
                    if seed == SEEDS[0] and label == scenes[0][0]:  # pictures of one scene per activity
                        tag = f"{activity}_{label.replace(' ', '_')}"
                        try:
                            row["figures"] = _pictures(res, tag)
                        except Exception as e:  # a picture must not lose the numbers
                            log.exception("pictures of %s failed: %s", tag, e)
                else:
                    row["error"] = res.error
                rows.append(row)
                log.info("%s %s seed %d: %s", activity, label, seed,
                         {k: round(v, 1) for k, v in row.get("metrics", {}).items() if k in SHOWN[:7]})
                if on_row is not None:
                    on_row(rows)
    return {"rows": rows, "quick": quick}


def merge_rows(old: list[dict], new: list[dict]) -> list[dict]:
    """``old`` rows with those of ``new`` replaced (same activity, scene, seed) or added, in protocol order."""
    by = {_row_key(r): r for r in old}
    by.update({_row_key(r): r for r in new})
    order = {(a, lab, sd): i for i, (a, lab, sd) in enumerate(
        (a, lab, sd) for a, sc in (("walking", WALK_SCENES), ("golf", GOLF_SCENES)) for lab, _ in sc for sd in SEEDS)}
    return sorted(by.values(), key=lambda r: order.get(_row_key(r), len(order)))


def _accuracy_md(data: dict) -> list[str]:
    rows = data["rows"]
    L = []
    groups: dict[tuple, list] = {}
    for r in rows:
        groups.setdefault((r["activity"], r["scene"]), []).append(r)
    cols = ["mpjpe_mm", "mpjpe_rel_mm", "root_dx_cm_mean", "root_dy_cm_mean", "heading_deg_mean",
            "track_precision", "track_recall", "coverage"]
    head = ["activity", "scene", "seeds ok", "MPJPE mm", "rel. MPJPE mm", "|ΔX| cm", "|ΔY| cm", "heading °",
            "track P", "track R", "coverage"]
    L += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    per_act: dict[str, dict[str, list]] = {}
    for (act, scene), rs in groups.items():
        ok = [r for r in rs if r.get("metrics")]
        cells = [act, scene, f"{len(ok)}/{len(rs)}"]
        for c in cols:
            m, s = _mean_std([r["metrics"].get(c) for r in ok])
            nd = 2 if c in ("track_precision", "track_recall", "coverage") else 1
            cells.append("—" if m is None else f"{m:.{nd}f} ± {s:.{nd}f}")
            per_act.setdefault(act, {}).setdefault(c, []).extend(r["metrics"].get(c) for r in ok)
        L.append("| " + " | ".join(cells) + " |")
    L.append("")
    L.append("Mean ± standard deviation over seeds (the std inside each run, over frames, is in the per-run "
             "table below). Pose metrics cover the frames between the first and last retained detection "
             "(`coverage`).")
    L.append("")
    L.append("**Against the targets** (mean over every scene and seed of the activity):")
    L.append("")
    for act, tg in TARGETS.items():
        for k, lim in tg.items():
            m, _ = _mean_std(per_act.get(act, {}).get(k, []))
            verdict = "not measured" if m is None else ("met" if m <= lim else "**not met**")
            L.append(f"- {act} {k}: {_fmt(m)} (target ≤ {lim:g}) — {verdict}")
    L.append("")
    fails = [r for r in rows if not r.get("metrics")]
    if fails:
        L.append("Failed runs:")
        L.append("")
        for r in fails:
            L.append(f"- {r['activity']} {r['scene']} seed {r['seed']}: {r.get('error', '')[:300]}")
        L.append("")
    L.append("<details><summary>Per run</summary>")
    L.append("")
    h = ["activity", "scene", "seed"] + SHOWN
    L += ["| " + " | ".join(h) + " |", "|" + "---|" * len(h)]
    for r in rows:
        m = r.get("metrics", {})
        L.append("| " + " | ".join([r["activity"], r["scene"], str(r["seed"])]
                                   + [_fmt(m.get(k), 2 if "precision" in k or "recall" in k or k == "coverage" or "_m_" in k
                                           else 1) for k in SHOWN]) + " |")
    L += ["", "</details>", ""]
    figs = [(r["activity"], r["scene"], r["figures"]) for r in rows if r.get("figures")]
    for act, scene, f in figs:
        L.append(f"**{act} {scene}, seed 0**: reprojected estimate (colour: left green, right red) and "
                 "ground truth (grey); side view; ground-plane trajectory with headings and speed (Fig. 18).")
        L.append("")
        for k in ("contact", "sideview", "trajectory"):
            if k in f:
                L.append(f"![{act} {scene} {k}](figures/{f[k]})")
        L.append("")
    return L


# -------------------------------------------------------------------------------------------- oracle
def oracle_spec(pipeline: Path, every: int = 1) -> dict:
    """The eval pipeline with detection, linking and registration replaced by the ground truth
    (``tests/pipelines/stages/oracle.py``: true key-pose frames with 10 cm / 0.2 rad / 0.5σ noise), plus
    an evaluation of the initialisation: isolates the initialiser, background, appearance and refiner."""
    import yaml
    d = yaml.safe_load(pipeline.read_text())
    d["name"] = d.get("name", pipeline.stem) + "_oracle"
    d["plugin_paths"] = [str(ORACLE_STAGES)]
    st = d["stages"]
    for k in ("templates", "detect"):
        st.pop(k, None)
    st["registration"] = {"uses": "oracle/registration", "inputs": {"scene": "scene"}}
    st["link"] = {"uses": "oracle/track", "inputs": {"scene": "scene", "motion_model": "motion_model"},
                  "params": {"every": every}}
    st["evaluate"]["inputs"].pop("hypotheses", None)
    st.get("size", {}).get("inputs", {}).pop("hypotheses", None)     # golf: no detections, the size stays
    st["evaluate_init"] = {"uses": "evaluate/groundtruth", "inputs": {"scene": "scene", "poses": "init",
                                                                       "track": "link",
                                                                       "motion_model": "motion_model"}}
    return d


def section_oracle(cache: Path, quick: bool) -> dict:
    import yaml
    extra = {"scene.n_frames": 80} if quick else {}
    rows = []
    for activity, pipe, scenes in (("walking", PIPES / "walking_eval.yaml", WALK_SCENES),
                                   ("golf", PIPES / "golf_eval.yaml", GOLF_SCENES)):
        for label, sets in scenes:
            with tempfile.TemporaryDirectory(prefix="kf-oracle-") as tmp:
                spec = Path(tmp) / f"{pipe.stem}_oracle.yaml"
                spec.write_text(yaml.safe_dump(oracle_spec(pipe), sort_keys=False))
                res = _run(spec, {**sets, **extra, "scene.seed": 0}, cache)
            row = {"activity": activity, "scene": label, "ok": bool(res.ok), "wall_s": res.wall_s,
                   "stage_seconds": res.seconds()}
            if res.ok:
                row["init"] = res.artefact("evaluate_init")["metrics"]
                row["refine"] = res.artefact("evaluate")["metrics"]
            else:
                row["error"] = res.error
            rows.append(row)
            log.info("oracle %s %s: init %s refine %s", activity, label,
                     round(row.get("init", {}).get("mpjpe_mm", float("nan")), 1),
                     round(row.get("refine", {}).get("mpjpe_mm", float("nan")), 1))
    return {"rows": rows, "quick": quick}


def _oracle_md(d: dict) -> list[str]:
    L = ["The eval pipelines with the detector, linker and registration replaced by the ground truth (true "
         "key-pose frames and cameras; key-pose ground position, model-frame heading and α perturbed by 10 cm, 0.2 rad and "
         "0.5σ): what the initialiser and the refiner achieve from near-perfect detections. Seed 0.", "",
         "| activity | scene | stage | MPJPE mm | rel. MPJPE mm | |ΔX| cm | |ΔY| cm | heading ° | coverage |",
         "|---|---|---|---|---|---|---|---|---|"]
    for r in d["rows"]:
        if not r.get("ok"):
            L.append(f"| {r['activity']} | {r['scene']} | failed | {r.get('error', '')[:200]} | | | | | |")
            continue
        for stage in ("init", "refine"):
            m = r[stage]
            L.append(f"| {r['activity']} | {r['scene']} | {stage} | " + " | ".join(
                _fmt(m.get(k), 2 if k == "coverage" else 1) for k in
                ("mpjpe_mm", "mpjpe_rel_mm", "root_dx_cm_mean", "root_dy_cm_mean", "heading_deg_mean",
                 "coverage")) + " |")
    L.append("")
    return L


# --------------------------------------------------------------------------------------- experiments
def _num(v: str):
    try:
        return int(v)
    except ValueError:
        try:
            return float(v)
        except ValueError:
            return v


def section_experiments(cache: Path, quick: bool, names: list[str] | None = None, on_done=None) -> dict:
    """Every experiment through ``keypose-flow sweep`` in a subprocess; rows read from its CSV.
    ``on_done(partial)`` is called after each experiment (the tool stores the numbers so far)."""
    import csv

    import yaml
    from keypose_flow.engine.sweep import load_experiment

    out = {}
    for p in sorted((PIPES / "experiments").glob("*.yaml")):
        if p.stem.startswith("walking_eval") or (names and p.stem not in names):
            continue  # walking_eval_*.yaml are base pipelines, not experiments
        exp = load_experiment(p)
        with tempfile.TemporaryDirectory(prefix="kf-sweep-") as tmp:
            path = p
            if quick:  # one seed, short scenes: a copy of the experiment next to its base pipeline
                d = yaml.safe_load(p.read_text())
                d["base"] = str((p.parent / d["base"]).resolve())
                d.setdefault("set", {})["scene.n_frames"] = 80
                if "scene.seed" in (d.get("grid") or {}):
                    d["grid"]["scene.seed"] = [0]
                path = Path(tmp) / p.name
                path.write_text(yaml.safe_dump(d, sort_keys=False))
            csv_path = Path(tmp) / "table.csv"
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-m", "keypose_flow.cli", "sweep", str(path), "--cache", str(cache),
                                   "--csv", str(csv_path)], cwd=ROOT, capture_output=True, text=True)
            seconds = time.perf_counter() - t0
            rows = []
            if csv_path.is_file():
                with open(csv_path, newline="", encoding="utf-8") as f:
                    rows = [{k: _num(v) if v != "" else None for k, v in r.items()} for r in csv.DictReader(f)]
        table = [ln for ln in proc.stdout.splitlines() if ln.startswith("|")]
        out[p.stem] = {"table": table, "rows": rows, "metrics": list(exp.metrics_keys), "seconds": seconds,
                       "rc": proc.returncode, "stderr": proc.stderr[-1500:] if proc.returncode else "",
                       "measured": _provenance()}
        log.info("experiment %s: %d variants in %.0f s (rc %d)", p.stem, len(rows), seconds, proc.returncode)
        if on_done is not None:
            on_done(out)
    return out


def _strip_seed(label: str) -> str:
    """``"lam_on[scene.seed=1]"`` -> ``"lam_on"``; other grid settings stay in the label."""
    base, _, rest = label.partition("[")
    parts = [p for p in rest.rstrip("]").split(", ") if p and not p.startswith("scene.seed=")]
    return base + (f"[{', '.join(parts)}]" if parts else "")


def _variant_means(e: dict) -> dict[str, dict[str, float]]:
    """Mean of every metric per variant (over the seeds of the grid)."""
    by: dict[str, dict[str, list]] = {}
    for r in e["rows"]:
        if r.get("status") != "ok":
            continue
        for k in e["metrics"]:
            if isinstance(r.get(k), (int, float)):
                by.setdefault(_strip_seed(r["variant"]), {}).setdefault(k, []).append(r[k])
    return {v: {k: float(np.mean(x)) for k, x in d.items()} for v, d in by.items()}


_RUN_COLUMNS = ("status", "ran", "hit", "seconds")  # how a sweep ran (cache state), not what it measured


def _drop_run_columns(table: list[str]) -> list[str]:
    """A sweep's markdown table without the columns that depend on the cache state (ran, hit, seconds)."""
    if not table:
        return table
    head = [c.strip() for c in table[0].strip().strip("|").split("|")]
    keep = [i for i, c in enumerate(head) if c not in _RUN_COLUMNS]
    out = []
    for ln in table:
        cells = [c.strip() for c in ln.strip().strip("|").split("|")]
        if len(cells) != len(head):
            out.append(ln)
            continue
        out.append("| " + " | ".join(cells[i] for i in keep) + " |")
    return out


def _experiments_md(data: dict) -> list[str]:
    L = []
    for name, e in data.items():
        if name.startswith("_"):
            continue
        L += [f"### {name}", "", f"`keypose-flow sweep pipelines/experiments/{name}.yaml`", ""]
        L += _drop_run_columns(e["table"]) or ["*(no table: the sweep failed)*", "", "```",
                                               e.get("stderr", "")[-800:], "```"]
        means = _variant_means(e)
        if means and any(r.get("scene.seed") is not None for r in e["rows"]) and len(e["rows"]) > len(means):
            L += ["", "Mean over seeds:", ""]
            ks = e["metrics"]
            L += ["| variant | " + " | ".join(k.split("/")[-1] for k in ks) + " |", "|" + "---|" * (len(ks) + 1)]
            for v, d in means.items():
                L.append(f"| {v} | " + " | ".join(_fmt(d.get(k), 2) for k in ks) + " |")
        L.append("")
    return L


# -------------------------------------------------------------------------------------------- timing
def _cli_run(args: list[str], cwd: Path) -> tuple[float, str, int]:
    t0 = time.perf_counter()
    p = subprocess.run([sys.executable, "-m", "keypose_flow.cli", "run", *args], cwd=cwd, capture_output=True,
                       text=True)
    return time.perf_counter() - t0, p.stdout + p.stderr, p.returncode


def _manifest_seconds(path: Path) -> dict[str, dict]:
    m = json.loads(path.read_text())
    return {sid: {"plugin": s["plugin"], "status": s["status"], "seconds": s["seconds"]}
            for sid, s in m["stages"].items()}


def section_timing(cache: Path, quick: bool) -> dict:
    pipe = PIPES / "walking.yaml"
    extra = ["--set", "scene.n_frames=60"] if quick else []
    import yaml
    order = list((yaml.safe_load(pipe.read_text()) or {}).get("stages", {}))
    out = {"pipeline": os.path.relpath(pipe, ROOT), "frames": 60 if quick else 200, "cpus": os.cpu_count(),
           "order": order, "load": round(os.getloadavg()[0], 1) if hasattr(os, "getloadavg") else None}
    with tempfile.TemporaryDirectory(prefix="kf-timing-") as tmp:
        c = Path(tmp) / "cache"
        for label, more in (("cold", []), ("cached", []), ("from_refine", ["--from", "refine"])):
            man = Path(tmp) / f"{label}.json"
            wall, text, rc = _cli_run([str(pipe), "--cache", str(c), "--manifest", str(man), *extra, *more], ROOT)
            out[label] = {"wall_s": wall, "rc": rc}
            if man.is_file():
                out[label]["stages"] = _manifest_seconds(man)
            if rc != 0:
                out[label]["error"] = text[-2000:]
            log.info("timing %s: %.1f s (rc %d)", label, wall, rc)
    return out


def _timing_md(d: dict) -> list[str]:
    load = f", load average {d['load']} when it started" if d.get("load") is not None else ""
    L = [f"`keypose-flow run {d['pipeline']}`, {d['frames']} frames at 320×240, {d['cpus']} CPUs visible{load}: "
         "cold in a fresh cache, rerun from the cache, and `--from refine`, each a subprocess (interpreter "
         "start-up included). Wall times on a shared machine are upper bounds.", ""]
    targets = {"cold": 120.0, "cached": 2.0, "from_refine": 60.0}
    L += ["| run | wall s | target s | |", "|---|---|---|---|"]
    for k, lim in targets.items():
        if k in d:
            w = d[k]["wall_s"]
            ok = d[k]["rc"] == 0 and w <= lim
            L.append(f"| {k} | {w:.1f} | ≤ {lim:g} | {'met' if ok else '**not met**'}"
                     f"{'' if d[k]['rc'] == 0 else ' (failed)'} |")
    L.append("")
    if "cold" in d and "stages" in d["cold"]:
        L += ["Per stage (cold run):", "", "| stage | plugin | seconds | s/frame |", "|---|---|---|---|"]
        stages = d["cold"]["stages"]
        order = [s for s in d.get("order", []) if s in stages] + [s for s in stages if s not in d.get("order", [])]
        for sid in order:
            s = stages[sid]
            L.append(f"| {sid} | {s['plugin']} | {s['seconds']:.2f} | {s['seconds'] / d['frames']:.3f} |")
        tot = sum(s["seconds"] for s in stages.values())
        L.append(f"| **total** | | {tot:.2f} | {tot / d['frames']:.3f} |")
        L.append("")
    for k in ("cold", "cached", "from_refine"):
        if k in d and d[k].get("error"):
            L += [f"{k} failed:", "", "```", d[k]["error"][-1200:], "```", ""]
    return L


# -------------------------------------------------------------------------------------------- stress
def _stress_module():
    import importlib.util
    spec = importlib.util.spec_from_file_location("stress_bench", STRESS)
    mod = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("stress_bench", mod)
    spec.loader.exec_module(mod)
    return mod


def section_stress(cache: Path, quick: bool, json_files: list[str] | None = None) -> dict:
    """The stress worlds: ``benchmarks/stress.py --json`` of each activity (run here, or read from
    ``json_files``: files that harness wrote). Returns {activity: {"meta", "rows"}}."""
    out: dict = {}
    if json_files:
        for f in json_files:
            d = json.loads(Path(f).read_text())
            if "meta" not in d or "rows" not in d:
                raise SystemExit(f"make_results: --stress-json {f}: not a --json file of benchmarks/stress.py")
            out[d["meta"]["activity"]] = {"meta": d["meta"], "rows": d["rows"]}
        return out
    with tempfile.TemporaryDirectory(prefix="kf-stress-") as tmp:
        for act in ("walking", "golf"):
            js = Path(tmp) / f"{act}.json"
            args = [sys.executable, str(STRESS), "--activity", act, "--json", str(js)] + (["--quick"] if quick else [])
            t0 = time.perf_counter()
            p = subprocess.run(args, cwd=ROOT, capture_output=True, text=True)
            log.info("stress %s: rc %d in %.0f s", act, p.returncode, time.perf_counter() - t0)
            if p.returncode != 0 or not js.is_file():
                out[act] = {"error": (p.stdout + p.stderr)[-1500:]}
                continue
            d = json.loads(js.read_text())
            out[act] = {"meta": d["meta"], "rows": d["rows"]}
    return out


def _kept_stress(d: dict, old_body: str | None, old_prov: list[tuple[str, str, str]]) -> dict:
    """The stress section's activities that ``d`` has no numbers for keep the current page's subsection
    (``### Walking`` / ``### Golf``) and its ``stress <activity>`` provenance row: measuring one activity
    again (``--only stress --stress-json walk.json``) must not drop the other from the page."""
    out = dict(d)
    subs: dict[str, list[str]] = {}
    cur = None
    for ln in (old_body or "").splitlines():
        if ln.startswith("### "):
            cur = ln[4:].strip()
            subs[cur] = []
        if cur is not None:
            subs[cur].append(ln)
    for act, title in (("walking", "Walking"), ("golf", "Golf")):
        e = d.get(act)
        if (isinstance(e, dict) and ("meta" in e or "error" in e)) or title not in subs:
            continue
        lines = subs[title]
        while lines and lines[-1] == "":
            lines.pop()
        out[act] = {"kept_md": lines + [""], "kept_prov": [r for r in old_prov if r[0] == f"stress {act}"]}
    return out


def _stress_md(d: dict) -> list[str]:
    st = _stress_module()
    L = ["Scenes of our generator that no setting was chosen on, given to `pipelines/walking.yaml` / "
         "`pipelines/golf.yaml` as plain bundles through `source/video` (no ground truth reaches the "
         "pipeline); the design, the scores and the causes: `python benchmarks/stress.py --help` and "
         "[scenes.md](scenes.md). Settings are tuned on the train-trial scenes; the figures that count are "
         "the test-trial ones. Dated runs, with the per-scene comparison against earlier commits: "
         "[notes/](notes/).", ""]
    for act, title in (("walking", "Walking"), ("golf", "Golf")):
        e = d.get(act)
        if not e:
            continue
        if "kept_md" in e:      # not measured in this run: the page's subsection as it was
            L += e["kept_md"]
            continue
        L += [f"### {title}", ""]
        if "error" in e:
            L += ["**The harness failed**:", "", "```", e["error"][-1000:], "```", ""]
            continue
        m, rows = e["meta"], e["rows"]
        n_design = 48 if act == "walking" else 24
        L += [f"`{m['command']}`: {m['n']} of the {n_design} scenes of the design.", ""]
        dist = st.distributions(rows, act)
        L += st.targets_text(dist, act, markdown=True).splitlines() + [""]
        L += st.distribution_text(dist, act, markdown=True).splitlines() + [""]
        if act == "golf":
            L += ["Per camera elevation:", ""] + st.elevation_table(rows, markdown=True).splitlines() + [""]
        L += ["<details><summary>Per scene</summary>", "", *st.table(rows, act, markdown=True).splitlines(), "",
              "</details>", ""]
    return L


# ---------------------------------------------------------------------------------------------- real
def section_real(cache: Path, quick: bool) -> dict:
    from keypose_flow.export.images import decode_mp4, encode_mp4

    pipe = PIPES / "golf_real.yaml"
    res = _run(pipe, {}, cache)
    out = {"ok": bool(res.ok), "wall_s": res.wall_s, "stage_seconds": res.seconds()}
    if not res.ok:
        out["error"] = res.error
        return out
    FIG.mkdir(parents=True, exist_ok=True)
    (FIG / "results_golf_real_contact.png").write_bytes(_bytes(res.artefact("contact_sheet")))
    # the overlay at half size keeps docs/ small (the full-size one is in out/golf_real/)
    frames = decode_mp4(_bytes(res.artefact("overlay")))
    import cv2
    small = np.stack([cv2.resize(f, (f.shape[1] // 2, f.shape[0] // 2), interpolation=cv2.INTER_AREA)
                      for f in frames]) if frames.shape[1] > 300 else frames
    (FIG / "results_golf_real_overlay.mp4").write_bytes(encode_mp4(small, float(res.artefact("scene")["fps"])))
    tr = res.artefact("link")
    out["track_frames"] = np.asarray(tr["frame"]).tolist()
    hyp = res.artefact("detect")
    out["key_names"] = np.asarray(hyp["key_names"]).astype(str).tolist()
    out["track_keys"] = np.asarray(tr["key"]).tolist()
    return out


def _real_md(d: dict) -> list[str]:
    L = ["`keypose-flow run pipelines/golf_real.yaml` on ../shared/videos/golfdb_swing.mp4 (GolfDB "
         "test_video.mp4, McNally et al. 2019, CC BY-NC 4.0), camera from examples/golfdb_swing/camera.yaml.", ""]
    if not d.get("ok"):
        return L + [f"**Failed**: {d.get('error', '')[:600]}", ""]
    names = d.get("key_names", [])
    keys = [names[k] if 0 <= k < len(names) else str(k) for k in d.get("track_keys", [])]
    L += [f"Run time {d['wall_s']:.0f} s. Retained key poses: "
          + ", ".join(f"{k} at frame {f}" for k, f in zip(keys, d.get("track_frames", []))), "",
          "![golf real contact sheet](figures/results_golf_real_contact.png)", "",
          "Overlay video: [figures/results_golf_real_overlay.mp4](figures/results_golf_real_overlay.mp4)", ""]
    return L


# --------------------------------------------------------------------------------------------- page
SECTION_INFO = (
    ("accuracy", "Accuracy on the evaluation scenes", "_accuracy_md",
     "`pipelines/walking_eval.yaml` on 07_03 (circle) and 05_01 (straight), `pipelines/golf_eval.yaml` on "
     "64_08–64_10, seeds 0, 1, 2: the `evaluate` stage's metrics, mean ± standard deviation over seeds."),
    ("stress", "Stress worlds (scenes not tuned on)", "_stress_md",
     "`benchmarks/stress.py`: walking (48 scenes: every walking trial × camera static / follow / orbit / "
     "hand-held × direction side / 3-4 / toward / away × 60–250 px × identical left/right clothing × other "
     "body proportions and shading) and golf (24 scenes: 64_01–64_10 × elevation 5–35° × distance 4–9 m × "
     "facing left / right)."),
    ("oracle", "Diagnostic: the method downstream of perfect detections", "_oracle_md",
     "The same pipelines with detection, linking and registration replaced by the ground truth: how far the "
     "initialiser and the refiner get from near-perfect key poses."),
    ("experiments", "Experiments (the paper's ablations)", "_experiments_md",
     "Every `pipelines/experiments/*.yaml` through `keypose-flow sweep`."),
    ("timing", "Time", "_timing_md", "`pipelines/walking.yaml` end to end."),
    ("real", "The real golf clip", "_real_md", "`pipelines/golf_real.yaml` on the GolfDB clip."),
)


def _section_provenance(name: str, d: dict) -> list[tuple[str, str, str]]:
    """(what, command, measured) rows of the provenance table for one stored section."""
    cmd = f"`python tools/make_results.py --only {name}`"
    if name == "experiments":
        return [(f"experiment {k}", f"`python tools/make_results.py --only experiments --experiments {k}`",
                 _provenance_text(e.get("measured"))) for k, e in d.items() if not k.startswith("_")]
    if name == "stress":
        rows = []
        for act in ("walking", "golf"):
            e = d.get(act)
            if isinstance(e, dict) and "kept_prov" in e:
                rows += [tuple(r) for r in e["kept_prov"]]
                continue
            if not isinstance(e, dict) or "meta" not in e:
                continue
            m = e["meta"]
            load = f" (load {m['load_start']:.1f}–{m['load_end']:.1f})" if "load_start" in m else ""
            rows.append((f"stress {act}", f"`{m['command']}`", f"{m['utc']} UTC, commit {m['commit']}{load}"))
        return rows or [(name, cmd, _provenance_text(d.get("_provenance")))]
    if name == "accuracy":
        by_commit: dict[str, list] = {}
        for r in d.get("rows", []):
            p = r.get("measured") or d.get("_provenance")
            by_commit.setdefault(_provenance_text(p).split(" (load")[0] if p else "—", []).append(
                f"{r['scene'].split()[0]} s{r['seed']}")
        if len(by_commit) > 1:
            return [(f"accuracy: {', '.join(v)}", cmd, k) for k, v in by_commit.items()]
    return [(name, cmd, _provenance_text(d.get("_provenance")))]


_MEASURED = re.compile(r"^\*Measured (?P<utc>[^*]+?) UTC on commit (?P<commit>\w+)(?P<rest>[^*]*)\.\*$")


def _old_sections(page: str) -> dict[str, str]:
    """``## title`` -> body of the current page (the text until the next ``## ``)."""
    out, title, body = {}, None, []
    for ln in page.splitlines():
        if ln.startswith("## "):
            if title is not None:
                out[title] = "\n".join(body)
            title, body = ln[3:].strip(), []
        elif title is not None:
            body.append(ln)
    if title is not None:
        out[title] = "\n".join(body)
    return out


def _kept_section(name: str, body: str, skip: list[str]) -> tuple[list[str], list[tuple[str, str, str]]]:
    """A section the cache holds no numbers for keeps its text from the current page: its "Measured …"
    lines become provenance rows, the lines this tool writes itself (``skip``) are left out, and sweep
    tables lose their cache-state columns. Returns (lines, provenance rows)."""
    lines, prov, sub, table = [], [], name, []

    def flush():
        if table:
            lines.extend(_drop_run_columns(table) if name == "experiments" else table)
            table.clear()

    for ln in body.strip("\n").splitlines():
        if ln.startswith("### "):
            sub = f"experiment {ln[4:].strip()}"
        m = _MEASURED.match(ln.strip())
        if m:
            if not (name == "experiments" and sub == name):  # the section-wide line repeats the newest
                cmd = f"`python tools/make_results.py --only {name}`"
                if sub.startswith("experiment "):
                    cmd = f"`python tools/make_results.py --only experiments --experiments {sub.split()[1]}`"
                prov.append((sub, cmd, f"{m['utc']} UTC, commit {m['commit']}{m['rest']} (numbers kept from "
                                       "the previous page)"))
            continue
        if ln.strip() in skip:
            continue
        if ln.startswith("|"):
            table.append(ln)
            continue
        flush()
        lines.append(re.sub(r"^(`keypose-flow sweep [^`]+`) \(\d+ s\)$", r"\1", ln))
    flush()
    out = []
    for ln in lines:  # no runs of blank lines where "Measured" lines were
        if not (ln == "" and (not out or out[-1] == "")):
            out.append(ln)
    while out and out[-1] == "":
        out.pop()
    return out + [""], prov


def _old_provenance(page_sections: dict[str, str]) -> dict[str, list[tuple[str, str, str]]]:
    """Rows of the current page's provenance table by section name (what a kept section carries over)."""
    out: dict[str, list] = {}
    for ln in page_sections.get("Provenance", "").splitlines():
        cells = [c.strip() for c in ln.strip().strip("|").split("|")]
        if len(cells) != 3 or cells[0] in ("section", "---"):
            continue
        name = ("experiments" if cells[0].startswith("experiment ") else
                "stress" if cells[0].startswith("stress ") else cells[0].split(":")[0])
        out.setdefault(name, []).append(tuple(cells))
    return out


def compose(cache: Path) -> str:
    old = (DOCS / "results.md").read_text() if (DOCS / "results.md").is_file() else ""
    old_sections = _old_sections(old)
    old_prov = _old_provenance(old_sections)
    status = ""
    if "<!-- status:begin -->" in old and "<!-- status:end -->" in old:
        status = old.split("<!-- status:begin -->", 1)[1].split("<!-- status:end -->", 1)[0].strip("\n")
    L = ["# Results", "",
         "What the method achieves, measured by the pipelines in `pipelines/`. The scenes are synthetic "
         "(DESIGN.md's \"no inverse crime\" world: other body proportions, textured clothing, clutter, "
         "distractors, noise, blur, JPEG, a moving camera) and driven by the held-out CMU `test` trials, "
         "except the real golf clip. Every table below is written by `python tools/make_results.py` (about an "
         "hour on two idle cores, cold cache); `--only SECTION` reruns one section and keeps the others' "
         "numbers, `--quick` is a smoke run. When and on which code each section was measured: "
         "[Provenance](#provenance), at the end. Dated measurement notes: [notes/](notes/).",
         "", "## Status", "", "<!-- status:begin -->", status, "<!-- status:end -->", ""]
    paper = ["The paper's anchors: 158 mm mean 3-D joint error on HumanEva-II S4 (real video, monocular); "
             "Table I (circle walk, moving camera) X 11.8 cm, Y 14.9 cm, heading 6.2° with orientation linked "
             "to motion, 12.0 cm / 16.8 cm / 11.7° without. Ours are on synthetic scenes, so they are not a like-"
             "for-like comparison: the detector and refiner see cleaner silhouettes and exact intrinsics.", ""]
    prov = []
    for name, title, fn, what in SECTION_INFO:
        d = load_section(cache, name)
        L += [f"## {title}", "", what + f" Regenerate: `python tools/make_results.py --only {name}`.", ""]
        if name == "accuracy":
            L += paper
        if d is None and title in old_sections:
            body, p = _kept_section(name, old_sections[title],
                                    skip=[what + f" Regenerate: `python tools/make_results.py --only {name}`."]
                                    + [x for x in paper if x])
            L += body
            prov += p or old_prov.get(name, [])
            continue
        if d is None:
            L += ["*(not run yet: `python tools/make_results.py --only " + name + "`)*", ""]
            continue
        if d.get("quick"):
            L += ["*(quick mode: short scenes, one seed — not the reported protocol)*", ""]
        if d.get("partial"):
            L += [f"*(interrupted: {len(d.get('rows', []))} runs stored; the others were not measured)*", ""]
        if name == "stress":
            d = _kept_stress(d, old_sections.get(title), old_prov.get("stress", []))
        L += globals()[fn](d)
        prov += _section_provenance(name, d)
    L += ["## Provenance", "", "| section | command | measured |", "|---|---|---|"]
    L += [f"| {w} | {c} | {m} |" for w, c, m in prov]
    L.append("")
    return "\n".join(L) + "\n"


def main(argv=None) -> int:
    global PIPES, DOCS, FIG
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", nargs="*", choices=SECTIONS, default=list(SECTIONS))
    ap.add_argument("--experiments", nargs="*", help="only these experiment names (file stems)")
    ap.add_argument("--cache", default=str(ROOT / "cache"), help="engine cache (shared by every run)")
    ap.add_argument("--quick", action="store_true", help="short scenes and one seed (smoke run)")
    ap.add_argument("--seeds", nargs="*", type=int, choices=SEEDS,
                    help="accuracy: only these seeds (the stored rows of the other seeds are kept)")
    ap.add_argument("--pipelines", default=str(PIPES), help="folder of the pipelines and experiments/")
    ap.add_argument("--docs", default=str(DOCS), help="where results.md and figures/ are written")
    ap.add_argument("--compose-only", action="store_true", help="rewrite docs/results.md from stored numbers")
    ap.add_argument("--stress-json", nargs="*", default=None, metavar="FILE",
                    help="stress: the --json files of benchmarks/stress.py runs (walking and/or golf) to show "
                    "instead of running the harness; an activity not given keeps what the page shows")
    a = ap.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")
    cache = Path(a.cache).resolve()
    PIPES, DOCS = Path(a.pipelines).resolve(), Path(a.docs).resolve()
    FIG = DOCS / "figures"
    os.chdir(ROOT)  # pipelines resolve out/ and ../shared from the repository root
    if not a.compose_only:
        for s in a.only:
            t0 = time.perf_counter()
            if s == "experiments":
                old = (load_section(cache, s) or {}) if a.experiments else {}

                def merged(partial, old=old):
                    d = {**old, **partial}
                    d.pop("quick", None)
                    d["_provenance"] = _provenance()
                    return d

                data = section_experiments(cache, a.quick, a.experiments,
                                           on_done=lambda part: save_section(cache, "experiments", merged(part)))
                data = merged(data)
            elif s == "accuracy":
                old_rows = (load_section(cache, s) or {}).get("rows", []) if a.seeds else []

                def partial(rows, old_rows=old_rows):  # keep what was measured if the run is interrupted
                    save_section(cache, "accuracy", {"rows": merge_rows(old_rows, rows), "quick": a.quick,
                                                     "partial": True, "_provenance": _provenance()})

                data = section_accuracy(cache, a.quick, a.seeds, on_row=partial)
                data["rows"] = merge_rows(old_rows, data["rows"])
            elif s == "stress":
                # with --stress-json, an activity not given keeps what the page shows (compose keeps its
                # subsection and provenance row), whatever this checkout's cache holds
                data = section_stress(cache, a.quick, a.stress_json)
            else:
                data = {"oracle": section_oracle, "timing": section_timing,
                        "real": section_real}[s](cache, a.quick)
            if s != "experiments":
                data.setdefault("quick", a.quick)
            data["_provenance"] = _provenance()
            save_section(cache, s, data)
            log.info("section %s done in %.0f s", s, time.perf_counter() - t0)
    (DOCS / "results.md").write_text(compose(cache))
    log.info("wrote %s", DOCS / "results.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
