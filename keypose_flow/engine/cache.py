"""The on-disk stage cache: one directory per key, HDF5 artefacts, manifest last, atomic, verified.

Layout under the cache root::

    <kind>__<name>/<key[:2]>/<key>/<output>.h5    one file per stage output
    <kind>__<name>/<key[:2]>/<key>/manifest.json  written last: key inputs, output digests, diagnostics
    locks/<key>.lock                              held while a key is being computed
    quarantine/                                   corrupt or partial entries, moved aside
    runs/                                         run manifests
    .memo/                                        stat-keyed memos (file digests, code, plugin index)

An entry is written into a temporary sibling directory (files fsynced, manifest last) and renamed
into place, so a reader sees a complete entry or none. Reading checks the manifest and each file's
(size, mtime, inode) against what was recorded; when they differ the artefacts are loaded and their
content digests compared. A mismatch quarantines the entry.
"""
from __future__ import annotations

import json
import logging
import os
import shutil
import time
import uuid
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Iterator

from . import h5store
from .errors import CacheError
from .hashing import canonical_json, digest_artefact
from .locks import acquire

__all__ = ["Cache", "Entry", "MANIFEST", "ENTRY_SCHEMA"]

log = logging.getLogger(__name__)
MANIFEST = "manifest.json"
ENTRY_SCHEMA = 1


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` via a temporary file, fsync and ``os.replace``."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _stamp(path: Path) -> list[int]:
    st = os.stat(path)
    return [st.st_size, st.st_mtime_ns, st.st_ino]


@dataclass
class Entry:
    """A complete cache entry."""

    dir: Path
    manifest: dict

    @property
    def key(self) -> str:
        return self.manifest["key"]

    def digest(self, output: str) -> str:
        return self.manifest["outputs"][output]["digest"]

    def path(self, output: str) -> Path:
        return self.dir / self.manifest["outputs"][output]["file"]

    @property
    def size(self) -> int:
        return sum(o.get("size", 0) for o in self.manifest["outputs"].values())


class Cache:
    """A cache root directory.

    Parameters
    ----------
    root : path
        Created on first write.
    stale_lock_after : float
        Seconds without heartbeat after which another process's lock is broken.
    """

    def __init__(self, root: str | os.PathLike, stale_lock_after: float = 60.0):
        self.root = Path(root).resolve()
        self.stale_lock_after = stale_lock_after
        self._memos: dict[str, dict] = {}

    # ------------------------------------------------------------------ paths
    @staticmethod
    def plugin_dir_name(plugin_id: str) -> str:
        kind, name = plugin_id.split("/", 1)
        return f"{kind}__{name}"

    def entry_dir(self, plugin_id: str, key: str) -> Path:
        if not (len(key) >= 16 and all(c in "0123456789abcdef" for c in key)):
            raise ValueError(f"not a cache key: {key!r}")
        return self.root / self.plugin_dir_name(plugin_id) / key[:2] / key

    @property
    def runs_dir(self) -> Path:
        return self.root / "runs"

    @property
    def quarantine_dir(self) -> Path:
        return self.root / "quarantine"

    # ------------------------------------------------------------------ memos
    def memo(self, name: str) -> dict:
        """A stat-keyed memo loaded from ``.memo/<name>.json`` (empty when absent or unreadable)."""
        if name not in self._memos:
            p = self.root / ".memo" / f"{name}.json"
            try:
                self._memos[name] = json.loads(p.read_text())
            except (OSError, ValueError):
                self._memos[name] = {}
        return self._memos[name]

    def save_memo(self, name: str) -> None:
        """Write a memo back (atomically; last writer wins, which is fine for a memo)."""
        if name not in self._memos:
            return
        d = self.root / ".memo"
        try:
            d.mkdir(parents=True, exist_ok=True)
            atomic_write_text(d / f"{name}.json", json.dumps(self._memos[name]))
        except OSError as e:
            log.debug("cannot save memo %s: %s", name, e)

    # ------------------------------------------------------------------ reading
    def _manifest(self, d: Path) -> dict | None:
        try:
            return json.loads((d / MANIFEST).read_text(encoding="utf-8"))
        except FileNotFoundError:
            return None

    def lookup(self, plugin_id: str, key: str, *, touch: bool = True) -> Entry | None:
        """The entry for ``key`` if it is complete and intact, else None.

        Raises
        ------
        CacheError
            When an entry exists but is partial or corrupt (the caller quarantines it under the lock).
        """
        d = self.entry_dir(plugin_id, key)
        try:
            m = self._manifest(d)
        except (OSError, ValueError) as e:
            raise CacheError(f"{d}: unreadable manifest ({e})") from None
        if m is None:
            if d.exists():
                raise CacheError(f"{d}: entry without manifest (partial write)")
            return None
        if m.get("schema") != ENTRY_SCHEMA or m.get("key") != key or not isinstance(m.get("outputs"), dict):
            raise CacheError(f"{d}: manifest does not describe key {key[:12]} (schema {m.get('schema')})")
        entry = Entry(d, m)
        verified = None
        for out, rec in m["outputs"].items():
            p = d / rec["file"]
            try:
                st = _stamp(p)
            except FileNotFoundError:
                raise CacheError(f"{p}: artefact file missing") from None
            if st == rec.get("stat"):
                continue
            if verified is None:
                try:
                    verified = json.loads((d / "verified.json").read_text())
                except (OSError, ValueError):
                    verified = {}
            if verified.get(out) == st:
                continue
            self.verify_output(entry, out)  # raises CacheError
            verified[out] = st
            try:
                atomic_write_text(d / "verified.json", json.dumps(verified))
            except OSError:
                pass
        if touch:
            try:
                os.utime(d / MANIFEST)
            except OSError:
                pass
        return entry

    def verify_output(self, entry: Entry, output: str) -> dict:
        """Load one output and check its content digest; returns the artefact."""
        p = entry.path(output)
        try:
            art = h5store.read_artefact(str(p))
        except Exception as e:  # noqa: BLE001 - h5py raises many kinds on a damaged file
            raise CacheError(f"{p}: cannot read ({type(e).__name__}: {e})") from None
        got = digest_artefact(art)
        if got != entry.digest(output):
            raise CacheError(f"{p}: content digest {got[:12]} != recorded {entry.digest(output)[:12]}")
        return art

    def load(self, entry: Entry, output: str) -> dict:
        """Load and verify one output of an entry (raises :class:`CacheError` when corrupt)."""
        return self.verify_output(entry, output)

    def verify(self, entry: Entry) -> list[str]:
        """Problems found when fully verifying every output (empty when intact)."""
        bad = []
        for out in entry.manifest["outputs"]:
            try:
                self.verify_output(entry, out)
            except CacheError as e:
                bad.append(str(e))
        return bad

    # ------------------------------------------------------------------ writing
    def lock(self, key: str, done: Callable[[], Any], on_wait: Callable[[dict | None], None] | None = None
             ) -> Any:
        """Acquire the per-key lock, or return ``done()``'s result when another process finished it."""
        return acquire(self.root / "locks" / f"{key}.lock", done, stale_after=self.stale_lock_after,
                       on_wait=on_wait)

    def write(self, plugin_id: str, key: str, artefacts: dict[str, dict], digests: dict[str, str],
              manifest: dict, provenance: dict[str, str]) -> Entry:
        """Write an entry atomically (call with the key's lock held).

        Parameters
        ----------
        artefacts : {output: normalised artefact}
        digests : {output: content digest}
        manifest : dict
            Extra manifest fields (plugin, key inputs, diagnostics, seconds ...).
        provenance : dict of str
            Root attributes of every HDF5 file.
        """
        final = self.entry_dir(plugin_id, key)
        parent = final.parent
        parent.mkdir(parents=True, exist_ok=True)
        for junk in list(parent.glob(f".tmp-{key}-*")) + list(parent.glob(f".old-{key}-*")):
            shutil.rmtree(junk, ignore_errors=True)  # left by a killed writer (we hold the lock)
        nonce = f"{os.getpid()}-{uuid.uuid4().hex[:8]}"
        tmp = parent / f".tmp-{key}-{nonce}"
        tmp.mkdir()
        outputs = {}
        for out, art in artefacts.items():
            fname = f"{out}.h5"
            prov = dict(provenance, output=out, digest=digests[out])
            h5store.write_artefact(str(tmp / fname), art, prov)
            st = _stamp(tmp / fname)
            outputs[out] = {"file": fname, "digest": digests[out], "size": st[0], "stat": st}
        m = dict(manifest, schema=ENTRY_SCHEMA, key=key, plugin=plugin_id, outputs=outputs,
                 written=datetime.now(timezone.utc).isoformat(timespec="seconds"))
        atomic_write_text(tmp / MANIFEST, json.dumps(m, indent=1, sort_keys=True, default=str))
        _fsync_dir(tmp)
        old = None
        if final.exists():
            old = parent / f".old-{key}-{nonce}"
            os.rename(final, old)
        os.rename(tmp, final)
        _fsync_dir(parent)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return Entry(final, m)

    def quarantine(self, plugin_id: str, key: str, reason: str) -> Path | None:
        """Move a bad entry aside into ``quarantine/`` (call with the key's lock held)."""
        d = self.entry_dir(plugin_id, key)
        if not d.exists():
            return None
        self.quarantine_dir.mkdir(parents=True, exist_ok=True)
        stamp = time.strftime("%Y%m%dT%H%M%S")
        dest = self.quarantine_dir / f"{self.plugin_dir_name(plugin_id)}__{key}__{stamp}-{uuid.uuid4().hex[:6]}"
        os.rename(d, dest)
        try:
            (dest / "QUARANTINED.txt").write_text(reason + "\n")
        except OSError:
            pass
        log.warning("quarantined cache entry %s %s: %s (moved to %s)", plugin_id, key[:12], reason, dest)
        return dest

    # ------------------------------------------------------------------ listing
    def entries(self) -> Iterator[tuple[str, str, Path]]:
        """(plugin dir name, key, entry dir) of every entry directory (complete or not)."""
        if not self.root.is_dir():
            return
        for pdir in sorted(self.root.iterdir()):
            if not pdir.is_dir() or "__" not in pdir.name or pdir.name.startswith("."):
                continue
            for sub in sorted(pdir.iterdir()):
                if not sub.is_dir() or len(sub.name) != 2:
                    continue
                for d in sorted(sub.iterdir()):
                    if d.is_dir() and not d.name.startswith("."):
                        yield pdir.name, d.name, d

    def plugin_id_of(self, dir_name: str) -> str:
        kind, _, name = dir_name.partition("__")
        return f"{kind}/{name}"

    def find_key(self, prefix: str) -> list[Entry]:
        """Complete entries whose key starts with ``prefix``."""
        out = []
        for pname, key, d in self.entries():
            if key.startswith(prefix):
                try:
                    m = self._manifest(d)
                except (OSError, ValueError):
                    m = None
                if m:
                    out.append(Entry(d, m))
        return out

    def write_run(self, record: dict, name: str) -> Path:
        """Write a run manifest under ``runs/`` and return its path."""
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in name)[:60] or "pipeline"
        stamp = time.strftime("%Y%m%dT%H%M%S") + f".{time.time_ns() % 10**9:09d}"
        p = self.runs_dir / f"{stamp}-{safe}-{os.getpid()}-{uuid.uuid4().hex[:4]}.json"
        atomic_write_text(p, json.dumps(record, indent=1, sort_keys=True, default=str))
        return p

    def runs(self) -> list[tuple[Path, dict]]:
        """Run manifests, newest first."""
        if not self.runs_dir.is_dir():
            return []
        out = []
        for p in self.runs_dir.glob("*.json"):
            try:
                out.append((p, json.loads(p.read_text())))
            except (OSError, ValueError):
                continue
        out.sort(key=lambda t: (t[1].get("started", ""), t[0].name), reverse=True)
        return out


def provenance_for(manifest: dict) -> dict[str, str]:
    """HDF5 provenance attributes from the manifest fields of an entry being written."""
    ki = manifest.get("key_inputs", {})
    return {
        "plugin": ki.get("plugin", ""),
        "version": ki.get("version", ""),
        "params": canonical_json(ki.get("params", {})),
        "key": manifest.get("key", ""),
        "inputs": canonical_json(ki.get("inputs", {})),
        "packages": canonical_json(ki.get("packages", {})),
        "time": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "diagnostics": canonical_json(manifest.get("diagnostics", [])),
        "stage_id": manifest.get("stage_id", ""),
    }
