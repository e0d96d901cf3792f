"""Crash safety of the cache: random SIGKILLs during runs and during ``cache gc``.

Usage: ``python benchmarks/reliability.py [--runs 200] [--gc 50] [--seed 0] [--mb 4]``

A tiny toy pipeline (``tests/engine/toys``: a source with a random payload of ``--mb`` megabytes, a
scaler, a second source, a sum and an evaluation; 8 parameter values, so runs mix cache hits and new
keys) is run in a subprocess and killed with SIGKILL (``--runs`` times): a third of the kills at a
random moment of a whole run, a third while a key's lock is held (stages computing and writing), a
third inside an entry's write (HDF5 files, manifest, renames). Every kill is followed by
a run that must succeed. ``--gc`` times, ``cache gc --keep-runs 0`` (which deletes entries) is killed
while it deletes (right after its first entry is gone, plus up to 20 ms), or every third time at a
random moment of its start-up, every other time with a ``cache verify`` running beside it; then a run
follows.

Counted after every follow-up run:

- corrupt served: an output the run served (hit or computed) whose content digest differs from its
  manifest, or whose evaluated mean is not the value the parameters give (a wrong artefact served);
- failed reruns: a follow-up run that did not exit 0;
- verify BAD: ``cache verify`` (beside gc) exiting non-zero, or any bad entry at the end;
- leftovers: stale locks or temporary files (``cache/locks/*``, ``cache/tmp/*``, legacy ``.tmp-*``)
  present after the follow-up run.

Also counted: kills that landed before the run ended, while an entry was being written (a temporary
entry folder existed at the moment of the kill) and while a key's lock was held.

The figures are printed as a table; the exit code is 1 when any count is not zero.
"""
from __future__ import annotations

import argparse
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
TOYS = REPO / "tests" / "engine" / "toys" / "kf_toys"
ENV = {**os.environ, "KEYPOSE_FLOW_ENTRY_POINTS": "0", "PYTHONPATH": str(REPO)}


def _pipeline(path: Path, mb: float) -> Path:
    doc = {"plugin_paths": [str(TOYS)], "stages": {
        "src": {"uses": "toy/source", "params": {"n": 6, "mb": mb}},
        "scale": {"uses": "toy/scale", "inputs": {"x": "src"}, "params": {"gain": 3.0}},
        "side": {"uses": "toy/source", "params": {"n": 6, "value": 2.0, "mb": mb / 2}},
        "add": {"uses": "toy/add", "inputs": {"a": "scale", "b": "side"}},
        "ev": {"uses": "toy/evaluate", "inputs": {"x": "add"}}}}
    path.write_text(yaml.safe_dump(doc, sort_keys=False))
    return path


def _cli(*args: object) -> list[str]:
    return [sys.executable, "-m", "keypose_flow.cli", *map(str, args)]


def _run_args(p: Path, cache: Path, value: int) -> list[str]:
    return _cli("run", p, "--cache", cache, "--set", f"src.value={value}", "--set", f"side.seed={value % 3}")


def _expected_mean(value: int) -> float:
    return 3.0 * value + 2.0


def _has(folder: Path, pattern: str) -> bool:
    try:
        return any((n.endswith(pattern) if pattern.startswith(".") else n.startswith(pattern))
                   for n in os.listdir(folder))
    except OSError:
        return False


def _entry_dirs(cache: Path) -> list[Path]:
    return [d for d in cache.glob("*__*/*/*") if not d.name.startswith(".")]


def _leftovers(cache: Path) -> list[str]:
    out = []
    locks = cache / "locks"
    if locks.is_dir():
        out += [f"locks/{p.name}" for p in locks.iterdir()]
    tmp = cache / "tmp"
    if tmp.is_dir():
        out += [f"tmp/{p.name}" for p in tmp.iterdir()]
    out += [str(p.relative_to(cache)) for p in cache.glob("*__*/*/.tmp-*")]
    out += [str(p.relative_to(cache)) for p in cache.glob("*__*/*/*/.*.tmp")]
    return out


