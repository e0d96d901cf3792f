"""The refine stage alone on a pipeline run's cached inputs, this tree beside a baseline commit.

    python benchmarks/refine_stage.py --cache CACHE              # the newest walking run in CACHE/runs
    python benchmarks/refine_stage.py --cache CACHE --set edge_weight=2 --baseline ''   # this tree only
    python benchmarks/refine_stage.py --cache CACHE --baseline '' --variant image_every=1   # this tree, and
                                                                  # this tree with a parameter overridden

Reads a run manifest of ``keypose-flow run`` (the newest one under ``CACHE/runs`` with a ``refine`` stage,
or ``--manifest``), finds the artefacts that fed its refine stage (every input's content digest matched
to the upstream stage that produced it), and runs the same refiner plugin with the same parameters
(``--set NAME=VALUE`` overrides) in fresh worker processes: once on the package at ``--baseline``
(``git archive`` of ``keypose_flow`` and ``plugins`` put first on ``PYTHONPATH``, as
``benchmarks/objective.py`` does) and once on this tree, one after the other. Prints each run's CPU and
wall seconds, the peak resident memory of the stage's process and of its largest child (a forked child
counts the pages it shares with its parent too), the objective evaluations, the load average, and whether
the refined poses' content digest is the same (a speed change must not change the output). This is the
stage a ``--from refine`` rerun recomputes; the engine's own overhead (reading the inputs, storing the
output) is left out.
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from objective import BASELINE_REF, OBJECTIVE_FILES, baseline_tree, load  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def refine_inputs(manifest: Path, stage: str = "refine") -> tuple[str, dict, dict[str, str]]:
    """``(plugin id, params, {port: artefact path})`` of ``stage`` in a run manifest."""
    run = json.loads(Path(manifest).read_text())
    st = run["stages"].get(stage)
    if st is None:
        raise SystemExit(f"refine_stage: {manifest} has no stage {stage!r}")
    by_digest = {}
    for other in run["stages"].values():
        for out, dg in (other.get("digests") or {}).items():
            if out in (other.get("artefacts") or {}):
                by_digest[dg] = other["artefacts"][out]
    paths = {}
    for port, dg in st["key_inputs"]["inputs"].items():
        if dg not in by_digest:
            raise SystemExit(f"refine_stage: input {port!r} of {stage!r} ({dg[:12]}) was produced by no stage of "
                             f"{manifest}; rerun the pipeline")
        paths[port] = by_digest[dg]
    return st["plugin"], dict(st["key_inputs"]["params"]), paths


def newest_manifest(cache: Path) -> Path:
    runs = sorted((cache / "runs").glob("*.json"), key=lambda p: p.stat().st_mtime, reverse=True)
    for p in runs:
        try:
            if "refine" in json.loads(p.read_text()).get("stages", {}):
                return p
        except (OSError, ValueError):
            continue
    raise SystemExit(f"refine_stage: no run manifest with a refine stage under {cache / 'runs'}")


def worker(plugin: str, params: dict, paths: dict) -> dict:
    """Run the refiner once on the inputs; CPU/wall seconds and the output's digest."""
    import importlib

    import cv2
    import keypose_flow
    from keypose_flow.engine.h5store import read_artefact
    from keypose_flow.engine.hashing import digest_artefact
    from keypose_flow.engine.stage import Context

    cv2.setNumThreads(1)
    kind, name = plugin.split("/")
    mod = importlib.import_module(f"keypose_flow_plugins.{kind}.{name}")
    cls = next(v for v in vars(mod).values() if isinstance(v, type) and getattr(v, "kind", None) == kind
               and getattr(v, "name", None) == name)
    inputs = {}
    for port, p in paths.items():
        try:
            inputs[port] = read_artefact(p, lazy=False)
        except TypeError:
            inputs[port] = read_artefact(p)
    fields = set(getattr(cls.Params, "__dataclass_fields__", {}))
    prm = cls.Params(**{k: v for k, v in params.items() if k in fields})
    l0 = load()
    k0 = os.times()
    c0, w0 = time.process_time(), time.perf_counter()
    out = cls().run(inputs, prm, Context("refine"))
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    k1 = os.times()
    child = (k1.children_user - k0.children_user) + (k1.children_system - k0.children_system)
    import resource
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024           # MB (Linux: KiB)
    rss_child = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024  # the largest child's peak
    poses = out["poses"]
    import numpy as np
    arrays = {k: np.asarray(v, float).tolist() for k, v in poses.items()
              if isinstance(v, np.ndarray) and v.dtype.kind in "fiub"}
    return {"arrays": arrays, "package": str(Path(keypose_flow.__file__).resolve().parent), "cpu": cpu, "wall": wall,
            "child_cpu": child, "peak_mb": rss, "child_peak_mb": rss_child,
            "load": [l0[0], load()[0]], "n_evals": int(poses.get("n_evals", -1)),
            "screen_evals": int(poses.get("chain_screen_evals", 0)), "chain": str(poses.get("chain", "")),
            "digest": digest_artefact(poses)}


