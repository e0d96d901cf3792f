"""Cache maintenance: list, verify, and garbage-collect entries (LRU, never what a kept run uses).

``gc`` and ``verify`` are safe against each other and against running pipelines: gc deletes an entry
only under its key's lock, by renaming it out of place first (a reader sees the whole entry or none),
and verify reports an entry that disappears while it is being checked as gone, not as bad.
"""
from __future__ import annotations

import logging
import os
import re
import shutil
import time
from dataclasses import dataclass
from pathlib import Path

from .cache import Cache, debris_name, validate_manifest, read_json, MANIFEST
from .errors import CacheError
from .locks import try_acquire

__all__ = ["EntryInfo", "list_entries", "verify_all", "gc", "parse_size", "parse_age", "format_size"]

log = logging.getLogger(__name__)

_SIZE = {"": 1, "b": 1, "k": 1e3, "kb": 1e3, "m": 1e6, "mb": 1e6, "g": 1e9, "gb": 1e9, "t": 1e12, "tb": 1e12,
         "kib": 2**10, "mib": 2**20, "gib": 2**30, "tib": 2**40}
_AGE = {"s": 1, "m": 60, "min": 60, "h": 3600, "d": 86400, "w": 7 * 86400}


def parse_size(text: str) -> int:
    """``"10G"``, ``"500MB"``, ``"1.5GiB"``, ``"1234"`` -> bytes."""
    m = re.fullmatch(r"\s*([0-9.]+)\s*([a-zA-Z]*)\s*", str(text))
    if not m or m.group(2).lower() not in _SIZE:
        raise ValueError(f"size {text!r}: write a number with an optional unit K, M, G, T (e.g. 10G)")
    return int(float(m.group(1)) * _SIZE[m.group(2).lower()])


def parse_age(text: str) -> float:
    """``"30d"``, ``"12h"``, ``"45m"``, ``"2w"``, ``"90s"`` -> seconds."""
    m = re.fullmatch(r"\s*([0-9.]+)\s*([a-zA-Z]*)\s*", str(text))
    if not m or m.group(2).lower() not in _AGE:
        raise ValueError(f"age {text!r}: write a number with a unit s, m, h, d or w (e.g. 30d)")
    return float(m.group(1)) * _AGE[m.group(2).lower()]


def format_size(n: float) -> str:
    for unit in ("B", "KB", "MB", "GB", "TB"):
        if abs(n) < 1000 or unit == "TB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000.0
    return f"{n} B"


def _du(path: Path) -> int:
    total = 0
    for root, _, files in os.walk(path):
        for f in files:
            try:
                total += os.stat(os.path.join(root, f)).st_size
            except OSError:
                pass
    return total


@dataclass
class EntryInfo:
    """One entry directory as seen by ``cache ls`` / ``gc``."""

    plugin: str
    key: str
    dir: Path
    size: int
    last_used: float
    complete: bool
    stage_id: str = ""
    created: str = ""


def list_entries(cache: Cache) -> list[EntryInfo]:
    """Every entry directory, complete (a valid manifest) or not; entries that vanish meanwhile are
    left out."""
    out = []
    for pname, key, d in cache.entries():
        mp = d / MANIFEST
        try:
            m = read_json(mp)
            complete = validate_manifest(m, key) is None
            used = mp.stat().st_mtime
        except (OSError, ValueError):
            m, complete = {}, False
            try:
                used = d.stat().st_mtime
            except OSError:
                continue  # deleted meanwhile (gc)
        if not complete:
            m = {}
        out.append(EntryInfo(cache.plugin_id_of(pname), key, d, _du(d), used, complete,
                             str(m.get("stage_id", "")), str(m.get("written", ""))))
    return out


def verify_all(cache: Cache, quarantine: bool = True) -> tuple[int, list[tuple[EntryInfo, str]]]:
    """Fully verify every entry; bad ones are quarantined (under their lock) when ``quarantine``.

    Returns
    -------
    (number checked, [(entry, problem)])
    """
    bad = []
    infos = list_entries(cache)
    checked = 0
    for info in infos:
        problem = _check(cache, info)
        if problem is None:
            checked += 1
            continue
        if problem is _GONE:
            continue  # deleted meanwhile (gc, or a run replacing it): not bad
        if quarantine:
            lock = cache.lock(info.key, lambda: None)
            try:
                problem = _check(cache, info)  # again, under the lock: a writer may have replaced it
                if problem is None or problem is _GONE:
                    checked += problem is None
                    continue
                cache.quarantine(info.plugin, info.key, problem)
            finally:
                lock.release()
        checked += 1
        bad.append((info, problem))
    return checked, bad


_GONE = object()


def _check(cache: Cache, info: EntryInfo):
    """None (intact), ``_GONE`` (vanished while being checked) or the problem."""
    try:
        entry = cache.lookup(info.plugin, info.key, touch=False)
        if entry is None:
            return _GONE
        errs = cache.verify(entry)
        problem = "; ".join(errs) if errs else None
    except CacheError as e:
        problem = str(e)
    if problem is not None and not os.path.lexists(info.dir):
        return _GONE
    return problem


