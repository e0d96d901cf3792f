"""Benchmark of whole pipeline runs (issue 18): cold, cached, ``--from refine``, and how time and memory
grow with the number of frames, each beside a baseline measured in the same run.

    python benchmarks/pipeline.py                        # cheap form: 100 frames, trend 50 100
    python benchmarks/pipeline.py --frames 200 --trend 100 200 400 800 \
        --baseline-python /path/to/venv-of-the-old-code/bin/python      # the full form (issue 18)
    python benchmarks/pipeline.py --keep                 # keep the cache folders (printed)

Every measured run is a fresh process on a fresh (or the named) cache.

- **cold**: the default run (independent stages in threads, per-frame work over the cores) beside
  today's sequential code path in the same code (``KEYPOSE_FLOW_JOBS=1 KEYPOSE_FLOW_FRAME_JOBS=1``),
  and, with ``--baseline-python``, the same pipeline run by another installation (e.g. the code before
  the speed work). The stage digests of the runs are compared: speed must not change an output.
- **cached**: ``keypose-flow run`` on the warm cache, timed from outside (median of ``--repeats``, CPU =
  the child's user + system), with and without bytecode files (``PYTHONDONTWRITEBYTECODE``), beside the
  baseline installation's cached rerun on its own warm cache; with the heaviest imports
  (``-X importtime``).
- **--from refine**: default and sequential.
- **trend**: cold runs at each ``--trend`` frame count, one stage at a time (``KEYPOSE_FLOW_JOBS=1``) so
  each stage's peak memory is its own: per stage wall s / CPU s / peak MB, and the MB per frame.

Per-stage figures come from a worker process (``--worker``) that runs
``keypose_flow.engine.runner.run_pipeline`` on ``pipelines/walking.yaml`` (``--set scene.n_frames=N``)
and records, per stage, wall and CPU seconds (``time.process_time`` of the process: with stages in
parallel, a stage's CPU includes what ran beside it, and worker processes' CPU is not counted — the
run's total CPU includes them) and the peak resident memory while the stage ran (``VmHWM``, reset at
each stage's start; meaningful per stage only with one stage at a time).

- **long clip** (``--long 800 15000``): a cheap pipeline (``LONG_STAGES``: a static-camera synthetic
  source without effects or distractors, ``registration/static``, ``background/static_median``) at
  each frame count, one stage at a time, streamed (frames, true backgrounds and masks written and read
  in chunks: ``keypose_flow/engine/arrays.py``) beside today's path, i.e. the same pipeline with
  ``KEYPOSE_FLOW_LAZY_MB`` above the clip's size (every array in memory) and, with
  ``--baseline-python``, the baseline installation, at the frame counts up to ``--long-baseline-max``
  (today's path at 15,000 frames would need ~8 GB for the scene alone; it is extrapolated, not run).
  Digests of the streamed and in-memory runs are compared at every frame count both ran.

The machine is shared: the load average is printed beside every figure.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PIPELINE = ROOT / "pipelines" / "walking.yaml"


def _hwm_mb() -> float:
    """Peak resident memory of this process since the last reset, MB (Linux)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _reset_hwm() -> bool:
    try:
        Path("/proc/self/clear_refs").write_text("5")
        return True
    except OSError:
        return False


