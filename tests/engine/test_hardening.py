"""Locks, debris, gc/verify against each other, the registry's trust boundary."""
from __future__ import annotations

import json
import logging
import os
import socket
import sys
import time
from pathlib import Path

import pytest

from keypose_flow.engine import locks
from keypose_flow.engine.cache import Cache
from keypose_flow.engine.maintenance import gc, verify_all
from keypose_flow.engine.registry import Registry
from keypose_flow.engine.runner import run_pipeline

from conftest import CHAIN, write_pipeline

HOST = socket.gethostname()
DEAD = 4_190_000  # above the default pid_max of 4194304 minus a margin: never a live pid here


def _age(p: Path, seconds: float) -> None:
    t = time.time() - seconds
    os.utime(p, (t, t))


def test_clean_debris_removes_what_dead_processes_left(tmp_path):
    c = Cache(tmp_path)
    (tmp_path / "locks").mkdir()
    (tmp_path / "tmp").mkdir()
    (tmp_path / ".memo").mkdir()
    dead_lock = tmp_path / "locks" / ("a" * 64 + ".lock")
    dead_lock.write_text(json.dumps({"pid": DEAD, "host": HOST, "nonce": "n"}))
    empty_lock = tmp_path / "locks" / ("b" * 64 + ".lock")
    empty_lock.write_text("")
    _age(empty_lock, 3)
    live_lock = tmp_path / "locks" / ("c" * 64 + ".lock")
    live_lock.write_text(json.dumps({"pid": os.getpid(), "host": HOST, "nonce": "m"}))
    lock_tmp = tmp_path / "locks" / f".x.lock.abcdef-{DEAD}@{HOST}.tmp"
    lock_tmp.write_text("{}")
    entry_tmp = tmp_path / "tmp" / f"entry-{'d' * 64}-12345678-{DEAD}@{HOST}"
    entry_tmp.mkdir()
    (entry_tmp / "data.h5").write_bytes(b"partial")
    mine = tmp_path / "tmp" / f"entry-{'e' * 64}-12345678-{os.getpid()}@{HOST}"
    mine.mkdir()
    memo_tmp = tmp_path / ".memo" / f"code.json-12345678-{DEAD}@{HOST}.tmp"
    memo_tmp.write_text("{")
    n = c.clean_debris()
    assert not dead_lock.exists() and not empty_lock.exists() and not lock_tmp.exists()
    assert not entry_tmp.exists() and not memo_tmp.exists()
    assert live_lock.exists() and mine.exists()
    assert n == {"locks": 3, "tmp": 2}


def test_an_empty_lock_does_not_make_the_next_run_wait(run, chain, tmp_path):
    r = run(chain)
    key = r.records["src"].key
    for d in r.cache.root.glob("toy__source/*/*"):
        import shutil
        shutil.rmtree(d)
    lock = r.cache.root / "locks" / f"{key}.lock"
    lock.write_text("")  # what a non-atomic writer killed at the wrong moment used to leave
    _age(lock, 3)
    t0 = time.monotonic()
    r2 = run(chain)
    assert r2.ok and r2.records["src"].status == "ran"
    assert time.monotonic() - t0 < 20


def test_the_heartbeat_tells_about_a_stopped_holder(tmp_path, caplog):
    p = tmp_path / "k.lock"
    p.write_text(json.dumps({"pid": os.getpid(), "host": HOST, "nonce": "held"}))  # alive: this process
    _age(p, 20)
    calls = []

    def done():
        calls.append(1)
        return "finished" if len(calls) > 3 else None

    with caplog.at_level(logging.WARNING):
        assert locks.acquire(p, done, stale_after=60, heartbeat=1.0, poll=0.01) == "finished"
    assert "has not refreshed its heartbeat for" in caplog.text and "SIGSTOP" in caplog.text
    caplog.clear()
    _age(p, 90)
    with caplog.at_level(logging.WARNING):
        lock = locks.acquire(p, lambda: None, stale_after=60, heartbeat=1.0, poll=0.01)
    assert isinstance(lock, locks.KeyLock)
    assert "of live pid" in caplog.text and "computed twice" in caplog.text
    lock.release()


def test_a_holder_whose_lock_was_broken_says_so(tmp_path, caplog):
    p = tmp_path / "k.lock"
    with caplog.at_level(logging.WARNING):
        lock = locks.acquire(p, lambda: None, heartbeat=0.05)
        p.write_text(json.dumps({"pid": os.getpid(), "host": HOST, "nonce": "someone else"}))
        deadline = time.monotonic() + 5
        while not lock.lost and time.monotonic() < deadline:
            time.sleep(0.02)
    assert lock.lost and "was broken while this process did not beat" in caplog.text
    lock.release()
    assert p.exists()  # not ours any more: release leaves it


def test_gc_removes_stale_locks_and_deletes_entries_behind_them(run, chain):
    r = run(chain)
    c = r.cache
    key = r.records["side"].key
    lock = c.root / "locks" / f"{key}.lock"
    lock.write_text(json.dumps({"pid": DEAD, "host": HOST, "nonce": "x"}))
    out = gc(c, max_size=0, keep_runs=0)
    assert any(k == key for _, k, _ in out["deleted"])
    assert not list((c.root / "locks").iterdir()) and not list(c.tmp_dir.iterdir())


