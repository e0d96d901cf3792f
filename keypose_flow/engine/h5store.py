"""Artefact dict <-> HDF5 file (no pickle anywhere).

Layout: a dict is a group; arrays are datasets (str arrays as variable-length UTF-8 strings); python
scalars, strings and ``None`` (an empty attribute) are attributes of their group. Provenance goes into
root attributes whose names start with ``kf:`` (``kf:plugin``, ``kf:version``, ``kf:params``,
``kf:key``, ``kf:inputs``, ``kf:packages``, ``kf:time``, ``kf:diagnostics``, ``kf:digest``); artefact keys
may not start with ``kf:``. Plain h5py reads every file.
"""
from __future__ import annotations

import os
from typing import Any, Mapping

import numpy as np

__all__ = ["write_artefact", "read_artefact", "read_provenance", "describe"]

PROVENANCE_PREFIX = "kf:"


def _h5py():
    import h5py  # deferred: a fully cached run never imports h5py
    return h5py


def _write_group(g: Any, art: Mapping[str, Any]) -> None:
    h5py = _h5py()
    for k, v in art.items():
        if isinstance(v, dict):
            _write_group(g.create_group(k), v)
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


def write_artefact(path: str, art: Mapping[str, Any], provenance: Mapping[str, str]) -> None:
    """Write a normalised artefact and its provenance to ``path`` and fsync it.

    Parameters
    ----------
    path : str
        Destination (the caller writes to a temporary name and renames).
    art : dict
        Output of :func:`keypose_flow.engine.hashing.normalize_artefact`.
    provenance : dict of str
        Stored as root attributes ``kf:<name>`` (strings, JSON where structured).
    """
    h5py = _h5py()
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


def _read_group(g: Any) -> dict:
    h5py = _h5py()
    out: dict = {}
    for k, v in g.attrs.items():
        if k.startswith(PROVENANCE_PREFIX):
            continue
        out[k] = _read_attr(v)
    for k, obj in g.items():
        if isinstance(obj, h5py.Group):
            out[k] = _read_group(obj)
        elif h5py.check_string_dtype(obj.dtype) is not None:
            raw = obj.asstr()[()] if obj.shape != () else np.array(obj.asstr()[()])
            lst = np.asarray(raw, dtype=object).reshape(obj.shape)
            out[k] = np.array(lst.tolist(), dtype=str).reshape(obj.shape) if lst.size else \
                np.zeros(obj.shape, dtype="<U1")
        else:
            out[k] = np.asarray(obj[()]) if obj.shape == () else obj[...]
    return out


def read_artefact(path: str) -> dict:
    """Load an artefact written by :func:`write_artefact` (arrays as numpy, scalars as python)."""
    h5py = _h5py()
    with h5py.File(path, "r") as f:
        return _read_group(f)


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