def worker(args) -> int:
    """Run the pipeline in this process and print one JSON line of per-stage figures."""
    try:    # as this installation's command line does before numpy loads (a baseline may not have it)
        from keypose_flow.parallel import limit_blas_threads
    except ImportError:
        limit_blas_threads = None
    if limit_blas_threads is not None and not os.environ.get("KPF_BENCH_NO_BLAS_LIMIT"):
        limit_blas_threads()
    try:    # as this installation's command line does before numpy loads (a baseline may not have it)
        from keypose_flow.cli import no_numpy_hugepages
        no_numpy_hugepages()
    except ImportError:
        pass
    t_imp = time.perf_counter()
    from keypose_flow.engine.runner import run_pipeline
    import_s = time.perf_counter() - t_imp
    stages: dict[str, dict] = {}
    marks: dict[str, tuple[float, float]] = {}
    can_reset = _reset_hwm()

    def on_event(event, rec):
        sid = rec.id
        if event == "start":
            if can_reset:
                _reset_hwm()
            marks[sid] = (time.perf_counter(), time.process_time())
        elif event == "done" and sid in marks:
            w0, c0 = marks.pop(sid)
            stages[sid] = {"wall": time.perf_counter() - w0, "cpu": time.process_time() - c0,
                           "peak_mb": _hwm_mb(), "status": rec.status}
            print("KPF_STAGE " + json.dumps({"stage": sid, **stages[sid], "load": os.getloadavg()[0],
                                             "time": time.strftime("%H:%M:%S")}), flush=True)

    sets = ([f"scene.n_frames={args.n_frames}"] if args.n_frames > 0 else []) + list(args.set or [])
    w0, c0 = time.perf_counter(), time.process_time()
    pipeline = Path(args.pipeline) if args.pipeline else PIPELINE
    res = run_pipeline(str(pipeline), sets=sets, cache_dir=args.cache, from_=args.from_,
                       on_event=on_event, base_dir=str(pipeline.parents[1]))
    disk = sum(f.stat().st_size for f in Path(args.cache).rglob("*.h5")) / 2 ** 20 if args.cache else 0.0
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    for sid, rec in res.records.items():
        if rec.status == "failed":
            print(f"stage {sid} failed: {rec.error}\n{rec.traceback}", file=sys.stderr, flush=True)
    for sid, rec in res.records.items():
        stages.setdefault(sid, {"wall": rec.seconds, "cpu": float("nan"), "peak_mb": float("nan"),
                                "status": rec.status})
    try:    # the per-frame worker processes (joblib/loky) exit here, so their CPU counts as the children's
        from joblib.externals.loky import reusable_executor
        if getattr(reusable_executor, "_executor", None) is not None:   # only a pool that was started
            reusable_executor._executor.shutdown(wait=True)
    except Exception:  # noqa: BLE001 - no pool was started, or another joblib: nothing to count
        pass
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    digests = {sid: rec.digests for sid, rec in res.records.items()}
    mpjpe = None
    if "evaluate" in res.records and res.ok:
        try:
            mpjpe = float(res.artefact("evaluate")["metrics"]["mpjpe_mm"])
        except (KeyError, TypeError, ValueError):
            mpjpe = None
    # with VmHWM reset at each stage's start, the process's maxrss is the last stage's peak: the run's
    # peak is the largest stage peak
    peak = max([resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0] +
               [s["peak_mb"] for s in stages.values() if s["peak_mb"] == s["peak_mb"]])
    out = {"ok": bool(res.ok), "wall": wall, "cpu": cpu, "import_s": import_s,
           "cpu_children": children.ru_utime + children.ru_stime, "digests": digests, "mpjpe_mm": mpjpe,
           "peak_mb": peak, "cache_mb": disk,
           "per_stage_peak": can_reset, "order": list(res.pipeline.order), "stages": stages}
    print("KPF_BENCH " + json.dumps(out))
    return 0 if res.ok else 1


SEQUENTIAL = {"KEYPOSE_FLOW_JOBS": "1", "KEYPOSE_FLOW_FRAME_JOBS": "1"}
#: the long-clip pipeline: every stage that reads or writes whole frame stacks, with a cheap source
LONG_STAGES = {
    "scene": {"uses": "source/synthetic",
              "params": {"activity": "walking", "driver": "model", "width": 320, "height": 240,
                         "path": "circle", "radius": 2.0, "camera": "static", "noise": 0.0, "blur": 0.0,
                         "jpeg": 0.0, "shadow": 0.0, "lighting": 0.0, "n_distractors": 0, "n_boxes": 2,
                         "n_walls": 1, "seed": 0}},
    "registration": {"uses": "registration/static", "inputs": {"scene": "scene"}},
    "background": {"uses": "background/static_median", "inputs": {"scene": "scene"}},
}


#: the long walking pipeline: ``pipelines/walking.yaml``'s stages up to ``appearance`` on a cheap scene (the
#: long clip's static camera without effects, so ``registration/static`` stands for the homography chain);
#: the refiner and the exports are left out (minutes of CPU per 1,000 frames; not whole-clip holders of
#: this work). Every stage that reads or writes whole frame stacks is in it: the scene, the person
#: tracker, the detector, the mosaic background, the ground contact (person masks and the person-free
#: background) and the appearance histograms.
WALKING_LONG_SCENE = dict(LONG_STAGES["scene"]["params"])
WALKING_LONG_UNTIL = "appearance"


