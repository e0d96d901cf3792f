"""The on-disk stage cache: one directory per key, HDF5 artefacts, manifest last, atomic, verified.

Layout under the cache root::

    <kind>__<name>/<key[:2]>/<key>/<output>.h5    one file per stage output
    <kind>__<name>/<key[:2]>/<key>/manifest.json  written last: key inputs, output digests, diagnostics
    locks/<key>.lock                              held while a key is being computed
    quarantine/                                   corrupt or partial entries, moved aside
    runs/                                         run manifests
    .memo/                                        stat-keyed memos (file digests, code, plugin index)
    tmp/                                          entries and files being written (name: ...-PID@HOST)

An entry is written into a temporary directory (files fsynced, manifest last) and renamed into place,
so a reader sees a complete entry or none. Looking an entry up checks the manifest and each file's
(size, mtime, inode) against what was recorded; when they differ the artefacts are loaded and their
content digests compared. A mismatch quarantines the entry.

Loading an artefact of an entry that was looked up does not hash it again when its file still has
the (size, mtime, inode) accepted by the lookup, before and after the read (as git trusts its index):
a load costs about what h5py's read costs (``benchmarks/engine.py``). A change that keeps all three
(bytes rewritten in place with the mtime restored, or bit rot) is found by ``keypose-flow cache
verify``, which re-hashes everything; ``KEYPOSE_FLOW_VERIFY_LOADS=1`` (or ``Cache(verify_loads=True)``)
re-hashes on every load instead.

Everything read back from the cache folder is untrusted: a manifest is validated against its schema
(types, a 64-hex digest per output, an artefact file named ``<output>.h5`` inside the entry folder) and
a bad one makes the entry corrupt (quarantined, recomputed); memos that do not match their schema are
dropped and rebuilt (they are caches); run manifests that do not match theirs are ignored (and moved
to ``quarantine/`` by ``gc``). Files are read only when they are regular files (no FIFO, device or
symbolic link) of bounded size, and no path from a file is followed out of the cache root.
"""
from __future__ import annotations

import json
import logging
import os
import re
import shutil
import stat as _stat
import time
import uuid
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Callable, Iterator

from . import h5store
from .errors import CacheError
from .hashing import canonical_json, digest_artefact
from .locks import HOST, acquire, clean_lock_dir, debris_name, debris_owner, pid_alive

__all__ = ["Cache", "Entry", "MANIFEST", "ENTRY_SCHEMA", "validate_manifest", "validate_run", "read_json",
           "debris_name", "debris_owner"]

log = logging.getLogger(__name__)
MANIFEST = "manifest.json"
ENTRY_SCHEMA = 1
#: bookkeeping JSON files larger than this are refused (bytes)
MAX_JSON_BYTES = 64 << 20
_HEX64 = re.compile(r"^[0-9a-f]{64}$")
_KEY = re.compile(r"^[0-9a-f]{16,128}$")
_OUTPUT = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def read_json(path: Path, max_bytes: int = MAX_JSON_BYTES) -> Any:
    """Parse a bookkeeping JSON file of the cache, trusting nothing.

    Raises
    ------
    FileNotFoundError
        The file does not exist.
    ValueError
        Not a regular file (FIFO, device, symbolic link, folder), too large, not UTF-8 or not JSON,
        nested too deep.
    """
    st = os.lstat(path)
    if not _stat.S_ISREG(st.st_mode):
        raise ValueError(f"{path.name} is not a regular file")
    if st.st_size > max_bytes:
        raise ValueError(f"{path.name} is {st.st_size} bytes (limit {max_bytes})")
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_NONBLOCK", 0))
    try:
        data = os.read(fd, max_bytes + 1)
    finally:
        os.close(fd)
    try:
        return json.loads(data.decode("utf-8"))
    except RecursionError:
        raise ValueError(f"{path.name} is nested too deep") from None
    except UnicodeDecodeError as e:
        raise ValueError(f"{path.name} is not UTF-8 ({e.reason})") from None


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_stamp(v: Any) -> bool:
    return isinstance(v, list) and len(v) == 3 and all(_is_int(x) for x in v)


