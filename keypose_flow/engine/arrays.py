"""Arrays larger than memory: read lazily from HDF5 in chunks, written in order through a spool.

A long clip (15,000 frames of 320x240 BGR are 3.5 GB; the scene also carries the true background and
person masks) does not fit in memory in one piece. Two classes keep it on disk:

* :class:`LazyArray` — a read-only array backed by an HDF5 dataset (an artefact file of the cache, or a
  spool file). ``shape``, ``dtype``, ``len``, ``a[t]``, ``a[a:b]``, ``a[[i, j]]``, ``a[t, v0:v1]`` read
  only the frames asked for (numpy arrays come back); ``iter_chunks()`` walks axis 0 in blocks;
  ``np.asarray(a)`` reads the whole array (it works, but it is what streaming avoids). It pickles by
  (file, dataset), so a worker process opens the file itself instead of receiving the data.
* :class:`ArraySpool` — an array of a known shape filled in order along axis 0 (``spool[t] = frame``,
  ``spool[t, v0:v1, u0:u1] = m``): one chunk of frames is held in memory and written out when the writer
  moves past it. :meth:`ArraySpool.finish` gives the :class:`LazyArray` of what was written.

The engine stores a lazy array chunk by chunk and digests it the same way (the digest equals the one of
the same values as an in-memory ndarray, so a stage's output digest does not depend on how it was
held). Arrays of 3 or more axes (image stacks) and at least :func:`lazy_bytes` bytes are stored in chunks and loaded back lazily
(``$KEYPOSE_FLOW_LAZY_MB``, default 64 MB: the default 200-frame scene stays in memory, a long clip
does not). ``Context.allocate`` gives a stage an ndarray below that size and a spool above it.

Duck typing: code outside the engine (the core's views, its frame loops) recognises a lazy array by
:func:`is_lazy` (``iter_chunks`` + ``shape`` + ``dtype``), never by importing this module.
"""
from __future__ import annotations

import atexit
import os
import shutil
import tempfile
import threading
import weakref
from typing import Any, Iterator

import numpy as np

__all__ = ["LazyArray", "ArraySpool", "is_lazy", "lazy_bytes", "chunk_len_for", "close_files",
           "iter_blocks"]

#: target bytes of one HDF5 chunk (a few frames of a small video, one frame of a large one)
CHUNK_BYTES = 4 << 20
#: the HDF5 chunk cache of an open lazy file (bytes)
CACHE_BYTES = 32 << 20


def lazy_bytes() -> int:
    """Arrays of at least this many bytes are stored chunked and loaded lazily
    (``$KEYPOSE_FLOW_LAZY_MB`` megabytes, default 64; 0 makes every array of 3+ axes lazy: image stacks, never small tables)."""
    env = os.environ.get("KEYPOSE_FLOW_LAZY_MB", "").strip()
    if env:
        try:
            mb = float(env)
        except ValueError:
            raise ValueError(f"KEYPOSE_FLOW_LAZY_MB={env!r} is not a number; unset it or give e.g. 64") from None
        return max(0, int(mb * (1 << 20)))
    return 64 << 20