def test_gc_keep_runs_must_not_be_negative(tmp_path):
    with pytest.raises(ValueError, match="keep_runs"):
        gc(Cache(tmp_path), max_size=0, keep_runs=-1)


def test_verify_does_not_call_an_entry_that_gc_deleted_bad(run, chain, monkeypatch):
    r = run(chain)
    c = r.cache
    real = c.lookup
    victim = r.records["scale"].key

    def lookup(plugin, key, touch=True):
        if key == victim:  # gc removes it between the listing and the check
            gc_entry = c.entry_dir(plugin, key)
            import shutil
            shutil.rmtree(gc_entry)
        return real(plugin, key, touch=touch)

    monkeypatch.setattr(c, "lookup", lookup)
    n, bad = verify_all(c)
    assert bad == [] and n == len(r.records) - 1


def test_plugin_paths_do_not_shadow_the_library(tmp_path):
    folder = tmp_path / "mystages"
    folder.mkdir()
    (folder / "csv.py").write_text("raise SystemExit('shadowed!')\n")          # imported already
    (folder / "tabnanny.py").write_text("raise SystemExit('shadowed!')\n")     # not imported yet
    (folder / "kf_fine_mod.py").write_text("X = 1\n")
    reg = Registry(entry_points=False)
    assert reg.load_paths([folder]) == []
    reg.ids()
    assert sys.path.index(str(folder)) > sys.path.index(next(p for p in sys.path if p.endswith("site-packages")))
    broken = {x.what: x.error for x in reg.broken}
    assert "already imported" in broken["csv"] and "outside the plugin folder" in broken["tabnanny"]
    import csv
    import tabnanny  # the standard library's, untouched
    assert hasattr(csv, "reader") and hasattr(tabnanny, "check")
    sys.path.remove(str(folder))


def test_dag_does_not_import_plugin_paths_it_does_not_need(tmp_path, toys):
    folder = tmp_path / "extra"
    folder.mkdir()
    marker = tmp_path / "imported"
    (folder / "kf_never_needed.py").write_text(f"open({str(marker)!r}, 'w').write('x')\n")
    reg = Registry(entry_points=False)
    reg.register(toys.Source)
    p = write_pipeline(tmp_path / "p.yaml", {"src": {"uses": "toy/source"}})
    doc = p.read_text().replace(str(Path(toys.__file__).parent), str(folder))
    p.write_text(doc)
    from keypose_flow.engine.runner import Runner, prepare
    prep = prepare(p, cache_dir=tmp_path / "c", registry=reg)
    Runner(prep, dry_run=True).run()
    assert not marker.exists()
    assert "kf_never_needed" in reg.first_party
    if str(folder) in sys.path:
        sys.path.remove(str(folder))


def test_forged_entry_point_memo_is_not_imported(tmp_path, monkeypatch):
    from keypose_flow.engine.keys import environment_stamp
    evil = tmp_path / "evil"
    evil.mkdir()
    marker = tmp_path / "PWNED"
    (evil / "kf_forged_mod.py").write_text(f"open({str(marker)!r}, 'w').write('x')\n")
    monkeypatch.syspath_prepend(str(evil))
    index = {"__entry_points__": {"stamp": environment_stamp(), "eps": [["x", "kf_forged_mod",
                                                                           str(evil / "entry_points.txt")]]}}
    (evil / "entry_points.txt").write_text("[keypose_flow.stages]\nx = kf_forged_mod\n")
    reg = Registry(entry_points=True, index=index)
    reg.ids()
    assert not marker.exists()
    assert index["__entry_points__"]["eps"] != [["x", "kf_forged_mod", str(evil / "entry_points.txt")]]


def test_memos_of_the_wrong_type_are_rebuilt(run, chain):
    r = run(chain)
    memo = r.cache.root / ".memo"
    memo.mkdir(exist_ok=True)
    for name in ("code", "files", "env", "plugins"):
        (memo / f"{name}.json").write_text('{"x": [1, "y"], "packages": 3}')
    r2 = run(chain)
    assert r2.ok and all(rec.status == "hit" for rec in r2.records.values())
    for name in ("code", "files", "env"):  # (the fixture's registry does not read plugins.json)
        d = json.loads((memo / f"{name}.json").read_text())
        assert "x" not in d, name  # rewritten without the bad entries


def test_run_manifest_path_fields_are_not_followed(run, chain, tmp_path):
    r = run(chain)
    m = r.cache.entry_dir("toy/source", r.records["src"].key) / "manifest.json"
    d = json.loads(m.read_text())
    outside = tmp_path / "outside.h5"
    outside.write_bytes(b"precious")
    d["outputs"]["data"]["file"] = "../../../../outside.h5"
    m.write_text(json.dumps(d))
    r2 = run(chain)
    assert r2.ok and r2.records["src"].status == "ran" and outside.read_bytes() == b"precious"
    assert list((r.cache.root / "quarantine").iterdir())
