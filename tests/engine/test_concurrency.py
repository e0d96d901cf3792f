"""Crash safety and concurrency, with real processes: kill -9 mid-write, two overlapping runs, stale locks."""
from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import pytest
import yaml

from keypose_flow.engine.cache import Cache
from keypose_flow.engine.locks import acquire

TOY_PKG = Path(__file__).resolve().parent / "toys" / "kf_toys"


def pipeline(path: Path, stages: dict) -> Path:
    path.write_text(yaml.safe_dump({"plugin_paths": [str(TOY_PKG)], "stages": stages}))
    return path


ENV = {**os.environ, "KEYPOSE_FLOW_ENTRY_POINTS": "0"}  # subprocesses load only the toy plugin_paths


def cli(*args):
    return [sys.executable, "-m", "keypose_flow.cli", *map(str, args)]


def env_with(log: Path) -> dict:
    e = dict(ENV)
    e["TOY_CALL_LOG"] = str(log)
    return e


def calls(log: Path) -> Counter:
    if not log.exists():
        return Counter()
    return Counter(line.split()[0] for line in log.read_text().splitlines())


def test_kill_9_mid_write_then_the_next_run_succeeds(tmp_path):
    cache = tmp_path / "cache"
    p = pipeline(tmp_path / "p.yaml", {"big": {"uses": "toy/source", "params": {"mb": 80.0}},
                                       "scale": {"uses": "toy/scale", "inputs": {"x": "big"}}})
    proc = subprocess.Popen(cli("run", p, "--cache", cache), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env=ENV)
    deadline = time.monotonic() + 60
    tmp_seen = False
    while time.monotonic() < deadline and proc.poll() is None:
        if list(cache.glob("tmp/entry-*")):
            tmp_seen = True
            time.sleep(0.02)  # inside the HDF5 write
            break
        time.sleep(0.002)
    assert tmp_seen, "the writer never reached the write phase (or finished too fast)"
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    assert not list(cache.glob("toy__source/*/*/manifest.json")), "no complete entry may appear"
    assert list((cache / "locks").glob("*.lock")), "the killed run left its lock behind"
    r = subprocess.run(cli("run", p, "--cache", cache), capture_output=True, text=True, timeout=120, env=ENV)
    assert r.returncode == 0, r.stderr
    assert not list(cache.glob("tmp/*")), "the killed writer's temporary files are cleaned"
    assert not list((cache / "locks").glob("*.lock")) and not list((cache / "locks").glob(".*.tmp"))
    c = Cache(cache)
    from keypose_flow.engine.maintenance import verify_all
    n, bad = verify_all(c, quarantine=False)
    assert n == 2 and not bad


@pytest.mark.parametrize("delay", [0.3, 0.9, 1.5])
def test_kill_9_at_other_moments_leaves_a_usable_cache(tmp_path, delay):
    cache = tmp_path / "cache"
    p = pipeline(tmp_path / "p.yaml", {"big": {"uses": "toy/source", "params": {"mb": 40.0}},
                                       "scale": {"uses": "toy/scale", "inputs": {"x": "big"}},
                                       "ev": {"uses": "toy/evaluate", "inputs": {"x": "scale"}}})
    proc = subprocess.Popen(cli("run", p, "--cache", cache), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env=ENV)
    time.sleep(delay)
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    r = subprocess.run(cli("run", p, "--cache", cache), capture_output=True, text=True, timeout=120, env=ENV)
    assert r.returncode == 0, r.stderr
    r2 = subprocess.run(cli("run", p, "--cache", cache), capture_output=True, text=True, timeout=120, env=ENV)
    assert r2.returncode == 0 and "3 stages: 3 hit" in r2.stdout, r2.stdout


def test_two_concurrent_overlapping_runs_compute_each_key_once(tmp_path):
    cache = tmp_path / "cache"
    log = tmp_path / "calls.log"
    a = pipeline(tmp_path / "a.yaml", {
        "src": {"uses": "toy/source", "params": {"sleep": 1.0}},
        "scale": {"uses": "toy/scale", "inputs": {"x": "src"}, "params": {"sleep": 0.5}},
        "ev_a": {"uses": "toy/evaluate", "inputs": {"x": "scale"}}})
    b = pipeline(tmp_path / "b.yaml", {  # same keys under other stage ids, plus its own tail
        "source": {"uses": "toy/source", "params": {"sleep": 1.0}},
        "scaled": {"uses": "toy/scale", "inputs": {"x": "source"}, "params": {"sleep": 0.5}},
        "diag_b": {"uses": "toy/diag", "inputs": {"x": "scaled"}}})
    procs = [subprocess.Popen(cli("run", x, "--cache", cache), env=env_with(log), stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for x in (a, b)]
    outs = [pr.communicate(timeout=120) for pr in procs]
    assert [pr.returncode for pr in procs] == [0, 0], outs
    n = calls(log)
    assert n["src"] + n["source"] == 1, n
    assert n["scale"] + n["scaled"] == 1, n
    assert n["ev_a"] == 1 and n["diag_b"] == 1
    joined = outs[0][0] + outs[1][0]
    # the second run used the first one's work: waited for it ("computed by another run") or, if it
    # started late on a loaded machine, found it cached
    assert "computed by another run" in joined or " hit " in joined
    assert not list((cache / "locks").glob("*.lock"))


def _dead_pid() -> int:
    p = subprocess.Popen([sys.executable, "-c", "pass"])
    p.wait()
    return p.pid


def test_stale_locks_are_broken_live_ones_are_waited_for(tmp_path):
    path = tmp_path / "locks" / "k.lock"
    path.parent.mkdir()
    # dead process on this host: broken at once
    path.write_text(json.dumps({"pid": _dead_pid(), "host": socket.gethostname(), "nonce": "a"}))
    lock = acquire(path, lambda: None, timeout=5)
    assert json.loads(path.read_text())["pid"] == os.getpid()
    lock.release()
    assert not path.exists()
    # another host, heartbeat too old: broken
    path.write_text(json.dumps({"pid": 1, "host": "elsewhere", "nonce": "b"}))
    old = time.time() - 600
    os.utime(path, (old, old))
    acquire(path, lambda: None, stale_after=60, timeout=5).release()
    # another host, fresh heartbeat: we wait (and time out here)
    path.write_text(json.dumps({"pid": 1, "host": "elsewhere", "nonce": "c"}))
    with pytest.raises(TimeoutError, match="still held"):
        acquire(path, lambda: None, stale_after=60, timeout=0.3)
    # ... unless the holder finishes meanwhile: done() is returned
    assert acquire(path, lambda: "finished", timeout=1) == "finished"


def test_heartbeat_keeps_a_long_held_lock_fresh(tmp_path):
    path = tmp_path / "k.lock"
    lock = acquire(path, lambda: None, heartbeat=0.05)
    old = time.time() - 600
    os.utime(path, (old, old))
    deadline = time.monotonic() + 30  # wait for the heartbeat (an event), not a fixed sleep
    while time.time() - path.stat().st_mtime > 5 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert time.time() - path.stat().st_mtime < 5
    lock.release()


def test_threads_in_one_process_share_locks(tmp_path):
    path = tmp_path / "k.lock"
    order = []

    def worker(i):
        lk = acquire(path, lambda: None, poll=0.01)
        order.append(("in", i))
        time.sleep(0.05)
        order.append(("out", i))
        lk.release()

    ts = [threading.Thread(target=worker, args=(i,)) for i in range(3)]
    [t.start() for t in ts]
    [t.join() for t in ts]
    assert all(order[k][0] == "in" and order[k + 1] == ("out", order[k][1]) for k in range(0, 6, 2))