def walking_long_pipeline(folder: Path, until: str = WALKING_LONG_UNTIL) -> Path:
    """Write the long walking pipeline YAML into ``folder``: walking.yaml's stages up to ``until`` (and
    what they need), the scene and the registration swapped for the cheap ones."""
    import yaml
    spec = yaml.safe_load(PIPELINE.read_text())["stages"]
    spec["scene"] = {"uses": "source/synthetic", "params": dict(WALKING_LONG_SCENE)}
    spec["registration"] = {"uses": "registration/static", "inputs": {"scene": "scene"}}
    need, todo = set(), [until]
    while todo:
        sid = todo.pop()
        if sid not in need:
            need.add(sid)
            todo += list((spec[sid].get("inputs") or {}).values())
    stages = {sid: st for sid, st in spec.items() if sid in need}
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / "walking_long.yaml"
    p.write_text(yaml.safe_dump({"name": "walking_long", "stages": stages}, sort_keys=False))
    return p


def long_pipeline(folder: Path) -> Path:
    """Write the long-clip pipeline YAML into ``folder`` (no plugin paths: bundled stages only)."""
    import yaml
    folder.mkdir(parents=True, exist_ok=True)
    p = folder / "long_clip.yaml"
    p.write_text(yaml.safe_dump({"name": "long_clip", "stages": LONG_STAGES}, sort_keys=False))
    return p


def _load() -> str:
    return f"load {os.getloadavg()[0]:.1f}"


def run_worker(n_frames: int, cache: Path, from_: str | None = None, sets=(), env: dict | None = None,
               python: str | None = None, pipeline: Path | None = None) -> dict:
    """One pipeline run in a fresh process; ``python`` another installation's interpreter (baseline)."""
    load0 = os.getloadavg()[0]
    cmd = [python or sys.executable, str(Path(__file__).resolve()), "--worker", "--n-frames", str(n_frames),
           "--cache", str(cache)]
    if pipeline is not None:
        cmd += ["--pipeline", str(pipeline)]
    elif python:
        cmd += ["--pipeline", str(_root_of(python) / "pipelines" / "walking.yaml")]
    if from_:
        cmd += ["--from", from_]
    for s in sets:
        cmd += ["--set", s]
    e = {**os.environ, **(env or {})}
    if python:      # the baseline installation runs its own code: not this checkout's
        e.pop("PYTHONPATH", None)
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT if not python else _root_of(python), env=e)
    for line in p.stdout.splitlines():
        if line.startswith("KPF_BENCH "):
            out = json.loads(line[len("KPF_BENCH "):])
            out["load"] = (load0 + os.getloadavg()[0]) / 2
            if not out["ok"]:
                raise RuntimeError(f"{' '.join(cmd)}: a stage failed:\n{p.stderr[-4000:]}")
            return out
    raise RuntimeError(f"worker failed ({p.returncode}):\n{p.stdout[-2000:]}\n{p.stderr[-4000:]}")


def _root_of(python: str) -> Path:
    """The repository an installation runs (where its ``keypose_flow`` package lives)."""
    out = subprocess.run([python, "-c", "import keypose_flow, pathlib; "
                          "print(pathlib.Path(keypose_flow.__file__).resolve().parents[1])"],
                         capture_output=True, text=True, check=True, cwd="/")   # not this checkout's
    return Path(out.stdout.strip())


def time_cli(args_list: list[str], repeats: int, env: dict | None = None, python: str | None = None,
             drop_env: tuple = ()) -> tuple[float, float, float]:
    """Median wall, median CPU (user + sys of the child) and max peak RSS (MB) of a CLI command
    (``python -m keypose_flow.cli``; one unmeasured run first writes bytecode files where allowed)."""
    cmd = [python or sys.executable, "-m", "keypose_flow.cli"] + args_list
    e = {k: v for k, v in {**os.environ, **(env or {})}.items() if k not in drop_env}
    cwd = ROOT if not python else _root_of(python)
    subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, env=e)
    walls, cpus, peak = [], [], 0.0
    for _ in range(repeats):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        w0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True, cwd=cwd, env=e)
        walls.append(time.perf_counter() - w0)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpus.append((r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime))
        peak = max(peak, r1.ru_maxrss / 1024.0)
        if p.returncode != 0:
            raise RuntimeError(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stderr[-3000:]}")
    return statistics.median(walls), statistics.median(cpus), peak


