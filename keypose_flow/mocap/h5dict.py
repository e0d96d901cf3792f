"""Nested dicts of numpy arrays and scalars <-> HDF5 groups (plain h5py, nothing pickled).

Used for the shipped motion-model files; the engine's own store handles stage artefacts.
"""
from __future__ import annotations

from keypose_flow.lazy import h5py
import numpy as np

__all__ = ["write_group", "read_group"]


def write_group(g, d: dict) -> None:
    """Write a nested dict into an open h5py group: arrays as datasets (str arrays as UTF-8 strings,
    arrays of more than 64 values gzip-compressed), scalars and strings as attributes, dicts as groups."""
    for k, v in d.items():
        if isinstance(v, dict):
            write_group(g.create_group(k), v)
        elif isinstance(v, np.ndarray):
            if v.dtype.kind == "U":
                g.create_dataset(k, data=v.astype(object), dtype=h5py.string_dtype())
            elif v.size > 64:
                g.create_dataset(k, data=v, compression="gzip", shuffle=True)
            else:
                g.create_dataset(k, data=v)
        else:
            g.attrs[k] = v


def read_group(g) -> dict:
    """Inverse of :func:`write_group`: str datasets come back as numpy ``str_`` arrays, scalar
    attributes as python scalars."""
    out = {k: v for k, v in g.attrs.items()}
    for k, v in g.items():
        if isinstance(v, h5py.Group):
            out[k] = read_group(v)
        elif v.dtype.kind == "O":
            out[k] = np.array([s.decode() if isinstance(s, bytes) else s for s in v[()]], dtype=str)
        else:
            out[k] = v[()]
    for k, v in list(out.items()):
        if isinstance(v, np.generic):
            out[k] = v.item()
        elif isinstance(v, bytes):
            out[k] = v.decode()
    return out
