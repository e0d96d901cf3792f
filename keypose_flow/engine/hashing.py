"""Content digests: canonical JSON, arrays, whole artefacts, and user files (memoised on stat).

Every digest is a hex SHA-256 (hardware-accelerated on CPUs with SHA extensions, where it is about
twice as fast as BLAKE2b; see ``benchmarks/engine.py``). Array digests see the dtype, the shape and
the C-order bytes
(so a transposed copy or a Fortran-ordered array with equal values gets the same digest, while a change
of dtype, shape or any bit of any value gives a different one). String arrays are digested by their
UTF-8 elements (not numpy's fixed item width), so they keep their digest through an HDF5 round trip.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import stat
from pathlib import Path
from typing import Any, Iterable

import numpy as np

from .arrays import is_lazy

__all__ = ["canonical_json", "digest_bytes", "digest_json", "digest_array", "digest_artefact",
           "normalize_artefact", "ArtefactError", "FileDigester"]

_CHUNK = 1 << 22


class ArtefactError(TypeError):
    """A stage returned something that is not a storable artefact (message names the key path)."""


def _new() -> "hashlib._Hash":
    return hashlib.sha256()


def _json_default(obj: Any) -> Any:
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.floating,)):
        return float(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (set, frozenset)):
        return sorted(obj)
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON-serialisable: {type(obj).__name__}")


def canonical_json(obj: Any) -> str:
    """JSON with sorted keys and no whitespace; tuples become lists, numpy scalars python scalars."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False,
                      default=_json_default)


def digest_bytes(data: bytes | memoryview) -> str:
    """SHA-256 of a byte buffer, hex."""
    h = _new()
    h.update(data)
    return h.hexdigest()


def digest_json(obj: Any) -> str:
    """Digest of :func:`canonical_json` of ``obj``."""
    return digest_bytes(canonical_json(obj).encode("utf-8"))


def _update_array(h: Any, a: np.ndarray) -> None:
    if a.dtype.kind == "U":
        flat = a.reshape(-1)
        h.update(b"str" + repr(a.shape).encode())
        for s in flat.tolist():
            b = s.encode("utf-8")
            h.update(len(b).to_bytes(8, "little"))
            h.update(b)
        return
    if a.dtype.hasobject:
        raise ArtefactError("object arrays cannot be digested; convert to a numeric or str dtype")
    h.update(a.dtype.str.encode() + b"|" + (a.dtype.descr.__repr__().encode() if a.dtype.fields else b"")
             + repr(a.shape).encode())
    c = np.ascontiguousarray(a)
    if c.size:
        h.update(memoryview(c).cast("B"))


def _update_lazy(h: Any, a: Any) -> None:
    """What :func:`_update_array` feeds for the same values in memory, read block by block."""
    dt = np.dtype(a.dtype)
    if dt.kind == "U" or dt.hasobject:
        _update_array(h, np.asarray(a))
        return
    h.update(dt.str.encode() + b"|" + (dt.descr.__repr__().encode() if dt.fields else b"")
             + repr(tuple(int(x) for x in a.shape)).encode())
    for _, block in a.iter_chunks():
        c = np.ascontiguousarray(block, dtype=dt)
        if c.size:
            h.update(memoryview(c).cast("B"))


def digest_array(a: np.ndarray) -> str:
    """Digest of one array: dtype, shape and C-order content.

    Parameters
    ----------
    a : ndarray of any shape
        Numeric, bool or str dtype.

    Returns
    -------
    str
        64 hex characters.
    """
    h = _new()
    if is_lazy(a):
        _update_lazy(h, a)
    else:
        _update_array(h, np.asarray(a))
    return h.hexdigest()


def _to_leaf(value: Any, where: str) -> Any:
    """Normalise one artefact leaf to what the HDF5 store gives back."""
    if isinstance(value, str):
        if "\x00" in value:
            raise ArtefactError(f"{where}: strings may not contain NUL characters (HDF5 cannot store them)")
        return str(value)
    if value is None or isinstance(value, bool):
        return value
    if isinstance(value, (int, np.integer)) and not isinstance(value, np.bool_):
        v = int(value)
        if not -(1 << 63) <= v < (1 << 63):
            raise ArtefactError(f"{where}: integer {v} does not fit in int64; store it as a float or str")
        return v
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if is_lazy(value):
        if hasattr(value, "finish"):  # an ArraySpool a stage filled: what it wrote, read lazily
            value = value.finish()
        if np.dtype(value.dtype).kind not in "biuf":
            raise ArtefactError(f"{where}: a lazy array of dtype {value.dtype} is not storable; use numeric "
                                f"or bool")
        return value
    if isinstance(value, (list, tuple)):
        arr = np.asarray(value)
        if arr.dtype.hasobject:
            raise ArtefactError(f"{where}: a list that numpy cannot turn into a numeric, bool or str array "
                                f"(ragged or mixed); store it as a dict of arrays instead")
        value = arr
    if isinstance(value, np.ndarray):
        if value.dtype.hasobject:
            raise ArtefactError(f"{where}: object arrays are not storable; use a numeric, bool or str dtype")
        if value.dtype.kind == "S":
            value = value.astype(str)
        if value.dtype.kind not in "biufcU":
            raise ArtefactError(f"{where}: dtype {value.dtype} is not storable; use numeric, bool or str")
        if value.dtype.kind == "U":
            items = value.reshape(-1).tolist()
            if any("\x00" in x for x in items):
                raise ArtefactError(f"{where}: strings may not contain NUL characters (HDF5 cannot store them)")
            # canonical item width: what an HDF5 round trip yields
            value = np.array(items, dtype=str).reshape(value.shape) if value.size else \
                np.zeros(value.shape, dtype="<U1")
        return value
    raise ArtefactError(f"{where}: {type(value).__name__} is not storable; an artefact holds numpy arrays, "
                        f"int, float, bool, str, None and dicts of those")