def heaviest_imports(args_list: list[str], n: int = 12, min_s: float = 0.015
                     ) -> tuple[float, list[tuple[str, str, float]]]:
    """Total import time (s) of a CLI command and its heaviest third-party imports made by
    first-party modules: ``(first-party module, imported module, cumulative s)``, heaviest first."""
    code = ("import sys; from keypose_flow.cli import main; sys.argv = ['keypose-flow'] + "
            f"{args_list!r}; sys.exit(main())")
    p = subprocess.run([sys.executable, "-X", "importtime", "-c", code], capture_output=True, text=True,
                       cwd=ROOT)
    rows = []
    for line in p.stderr.splitlines():
        if not line.startswith("import time:") or "|" not in line:
            continue
        parts = line[len("import time:"):].split("|")
        try:
            cum = int(parts[1]) / 1e6
        except ValueError:
            continue
        name = parts[2].rstrip()
        rows.append(((len(name) - len(name.lstrip())) // 2, name.strip(), cum))
    total = sum(c for d, _, c in rows if d == 0)
    first = ("keypose_flow", "keypose_flow_plugins")
    out = []
    for i, (d, name, cum) in enumerate(rows):     # -X importtime lists a module after its imports
        parent = next((rows[j][1] for j in range(i + 1, len(rows)) if rows[j][0] == d - 1), None)
        if cum >= min_s and parent and parent.startswith(first) and not name.startswith(first):
            out.append((parent, name, cum))
    return total, sorted(out, key=lambda r: -r[2])[:n]


def fmt_stage_table(results: list[tuple[str, dict]]) -> list[str]:
    order = []
    for _, r in results:
        for sid in r["order"]:
            if sid not in order:
                order.append(sid)
    head = "| stage | " + " | ".join(f"{name}: wall s / CPU s / peak MB" for name, _ in results) + " |"
    lines = [head, "|---|" + "---|" * len(results)]
    for sid in order:
        cells = []
        for _, r in results:
            s = r["stages"].get(sid)
            if s is None:
                cells.append("-")
            elif s["status"] in ("hit", "cached"):
                cells.append(f"hit {s['wall']:.2f}")
            else:
                cells.append(f"{s['wall']:.2f} / {s['cpu']:.2f} / {s['peak_mb']:.0f}")
        lines.append(f"| {sid} | " + " | ".join(cells) + " |")
    tot = " | ".join(f"**{r['wall']:.1f} / {r['cpu']:.1f} / {r['peak_mb']:.0f}**" for _, r in results)
    lines.append(f"| total (in process, after {results[0][1]['import_s']:.2f} s of imports) | {tot} |")
    return lines


def _same_digests(a: dict, b: dict) -> str:
    """'equal' or the stages whose output digests differ between two runs."""
    diff = sorted(s for s in set(a["digests"]) & set(b["digests"]) if a["digests"][s] != b["digests"][s])
    return "equal (every stage)" if not diff else "DIFFER: " + ", ".join(diff)


def _total(r: dict) -> str:
    return f"{r['wall']:.1f} s wall, {r['cpu'] + r.get('cpu_children', 0.0):.1f} s CPU, peak {r['peak_mb']:.0f} MB"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--n-frames", type=int, default=100, dest="n_frames", help=argparse.SUPPRESS)
    ap.add_argument("--from", dest="from_", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--set", action="append", help=argparse.SUPPRESS)
    ap.add_argument("--pipeline", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--cache", default=None, help="cache root (default: a new temporary folder)")
    ap.add_argument("--frames", type=int, default=100, help="frames of the cold/cached/--from refine runs")
    ap.add_argument("--trend", type=int, nargs="*", default=[50, 100],
                    help="frame counts of the memory/time trend (cold runs, one stage at a time)")
    ap.add_argument("--repeats", type=int, default=5, help="cached CLI reruns (median)")
    ap.add_argument("--baseline-python", default=None, metavar="PYTHON",
                    help="the interpreter of another installation (e.g. a venv of the code before the speed "
                         "work) whose cold and cached runs are measured beside this code's")
    ap.add_argument("--keep", action="store_true", help="keep the cache folders")
    ap.add_argument("--long", type=int, nargs="*", default=[], metavar="N",
                    help="frame counts of the long-clip runs (LONG_STAGES), e.g. 200 800 15000")
    ap.add_argument("--long-baseline-max", type=int, default=800, metavar="N",
                    help="today's path (in memory, and the baseline installation) runs the long clip (and "
                         "the baseline the long walking pipeline) up to this many frames")
    ap.add_argument("--skip-walking", action="store_true",
                    help="only the long-clip runs (no cold/cached/--from refine/trend of walking.yaml)")
    ap.add_argument("--walking-long", type=int, nargs="*", default=[], metavar="N",
                    help="frame counts of the long walking pipeline (walking.yaml up to appearance on a cheap "
                         "scene, one stage at a time), beside --baseline-python's installation, e.g. 200 800 1600")
    ap.add_argument("--video-long", type=int, nargs="*", default=[], metavar="N",
                    help="frame counts of source/video alone on the long clip written as a video (read_video, "
                         "the person track, the resize), beside --baseline-python's installation")
    ap.add_argument("--walking-long-until", default=WALKING_LONG_UNTIL, metavar="STAGE",
                    help="the long walking pipeline's last stage (default appearance; refine adds the refiner)")
    ap.add_argument("--cached-only", action="store_true",
                    help="one cold default run of walking.yaml (--frames) to warm a cache, then only the fully "
                         "cached reruns (and the baseline installation's, with --baseline-python)")
    args = ap.parse_args(argv)
    if args.worker:
        return worker(args)
    if args.cached_only:
        root = Path(args.cache) if args.cache else Path(tempfile.mkdtemp(prefix="kpf_pipeline_bench_"))
        print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} (2 cores shared); "
              f"{os.cpu_count()} CPUs; nice {os.nice(0)}")
        try:
            rel = str(PIPELINE.relative_to(ROOT))
            warm = run_worker(args.frames, root / "par")
            print(f"\nwarm-up: cold default run of {rel}, {args.frames} frames: {_total(warm)}, load {warm['load']:.1f}")
            if args.baseline_python:
                b = run_worker(args.frames, root / "base", python=args.baseline_python)
                print(f"baseline installation's warm-up: {_total(b)}; stage digests {_same_digests(warm, b)}")
            cached_runs(args, root, args.frames, rel)
        finally:
            if not args.keep and not args.cache:
                shutil.rmtree(root, ignore_errors=True)
        print(f"\nload average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        return 0
    if args.skip_walking:
        root = Path(args.cache) if args.cache else Path(tempfile.mkdtemp(prefix="kpf_pipeline_bench_"))
        print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} (2 cores shared); "
              f"{os.cpu_count()} CPUs; nice {os.nice(0)}")
        try:
            if args.long:
                long_runs(args, root)
            if args.walking_long:
                walking_long_runs(args, root)
            if args.video_long:
                video_long_runs(args, root)
        finally:
            if not args.keep and not args.cache:
                shutil.rmtree(root, ignore_errors=True)
        print(f"\nload average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
        return 0

    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} (2 cores shared); "
          f"{os.cpu_count()} CPUs; nice {os.nice(0)}")
    root = Path(args.cache) if args.cache else Path(tempfile.mkdtemp(prefix="kpf_pipeline_bench_"))
    n = args.frames
    rel = str(PIPELINE.relative_to(ROOT))
    try:
        print(f"\n== cold: {rel} with {n} frames (scene.n_frames={n}), fresh caches under {root} ==")
        seq = run_worker(n, root / "seq", env=SEQUENTIAL)
        par = run_worker(n, root / "par")
        runs = [("sequential (KEYPOSE_FLOW_JOBS=1 FRAME_JOBS=1)", seq), ("default (parallel)", par)]
        base = None
        if args.baseline_python:
            base = run_worker(n, root / "base", python=args.baseline_python)
            runs.append(("baseline installation", base))
        for line in fmt_stage_table(runs):
            print(line)
        print()
        for name, r in runs:
            print(f"cold, {name}: {_total(r)}; MPJPE {r['mpjpe_mm']} mm; load {r['load']:.1f}")
        print(f"speed-up of the default over the sequential path: {seq['wall'] / par['wall']:.2f}x wall")
        print(f"stage digests, default vs sequential: {_same_digests(par, seq)}")
        if base is not None:
            print(f"stage digests, default vs baseline installation: {_same_digests(par, base)}")

        cached_runs(args, root, n, rel)

        print("\n== --from refine (refine and everything downstream recomputed) ==")
        fr_par = run_worker(n, root / "par", from_="refine")
        fr_seq = run_worker(n, root / "seq", from_="refine", env=SEQUENTIAL)
        for line in fmt_stage_table([("sequential", fr_seq), ("default", fr_par)]):
            print(line)
        print(f"--from refine, default: {_total(fr_par)}, load {fr_par['load']:.1f}; sequential: "
              f"{_total(fr_seq)}, load {fr_seq['load']:.1f}")

        if args.trend:
            print("\n== frames trend (cold, fresh cache each, one stage at a time: per-stage peaks) ==")
            trend = []
            for m in args.trend:
                trend.append((f"{m} frames", seq if m == n else run_worker(m, root / f"trend{m}", env=SEQUENTIAL)))
            for line in fmt_stage_table(trend):
                print(line)
            print("\n| frames | wall s | CPU s | peak MB | MB per frame above the smallest | load |")
            print("|---|---|---|---|---|---|")
            m0, r0 = args.trend[0], trend[0][1]
            for m, (_, r) in zip(args.trend, trend):
                slope = (r["peak_mb"] - r0["peak_mb"]) / (m - m0) if m != m0 else float("nan")
                print(f"| {m} | {r['wall']:.1f} | {r['cpu'] + r.get('cpu_children', 0):.1f} | {r['peak_mb']:.0f} | "
                      f"{slope:.2f} | {r['load']:.1f} |")
            if len(args.trend) >= 2:
                (ma, ra), (mb, rb) = (args.trend[0], trend[0][1]), (args.trend[-1], trend[-1][1])
                mbf = (rb["peak_mb"] - ra["peak_mb"]) / (mb - ma)
                print(f"\nper stage, MB per frame of its peak ({ma} -> {mb} frames):")
                for sid in rb["stages"]:
                    a, b = ra["stages"].get(sid), rb["stages"].get(sid)
                    if a and b and a["status"] == b["status"] == "ran":
                        print(f"    {sid}: {(b['peak_mb'] - a['peak_mb']) / (mb - ma):.3f} MB/frame, "
                              f"{(b['wall'] - a['wall']) / (mb - ma) * 1000:.1f} ms/frame")
                print(f"whole run: {mbf:.2f} MB/frame -> 15,000 frames would need about "
                      f"{ra['peak_mb'] + mbf * (15000 - ma):.0f} MB (goal 4096 MB)")
        if args.long:
            long_runs(args, root)
        if args.walking_long:
            walking_long_runs(args, root)
    finally:
        if not args.keep and not args.cache:
            shutil.rmtree(root, ignore_errors=True)
        elif args.keep:
            print(f"caches kept under {root}")
    print(f"\nload average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


def cached_runs(args, root: Path, n: int, rel: str) -> None:
    """The fully cached ``keypose-flow run`` of ``rel`` on the warm cache ``root/par`` (and the baseline
    installation's on ``root/base``): median wall and CPU of ``--repeats`` reruns with the load, and the
    heaviest imports."""
    print(f"\n== fully cached `keypose-flow run` (whole command, median of {args.repeats}) ==")
    cli = ["run", rel, "--set", f"scene.n_frames={n}", "--cache", str(root / "par")]
    print("| code | bytecode files | wall s | CPU s | load |")
    print("|---|---|---|---|---|")
    # a normal install has bytecode files (pip writes them; an editable checkout gets them at its first
    # import): time_cli's unmeasured first run writes them, PYTHONDONTWRITEBYTECODE dropped
    rows = [("this", "written (normal install)", {}, None, ("PYTHONDONTWRITEBYTECODE",))]
    if args.baseline_python:
        bcli = ["run", "pipelines/walking.yaml", "--set", f"scene.n_frames={n}", "--cache", str(root / "base")]
        rows += [("baseline", "written (normal install)", {}, args.baseline_python, ("PYTHONDONTWRITEBYTECODE",))]
    for code, bc, env, py, drop in rows:
        w, c, _ = time_cli(bcli if py else cli, args.repeats, env=env, python=py, drop_env=drop)
        print(f"| {code} | {bc} | {w:.2f} | {c:.2f} | {os.getloadavg()[0]:.1f} |")
    total, best = heaviest_imports(cli)
    print(f"this code's imports (-X importtime, top level): {total:.2f} s; heaviest third-party imports of "
          "first-party modules (module:import:cumulative s):")
    for parent, name, c in best:
        print(f"    {parent}:{name}:{c:.3f}")


def _print_runs(m: int, runs: list[tuple[str, dict]], first: str) -> None:
    """The per-stage table of the runs at ``m`` frames and the first run's digests against the others'."""
    print(f"\n{m} frames:")
    for line in fmt_stage_table(runs):
        print(line)
    for name, r in runs[1:]:
        print(f"stage digests, {first} vs {name}: {_same_digests(runs[0][1], r)}")


def _print_totals(rows: list[tuple[int, list[tuple[str, dict]]]]) -> None:
    """One row per frame count and run: wall, CPU (with worker processes), per frame, peak, cache, load."""
    print("\n| frames | run | wall s | CPU s | ms CPU per frame | peak MB (largest stage) | cache MB on disk | load |")
    print("|---|---|---|---|---|---|---|---|")
    for m, runs in rows:
        for name, r in runs:
            c = r["cpu"] + r.get("cpu_children", 0.0)
            print(f"| {m} | {name} | {r['wall']:.1f} | {c:.1f} | {c / m * 1000:.1f} | {r['peak_mb']:.0f} | "
                  f"{r.get('cache_mb', 0):.0f} | {r['load']:.1f} |")


def long_runs(args, root: Path) -> None:
    """The long-clip runs: streamed beside today's path (in memory) and the baseline installation."""
    pl = long_pipeline(root / "long")
    print(f"\n== long clip: {', '.join(LONG_STAGES)} (LONG_STAGES), one stage at a time ==")
    rows = []
    for m in args.long:
        runs = [("streamed", run_worker(m, root / f"long{m}", env=SEQUENTIAL, pipeline=pl))]
        shutil.rmtree(root / f"long{m}", ignore_errors=True)     # a 15,000-frame cache is ~12 GB
        streams = m * 320 * 240 * 3 >= 64 * 2 ** 20       # below $KEYPOSE_FLOW_LAZY_MB both paths are one
        if m <= args.long_baseline_max and streams:
            runs.append(("today's path (in memory, this code)",
                         run_worker(m, root / f"long{m}mem", pipeline=pl,
                                    env={**SEQUENTIAL, "KEYPOSE_FLOW_LAZY_MB": "1000000"})))
            shutil.rmtree(root / f"long{m}mem", ignore_errors=True)
        if m <= args.long_baseline_max and args.baseline_python:
            runs.append(("baseline installation", run_worker(m, root / f"long{m}base", env=SEQUENTIAL,
                                                              pipeline=pl, python=args.baseline_python)))
            shutil.rmtree(root / f"long{m}base", ignore_errors=True)
        _print_runs(m, runs, "streamed")
        rows.append((m, runs))
    _print_totals(rows)
    mem = [(m, dict(runs)["baseline installation"]) for m, runs in rows if "baseline installation" in dict(runs)]
    if len(mem) >= 2:
        (ma, ra), (mb, rb) = mem[0], mem[-1]
        slope = (rb["peak_mb"] - ra["peak_mb"]) / (mb - ma)
        print(f"baseline installation: {slope:.2f} MB per frame of peak ({ma} -> {mb} frames): 15,000 frames would need "
              f"about {ra['peak_mb'] + slope * (15000 - ma):.0f} MB")


def write_clip(n_frames: int, path: Path, cache: Path) -> tuple[int, int]:
    """Render the long clip's scene (``LONG_STAGES``' source, ``n_frames``) with this code and write its
    frames as an MJPG video at 25 fps, one frame at a time; returns (height, width)."""
    import cv2
    import numpy as np
    from keypose_flow.engine.runner import run_pipeline
    pl = long_pipeline(cache)
    res = run_pipeline(str(pl), sets=[f"scene.n_frames={n_frames}"], cache_dir=str(cache), until="scene")
    if not res.ok:
        raise RuntimeError(f"rendering the {n_frames}-frame clip failed: {res.records['scene'].error}")
    frames = res.artefact("scene")["frames"]
    h, w = int(frames.shape[1]), int(frames.shape[2])
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (w, h))
    for s in range(0, len(frames), 64):
        for f in np.asarray(frames[s:s + 64]):
            vw.write(f)
    vw.release()
    return h, w


