"""Engine overhead and array-digest throughput, with baselines in the same run.

Usage: ``python benchmarks/engine.py [--repeats N] [--mb MB]``

1. A 12-stage toy pipeline is run once (cold), then fully cached: the wall time of
   ``keypose-flow run`` minus that of ``python -c pass`` (interpreter start-up) and minus
   ``python -c "import numpy"`` (the numeric stack every stage module imports), plus the in-process
   time of ``run_pipeline`` on a warm interpreter. Target: < 0.3 s beyond interpreter start-up.
2. Array digest throughput on one core for a float64 array of ``--mb`` megabytes: the engine's
   ``digest_array`` (SHA-256 over the buffer), ``hashlib.blake2b`` and ``md5`` over the buffer, and the naive
   ``np.save`` to memory + sha256. Target: >= 0.5 GB/s.
3. Loading a cached artefact (``--mb`` megabytes: a float64 array and a uint8 frame stack) the way a
   stage's input is loaded (``Cache.lookup`` + ``Cache.load``: the file stamp is trusted, no re-hash),
   against the baseline of reading the same file with plain h5py, and against a full re-hash on load
   (``KEYPOSE_FLOW_VERIFY_LOADS=1``). Target: within 1.5x of h5py. Storing the same artefact the way a
   stage's output is stored (``digest_artefact`` + ``Cache.write``: atomic, fsynced) beside a plain h5py
   write of its arrays, with and without an fsync.
"""
from __future__ import annotations

import argparse
import hashlib
import io
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np
import yaml

PLUGIN = textwrap.dedent('''
    """Benchmark stages: a source and a chain of scalers (tiny arrays: the run is all overhead)."""
    from dataclasses import dataclass

    import numpy as np

    from keypose_flow.engine.stage import Stage, param


    @dataclass
    class SrcParams:
        n: int = param(1000, "values")


    class Src(Stage):
        kind, name, version = "bench", "source", "1"
        Params = SrcParams
        outputs = {"data": "values (n,)"}

        def run(self, inputs, params, ctx):
            return {"data": {"values": np.arange(params.n, dtype=float)}}


    @dataclass
    class StepParams:
        gain: float = param(1.0, "multiplier")


    class Step(Stage):
        kind, name, version = "bench", "step", "1"
        Params = StepParams
        inputs = {"x": "values"}
        outputs = {"y": "values"}

        def run(self, inputs, params, ctx):
            return {"y": {"values": inputs["x"]["values"] * params.gain}}
''')


def _wall(cmd: list[str], repeats: int, env: dict) -> list[tuple[float, float]]:
    """(wall seconds, CPU seconds user+sys) of each run of ``cmd``."""
    import resource
    out = []
    for _ in range(repeats):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env)
        wall = time.perf_counter() - t0
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        out.append((wall, (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)))
    return out


def overhead(repeats: int) -> None:
    from keypose_flow.engine.runner import run_pipeline

    tmp = Path(tempfile.mkdtemp(prefix="kf-bench-"))
    (tmp / "bench_stages.py").write_text(PLUGIN)
    stages = {"s0": {"uses": "bench/source"}}
    for i in range(1, 12):
        stages[f"s{i}"] = {"uses": "bench/step", "inputs": {"x": f"s{i - 1}"}, "params": {"gain": 1.0 + i}}
    p = tmp / "bench12.yaml"
    p.write_text(yaml.safe_dump({"name": "bench12", "plugin_paths": ["bench_stages.py"], "stages": stages}))
    cache = tmp / "cache"
    env = dict(os.environ)
    exe = str(Path(sys.executable).with_name("keypose-flow"))
    cmd = [exe] if Path(exe).exists() else [sys.executable, "-m", "keypose_flow.cli"]
    cold = _wall(cmd + ["run", str(p), "--cache", str(cache)], 1, env)[0][0]
    cached = _wall(cmd + ["run", str(p), "--cache", str(cache)], repeats, env)
    bare = _wall([sys.executable, "-c", "pass"], repeats, env)
    npy = _wall([sys.executable, "-c", "import numpy, yaml"], repeats, env)
    t_in = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = run_pipeline(p, cache_dir=cache)
        t_in.append(time.perf_counter() - t0)
        assert r.ok and all(rec.status == "hit" for rec in r.records.values())

    def med(xs, i):
        return statistics.median(x[i] for x in xs)

    print("== fully cached 12-stage pipeline (median of %d; wall and CPU seconds) ==" % repeats)
    print(f"cold run (computes and writes 12 entries)      {cold:7.3f} s wall")
    print(f"{'':47}{'wall':>8}{'CPU':>8}")
    for label, xs in (("`keypose-flow run` fully cached", cached), ("`python -c pass` (interpreter start-up)", bare),
                      ("`python -c 'import numpy, yaml'`", npy)):
        print(f"{label:<47}{med(xs, 0):8.3f}{med(xs, 1):8.3f}")
    for label, ref in (("overhead beyond interpreter start-up", bare), ("  of which beyond importing numpy + yaml", npy)):
        print(f"{label:<47}{med(cached, 0) - med(ref, 0):8.3f}{med(cached, 1) - med(ref, 1):8.3f}"
              + ("   (target < 0.3 s)" if ref is bare else ""))
    print(f"{'in-process run_pipeline, warm interpreter':<47}{statistics.median(t_in):8.3f}")
    try:
        load = os.getloadavg()[0]
        print(f"(load average {load:.1f} on {os.cpu_count()} cores while measuring)")
    except OSError:
        pass


