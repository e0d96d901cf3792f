"""Artefact dict <-> HDF5 file (no pickle anywhere).

Layout: a dict is a group; arrays are datasets (str arrays as variable-length UTF-8 strings); python
scalars, strings and ``None`` (an empty attribute) are attributes of their group. Provenance goes into
root attributes whose names start with ``kf:`` (``kf:plugin``, ``kf:version``, ``kf:params``,
``kf:key``, ``kf:inputs``, ``kf:packages``, ``kf:time``, ``kf:diagnostics``, ``kf:digest``); artefact keys
may not start with ``kf:``. Plain h5py reads every file.

Arrays of at least :func:`keypose_flow.engine.arrays.lazy_bytes` bytes (long clips' frames) are stored
as chunked datasets, written block by block when they are lazy themselves, and read back as
:class:`keypose_flow.engine.arrays.LazyArray` (read on demand) by :func:`read_artefact`.
"""
from __future__ import annotations

import os
from typing import Any, Mapping

import numpy as np

from .arrays import LazyArray, chunk_len_for, is_lazy, lazy_bytes

__all__ = ["write_artefact", "read_artefact", "read_provenance", "describe"]

PROVENANCE_PREFIX = "kf:"


def _h5py():
    import h5py  # deferred: a fully cached run never imports h5py
    return h5py