def validate_manifest(m: Any, key: str | None = None) -> str | None:
    """The first problem of an entry manifest (None when it matches the schema).

    The schema: a JSON object with ``schema`` == ENTRY_SCHEMA, ``key`` (the entry's key), ``plugin`` str,
    ``outputs`` a non-empty object ``{output: {file: "<output>.h5", digest: 64 hex, size: int >= 0,
    stat: [size, mtime_ns, inode]}}``, and, when present, ``diagnostics`` a list of objects with str
    ``code`` and ``message``, ``seconds`` a number or null, ``key_inputs`` and ``stage_id`` an object and
    a str.
    """
    if not isinstance(m, dict):
        return f"the manifest is a JSON {type(m).__name__}, not an object"
    if m.get("schema") != ENTRY_SCHEMA:
        return f"manifest schema {str(m.get('schema'))[:20]!r} is not {ENTRY_SCHEMA}"
    if not isinstance(m.get("key"), str) or not _KEY.match(m["key"]) or (key is not None and m["key"] != key):
        return f"the manifest does not describe key {str(key)[:12]}"
    if not isinstance(m.get("plugin", ""), str):
        return "manifest 'plugin' is not a string"
    outs = m.get("outputs")
    if not isinstance(outs, dict) or not outs:
        return "manifest 'outputs' is not a non-empty object"
    for out, rec in outs.items():
        if not _OUTPUT.match(out):
            return f"manifest output name {out[:40]!r} is not an identifier"
        if not isinstance(rec, dict):
            return f"manifest output {out!r} is not an object"
        if rec.get("file") != f"{out}.h5":
            return f"manifest output {out!r} names file {str(rec.get('file'))[:60]!r}, not {out}.h5"
        if not isinstance(rec.get("digest"), str) or not _HEX64.match(rec["digest"]):
            return f"manifest output {out!r} has no valid digest"
        if not _is_int(rec.get("size")) or rec["size"] < 0:
            return f"manifest output {out!r} has no valid size"
        if not _is_stamp(rec.get("stat")):
            return f"manifest output {out!r} has no valid stat"
    diags = m.get("diagnostics", [])
    if not isinstance(diags, list) or not all(isinstance(d, dict) and isinstance(d.get("code"), str)
                                              and isinstance(d.get("message"), str) for d in diags):
        return "manifest 'diagnostics' is not a list of {code, message, details}"
    sec = m.get("seconds")
    if sec is not None and (not isinstance(sec, (int, float)) or isinstance(sec, bool)):
        return "manifest 'seconds' is not a number"
    if not isinstance(m.get("key_inputs", {}), dict) or not isinstance(m.get("stage_id", ""), str):
        return "manifest 'key_inputs'/'stage_id' have the wrong type"
    if not isinstance(m.get("written", ""), str):
        return "manifest 'written' is not a string"
    return None


def validate_run(run: Any) -> str | None:
    """The first problem of a run manifest (``runs/*.json``), None when it matches the schema: an object
    with ``stages`` an object of objects (``key`` a str or null, ``key_inputs`` an object or null,
    ``plugin`` str), ``started``/``name`` strings, ``pipeline`` a string or null."""
    if not isinstance(run, dict):
        return f"a JSON {type(run).__name__}, not an object"
    for k in ("started", "name"):
        if not isinstance(run.get(k, ""), str):
            return f"'{k}' is not a string"
    if run.get("pipeline") is not None and not isinstance(run["pipeline"], str):
        return "'pipeline' is not a string"
    stages = run.get("stages", {})
    if not isinstance(stages, dict):
        return "'stages' is not an object"
    for sid, rec in stages.items():
        if not isinstance(rec, dict):
            return f"stage {sid[:40]!r} is not an object"
        if rec.get("key") is not None and not isinstance(rec["key"], str):
            return f"stage {sid[:40]!r}: 'key' is not a string"
        if rec.get("key_inputs") is not None and not isinstance(rec["key_inputs"], dict):
            return f"stage {sid[:40]!r}: 'key_inputs' is not an object"
        if not isinstance(rec.get("plugin", ""), str):
            return f"stage {sid[:40]!r}: 'plugin' is not a string"
    return None


def _list_of(v: Any, n: int, types: tuple) -> bool:
    return isinstance(v, list) and len(v) == n and all(
        (_is_int(x) if t is int else isinstance(x, t)) for x, t in zip(v, types))