def _try_lock(cache: Cache, key: str):
    """The key's lock (atomic, with heartbeat; a stale one is broken), or None while a live process
    holds it."""
    return try_acquire(cache.root / "locks" / f"{key}.lock", stale_after=cache.stale_lock_after)


def _remove_entry(cache: Cache, d: Path) -> None:
    """Rename the entry out of place (atomic: readers see all of it or nothing), then delete it."""
    gone = cache._tmp() / debris_name("del", d.name)
    try:
        os.rename(d, gone)
    except FileNotFoundError:
        return
    shutil.rmtree(gone, ignore_errors=True)


def gc(cache: Cache, *, max_size: int | None = None, older_than: float | None = None, keep_runs: int = 1,
       dry_run: bool = False) -> dict:
    """Delete least-recently-used entries; never one referenced by a kept run.

    Parameters
    ----------
    max_size : int, optional
        Bytes; delete LRU entries until the cache is at most this large.
    older_than : float, optional
        Seconds; delete every entry not used for this long.
    keep_runs : int
        Run manifests kept per pipeline (newest first); their entries are protected. Older run
        manifests are deleted.
    dry_run : bool
        Report only.

    Returns
    -------
    dict with ``deleted`` (list of (plugin, key, size)), ``freed``, ``kept_size``, ``protected``,
    ``runs_deleted``, ``quarantine_deleted``.
    """
    if not isinstance(keep_runs, int) or keep_runs < 0:
        raise ValueError(f"keep_runs must be an integer >= 0, got {keep_runs!r}")
    now = time.time()
    debris = {"locks": 0, "tmp": 0} if dry_run else cache.clean_debris()
    by_pipeline: dict[str, list[tuple[Path, dict]]] = {}
    bad_runs: list[tuple[Path, str]] = []
    for p, run in cache.runs(bad=bad_runs):
        by_pipeline.setdefault(str(run.get("pipeline") or run.get("name")), []).append((p, run))
    runs_quarantined = 0
    if not dry_run:
        for p, problem in bad_runs:  # not a reason to crash, nor to protect anything
            try:
                cache.quarantine_dir.mkdir(parents=True, exist_ok=True)
                os.rename(p, cache.quarantine_dir / f"run__{p.name}")
                (cache.quarantine_dir / f"run__{p.name}.QUARANTINED.txt").write_text(problem + "\n")
                runs_quarantined += 1
                log.warning("quarantined run manifest %s: %s", p.name, problem)
            except OSError:
                pass
    protected: set[str] = set()
    old_runs: list[Path] = []
    for runs in by_pipeline.values():
        for i, (p, run) in enumerate(runs):
            if i < keep_runs:
                protected |= {s.get("key") for s in run.get("stages", {}).values() if s.get("key")}
            else:
                old_runs.append(p)
    infos = list_entries(cache)
    total = sum(i.size for i in infos)
    deleted: list[tuple[str, str, int]] = []
    candidates = sorted((i for i in infos if i.key not in protected), key=lambda i: i.last_used)

    def delete(info: EntryInfo) -> bool:
        if not dry_run:
            lock = _try_lock(cache, info.key)
            if lock is None:
                return False  # in use by a running stage
            try:
                _remove_entry(cache, info.dir)
            finally:
                lock.release()
        deleted.append((info.plugin, info.key, info.size))
        return True

    remaining = []
    for info in candidates:
        stale_partial = not info.complete and now - info.last_used > 3600
        if stale_partial or (older_than is not None and now - info.last_used > older_than):
            if delete(info):
                total -= info.size
                continue
        remaining.append(info)
    if max_size is not None:
        for info in remaining:
            if total <= max_size:
                break
            if delete(info):
                total -= info.size
    qdel = 0
    if cache.quarantine_dir.is_dir():
        for q in list(cache.quarantine_dir.iterdir()):
            try:
                old = now - q.lstat().st_mtime
            except OSError:
                continue
            if older_than is None or old > older_than:
                qdel += 1
                if not dry_run:
                    if q.is_dir() and not q.is_symlink():
                        shutil.rmtree(q, ignore_errors=True)
                    else:
                        q.unlink(missing_ok=True)
    for pdir in cache.root.glob("*__*/*/.tmp-*"):  # left by an older version of the writer
        try:
            if now - pdir.lstat().st_mtime > 3600 and not dry_run:
                shutil.rmtree(pdir, ignore_errors=True)
        except OSError:
            pass
    if not dry_run:
        for p in old_runs:
            try:
                p.unlink()
            except OSError:
                pass
    return {"deleted": deleted, "freed": sum(d[2] for d in deleted), "kept_size": total,
            "protected": len(protected), "runs_deleted": len(old_runs), "quarantine_deleted": qdel,
            "locks_removed": debris["locks"], "tmp_removed": debris["tmp"], "runs_quarantined": runs_quarantined}