#: ``source/video`` on the long clip written as a video: the person tracked, the clip resized to bring her
#: box to 100 px (keep_px empty: always resized), so both ``read_video`` and ``rescale_scene`` run
VIDEO_LONG_PARAMS = {"fit_person_px": 100.0, "keep_px": []}


def video_long_runs(args, root: Path) -> None:
    """``source/video`` alone on the long clip as an MJPG video at each ``--video-long`` count, this code
    beside the baseline installation: the stage's peak memory (the read, the person track, the resize)."""
    import yaml
    print("\n== source/video on the long clip written as an MJPG video (fit_person_px 100, keep_px []: resized), "
          "fresh caches ==")
    rows = []
    for m in args.video_long:
        vid = root / f"clip{m}.avi"
        h, w = write_clip(m, vid, root / f"render{m}")
        shutil.rmtree(root / f"render{m}", ignore_errors=True)
        pl = root / f"video_long{m}.yaml"
        pl.write_text(yaml.safe_dump({"name": "video_long", "stages": {"scene": {
            "uses": "source/video", "params": {"video": str(vid), **VIDEO_LONG_PARAMS}}}}, sort_keys=False))
        runs = []
        base = args.baseline_python if args.baseline_python and m <= args.long_baseline_max else None
        for name, py in [("this code", None)] + ([("baseline installation", base)] if base else []):
            cache = root / f"vlong{m}{'base' if py else ''}"
            runs.append((name, run_worker(0, cache, env=SEQUENTIAL, pipeline=pl, python=py)))
            shutil.rmtree(cache, ignore_errors=True)
        print(f"({m} frames of {w}x{h}: {m * w * h * 3 / 2 ** 20:.0f} MB decoded)")
        _print_runs(m, runs, "this code")
        rows.append((m, runs))
        vid.unlink()
    _print_totals(rows)