def _valid_memo_entry(name: str, k: str, v: Any) -> bool:
    """Schema of one entry of ``.memo/<name>.json`` (see :meth:`Cache.memo`)."""
    if name == "files":
        return _list_of(v, 4, (int, int, int, str))
    if name == "code":      # [size, mtime_ns, inode, digest, deps, module(, re-exports, rule)]
        if isinstance(v, list) and len(v) == 8:
            return _list_of(v, 8, (int, int, int, str, list, str, dict, int)) and \
                all(isinstance(d, str) for d in v[4]) and all(
                    isinstance(e, str) and _list_of(x, 2, (str, str)) for e, x in v[6].items())
        return _list_of(v, 6, (int, int, int, str, list, str)) and all(isinstance(d, str) for d in v[4])
    if name == "env":
        return k == "packages" and isinstance(v, dict) and isinstance(v.get("stamp"), list) and \
            isinstance(v.get("versions"), dict) and all(isinstance(x, str) for x in v["versions"].values())
    if name == "plugins":
        if not isinstance(v, dict):
            return False
        if k == "__entry_points__":
            return isinstance(v.get("stamp"), list) and isinstance(v.get("eps"), list) and all(
                _list_of(e, 3, (str, str, str)) for e in v["eps"])
        return _list_of(v.get("stamp"), 4, (str, int, int, int)) and isinstance(v.get("stages"), list) and \
            all(_list_of(t, 3, (str, str, str)) for t in v["stages"])
    return True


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


def atomic_write_text(path: Path, text: str, tmp_dir: Path | None = None) -> None:
    """Write ``text`` to ``path`` via a temporary file, fsync and ``os.replace``.

    Parameters
    ----------
    tmp_dir : Path, optional
        Folder of the temporary file (same filesystem; default beside ``path``). The cache passes its
        ``tmp/`` so that a writer killed mid-write leaves its debris where the next run looks for it.
    """
    folder = tmp_dir if tmp_dir is not None else path.parent
    tmp = folder / (debris_name("", path.name.lstrip(".")).lstrip("-") + ".tmp")
    if tmp_dir is None:
        tmp = tmp.with_name("." + tmp.name)
    try:
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _stamp(path: Path) -> list[int]:
    st = os.lstat(path)
    if not _stat.S_ISREG(st.st_mode):
        raise CacheError(f"{path}: not a regular file")
    return [st.st_size, st.st_mtime_ns, st.st_ino]