def chunk_len_for(shape: tuple, dtype: Any) -> int:
    """Rows of axis 0 per HDF5 chunk: about :data:`CHUNK_BYTES`, at least 1."""
    row = int(np.dtype(dtype).itemsize * int(np.prod(shape[1:], dtype=np.int64)))
    return int(max(1, min(max(1, int(shape[0])), CHUNK_BYTES // max(row, 1))))


def is_lazy(a: Any) -> bool:
    """True for an array-like read in chunks (:class:`LazyArray`, :class:`ArraySpool`, or any object
    with ``shape``, ``dtype`` and ``iter_chunks``) — not for an ndarray."""
    return not isinstance(a, np.ndarray) and hasattr(a, "iter_chunks") and hasattr(a, "shape") \
        and hasattr(a, "dtype")


def iter_blocks(a: Any, n: int | None = None) -> Iterator[tuple[int, np.ndarray]]:
    """``(start, block)`` along axis 0 of an ndarray or a lazy array, blocks of ``n`` rows (default:
    the lazy array's chunk length, or about :data:`CHUNK_BYTES`)."""
    if is_lazy(a):
        yield from a.iter_chunks(n)
        return
    a = np.asarray(a)
    n = int(n or chunk_len_for(a.shape, a.dtype)) if a.ndim else 1
    for s in range(0, len(a), n):
        yield s, a[s:s + n]


# ------------------------------------------------------------------------- open files (per process)
_files: dict[tuple[int, str], Any] = {}
_files_lock = threading.Lock()
#: live spools, so that a forked child can give each a fresh lock (see :func:`_fresh_locks_after_fork`)
_spools: "weakref.WeakSet[ArraySpool]" = weakref.WeakSet()


def _fresh_locks_after_fork() -> None:
    """In a forked child: new locks for the open-file table and every live spool (the parent's file
    handles stay in the table under the parent's pid, which the child never looks up). A lock that
    another thread of the parent held at the fork would otherwise stay held for ever in the child (that
    thread does not exist there), and the child's first lazy read would block without a message
    (keypose_flow.refine.screen_parallel forks worker processes from a runner whose stages run in
    threads)."""
    global _files_lock
    _files_lock = threading.Lock()
    for sp in list(_spools):
        sp._lock = threading.Lock()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_fresh_locks_after_fork)


def _h5py():
    import h5py  # deferred (a fully cached run never imports h5py)
    return h5py


def _open(path: str) -> Any:
    try:
        st = os.stat(path)
        stamp = (st.st_ino, st.st_mtime_ns)
    except FileNotFoundError:
        stamp = None  # deleted while open (a finished scratch file): the open handle still reads it
    key = (os.getpid(), path)
    with _files_lock:
        rec = _files.get(key)
        if rec is not None and (stamp is None or rec[1] == stamp) and rec[0].id.valid:
            return rec[0]
        if rec is not None and rec[0].id.valid:
            try:
                rec[0].close()  # the file was replaced (a repaired cache entry): read the new one
            except Exception:  # noqa: BLE001
                pass
        f = _h5py().File(path, "r", rdcc_nbytes=CACHE_BYTES, rdcc_nslots=10007)
        _files[key] = (f, stamp)
        return f


def close_files(under: str | os.PathLike | None = None) -> int:
    """Close the lazily opened files of this process (those below folder ``under``, or all); returns
    how many. A lazy array whose file was closed opens it again on its next read."""
    pid = os.getpid()
    root = None if under is None else os.path.abspath(os.fspath(under)) + os.sep
    n = 0
    with _files_lock:
        for key in [k for k in _files if k[0] == pid and (root is None or k[1].startswith(root))]:
            f = _files.pop(key)[0]
            try:
                f.close()
            except Exception:  # noqa: BLE001 - closing a file whose folder is gone
                pass
            n += 1
    return n


atexit.register(close_files)


# ------------------------------------------------------------------------- indexing helpers
def _axis0(idx: Any) -> tuple[Any, tuple]:
    """Split an index into (the axis-0 part, the rest)."""
    if not isinstance(idx, tuple):
        idx = (idx,)
    if idx and idx[0] is Ellipsis:
        if len(idx) == 1:
            return slice(None), ()
        return slice(None), (Ellipsis,) + idx[1:]  # a[..., x]: every frame, then x on the last axes
    return (idx[0], idx[1:]) if idx else (slice(None), ())


def _as_index(i: Any, n: int, where: str) -> int:
    j = int(i)
    if j < -n or j >= n:
        raise IndexError(f"{where}: index {j} is out of bounds for axis 0 with size {n}")
    return j + n if j < 0 else j


class LazyArray:
    """A read-only array backed by dataset ``name`` of HDF5 file ``path`` (see the module doc).

    Parameters
    ----------
    path : str
        The HDF5 file (kept open in this process after the first read).
    name : str
        The dataset's path inside the file (``"/frames"``, ``"/groundtruth/background"``).

    Attributes
    ----------
    shape : tuple of int
    dtype : numpy.dtype
    chunk_len : int
        Rows of axis 0 per stored chunk (the block length of :meth:`iter_chunks`).
    """

    __array_priority__ = 10.0

    def __init__(self, path: str | os.PathLike, name: str):
        self.path = os.path.abspath(os.fspath(path))
        self.name = str(name)
        ds = self._ds()
        self.shape = tuple(int(x) for x in ds.shape)
        self.dtype = np.dtype(ds.dtype)
        self.chunk_len = int(ds.chunks[0]) if ds.chunks else chunk_len_for(self.shape, self.dtype)

    def _ds(self) -> Any:
        return _open(self.path)[self.name]

    # -- array protocol
    @property
    def ndim(self) -> int:
        return len(self.shape)

    @property
    def size(self) -> int:
        return int(np.prod(self.shape, dtype=np.int64))

    @property
    def nbytes(self) -> int:
        return self.size * self.dtype.itemsize

    def __len__(self) -> int:
        if not self.shape:
            raise TypeError("len() of a 0-d lazy array")
        return self.shape[0]

    def __repr__(self) -> str:
        return f"LazyArray(shape={self.shape}, dtype={self.dtype}, file={self.path!r}, dataset={self.name!r})"

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        a = self._read(slice(None))
        return a if dtype is None else a.astype(dtype, copy=False)

    def __reduce__(self):
        return (LazyArray, (self.path, self.name))

    def _read(self, sel: Any) -> np.ndarray:
        return np.asarray(self._ds()[sel])

    def __getitem__(self, idx: Any) -> Any:
        if not self.shape:
            return self._read(())[idx]
        first, rest = _axis0(idx)
        n = self.shape[0]
        if first is None:  # a[None, ...]
            return np.asarray(self)[idx]
        if isinstance(first, (int, np.integer)):
            block = self._read(_as_index(first, n, "LazyArray"))
            return block[rest] if rest else block
        if isinstance(first, slice):
            start, stop, step = first.indices(n)
            if step == 1 or (step > 0 and stop <= start):
                block = self._read(slice(start, max(start, stop)))
            else:   # one read per frame: h5py's strided selection is ~15x slower (benchmarks/pipeline.py)
                block = self._take(np.arange(start, stop, step))
            return block[(slice(None),) + rest] if rest else block
        sel = np.asarray(first)
        if sel.dtype == bool:
            if sel.shape != (n,):
                raise IndexError(f"LazyArray: boolean index of shape {sel.shape} for axis 0 of size {n}")
            sel = np.flatnonzero(sel)
        if sel.dtype.kind not in "iu":
            raise IndexError(f"LazyArray: axis-0 index must be int, slice, int or bool array; got {sel.dtype}")
        block = self._take(sel.reshape(-1)).reshape(sel.shape + self.shape[1:])
        return block[(slice(None),) * sel.ndim + rest] if rest else block

    def _take(self, idxs: np.ndarray) -> np.ndarray:
        n = self.shape[0]
        idxs = np.array([_as_index(i, n, "LazyArray") for i in idxs.tolist()], np.int64)
        if not len(idxs):
            return np.empty((0,) + self.shape[1:], self.dtype)
        uniq, inv = np.unique(idxs, return_inverse=True)
        if len(uniq) > 1 and np.all(np.diff(uniq) == 1):
            block = self._read(slice(int(uniq[0]), int(uniq[-1]) + 1))
        else:
            block = np.stack([self._read(int(i)) for i in uniq])
        return block[inv]

    def __iter__(self) -> Iterator[np.ndarray]:
        for _, block in self.iter_chunks():
            yield from block

    def iter_chunks(self, n: int | None = None) -> Iterator[tuple[int, np.ndarray]]:
        """``(start, block)`` over axis 0 in order, blocks of ``n`` rows (default :attr:`chunk_len`)."""
        n = int(n or self.chunk_len)
        for s in range(0, self.shape[0], n):
            yield s, self._read(slice(s, min(s + n, self.shape[0])))

    # -- conveniences that read everything (as numpy would)
    def __getattr__(self, name: str) -> Any:
        # any other ndarray attribute (reshape, mean, transpose, ...): on the whole array, read into
        # memory — correct for code written for ndarrays, but what a streaming consumer avoids
        if name.startswith("__") or name in ("path", "name", "shape", "dtype", "chunk_len"):
            raise AttributeError(name)
        if hasattr(np.ndarray, name):
            return getattr(np.asarray(self), name)
        raise AttributeError(f"'LazyArray' object has no attribute {name!r}")

    def astype(self, dtype: Any, copy: bool = True) -> np.ndarray:
        return np.asarray(self).astype(dtype, copy=copy)

    def copy(self) -> np.ndarray:
        return np.asarray(self).copy()

    @property
    def flags(self):  # noqa: D401 - numpy-like
        """Read-only (``flags.writeable`` is False)."""
        class _F:
            writeable = False
            c_contiguous = True
        return _F()


# ------------------------------------------------------------------------- writing in order
_scratch_dirs: list[str] = []


def _rm_scratch() -> None:
    for d in _scratch_dirs:
        close_files(d)
        shutil.rmtree(d, ignore_errors=True)


atexit.register(_rm_scratch)


def scratch_dir() -> str:
    """A temporary folder removed at exit (spools of stages run outside the runner: tests, notebooks)."""
    d = tempfile.mkdtemp(prefix="keypose-flow-spool-")
    _scratch_dirs.append(d)
    return d


class ArraySpool:
    """An array of a known shape, filled in order along axis 0 into a chunked HDF5 dataset.

    Writes and reads inside the current chunk go to memory; moving past it writes the chunk out (rows
    never written read as ``fill``). Writing to an earlier chunk is allowed (read-modify-write of that
    chunk in the file) but slow: fill in order.

    Parameters
    ----------
    path : str
        The HDF5 file to create (a scratch file: the engine moves or copies the data into the cache
        entry).
    shape : tuple of int
    dtype : numpy dtype
    fill : scalar
        Value of rows never written (0).
    chunk_len : int, optional
        Rows per chunk (default :func:`chunk_len_for`).
    file : h5py.File, optional
        An open (writable) file of ``path`` shared by several spools (a stage's scratch file, see
        ``Context.allocate``); the spool then writes dataset ``name`` in it and leaves it open.
    name : str
        The dataset's name in the file.
    """

    def __init__(self, path: str | os.PathLike, shape: tuple, dtype: Any, fill: Any = 0,
                 chunk_len: int | None = None, *, file: Any = None, name: str = "data"):
        self.path = os.path.abspath(os.fspath(path))
        self.shape = tuple(int(x) for x in shape)
        if not self.shape:
            raise ValueError("ArraySpool: shape must have at least one axis")
        self.dtype = np.dtype(dtype)
        self.fill = fill
        self.chunk_len = int(chunk_len or chunk_len_for(self.shape, self.dtype))
        self.name = "/" + name.lstrip("/")
        self._own_file = file is None
        self._file = _h5py().File(self.path, "w") if file is None else file
        self._ds = self._file.create_dataset(
            self.name, shape=self.shape, dtype=self.dtype, fillvalue=np.asarray(fill, self.dtype),
            chunks=(self.chunk_len,) + self.shape[1:] if self.shape[0] else None)
        self._c0 = 0
        self._buf = np.full((self.chunk_len,) + self.shape[1:], fill, self.dtype)
        self._dirty = False
        self._done: LazyArray | None = None
        self._lock = threading.Lock()
        _spools.add(self)

    ndim = property(lambda self: len(self.shape))
    size = property(lambda self: int(np.prod(self.shape, dtype=np.int64)))
    nbytes = property(lambda self: self.size * self.dtype.itemsize)

    def __len__(self) -> int:
        return self.shape[0]

    def __repr__(self) -> str:
        return f"ArraySpool(shape={self.shape}, dtype={self.dtype}, file={self.path!r})"

    def _flush(self) -> None:
        if self._dirty:
            hi = min(self._c0 + self.chunk_len, self.shape[0])
            self._ds[self._c0:hi] = self._buf[:hi - self._c0]
            self._dirty = False

    def _goto(self, t: int) -> None:
        c0 = (t // self.chunk_len) * self.chunk_len
        if c0 == self._c0:
            return
        self._flush()
        self._c0 = c0
        hi = min(c0 + self.chunk_len, self.shape[0])
        self._buf[:hi - c0] = self._ds[c0:hi]  # unwritten rows read as the fill value
        self._dirty = False

    def _rows(self, first: Any) -> list[int]:
        n = self.shape[0]
        if isinstance(first, (int, np.integer)):
            return [_as_index(first, n, "ArraySpool")]
        if isinstance(first, slice):
            return list(range(*first.indices(n)))
        raise IndexError("ArraySpool: index axis 0 with an int or a slice (fill it in order)")

    def __setitem__(self, idx: Any, value: Any) -> None:
        if self._done is not None:
            raise ValueError("ArraySpool: written after finish()")
        first, rest = _axis0(idx)
        rows = self._rows(first)
        value = np.asarray(value)
        single = isinstance(first, (int, np.integer))
        with self._lock:
            for k, t in enumerate(rows):
                self._goto(t)
                v = value if single or value.ndim == 0 else \
                    (value[k] if value.ndim and len(value) == len(rows) else value)
                if rest:
                    self._buf[t - self._c0][rest] = v
                else:
                    self._buf[t - self._c0] = v
                self._dirty = True

    def __getitem__(self, idx: Any) -> Any:
        if self._done is not None:      # finished: its buffer is gone, the file holds every row
            return self._done[idx]
        first, rest = _axis0(idx)
        rows = self._rows(first)
        with self._lock:
            out = []
            for t in rows:
                if self._c0 <= t < self._c0 + self.chunk_len:
                    out.append(self._buf[t - self._c0].copy())
                else:
                    out.append(np.asarray(self._ds[t]))
        if isinstance(first, (int, np.integer)):
            return out[0][rest] if rest else out[0]
        block = np.stack(out) if out else np.empty((0,) + self.shape[1:], self.dtype)
        return block[(slice(None),) + rest] if rest else block

    def finish(self) -> LazyArray:
        """Write the last chunk, close the file and return its :class:`LazyArray` (idempotent)."""
        with self._lock:
            if self._done is None:
                self._flush()
                if self._own_file:
                    self._file.close()
                else:
                    self._file.flush()
                self._buf = np.empty((0,) + self.shape[1:], self.dtype)
                self._done = LazyArray(self.path, self.name)
            return self._done

    def iter_chunks(self, n: int | None = None) -> Iterator[tuple[int, np.ndarray]]:
        """The finished array's blocks (finishes the spool first)."""
        return self.finish().iter_chunks(n)

    def __array__(self, dtype: Any = None, copy: Any = None) -> np.ndarray:
        return self.finish().__array__(dtype)