def throughput(mb: int, repeats: int) -> None:
    from keypose_flow.engine.hashing import digest_array

    a = np.random.default_rng(0).standard_normal(mb * 2**20 // 8)
    gb = a.nbytes / 1e9

    def best(f) -> float:
        ts = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            f()
            ts.append(time.perf_counter() - t0)
        return min(ts)

    rows = [
        ("keypose_flow digest_array (sha256, buffer)", lambda: digest_array(a)),
        ("baseline hashlib.blake2b over the buffer",
         lambda: hashlib.blake2b(memoryview(a).cast("B"), digest_size=32).hexdigest()),
        ("baseline hashlib.md5 over the buffer", lambda: hashlib.md5(memoryview(a).cast("B")).hexdigest()),
        ("baseline np.save to BytesIO + sha256", lambda: hashlib.sha256(_npsave(a)).hexdigest()),
        ("baseline a.tobytes() + blake2b", lambda: hashlib.blake2b(a.tobytes(), digest_size=32).hexdigest()),
    ]
    print(f"== array digest throughput, {a.nbytes / 2**20:.0f} MiB float64, one core (best of {repeats}) ==")
    for name, f in rows:
        t = best(f)
        print(f"{name:<48} {gb / t:6.2f} GB/s  ({t * 1e3:6.1f} ms)")
    print("target: >= 0.5 GB/s")


def load_speed(mb: int, repeats: int) -> None:
    import h5py

    from keypose_flow.engine.cache import Cache
    from keypose_flow.engine.hashing import digest_artefact, normalize_artefact

    n = mb * 2**20
    art = normalize_artefact({"x": np.random.default_rng(0).standard_normal(n // 16),
                              "frames": np.zeros((n // 2 // (240 * 320 * 3), 240, 320, 3), np.uint8),
                              "name": "bench", "fps": 25.0})
    with tempfile.TemporaryDirectory() as d:
        cache = Cache(d, verify_loads=False)
        key = "ab" * 32
        cache.write("bench/load", key, {"out": art}, {"out": digest_artefact(art)}, {"key_inputs": {}}, {})
        path = cache.entry_dir("bench/load", key) / "out.h5"
        size = path.stat().st_size / 2**20

        def raw():
            with h5py.File(path, "r") as f:
                return {k: f[k][...] for k in f} | dict(f.attrs)

        def fast():
            return cache.load(cache.lookup("bench/load", key, touch=False), "out")

        def full():
            return cache.load(cache.lookup("bench/load", key, touch=False), "out", full=True)

        def best(f) -> float:
            f()
            ts = []
            for _ in range(repeats):
                t0 = time.perf_counter()
                f()
                ts.append(time.perf_counter() - t0)
            return min(ts)

        t_raw, t_fast, t_full = best(raw), best(fast), best(full)
        arrays = {k: v for k, v in art.items() if isinstance(v, np.ndarray)}
        n_store = [0]

        def raw_store(sync: bool):
            n_store[0] += 1
            q = Path(d) / f"raw-{n_store[0]}.h5"
            with h5py.File(q, "w") as f:
                for k, v in arrays.items():
                    f.create_dataset(k, data=v)
                f.attrs["name"], f.attrs["fps"] = art["name"], art["fps"]
            if sync:
                fd = os.open(q, os.O_RDONLY)
                os.fsync(fd)
                os.close(fd)
            q.unlink()

        def store():
            n_store[0] += 1
            k2 = f"{n_store[0]:064x}"
            cache.write("bench/store", k2, {"out": art}, {"out": digest_artefact(art)}, {"key_inputs": {}}, {})
            shutil.rmtree(cache.entry_dir("bench/store", k2))

        t_raw_w, t_raw_ws, t_store = best(lambda: raw_store(False)), best(lambda: raw_store(True)), best(store)
    print(f"== storing an artefact of {size:.0f} MiB (best of {repeats}) ==")
    print(f"{'baseline: plain h5py write':<48} {t_raw_w * 1e3:7.1f} ms")
    print(f"{'baseline: plain h5py write + fsync':<48} {t_raw_ws * 1e3:7.1f} ms")
    print(f"{'digest_artefact + Cache.write (fsync, atomic)':<48} {t_store * 1e3:7.1f} ms  "
          f"({t_store / t_raw_w:.2f}x h5py, {t_store / t_raw_ws:.2f}x h5py + fsync; target <= 1.5x)")
    print()
    print(f"== loading a cached artefact of {size:.0f} MiB (best of {repeats}) ==")
    print(f"{'baseline: plain h5py read of the file':<48} {t_raw * 1e3:7.1f} ms")
    print(f"{'Cache.lookup + Cache.load (stamp trusted)':<48} {t_fast * 1e3:7.1f} ms  ({t_fast / t_raw:.2f}x h5py; "
          f"target <= 1.5x)")
    print(f"{'Cache.load re-hashing (VERIFY_LOADS=1)':<48} {t_full * 1e3:7.1f} ms  ({t_full / t_raw:.2f}x h5py)")


def _npsave(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--mb", type=int, default=256)
    args = ap.parse_args()
    overhead(args.repeats)
    print()
    throughput(args.mb, max(2, args.repeats // 2))
    print()
    load_speed(args.mb, max(3, args.repeats))


if __name__ == "__main__":
    main()