def _write_blocks(g: Any, k: str, v: Any) -> None:
    """A lazy array (or a large ndarray) as a chunked dataset, one block at a time."""
    shape, dt = tuple(int(x) for x in v.shape), np.dtype(v.dtype)
    n = chunk_len_for(shape, dt) if shape and shape[0] else None
    ds = g.create_dataset(k, shape=shape, dtype=dt, chunks=(n,) + shape[1:] if n else None)
    if not shape or not shape[0]:
        if not shape:
            ds[()] = np.asarray(v)
        return
    step = max(n, getattr(v, "chunk_len", n) // n * n)
    if isinstance(v, np.ndarray):
        for s in range(0, shape[0], step):
            ds[s:s + step] = v[s:s + step]
    else:
        for s, block in v.iter_chunks(step):
            ds[s:s + len(block)] = block


def _write_group(g: Any, art: Mapping[str, Any]) -> None:
    h5py = _h5py()
    big = lazy_bytes()
    for k, v in art.items():
        if isinstance(v, dict):
            _write_group(g.create_group(k), v)
        elif is_lazy(v):
            _write_blocks(g, k, v)
        elif isinstance(v, np.ndarray) and v.dtype.kind in "biuf" and v.ndim >= 3 and v.nbytes >= big:
            _write_blocks(g, k, v)
        elif isinstance(v, np.ndarray):
            if v.dtype.kind == "U":
                dt = h5py.string_dtype("utf-8")
                data = np.array([s.encode("utf-8") for s in v.reshape(-1).tolist()], dtype=object)
                g.create_dataset(k, data=data.reshape(v.shape), dtype=dt)
            else:
                g.create_dataset(k, data=v)
        elif v is None:
            g.attrs[k] = h5py.Empty("f")
        elif isinstance(v, bool):
            g.attrs[k] = np.bool_(v)
        elif isinstance(v, int):
            g.attrs[k] = np.int64(v)
        elif isinstance(v, float):
            g.attrs[k] = np.float64(v)
        elif isinstance(v, str):
            g.attrs.create(k, v, dtype=h5py.string_dtype("utf-8"))
        else:  # normalize_artefact guarantees this never happens
            raise TypeError(f"cannot store {type(v).__name__} at {g.name}/{k}")


def _lazy_leaves(art: Mapping[str, Any], prefix: str = "") -> list[tuple[str, Any]]:
    out = []
    for k, v in art.items():
        if isinstance(v, dict):
            out += _lazy_leaves(v, f"{prefix}/{k}")
        elif is_lazy(v):
            out.append((f"{prefix}/{k}", v))
    return out


def _write_adopting(g: Any, art: Mapping[str, Any], prefix: str, moves: dict[str, str]) -> None:
    """Write ``art`` into the scratch file ``g``: lazy leaves are moved to their place (no data copied),
    everything else is written as usual."""
    for k, v in art.items():
        where = f"{prefix}/{k}"
        if isinstance(v, dict):
            sub = g.file.require_group(where)
            _write_adopting(sub, v, where, moves)
        elif where in moves:
            g.file.move(moves[where], where)
        else:
            _write_group(g, {k: v})


#: a spool file whose datasets the artefact does not use hold more than this fraction of its bytes is
#: copied, not adopted (HDF5 does not give a deleted dataset's space back: the entry would keep it)
ADOPT_MAX_UNUSED = 0.25


def can_adopt(art: Mapping[str, Any], spool_file: str) -> bool:
    """Whether :func:`write_artefact` may move the lazy leaves of ``art`` out of ``spool_file`` (each
    one a distinct dataset of that file) instead of copying them: not when the file's other datasets
    (e.g. a stage's intermediate spools: a video's frames before its resize) are more than
    :data:`ADOPT_MAX_UNUSED` of its size."""
    leaves = _lazy_leaves(art)
    names = [getattr(v, "name", None) for _, v in leaves]
    if not (bool(leaves) and all(isinstance(v, LazyArray) and v.path == os.path.abspath(spool_file)
                                 for _, v in leaves) and len(set(names)) == len(names)):
        return False
    try:
        size = os.path.getsize(spool_file)
    except OSError:
        return False
    used = sum(int(v.nbytes) for _, v in leaves)
    return size - used <= ADOPT_MAX_UNUSED * size


def write_artefact(path: str, art: Mapping[str, Any], provenance: Mapping[str, str],
                   adopt: str | None = None) -> None:
    """Write a normalised artefact and its provenance to ``path`` and fsync it.

    Parameters
    ----------
    path : str
        Destination (the caller writes to a temporary name and renames).
    art : dict
        Output of :func:`keypose_flow.engine.hashing.normalize_artefact`.
    provenance : dict of str
        Stored as root attributes ``kf:<name>`` (strings, JSON where structured).
    adopt : str, optional
        A stage's scratch spool file holding every lazy leaf of ``art`` (:func:`can_adopt`): the
        file itself becomes the artefact (its datasets are moved into place, the unused ones deleted,
        the rest written beside them) and is renamed to ``path`` — a long clip is never copied.
    """
    h5py = _h5py()
    if adopt is not None and can_adopt(art, adopt):
        from .arrays import close_files
        close_files(os.path.dirname(os.path.abspath(adopt)))  # the readers' handles of the scratch file
        moves = {where: v.name for where, v in _lazy_leaves(art)}
        with h5py.File(adopt, "r+") as f:
            for name in list(f.keys()):
                if "/" + name not in moves.values():
                    del f[name]
            _write_adopting(f, art, "", moves)
            for k, v in provenance.items():
                f.attrs.create(PROVENANCE_PREFIX + k, str(v), dtype=h5py.string_dtype("utf-8"))
        os.replace(adopt, path)
        fd = os.open(path, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        return
    with h5py.File(path, "w", track_order=False) as f:
        _write_group(f, art)
        for k, v in provenance.items():
            f.attrs.create(PROVENANCE_PREFIX + k, str(v), dtype=h5py.string_dtype("utf-8"))
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _read_attr(v: Any) -> Any:
    h5py = _h5py()
    if isinstance(v, h5py.Empty):
        return None
    if isinstance(v, bytes):
        return v.decode("utf-8")
    if isinstance(v, str):
        return v
    if isinstance(v, (np.bool_, bool)):
        return bool(v)
    if isinstance(v, np.integer):
        return int(v)
    if isinstance(v, np.floating):
        return float(v)
    if isinstance(v, np.ndarray) and v.shape == ():
        return _read_attr(v[()])
    raise TypeError(f"unexpected attribute value {v!r} ({type(v).__name__})")


def _read_group(g: Any, path: str | None = None, big: int | None = None) -> dict:
    h5py = _h5py()
    out: dict = {}
    for k, v in g.attrs.items():
        if k.startswith(PROVENANCE_PREFIX):
            continue
        out[k] = _read_attr(v)
    for k, obj in g.items():
        if isinstance(obj, h5py.Group):
            out[k] = _read_group(obj, path, big)
        elif h5py.check_string_dtype(obj.dtype) is not None:
            raw = obj.asstr()[()] if obj.shape != () else np.array(obj.asstr()[()])
            lst = np.asarray(raw, dtype=object).reshape(obj.shape)
            out[k] = np.array(lst.tolist(), dtype=str).reshape(obj.shape) if lst.size else \
                np.zeros(obj.shape, dtype="<U1")
        elif path is not None and big is not None and obj.chunks is not None and len(obj.shape) >= 3 \
                and obj.dtype.kind in "biuf" and obj.size * obj.dtype.itemsize >= big:
            out[k] = LazyArray(path, obj.name)
        else:
            out[k] = np.asarray(obj[()]) if obj.shape == () else obj[...]
    return out


def read_artefact(path: str, lazy: bool = True) -> dict:
    """Load an artefact written by :func:`write_artefact` (arrays as numpy, scalars as python).

    Parameters
    ----------
    lazy : bool
        Chunked datasets of at least :func:`~keypose_flow.engine.arrays.lazy_bytes` bytes come back as
        :class:`~keypose_flow.engine.arrays.LazyArray` (read on demand from ``path``); False reads
        everything into memory.
    """
    h5py = _h5py()
    with h5py.File(path, "r") as f:
        return _read_group(f, os.path.abspath(path), lazy_bytes() if lazy else None)


def read_provenance(path: str) -> dict[str, str]:
    """The ``kf:`` root attributes of an artefact file, without the prefix."""
    h5py = _h5py()
    with h5py.File(path, "r") as f:
        return {k[len(PROVENANCE_PREFIX):]: _read_attr(v) for k, v in f.attrs.items()
                if k.startswith(PROVENANCE_PREFIX)}


def describe(path: str) -> list[str]:
    """Lines describing every group, dataset (shape, dtype) and attribute of an HDF5 file."""
    h5py = _h5py()
    lines: list[str] = []

    def attrs(obj: Any, indent: str) -> None:
        for k, v in obj.attrs.items():
            val = _read_attr(v)
            s = repr(val)
            if len(s) > 100:
                s = s[:97] + "..."
            lines.append(f"{indent}@{k} = {s}")

    def walk(g: Any, indent: str) -> None:
        attrs(g, indent)
        for k, obj in g.items():
            if isinstance(obj, h5py.Group):
                lines.append(f"{indent}{k}/")
                walk(obj, indent + "  ")
            else:
                dt = "str" if h5py.check_string_dtype(obj.dtype) is not None else str(obj.dtype)
                lines.append(f"{indent}{k}  {tuple(obj.shape)} {dt}")

    with h5py.File(path, "r") as f:
        walk(f, "")
    return lines
