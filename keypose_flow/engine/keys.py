"""Cache keys: the digest of everything a stage's output depends on, and why two keys differ.

``key_inputs`` (stored in every manifest and run record) holds: the key schema, the plugin id and
version, the code fingerprint ``{module: digest}``, the canonical resolved parameters, the content
digest of each connected input artefact, the versions of python/numpy/scipy/opencv/h5py, and the
content digests of the stage's ``source_files``. The key is the digest of its canonical JSON.
"""
from __future__ import annotations

import os
import platform
import sys
from typing import Any

from .hashing import digest_json

__all__ = ["KEY_SCHEMA", "package_versions", "cache_key", "diff_key_inputs", "environment_stamp"]

KEY_SCHEMA = 1
_PACKAGES = {
    "numpy": ("numpy",),
    "scipy": ("scipy",),
    "opencv": ("opencv-python-headless", "opencv-python", "opencv-contrib-python-headless",
               "opencv-contrib-python"),
    "h5py": ("h5py",),
}
_versions: dict[str, str] | None = None


def environment_stamp() -> list:
    """What changes when packages are installed or upgraded: the interpreter and the mtime of every
    ``site-packages`` folder on ``sys.path`` (installing or removing a distribution, editable or not,
    touches it). Script and plugin folders are left out: they vary per invocation."""
    stamp: list = [sys.version, sys.prefix]
    for p in sys.path:
        if os.path.basename(os.path.normpath(p)) in ("site-packages", "dist-packages"):
            try:
                stamp.append([p, os.stat(p).st_mtime_ns])
            except OSError:
                stamp.append([p, None])
    return stamp


def package_versions(memo: dict | None = None) -> dict[str, str]:
    """Versions of python and the numerical packages (``"absent"`` when not installed).

    Parameters
    ----------
    memo : dict, optional
        Persistent memo (the cache's ``.memo/env.json``): reused while :func:`environment_stamp` is
        unchanged, which spares importing ``importlib.metadata`` on every run.
    """
    global _versions
    if _versions is not None:
        return dict(_versions)
    if memo is not None:
        rec = memo.get("packages")
        if rec and rec.get("stamp") == environment_stamp() and set(rec.get("versions", {})) >= set(_PACKAGES):
            _versions = dict(rec["versions"])
            return dict(_versions)
    import importlib.metadata
    v = {"python": platform.python_version()}
    for label, dists in _PACKAGES.items():
        v[label] = "absent"
        for d in dists:
            try:
                v[label] = importlib.metadata.version(d)
                break
            except importlib.metadata.PackageNotFoundError:
                continue
    _versions = v
    if memo is not None:
        memo["packages"] = {"stamp": environment_stamp(), "versions": dict(v)}
        memo["_dirty"] = True
    return dict(v)


def cache_key(key_inputs: dict[str, Any]) -> str:
    """The cache key: digest of the canonical JSON of ``key_inputs``."""
    return digest_json(key_inputs)


def _fmt(v: Any) -> str:
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


def diff_key_inputs(old: dict, new: dict, port_sources: dict[str, str] | None = None) -> list[str]:
    """Field-by-field differences between two ``key_inputs`` (empty when equal).

    Parameters
    ----------
    port_sources : {port: "STAGE.OUTPUT"}, optional
        To name the upstream stage of a changed input digest.
    """
    out: list[str] = []
    port_sources = port_sources or {}
    for field in ("schema", "plugin", "version"):
        if old.get(field) != new.get(field):
            out.append(f"{field}: {_fmt(old.get(field))} -> {_fmt(new.get(field))}")
    for field, label in (("params", "parameter"), ("code", "code module"), ("inputs", "input"),
                         ("packages", "package"), ("sources", "source file")):
        a, b = old.get(field, {}) or {}, new.get(field, {}) or {}
        for k in sorted(set(a) | set(b)):
            if k not in a:
                out.append(f"{label} {k}: added ({_fmt(b[k]) if field == 'params' else str(b[k])[:12]})")
            elif k not in b:
                out.append(f"{label} {k}: removed")
            elif a[k] != b[k]:
                if field == "params" or field == "packages":
                    out.append(f"{label} {k}: {_fmt(a[k])} -> {_fmt(b[k])}")
                elif field == "inputs":
                    src = port_sources.get(k)
                    short = [v if str(v).startswith("unknown") else str(v)[:12] for v in (a[k], b[k])]
                    out.append(f"{label} {k}" + (f" (from {src})" if src else "") +
                               f": upstream digest {short[0]} -> {short[1]}")
                else:
                    out.append(f"{label} {k}: content changed ({str(a[k])[:12]} -> {str(b[k])[:12]})")
    return out