def walking_long_runs(args, root: Path) -> None:
    """The long walking pipeline at each ``--walking-long`` frame count, this code beside the baseline
    installation (``--baseline-python``), one stage at a time: per-stage peak memory, its growth per
    frame, the stage digests compared."""
    pl = walking_long_pipeline(root / "walking_long", args.walking_long_until)
    import yaml
    names = list(yaml.safe_load(pl.read_text())["stages"])
    print(f"\n== long walking pipeline ({', '.join(names)}; scene {WALKING_LONG_SCENE['camera']} camera, no "
          f"effects; registration/static), one stage at a time, fresh caches ==")
    rows = []
    for m in args.walking_long:
        runs = []
        base = args.baseline_python if args.baseline_python and m <= args.long_baseline_max else None
        for name, py in [("this code", None)] + ([("baseline installation", base)] if base else []):
            cache = root / f"wlong{m}{'base' if py else ''}"
            runs.append((name, run_worker(m, cache, env=SEQUENTIAL, pipeline=pl, python=py)))
            shutil.rmtree(cache, ignore_errors=True)
        _print_runs(m, runs, "this code")
        rows.append((m, runs))
    _print_totals(rows)
    names_run = [name for name, _ in rows[0][1]]
    if len(rows) >= 2:
        print("\nper stage: peak MB at each frame count the run made, and MB per frame from the first to the last "
              "(at 15,000 frames: an extrapolation, not a run)")
        series = {name: [(m, dict(runs)[name]) for m, runs in rows if name in dict(runs)] for name in names_run}
        print("| stage | " + " | ".join(f"{name} ({' / '.join(str(m) for m, _ in series[name])})"
                                       for name in names_run) + " |")
        print("|---|" + "---|" * len(names_run))
        for sid in names:
            cells = []
            for name in names_run:
                ser = series[name]
                pk = [r["stages"].get(sid, {}).get("peak_mb", float("nan")) for _, r in ser]
                if len(ser) < 2:
                    cells.append(" / ".join(f"{x:.0f}" for x in pk))
                    continue
                slope = (pk[-1] - pk[0]) / (ser[-1][0] - ser[0][0])
                # a stage's peak includes what earlier stages left resident, so it moves by tens of MB
                # either way: no growth from the first count to the last reads as flat
                grow = f"{slope:.3f} MB/frame -> ~{pk[0] + slope * (15000 - ser[0][0]):.0f} MB at 15,000" \
                    if slope > 0 else f"no growth (<= {max(pk):.0f} MB)"
                cells.append(" / ".join(f"{x:.0f}" for x in pk) + "; " + grow)
            print(f"| {sid} | " + " | ".join(cells) + " |")

if __name__ == "__main__":
    sys.exit(main())