def normalize_artefact(art: Any, where: str = "artefact", *, readonly: bool = True) -> dict:
    """Return the canonical in-memory form of an artefact: exactly what the store loads back.

    Lists and tuples become arrays, numpy scalars python scalars, bytes arrays str arrays. Arrays are
    made read-only when ``readonly`` (stages must not mutate their inputs).

    Raises
    ------
    ArtefactError
        Naming the key path, for anything that cannot be stored.
    """
    if not isinstance(art, dict):
        raise ArtefactError(f"{where}: an artefact must be a dict, got {type(art).__name__}")
    out: dict = {}
    for k, v in art.items():
        if not isinstance(k, str) or not k or "/" in k or "\x00" in k or k in (".", "..") \
                or k.startswith("kf:"):
            raise ArtefactError(f"{where}: key {k!r} is not allowed (non-empty str without '/' or NUL, "
                                f"not '.', '..' or starting with 'kf:')")
        sub = f"{where}/{k}"
        if isinstance(v, dict):
            out[k] = normalize_artefact(v, sub, readonly=readonly)
        else:
            leaf = _to_leaf(v, sub)
            if isinstance(leaf, np.ndarray) and readonly:
                if leaf.flags.writeable:
                    leaf = leaf.view()
                    leaf.flags.writeable = False
            out[k] = leaf
    return out


def _update_artefact(h: Any, art: dict) -> None:
    for k in sorted(art):
        v = art[k]
        kb = k.encode("utf-8")
        h.update(len(kb).to_bytes(4, "little") + kb)
        if isinstance(v, dict):
            h.update(b"{")
            _update_artefact(h, v)
            h.update(b"}")
        elif isinstance(v, np.ndarray):
            h.update(b"A")
            _update_array(h, v)
        elif is_lazy(v):
            h.update(b"A")
            _update_lazy(h, v)
        elif v is None:
            h.update(b"N")
        elif isinstance(v, bool):
            h.update(b"B1" if v else b"B0")
        elif isinstance(v, int):
            h.update(b"I" + str(v).encode())
        elif isinstance(v, float):
            h.update(b"F" + (float.hex(v) if math.isfinite(v) or math.isinf(v) else "nan").encode())
        elif isinstance(v, str):
            b = v.encode("utf-8")
            h.update(b"S" + len(b).to_bytes(8, "little") + b)
        else:  # pragma: no cover - normalize_artefact rejects these first
            raise ArtefactError(f"cannot digest {type(v).__name__} at key {k!r}")


def digest_artefact(art: dict) -> str:
    """Digest of a *normalised* artefact (see :func:`normalize_artefact`): names, types and values."""
    h = _new()
    _update_artefact(h, art)
    return h.hexdigest()


def _digest_file(path: str) -> str:
    h = _new()
    with open(path, "rb") as f:
        while True:
            b = f.read(_CHUNK)
            if not b:
                break
            h.update(b)
    return h.hexdigest()


class FileDigester:
    """Content digests of user files and folders, memoised on (size, mtime_ns, inode).

    Parameters
    ----------
    memo : dict, optional
        ``{abs_path: [size, mtime_ns, inode, digest]}``; shared with the on-disk memo of the cache.
    """

    def __init__(self, memo: dict | None = None):
        self.memo: dict = memo if memo is not None else {}
        self.dirty = False

    def file(self, path: str) -> str:
        """Digest of one file's bytes (``"missing"`` when it does not exist)."""
        p = os.path.abspath(path)
        try:
            st = os.stat(p)
        except FileNotFoundError:
            return "missing"
        if not stat.S_ISREG(st.st_mode):  # a FIFO or device is never opened (it could block forever)
            return "not-a-regular-file"
        stamp = [st.st_size, st.st_mtime_ns, st.st_ino]
        rec = self.memo.get(p)
        if rec is not None and rec[:3] == stamp:
            return rec[3]
        d = _digest_file(p)
        self.memo[p] = stamp + [d]
        self.dirty = True
        return d

    def path(self, path: str) -> str:
        """Digest of a file, or of a folder (relative names and contents of every file below it)."""
        p = os.path.abspath(path)
        if not os.path.isdir(p):
            return self.file(p)
        h = _new()
        for root, dirs, files in os.walk(p):
            dirs.sort()
            for name in sorted(files):
                full = os.path.join(root, name)
                rel = os.path.relpath(full, p).replace(os.sep, "/")
                h.update(rel.encode("utf-8") + b"\0" + self.file(full).encode() + b"\n")
        return "dir:" + h.hexdigest()

    def many(self, paths: Iterable[str]) -> dict[str, str]:
        """``{path as given: digest}`` for each path (in the order given, duplicates once)."""
        return {str(p): self.path(str(p)) for p in paths}