def run_worker(args: list[str], pythonpath: str | None, env_extra: dict | None = None) -> dict:
    env = dict(os.environ)
    env.update(env_extra or {})
    if pythonpath:
        env["PYTHONPATH"] = pythonpath + os.pathsep + env.get("PYTHONPATH", "")
    env.setdefault("OMP_NUM_THREADS", "1")
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
        path = f.name
    try:
        subprocess.run([sys.executable, __file__, "--worker", path] + args, check=True, env=env, cwd=ROOT)
        return json.loads(Path(path).read_text())
    finally:
        os.unlink(path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--cache", default=str(ROOT / "cache"), help="the engine cache of the run")
    ap.add_argument("--manifest", default="", help="run manifest (default: the newest with a refine stage)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="override a refiner parameter (JSON value)")
    ap.add_argument("--baseline", default=BASELINE_REF, help="git ref run beside this tree ('' skips it)")
    ap.add_argument("--only-objective", action="store_true", help="baseline = HEAD with only the objective's "
                    "files (benchmarks/objective.py OBJECTIVE_FILES) at --baseline: the other changes since then left in")
    ap.add_argument("--sequential", action="store_true", help="also this tree with KEYPOSE_FLOW_FRAME_JOBS=1 "
                    "(the chain choice's screening refinements one after the other in the stage's process)")
    ap.add_argument("--variant", action="append", default=[], metavar="NAME=VALUE",
                    help="also this tree with this parameter overridden (JSON value), in its own worker before "
                    "the plain run (repeat for more variants)")
    ap.add_argument("--worker", default="", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    manifest = Path(a.manifest) if a.manifest else newest_manifest(Path(a.cache))
    plugin, params, paths = refine_inputs(manifest)
    for s in a.set:
        k, v = s.split("=", 1)
        params[k] = json.loads(v)
    if a.worker:
        Path(a.worker).write_text(json.dumps(worker(plugin, params, paths)))
        return
    args = ["--manifest", str(manifest)] + [x for s in a.set for x in ("--set", s)]
    print(f"refine stage {plugin} of {manifest}; load average {load()[0]:.1f} {load()[1]:.1f} {load()[2]:.1f}")
    rows = []
    if a.baseline:
        import shutil
        tree = baseline_tree(a.baseline, OBJECTIVE_FILES if a.only_objective else None)
        try:
            label = f"HEAD, objective@{a.baseline}" if a.only_objective else f"baseline {a.baseline}"
            rows.append((label, run_worker(args, tree)))
        finally:
            shutil.rmtree(tree, ignore_errors=True)
    if a.sequential:
        rows.append(("this tree, 1 process", run_worker(args, None, {"KEYPOSE_FLOW_FRAME_JOBS": "1"})))
    for v in a.variant:
        json.loads(v.split("=", 1)[1]) if "=" in v else ap.error(f"--variant {v!r}: write NAME=VALUE")
        rows.append((f"this tree, {v}", run_worker(args + ["--set", v], None)))
    rows.append(("this tree", run_worker(args, None)))
    for name, r in rows:
        print(f"  {name:28s} CPU {r['cpu']:7.1f} s (+ {r.get('child_cpu', 0.0):4.1f} s in worker processes)  wall "
              f"{r['wall']:7.1f} s  peak RSS {r.get('peak_mb', float('nan')):.0f} MB (largest child "
              f"{r.get('child_peak_mb', float('nan')):.0f} MB)  evaluations {r['n_evals']} "
              f"(+{r['screen_evals']} screening), chain {r['chain']!r}, "
              f"load {r['load'][0]:.1f} -> {r['load'][1]:.1f}, poses digest {r['digest'][:12]}")
    if len(rows) >= 2:
        b, n = rows[0][1], rows[-1][1]
        tot = lambda r: r["cpu"] + r.get("child_cpu", 0.0)  # noqa: E731
        print(f"  first row -> this tree: CPU (all processes) x{tot(b) / tot(n):.2f}, wall x{b['wall'] / n['wall']:.2f}; "
              f"refined poses identical: {all(r['digest'] == n['digest'] for _, r in rows)}")
        import numpy as np
        diffs = []
        for k in sorted(set(b["arrays"]) & set(n["arrays"])):
            x, y = np.asarray(b["arrays"][k], float), np.asarray(n["arrays"][k], float)
            if x.shape != y.shape:
                diffs.append(f"{k} shape {x.shape} vs {y.shape}")
            elif not np.array_equal(x, y, equal_nan=True):
                diffs.append(f"{k} {np.nanmax(np.abs(x - y)):.1e}")
        print("  fields that differ (max |difference|): " + (", ".join(diffs) if diffs else "none"))


if __name__ == "__main__":
    main()