def _check_served(cache: Path, manifest: Path, value: int) -> list[str]:
    """Problems of what a run served: each output's content against its manifest, and the result."""
    from keypose_flow.engine import h5store
    from keypose_flow.engine.cache import Cache
    from keypose_flow.engine.hashing import digest_artefact

    run = json.loads(manifest.read_text())
    problems = []
    c = Cache(cache)
    for sid, rec in run["stages"].items():
        for out, path in rec.get("artefacts", {}).items():
            try:
                art = h5store.read_artefact(path)
            except Exception as e:  # noqa: BLE001 - any unreadable served file counts
                problems.append(f"{sid}.{out}: unreadable ({type(e).__name__})")
                continue
            if digest_artefact(art) != rec["digests"][out]:
                problems.append(f"{sid}.{out}: content digest differs from the manifest")
            if sid == "ev":
                mean = art["metrics"]["mean"]
                if abs(mean - _expected_mean(value)) > 1e-9:
                    problems.append(f"ev: mean {mean} != {_expected_mean(value)}")
    del c
    return problems


def _manifest_of(stdout: str) -> Path | None:
    for line in stdout.splitlines():
        if "run manifest " in line:
            return Path(line.rsplit("run manifest ", 1)[1].strip())
    return None


def measure(runs: int, gcs: int, seed: int = 0, mb: float = 4.0, work: Path | None = None,
            quiet: bool = False) -> dict:
    """Kill runs and gcs at random moments; return the counts (see the module docstring)."""
    rng = random.Random(seed)
    work = Path(work or tempfile.mkdtemp(prefix="kf-reliability-"))
    cache = work / "cache"
    p = _pipeline(work / "p.yaml", mb)
    t0 = time.perf_counter()
    r = subprocess.run(_run_args(p, cache, 0), capture_output=True, text=True, env=ENV, timeout=300)
    if r.returncode:
        raise SystemExit(f"the baseline run failed:\n{r.stderr}")
    cold = time.perf_counter() - t0
    counts = {"kills_run": 0, "kills_gc": 0, "killed_before_end": 0, "killed_mid_write": 0,
              "killed_holding_a_lock": 0, "gc_killed_mid_delete": 0, "reruns": 0, "failed_reruns": 0,
              "corrupt_served": 0, "verify_bad": 0, "leftovers": 0, "cold_run_s": round(cold, 2)}
    examples: list[str] = []

    def follow_up(value: int, what: str) -> None:
        r = subprocess.run(_run_args(p, cache, value), capture_output=True, text=True, env=ENV, timeout=300)
        counts["reruns"] += 1
        if r.returncode != 0:
            counts["failed_reruns"] += 1
            examples.append(f"{what}: rerun exit {r.returncode}: {r.stderr[-300:]}")
            return
        m = _manifest_of(r.stdout)
        bad = _check_served(cache, m, value) if m else ["no run manifest"]
        if bad:
            counts["corrupt_served"] += 1
            examples.append(f"{what}: {bad[:3]}")
        left = _leftovers(cache)
        if left:
            counts["leftovers"] += 1
            examples.append(f"{what}: leftovers {left[:4]}")

    for i in range(runs):
        phase = i % 3
        value = rng.randrange(8) if phase == 0 else 100 + i  # phases 1, 2: a new key, so it computes
        proc = subprocess.Popen(_run_args(p, cache, value), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                                env=ENV)
        # where the kill lands: a third at a random moment of the whole run (mostly interpreter start-up),
        # a third while a key's lock is held (computing or writing: up to 0.3 s after the first lock
        # appears), a third inside an entry's write (up to 30 ms after its temporary folder appears)
        if phase == 0:
            time.sleep(rng.uniform(0.0, 1.2 * cold))
        else:
            deadline = time.monotonic() + 60
            while proc.poll() is None and time.monotonic() < deadline and not (
                    _has(cache / "locks", ".lock") if phase == 1 else _has(cache / "tmp", "entry-")):
                time.sleep(0.001)
            time.sleep(rng.uniform(0.0, 0.3 if phase == 1 else 0.03))
        if proc.poll() is None:
            writing = _has(cache / "tmp", "entry-")
            locked = _has(cache / "locks", ".lock")
            os.kill(proc.pid, signal.SIGKILL)
            counts["killed_before_end"] += 1
            counts["killed_mid_write"] += writing
            counts["killed_holding_a_lock"] += locked
        proc.wait()
        counts["kills_run"] += 1
        follow_up(rng.randrange(8) if phase == 0 and rng.random() < 0.3 else value, f"run kill {i}")
        if not quiet and (i + 1) % 20 == 0:
            print(f"  {i + 1}/{runs} run kills: {counts}", flush=True)
    for i in range(gcs):
        # make sure there is something to delete: a few runs with other values
        for v in rng.sample(range(8), 2):
            subprocess.run(_run_args(p, cache, v), capture_output=True, env=ENV, timeout=300)
        gc = subprocess.Popen(_cli("cache", "--cache", cache, "gc", "--max-size", "1", "--keep-runs", "0"),
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=ENV)
        verify = None
        if i % 2 == 0:
            verify = subprocess.Popen(_cli("cache", "--cache", cache, "verify", "--no-quarantine"),
                                      stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=ENV, text=True)
        # kill it while it deletes: once the first entry is gone (or, every third time, at a random
        # moment of its start-up), after a random delay of up to 20 ms
        n0 = len(_entry_dirs(cache))
        deadline = time.monotonic() + 30
        if i % 3 == 2:
            time.sleep(rng.uniform(0.0, 1.5))
        else:
            while gc.poll() is None and time.monotonic() < deadline and len(_entry_dirs(cache)) >= n0:
                time.sleep(0.001)
            time.sleep(rng.uniform(0.0, 0.02))
        if gc.poll() is None:
            left = len(_entry_dirs(cache))
            os.kill(gc.pid, signal.SIGKILL)
            counts["killed_before_end"] += 1
            counts["gc_killed_mid_delete"] += 0 < left < n0
        gc.wait()
        counts["kills_gc"] += 1
        if verify is not None:
            out, _ = verify.communicate(timeout=300)
            if verify.returncode != 0:
                counts["verify_bad"] += 1
                examples.append(f"gc kill {i}: verify beside gc: {out[-300:]}")
        follow_up(rng.randrange(8), f"gc kill {i}")
        if not quiet and (i + 1) % 10 == 0:
            print(f"  {i + 1}/{gcs} gc kills: {counts}", flush=True)
    r = subprocess.run(_cli("cache", "--cache", cache, "verify"), capture_output=True, text=True, env=ENV,
                       timeout=300)
    if r.returncode != 0:
        counts["verify_bad"] += 1
        examples.append(f"final verify: {r.stdout[-300:]}")
    counts["seconds"] = round(time.perf_counter() - t0, 1)
    counts["examples"] = examples[:10]
    return counts


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=200, help="SIGKILLs during runs")
    ap.add_argument("--gc", type=int, default=50, help="SIGKILLs during cache gc")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--mb", type=float, default=4.0, help="payload of the source stage, megabytes")
    args = ap.parse_args(argv)
    c = measure(args.runs, args.gc, args.seed, args.mb)
    print()
    print("| what | count |")
    print("|---|---|")
    for k in ("kills_run", "kills_gc", "killed_before_end", "killed_mid_write", "killed_holding_a_lock",
              "gc_killed_mid_delete", "reruns",
              "failed_reruns", "corrupt_served",
              "verify_bad", "leftovers", "cold_run_s", "seconds"):
        print(f"| {k} | {c[k]} |")
    for e in c["examples"]:
        print("  ", e)
    bad = c["failed_reruns"] + c["corrupt_served"] + c["verify_bad"] + c["leftovers"]
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
