"""Benchmark of whole pipeline runs: cold, cached, ``--from refine``, and how time and memory grow with
the number of frames.

    python benchmarks/pipeline.py                       # cheap form: 100 frames cold/cached/--from refine,
                                                        # trend 50, 100 frames (about 2 min CPU)
    python benchmarks/pipeline.py --frames 200 --trend 100 200 400 800     # the full form (issue 18)
    python benchmarks/pipeline.py --keep                # keep the cache folders (printed)

Every measured run is a fresh process. The per-stage table comes from a worker process
(``--worker``) that runs ``keypose_flow.engine.runner.run_pipeline`` on ``pipelines/walking.yaml``
(``--set scene.n_frames=N``) and, for every stage, records wall and CPU seconds (``time.process_time``
of the process: stages run one after another, ``jobs=1``) and the peak resident memory while the stage
ran (``VmHWM`` of /proc/self/status, reset with /proc/self/clear_refs at each stage's start; without
that, the process peak so far). The cached figure is the command line itself, ``keypose-flow run``,
timed from outside (median of ``--repeats`` runs, CPU = the child's user + system time), with the
imports it spends (``-X importtime``, the heaviest listed).

15,000 frames (10 minutes at 25 fps) needs frames streamed in chunks (issue 18, "long videos"), which
is not built: memory grows linearly with the frames (the trend table shows how), so it is not run.

The machine is shared: the load average is printed before and after.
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

    sets = [f"scene.n_frames={args.n_frames}"] + list(args.set or [])
    w0, c0 = time.perf_counter(), time.process_time()
    res = run_pipeline(str(PIPELINE), sets=sets, cache_dir=args.cache, from_=args.from_,
                       on_event=on_event, base_dir=str(ROOT))
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    for sid, rec in res.records.items():
        stages.setdefault(sid, {"wall": rec.seconds, "cpu": float("nan"), "peak_mb": float("nan"),
                                "status": rec.status})
    out = {"ok": bool(res.ok), "wall": wall, "cpu": cpu, "import_s": import_s,
           "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
           "per_stage_peak": can_reset, "order": list(res.pipeline.order), "stages": stages}
    print("KPF_BENCH " + json.dumps(out))
    return 0 if res.ok else 1


def run_worker(n_frames: int, cache: Path, from_: str | None = None, sets=()) -> dict:
    cmd = [sys.executable, str(Path(__file__).resolve()), "--worker", "--n-frames", str(n_frames),
           "--cache", str(cache)]
    if from_:
        cmd += ["--from", from_]
    for s in sets:
        cmd += ["--set", s]
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    for line in p.stdout.splitlines():
        if line.startswith("KPF_BENCH "):
            return json.loads(line[len("KPF_BENCH "):])
    raise RuntimeError(f"worker failed ({p.returncode}):\n{p.stdout[-2000:]}\n{p.stderr[-4000:]}")


def time_cli(args_list: list[str], repeats: int) -> tuple[float, float, float]:
    """Median wall, median CPU (user + sys of the child) and max peak RSS (MB) of a CLI command."""
    exe = shutil.which("keypose-flow") or ""
    cmd = [exe] + args_list if exe else [sys.executable, "-m", "keypose_flow.cli"] + args_list
    walls, cpus, peak = [], [], 0.0
    for _ in range(repeats):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        w0 = time.perf_counter()
        p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--n-frames", type=int, default=100, dest="n_frames", help=argparse.SUPPRESS)
    ap.add_argument("--from", dest="from_", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--set", action="append", help=argparse.SUPPRESS)
    ap.add_argument("--cache", default=None, help="cache root (default: a new temporary folder)")
    ap.add_argument("--frames", type=int, default=100, help="frames of the cold/cached/--from refine runs")
    ap.add_argument("--trend", type=int, nargs="*", default=[50, 100],
                    help="frame counts of the memory/time trend (cold runs, shared cache)")
    ap.add_argument("--repeats", type=int, default=3, help="cached CLI reruns (median)")
    ap.add_argument("--keep", action="store_true", help="keep the cache folders")
    args = ap.parse_args(argv)
    if args.worker:
        return worker(args)

    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())} (2 cores shared)")
    root = Path(args.cache) if args.cache else Path(tempfile.mkdtemp(prefix="kpf_pipeline_bench_"))
    try:
        cache = root / "main"
        n = args.frames
        print(f"\n== {PIPELINE.relative_to(ROOT)} with {n} frames (scene.n_frames={n}), cache {cache} ==")
        cold = run_worker(n, cache)
        cli = ["run", str(PIPELINE.relative_to(ROOT)), "--set", f"scene.n_frames={n}", "--cache", str(cache)]
        wall, cpu, peak = time_cli(cli, args.repeats)
        fr = run_worker(n, cache, from_="refine")
        for line in fmt_stage_table([("cold", cold), ("--from refine", fr)]):
            print(line)
        print(f"\ncold run: {cold['wall']:.1f} s wall, {cold['cpu']:.1f} s CPU, peak {cold['peak_mb']:.0f} MB "
              f"(+ {cold['import_s']:.2f} s imports)")
        print(f"--from refine: {fr['wall']:.1f} s wall, {fr['cpu']:.1f} s CPU")
        print(f"fully cached `keypose-flow run` (whole command, median of {args.repeats}): {wall:.2f} s wall, "
              f"{cpu:.2f} s CPU, peak {peak:.0f} MB")
        total, best = heaviest_imports(cli)
        print(f"  its imports (-X importtime, top level): {total:.2f} s; heaviest third-party imports of "
              "first-party modules (module:import:cumulative s):")
        for parent, name, c in best:
            print(f"    {parent}:{name}:{c:.3f}")

        if args.trend:
            print("\n== frames trend (cold runs, a fresh cache each) ==")
            trend = []
            for m in args.trend:     # the cold run above is the trend's point at --frames
                trend.append((f"{m} frames", cold if m == n else run_worker(m, root / f"trend{m}")))
            for line in fmt_stage_table(trend):
                print(line)
            print("\n| frames | wall s | CPU s | peak MB | MB per frame above the smallest |")
            print("|---|---|---|---|---|")
            m0, r0 = args.trend[0], trend[0][1]
            for m, (_, r) in zip(args.trend, trend):
                slope = (r["peak_mb"] - r0["peak_mb"]) / (m - m0) if m != m0 else float("nan")
                print(f"| {m} | {r['wall']:.1f} | {r['cpu']:.1f} | {r['peak_mb']:.0f} | {slope:.2f} |")
        print("\n15,000 frames: not run — frames are not streamed in chunks yet (issue 18 'long videos'), so "
              "peak memory grows linearly with the frames (see the trend).")
    finally:
        if not args.keep and not args.cache:
            shutil.rmtree(root, ignore_errors=True)
        elif args.keep:
            print(f"caches kept under {root}")
    print(f"\nload average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