@dataclass
class Entry:
    """A complete cache entry."""

    dir: Path
    manifest: dict
    #: {output: [size, mtime_ns, inode]} accepted for each artefact file (at write or lookup): a load
    #: that finds the same stamp before and after reading skips the content digest
    trusted: dict = field(default_factory=dict)

    @property
    def key(self) -> str:
        return self.manifest["key"]

    def digest(self, output: str) -> str:
        return self.manifest["outputs"][output]["digest"]

    def path(self, output: str) -> Path:
        name = self.manifest["outputs"][output]["file"]
        if name != f"{output}.h5":  # validate_manifest guarantees it; never follow another name
            raise CacheError(f"{self.dir}: manifest names file {name!r} for output {output!r}")
        return self.dir / name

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

    def __init__(self, root: str | os.PathLike, stale_lock_after: float = 60.0,
                 verify_loads: bool | None = None):
        self.root = Path(root).resolve()
        self.stale_lock_after = stale_lock_after
        if verify_loads is None:
            verify_loads = os.environ.get("KEYPOSE_FLOW_VERIFY_LOADS", "0").strip().lower() in ("1", "yes", "true")
        #: re-hash every artefact on every load (default: only when its file stamp changed)
        self.verify_loads = verify_loads
        self._memos: dict[str, dict] = {}
        #: memos whose file did not match the schema: rewritten by :meth:`save_repaired_memos`
        self.repaired_memos: set[str] = set()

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

    @property
    def tmp_dir(self) -> Path:
        """Where entries and bookkeeping files are written before they are renamed into place."""
        return self.root / "tmp"

    def _tmp(self) -> Path:
        d = self.tmp_dir
        d.mkdir(parents=True, exist_ok=True)
        return d

    def clean_debris(self, min_age: float = 0.0) -> dict[str, int]:
        """Remove what killed processes left behind: stale locks, lock temp files, and temporary
        entries/files of dead writers (named ``...-PID@HOST``). A file of a live process, or of another
        host younger than a day, is left alone.

        Returns
        -------
        dict
            Counts: ``locks``, ``tmp``.
        """
        n_locks = clean_lock_dir(self.root / "locks", self.stale_lock_after)
        n_tmp = 0
        now = time.time()
        dirs = [self.tmp_dir, self.root / ".memo", self.runs_dir]
        for d in dirs:
            try:
                it = list(os.scandir(d))
            except OSError:
                continue
            for e in it:
                owner = debris_owner(e.name)
                legacy = d != self.tmp_dir and e.name.startswith(".") and e.name.endswith(".tmp")
                if owner is None and not legacy and d != self.tmp_dir:
                    continue
                try:
                    age = now - e.stat(follow_symlinks=False).st_mtime
                except OSError:
                    continue
                if age < min_age:
                    continue
                if owner is not None:
                    pid, host = owner
                    dead = (host == HOST and not pid_alive(pid)) or (host != HOST and age > 86400)
                else:
                    dead = age > 3600  # an old-style name without its owner
                if not dead:
                    continue
                try:
                    if e.is_dir(follow_symlinks=False):
                        shutil.rmtree(e.path, ignore_errors=True)
                    else:
                        os.unlink(e.path)
                    n_tmp += 1
                except OSError:
                    pass
        return {"locks": n_locks, "tmp": n_tmp}

    # ------------------------------------------------------------------ memos
    def memo(self, name: str) -> dict:
        """A stat-keyed memo loaded from ``.memo/<name>.json``: empty when absent or unreadable, and
        without the entries that do not match the memo's schema (a memo is a cache: what is dropped is
        recomputed, and the memo is rewritten at the end of the run)."""
        if name not in self._memos:
            p = self.root / ".memo" / f"{name}.json"
            try:
                data = read_json(p)
            except FileNotFoundError:
                data = {}
            except (OSError, ValueError) as e:
                log.info("memo %s is unreadable (%s); rebuilding it", p, e)
                data = {}
            if not isinstance(data, dict):
                log.info("memo %s is a JSON %s, not an object; rebuilding it", p, type(data).__name__)
                data = {}
                self.repaired_memos.add(name)
            bad = [k for k, v in data.items() if not _valid_memo_entry(name, k, v)]
            for k in bad:
                del data[k]
            if bad:
                log.info("memo %s: %d entries do not match its schema; recomputing them", p, len(bad))
                self.repaired_memos.add(name)
            self._memos[name] = data
        return self._memos[name]

    def save_memo(self, name: str) -> None:
        """Write a memo back (atomically; last writer wins, which is fine for a memo)."""
        if name not in self._memos:
            return
        d = self.root / ".memo"
        try:
            d.mkdir(parents=True, exist_ok=True)
            atomic_write_text(d / f"{name}.json", json.dumps(self._memos[name]), self._tmp())
        except OSError as e:
            log.debug("cannot save memo %s: %s", name, e)

    def save_repaired_memos(self) -> None:
        """Rewrite the memos whose file did not match its schema (read-only caches: skipped)."""
        for name in sorted(self.repaired_memos):
            if (self.root / ".memo").is_dir():
                self.save_memo(name)
        self.repaired_memos.clear()

    # ------------------------------------------------------------------ reading
    def _manifest(self, d: Path) -> Any:
        try:
            return read_json(d / MANIFEST)
        except FileNotFoundError:
            return None

    def valid_manifest(self, d: Path, key: str | None = None) -> dict | None:
        """The manifest of entry folder ``d`` when it is readable and valid, else None."""
        try:
            m = self._manifest(d)
        except (OSError, ValueError):
            return None
        return m if m is not None and validate_manifest(m, key) is None else None

    def lookup(self, plugin_id: str, key: str, *, touch: bool = True) -> Entry | None:
        """The entry for ``key`` if it is complete and intact, else None.

        Raises
        ------
        CacheError
            When an entry exists but is partial or corrupt (the caller quarantines it under the lock).
        """
        d = self.entry_dir(plugin_id, key)
        if d.is_symlink():
            raise CacheError(f"{d}: the entry folder is a symbolic link (not followed)")
        try:
            m = self._manifest(d)
        except (OSError, ValueError) as e:
            raise CacheError(f"{d}: unreadable manifest ({e})") from None
        if m is None:
            if d.exists():
                raise CacheError(f"{d}: entry without manifest (partial write)")
            return None
        problem = validate_manifest(m, key)
        if problem:
            raise CacheError(f"{d}: {problem}")
        entry = Entry(d, m)
        verified = None
        for out, rec in m["outputs"].items():
            p = entry.path(out)
            try:
                st = _stamp(p)
            except FileNotFoundError:
                raise CacheError(f"{p}: artefact file missing") from None
            if st == rec.get("stat"):
                entry.trusted[out] = st
                continue
            if verified is None:
                try:
                    verified = read_json(d / "verified.json", 1 << 20)
                except (OSError, ValueError):
                    verified = {}
                if not isinstance(verified, dict):
                    verified = {}
            if verified.get(out) == st:
                entry.trusted[out] = st
                continue
            self.verify_output(entry, out)  # raises CacheError
            entry.trusted[out] = st
            verified = {k: v for k, v in verified.items() if k in m["outputs"] and _is_stamp(v)}
            verified[out] = st
            try:
                atomic_write_text(d / "verified.json", json.dumps(verified), self._tmp())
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
            _stamp(p)  # a regular file, not a link or a FIFO
        except FileNotFoundError:
            raise CacheError(f"{p}: artefact file missing") from None
        try:
            art = h5store.read_artefact(str(p))
        except Exception as e:  # noqa: BLE001 - h5py raises many kinds on a damaged file
            raise CacheError(f"{p}: cannot read ({type(e).__name__}: {e})") from None
        got = digest_artefact(art)
        if got != entry.digest(output):
            raise CacheError(f"{p}: content digest {got[:12]} != recorded {entry.digest(output)[:12]}")
        return art

    def load(self, entry: Entry, output: str, *, full: bool | None = None) -> dict:
        """Load one output of an entry (raises :class:`CacheError` when corrupt).

        Parameters
        ----------
        full : bool, optional
            Re-hash the content whatever the file's stamp (default: :attr:`verify_loads`). Otherwise
            the content digest is checked only when the file's (size, mtime, inode) is not the one
            accepted when the entry was written or looked up, or changes while it is read.
        """
        full = self.verify_loads if full is None else full
        st0 = entry.trusted.get(output)
        if full or st0 is None:
            return self.verify_output(entry, output)
        p = entry.path(output)
        try:
            if _stamp(p) != st0:
                return self.verify_output(entry, output)
        except FileNotFoundError:
            raise CacheError(f"{p}: artefact file missing") from None
        try:
            art = h5store.read_artefact(str(p))
        except Exception as e:  # noqa: BLE001 - h5py raises many kinds on a damaged file
            raise CacheError(f"{p}: cannot read ({type(e).__name__}: {e})") from None
        try:
            same = _stamp(p) == st0
        except FileNotFoundError:
            same = False  # replaced while read (a repair): what was read was complete; check it
        return art if same else self.verify_output(entry, output)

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
              manifest: dict, provenance: dict[str, str], adopt: dict[str, str] | None = None) -> Entry:
        """Write an entry atomically (call with the key's lock held).

        Parameters
        ----------
        artefacts : {output: normalised artefact}
        digests : {output: content digest}
        manifest : dict
            Extra manifest fields (plugin, key inputs, diagnostics, seconds ...).
        provenance : dict of str
            Root attributes of every HDF5 file.
        adopt : dict, optional
            ``{output: scratch spool file}``: that output's lazy arrays are moved out of the stage's
            spool file instead of copied (:func:`keypose_flow.engine.h5store.write_artefact`).
        """
        final = self.entry_dir(plugin_id, key)
        parent = final.parent
        parent.mkdir(parents=True, exist_ok=True)
        for junk in list(parent.glob(f".tmp-{key}-*")) + list(parent.glob(f".old-{key}-*")):
            shutil.rmtree(junk, ignore_errors=True)  # left by a killed writer of an older version
        tmp = self._tmp() / debris_name("entry", key)
        tmp.mkdir()
        outputs = {}
        for out, art in artefacts.items():
            fname = f"{out}.h5"
            prov = dict(provenance, output=out, digest=digests[out])
            h5store.write_artefact(str(tmp / fname), art, prov, adopt=(adopt or {}).get(out))
            st = _stamp(tmp / fname)
            outputs[out] = {"file": fname, "digest": digests[out], "size": st[0], "stat": st}
        m = dict(manifest, schema=ENTRY_SCHEMA, key=key, plugin=plugin_id, outputs=outputs,
                 written=datetime.now(timezone.utc).isoformat(timespec="seconds"))
        atomic_write_text(tmp / MANIFEST, json.dumps(m, indent=1, sort_keys=True, default=str))
        _fsync_dir(tmp)
        trusted = {o: list(r["stat"]) for o, r in outputs.items()}
        old = None
        if final.exists() or final.is_symlink():
            old = self.tmp_dir / debris_name("old", key)
            os.rename(final, old)
        os.rename(tmp, final)
        _fsync_dir(parent)
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
        return Entry(final, m, trusted)

    def quarantine(self, plugin_id: str, key: str, reason: str) -> Path | None:
        """Move a bad entry aside into ``quarantine/`` (call with the key's lock held)."""
        d = self.entry_dir(plugin_id, key)
        if d.is_symlink():  # not made by the cache: drop the link, never follow it
            log.warning("removed cache entry %s %s: a symbolic link (%s)", plugin_id, key[:12], reason)
            os.unlink(d)
            return None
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
        """(plugin dir name, key, entry dir) of every entry directory (complete or not).

        Only real folders named like entries (``KIND__NAME/kk/<hex key starting with kk>``) are listed;
        symbolic links and other names are skipped (never followed).
        """
        if not self.root.is_dir():
            return
        for pdir in sorted(self.root.iterdir()):
            if pdir.is_symlink() or not pdir.is_dir() or "__" not in pdir.name or pdir.name.startswith("."):
                continue
            for sub in sorted(pdir.iterdir()):
                if sub.is_symlink() or not sub.is_dir() or len(sub.name) != 2:
                    continue
                for d in sorted(sub.iterdir()):
                    if d.is_symlink() or not d.is_dir() or not _KEY.match(d.name) or d.name[:2] != sub.name:
                        continue
                    yield pdir.name, d.name, d

    def plugin_id_of(self, dir_name: str) -> str:
        kind, _, name = dir_name.partition("__")
        return f"{kind}/{name}"

    def find_key(self, prefix: str) -> list[Entry]:
        """Complete entries whose key starts with ``prefix``."""
        out = []
        for pname, key, d in self.entries():
            if key.startswith(prefix):
                m = self.valid_manifest(d, key)
                if m:
                    out.append(Entry(d, m))
        return out

    def write_run(self, record: dict, name: str) -> Path:
        """Write a run manifest under ``runs/`` and return its path."""
        self.runs_dir.mkdir(parents=True, exist_ok=True)
        safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in name)[:60] or "pipeline"
        stamp = time.strftime("%Y%m%dT%H%M%S") + f".{time.time_ns() % 10**9:09d}"
        p = self.runs_dir / f"{stamp}-{safe}-{os.getpid()}-{uuid.uuid4().hex[:4]}.json"
        atomic_write_text(p, json.dumps(record, indent=1, sort_keys=True, default=str), self._tmp())
        return p

    def runs(self, bad: list[tuple[Path, str]] | None = None) -> list[tuple[Path, dict]]:
        """Valid run manifests, newest first.

        Parameters
        ----------
        bad : list, optional
            Receives ``(path, problem)`` of every run manifest that is unreadable or does not match
            :func:`validate_run` (those are left out).
        """
        if not self.runs_dir.is_dir():
            return []
        out = []
        for p in self.runs_dir.glob("*.json"):
            if p.name.startswith("."):
                continue
            try:
                run = read_json(p)
                problem = validate_run(run)
            except FileNotFoundError:
                continue
            except (OSError, ValueError) as e:
                problem = str(e)
            if problem:
                log.debug("ignoring run manifest %s: %s", p, problem)
                if bad is not None:
                    bad.append((p, problem))
                continue
            out.append((p, run))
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
